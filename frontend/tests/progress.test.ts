import { describe, expect, it } from "vitest";
import {
  calibrationProgressText,
  clockSpeed,
  formatDuration,
  phaseOf,
  planningText,
  runProgressText,
  segmentAt,
} from "../src/logic/progress";

const health = (driver: string, sim_speed: number, actual_x: number | null) => ({
  driver,
  sim_speed,
  loop: { sim_clock: actual_x === undefined ? null : { actual_x } },
});

describe("progress in words", () => {
  it("formats wall-clock durations", () => {
    expect(formatDuration(44.6)).toBe("45 s");
    expect(formatDuration(380)).toBe("6 min 20 s");
    expect(formatDuration(120)).toBe("2 min");
    expect(formatDuration(3900)).toBe("1 h 05 min");
    expect(formatDuration(-1)).toBe("—");
  });

  it("names the phase from the latest row", () => {
    expect(phaseOf({ flags: 1 | 4, T_ref_C: [null], T_meas_C: [30] })).toBe("preheat");
    expect(phaseOf({ flags: 1, T_ref_C: [45], T_meas_C: [44.5] })).toBe("tracking");
    expect(phaseOf({ flags: 1, T_ref_C: [40], T_meas_C: [48] })).toBe("cooling");
    // one wire cooling, one tracking: tracking; a held-off wire (no reference) does not count
    expect(phaseOf({ flags: 1, T_ref_C: [40, 50], T_meas_C: [48, 50] })).toBe("tracking");
    expect(phaseOf({ flags: 1, T_ref_C: [40, null], T_meas_C: [48, 22] })).toBe("cooling");
    expect(phaseOf({})).toBe("tracking");
  });

  it("takes the rig clock's measured speed, else the asked one; 1 on hardware", () => {
    expect(clockSpeed(health("sim", 5, 4.8))).toBe(4.8);
    expect(clockSpeed(health("sim", 5, null))).toBe(5);
    expect(clockSpeed(health("serial", 5, 4.8))).toBe(1);
  });

  it("says t of T and the wall-clock time left at the clock's speed", () => {
    const run = { id: 5, progress: 0.1, duration_s: 120 };
    const latest = { flags: 1, t_traj_s: 12.34, T_ref_C: [45], T_meas_C: [44.9] };
    expect(runProgressText(run, latest, 5)).toBe(
      "Run 5 is running: tracking, t = 12.3 of 120.0 s; about 22 s left at 5x.",
    );
    expect(runProgressText(run, latest, 1)).toBe("Run 5 is running: tracking, t = 12.3 of 120.0 s; about 1 min 48 s left.");
    expect(runProgressText(run, { flags: 5, t_traj_s: -1, T_meas_C: [31.25] }, 5)).toBe(
      "Run 5 is running: preheating to the first value (now 31.3 °C); then 120.0 s of tracking.",
    );
    expect(runProgressText({ ...run, purpose: "calibration_thermal" }, latest, 5)).toBe(
      "Run 5 is running: thermal calibration (open loop), t = 12.3 of 120.0 s; about 22 s left at 5x.",
    );
    // no row yet: the run's own fraction
    expect(runProgressText(run, {}, 2)).toBe("Run 5 is running: tracking, t = 12.0 of 120.0 s; about 54 s left at 2x.");
  });
});

describe("a calibration job's progress", () => {
  const segments = [
    { width_ms: 10, x_A2: 0.2, t_on_s: 10, t_off_s: 130, after_s: 90 },
    { width_ms: 60, x_A2: 1.2, t_on_s: 220, t_off_s: 340, after_s: 90 },
  ];
  it("finds the segment and whether its width is on", () => {
    expect(segmentAt(segments, 5)).toMatchObject({ k: 1, phase: "cooling" });
    expect(segmentAt(segments, 50)).toMatchObject({ k: 1, phase: "heating" });
    expect(segmentAt(segments, 200)).toMatchObject({ k: 1, phase: "cooling" });
    expect(segmentAt(segments, 230)).toMatchObject({ k: 2, phase: "heating" });
    expect(segmentAt(segments, 1000)).toMatchObject({ k: 2, phase: "cooling" });
    expect(segmentAt([], 3)).toBeNull();
  });
  it("says the width, segment k of n, t of T and the time left", () => {
    const job = { run_id: 7, progress: 230 / 430, duration_s: 430, segments };
    expect(calibrationProgressText(job, 10)).toBe(
      "Calibration run 7: segment 2 of 2, 60 ms (x = 1.2 A²) on, t = 230 of 430 s; about 20 s left at 10x.",
    );
    expect(calibrationProgressText({ ...job, progress: 0 }, 1)).toContain("segment 1 of 2, 10 ms (x = 0.20 A²) waiting");
  });
});

describe("planningText", () => {
  it("says the planning in words, about how long and how long so far", () => {
    expect(planningText(5, { phase: "planning", started_s: 1000, estimate_s: 12.4 }, 1004.2)).toBe(
      "Run 5: Planning the heating: about 12 s (4 s so far); it starts when the plan is made.",
    );
    expect(planningText(6, { phase: "planning", estimate_s: 75 }, 0)).toBe(
      "Run 6: Planning the heating: about 1 min 15 s; it starts when the plan is made.",
    );
    expect(planningText(7, null, 0)).toBe("Run 7: Planning the heating: a moment; it starts when the plan is made.");
    expect(planningText(8, { phase: "planning", started_s: 1000, estimate_s: 14 }, 1030)).toBe(
      "Run 8: Planning the heating: 30 s so far, longer than the 14 s expected (a busy machine plans slower); it starts when the plan is made.",
    );
  });
});
