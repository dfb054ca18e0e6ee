import { describe, expect, it } from "vitest";
import type { components } from "../src/generated/openapi";
import { LATE_WARN, RECENT_MS, keepRecent, loopPill, recentLate } from "../src/logic/loophealth";

type LoopHealth = components["schemas"]["LoopHealth"];

const loop = (ticks: number, late: number, note: string | null = null): LoopHealth => ({
  rate_hz: 500,
  ticks,
  late_ticks: late,
  lateness_us: { p50: 40, p99: 25119, p999: 30000, max: 41000 },
  realtime: {},
  restarts: 0,
  events_dropped: 0,
  gc_max_us: 0,
  sim_clock: { asked_x: 5, actual_x: note ? 3.41 : 5, ratio: note ? 0.68 : 1, slowed_s: 0, note },
});

const NOTE = "running at 3.41x of the asked 5x: the loop cannot keep up";

describe("the loop pill", () => {
  it("keeps the health answers of the last few seconds, and starts again when the loop restarts", () => {
    let s = keepRecent([], { at_ms: 0, ticks: 0, late: 0 });
    for (let t = 1000; t <= 10_000; t += 1000) s = keepRecent(s, { at_ms: t, ticks: t, late: 0 });
    const first = s[0]!;
    expect(10_000 - first.at_ms).toBeGreaterThanOrEqual(RECENT_MS);
    expect(10_000 - first.at_ms).toBeLessThanOrEqual(RECENT_MS + 1000);
    expect(keepRecent(s, { at_ms: 11_000, ticks: 5, late: 0 })).toEqual([{ at_ms: 11_000, ticks: 5, late: 0 }]);
  });

  it("counts the late ticks of the window, not of the server's life", () => {
    // late for most of its life, on time in the last 5 s
    const quiet = [
      { at_ms: 0, ticks: 564_166, late: 371_698 },
      { at_ms: 5000, ticks: 566_666, late: 371_700 },
    ];
    const r = recentLate(quiet)!;
    expect(r.fraction).toBeCloseTo(2 / 2500);
    expect(r.span_s).toBe(5);
    expect(loopPill(loop(566_666, 371_700), "ok", r).level).toBe("ok");
    expect(recentLate(quiet.slice(0, 1))).toBeNull();
  });

  it("warns while the recent ticks are late, though the health says ok", () => {
    const late = recentLate([
      { at_ms: 0, ticks: 1000, late: 0 },
      { at_ms: 2000, ticks: 2000, late: 500 },
    ]);
    const pill = loopPill(loop(2000, 500), "ok", late);
    expect(pill.level).toBe("warn");
    expect(pill.text).toBe("loop: 500 Hz, late now 50% · since start: p99 25119 µs, late 500/2000");
    expect(pill.title).toContain("50% of the ticks of the last 2.0 s");
    // just at the threshold: not yet
    const edge = recentLate([
      { at_ms: 0, ticks: 0, late: 0 },
      { at_ms: 1000, ticks: 1000, late: 1000 * LATE_WARN },
    ]);
    expect(loopPill(loop(1000, 10), "ok", edge).level).toBe("ok");
  });

  it("says the simulated clock's note, and warns with it", () => {
    const pill = loopPill(loop(10, 0, NOTE), "ok", null);
    expect(pill.level).toBe("warn");
    expect(pill.text).toContain(NOTE);
    expect(pill.title).toContain(`The simulated clock is ${NOTE}.`);
    expect(pill.title).toContain("not known yet");
  });

  it("is red when the instrument is degraded", () => {
    expect(loopPill(loop(10, 0, NOTE), "degraded", null).level).toBe("bad");
    expect(loopPill({ ...loop(10, 0), sim_clock: null }, "ok", null).level).toBe("ok");
  });
});
