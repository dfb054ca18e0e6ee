import { describe, expect, it } from "vitest";
import {
  MAX_HEIGHT_PX,
  MIN_HEIGHT_PX,
  moved,
  parseLayout,
  resolveTheme,
  withHeight,
  withShown,
} from "../src/logic/layout";
import { decimateColumns, minMaxIndices } from "../src/logic/decimate";
import { calibrationSegments, markerOf, markersOfEvents, setpointSteps } from "../src/logic/markers";
import { axisSize, tickLabels } from "../src/logic/ticks";
import { WallClock, hoverTime } from "../src/logic/wallclock";

/** A PWM-like pulse-width trace: 0 ms for 7 rows, then a pulse of 3 rows whose height varies. */
function pulses(n: number): { t: number[]; w: number[] } {
  const t: number[] = [];
  const w: number[] = [];
  for (let i = 0; i < n; i++) {
    t.push(i * 0.002);
    w.push(i % 10 >= 7 ? 20 + (i % 97) : 0);
  }
  return { t, w };
}

describe("min/max-per-pixel decimation", () => {
  it("keeps every pixel column's min and max of a pulse-width trace", () => {
    const { t, w } = pulses(100_000);
    const buckets = 500;
    const keep = minMaxIndices(t, [w], buckets);
    expect(keep.length).toBeLessThan(4 * buckets + 1);
    const span = (t[t.length - 1]! - t[0]!) / buckets;
    const col = (x: number) => Math.min(buckets - 1, Math.floor((x - t[0]!) / span));
    const full = new Map<number, [number, number]>();
    t.forEach((x, i) => {
      const c = col(x);
      const [lo, hi] = full.get(c) ?? [Infinity, -Infinity];
      full.set(c, [Math.min(lo, w[i]!), Math.max(hi, w[i]!)]);
    });
    const kept = new Map<number, [number, number]>();
    for (const i of keep) {
      const c = col(t[i]!);
      const [lo, hi] = kept.get(c) ?? [Infinity, -Infinity];
      kept.set(c, [Math.min(lo, w[i]!), Math.max(hi, w[i]!)]);
    }
    expect(kept).toEqual(full); // no pulse lost, no trough filled: every column's extremes drawn
  });
  it("takes every n-th row no more: a stride that aliases the pulses away is not what it does", () => {
    const { t, w } = pulses(100_000);
    const strided = w.filter((_, i) => i % 10 === 0); // every 10th row: all in the off part
    expect(Math.max(...strided)).toBe(0);
    const [, dw] = decimateColumns([t, w], 300);
    expect(Math.max(...(dw as number[]))).toBe(Math.max(...w));
    expect(Math.min(...(dw as number[]))).toBe(0);
  });
  it("keeps rows in time order, every series' extremes, and all rows when few", () => {
    const t = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9];
    expect(minMaxIndices(t, [t], 5)).toEqual(t); // <= 4 rows a bucket: all
    const n = 1000;
    const tt = Array.from({ length: n }, (_, i) => i);
    const a = tt.map((i) => (i === 123 ? 99 : 0));
    const b = tt.map((i) => (i === 777 ? -99 : 0));
    const keep = minMaxIndices(tt, [a, b], 10);
    expect(keep).toContain(123);
    expect(keep).toContain(777);
    expect([...keep].sort((x, y) => x - y)).toEqual(keep);
    expect(minMaxIndices([], [[]], 10)).toEqual([]);
    const withNulls = decimateColumns([tt, tt.map((i) => (i % 2 ? null : i))], 10);
    expect(withNulls[0]!.length).toBe(withNulls[1]!.length);
  });
});

describe("tick labels", () => {
  it("tells close strain ticks apart (not two '0.019')", () => {
    const labels = tickLabels([0.0185, 0.019, 0.0195, 0.02]);
    expect(new Set(labels).size).toBe(4);
    expect(labels).toEqual(["0.0185", "0.0190", "0.0195", "0.0200"]);
  });
  it("uses as few decimals as the step needs", () => {
    expect(tickLabels([0, 50, 100, 150])).toEqual(["0", "50", "100", "150"]);
    expect(tickLabels([-0.2, 0, 0.2])).toEqual(["-0.2", "0.0", "0.2"]);
    expect(tickLabels([38.5, 39, 39.5])).toEqual(["38.5", "39.0", "39.5"]);
  });
  it("sizes the axis for its longest label and its title", () => {
    expect(axisSize(["0.0185"], true)).toBeGreaterThan(axisSize(["5"], true));
    expect(axisSize(["5"], true)).toBeGreaterThan(axisSize(["5"], false));
  });
});

describe("markers", () => {
  it("words each event kind and drops the others", () => {
    const g = markerOf({ kind: "gains_applied", paper: { kp: 61, kd: 0.5 }, model: { lead_s: 0.2 }, wire: null }, 3);
    expect(g).toEqual({ t: 3, kind: "gains", text: "gains applied (every wire): paper kp 61, kd 0.5; model lead_s 0.2" });
    expect(markerOf({ kind: "tripped", estop: true, reason: "api" }, 1)?.kind).toBe("estop");
    expect(markerOf({ kind: "tripped", estop: false, reason: "over 90 °C" }, 1)?.text).toBe("tripped: over 90 °C");
    expect(markerOf({ kind: "preheat_done" }, 2)?.kind).toBe("preheat");
    expect(markerOf({ kind: "note", text: "hi" }, 2)?.text).toBe("note: hi");
    expect(markerOf({ kind: "stats" }, 2)).toBeNull();
    expect(markerOf({ kind: "note", text: "x" }, null)).toBeNull();
  });
  it("orders a stored run's events by their run time", () => {
    const m = markersOfEvents([
      { kind: "note", text: "b", run_t_s: 5 },
      { kind: "run_started", run_t_s: 0 },
      { kind: "gains_applied", paper: {}, model: {}, run_t_s: 2 },
    ]);
    expect(m.map((x) => x.t)).toEqual([2, 5]);
  });
  it("finds set-point steps, not a ramp's small changes", () => {
    const t = [0, 1, 2, 3, 4, 5];
    const ref = [40, 40, 50, 50.5, 51, null];
    const steps = setpointSteps(t, ref, 0);
    expect(steps).toEqual([{ t: 2, kind: "setpoint", text: "set point wire 0: 40.0 → 50.0 °C" }]);
  });
  it("marks a calibration's segments where each width starts", () => {
    const m = calibrationSegments([
      { width_ms: 10, t_on_s: 5, t_off_s: 65 },
      { width_ms: 30, t_on_s: 155, t_off_s: 215 },
    ]);
    expect(m.map((x) => x.t)).toEqual([5, 155]);
    expect(m[1]!.text).toBe("calibration segment 2 of 2: 30 ms");
  });
});

describe("wall clock", () => {
  it("interpolates a rig clock running 5x the wall's", () => {
    const c = new WallClock(0.5);
    for (let t = 0; t <= 10; t += 0.1) c.push(t, 1000 + t / 5);
    expect(c.at(5)).toBeCloseTo(1001, 6);
    expect(c.at(12)).toBeCloseTo(1002.4, 6); // beyond the last sample: at its rate
    c.push(0, 2000); // a new run
    expect(c.at(0)).toBe(2000);
    expect(new WallClock().at(1)).toBeNull();
  });
  it("shows run time and local wall-clock time", () => {
    expect(hoverTime(12.345, null)).toBe("12.35 s");
    expect(hoverTime(1, new Date(2026, 0, 1, 17, 58, 3, 120).getTime() / 1000)).toBe("1.00 s · 17:58:03.120");
  });
});

describe("plot layout", () => {
  const names = ["temp", "error", "width", "strain", "stress"] as const;
  it("reads a saved layout back checked, defaults for anything else", () => {
    expect(parseLayout(null, names)).toEqual({ order: [...names], hidden: [], heights: {} });
    expect(parseLayout("{not json", names).order).toEqual([...names]);
    const l = parseLayout(
      JSON.stringify({ order: ["stress", "temp", "bogus", "temp"], hidden: ["error", "x"], heights: { width: 5000, temp: 10, y: 3 } }),
      names,
    );
    expect(l.order).toEqual(["stress", "temp", "error", "width", "strain"]); // unknown dropped, missing added
    expect(l.hidden).toEqual(["error"]);
    expect(l.heights).toEqual({ width: MAX_HEIGHT_PX, temp: MIN_HEIGHT_PX });
  });
  it("moves, hides and sizes a plot", () => {
    const l = parseLayout(null, names);
    expect(moved(l, "stress", -1).order).toEqual(["temp", "error", "width", "stress", "strain"]);
    expect(moved(l, "temp", -1).order).toEqual([...names]); // already first
    expect(withShown(withShown(l, "error", false), "error", true).hidden).toEqual([]);
    expect(withHeight(l, "width", 300).heights).toEqual({ width: 300 });
  });
  it("follows the system's theme unless one is chosen", () => {
    expect(resolveTheme(null, true)).toBe("dark");
    expect(resolveTheme("system", false)).toBe("light");
    expect(resolveTheme("light", true)).toBe("light");
    expect(resolveTheme("dark", false)).toBe("dark");
  });
});
