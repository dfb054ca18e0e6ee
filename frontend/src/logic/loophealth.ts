/** The header's loop pill: its words, its title and its colour from the health's loop figures.
 * The health's `ticks` and `late_ticks` count over the server's whole life, so a loop late an
 * hour ago and a loop late now read alike; the pill's colour follows the recent ticks (the
 * health answers of the last few seconds) and the simulated clock's note ("running at 3.41x of
 * the asked 5x: the loop cannot keep up"), which the pill also says. Pure: the times are passed in. */
import type { components } from "../generated/openapi";

type LoopHealth = components["schemas"]["LoopHealth"];

/** One health answer's loop counts, and when (ms, the panel's clock) it came. */
export interface LoopSample {
  at_ms: number;
  ticks: number;
  late: number;
}

/** How far back "recent" reaches, ms. */
export const RECENT_MS = 5000;
/** Late over this fraction of the recent ticks: the pill warns (the loop counts a tick late past 1 ms). */
export const LATE_WARN = 0.01;

export type PillLevel = "ok" | "warn" | "bad";

export interface LoopPill {
  text: string;
  title: string;
  level: PillLevel;
}

/** The samples within RECENT_MS of `now` (the newest is always kept), `now` added; a loop whose
 * counts fell (it restarted) starts the window again. */
export function keepRecent(samples: readonly LoopSample[], now: LoopSample): LoopSample[] {
  const last = samples[samples.length - 1];
  if (last && (now.ticks < last.ticks || now.late < last.late)) return [now];
  const within = samples.filter((s) => now.at_ms - s.at_ms <= RECENT_MS);
  // keep the oldest sample just outside the window, so a window always spans about RECENT_MS
  const older = samples.filter((s) => now.at_ms - s.at_ms > RECENT_MS);
  const edge = older[older.length - 1];
  return [...(edge ? [edge] : []), ...within, now];
}

/** The late fraction of the ticks between the window's first and last sample, and the
 * window's length (s); null until two samples differ in ticks. */
export function recentLate(samples: readonly LoopSample[]): { fraction: number; span_s: number } | null {
  const first = samples[0];
  const last = samples[samples.length - 1];
  if (!first || !last || last.ticks <= first.ticks) return null;
  return { fraction: (last.late - first.late) / (last.ticks - first.ticks), span_s: (last.at_ms - first.at_ms) / 1000 };
}

function percent(f: number): string {
  const p = f * 100;
  return p === 0 ? "0%" : p < 0.1 ? "<0.1%" : p < 10 ? `${p.toFixed(1)}%` : `${p.toFixed(0)}%`;
}

/** The pill for the loop: bad when the instrument is degraded, warn when the recent ticks are
 * late (over LATE_WARN) or the simulated clock cannot keep the asked speed, else ok. */
export function loopPill(loop: LoopHealth, status: "ok" | "degraded", recent: ReturnType<typeof recentLate>): LoopPill {
  const note = loop.sim_clock?.note ?? null;
  const lateNow = recent !== null && recent.fraction > LATE_WARN;
  const level: PillLevel = status !== "ok" ? "bad" : note !== null || lateNow ? "warn" : "ok";
  const now = recent === null ? "" : `, late now ${percent(recent.fraction)}`;
  const total = `since start: p99 ${loop.lateness_us.p99.toFixed(0)} µs, late ${loop.late_ticks}/${loop.ticks}`;
  const text = `loop: ${loop.rate_hz} Hz${now} · ${total}${note ? ` · ${note}` : ""}`;
  const title = [
    status !== "ok" ? "The instrument is degraded (the loop is not ready or not alive)." : "",
    note ? `The simulated clock is ${note}.` : "",
    recent === null
      ? "Late now: not known yet (two health answers are needed)."
      : `Late now: ${percent(recent.fraction)} of the ticks of the last ${recent.span_s.toFixed(1)} s woke over 1 ms late (amber above ${percent(LATE_WARN)}).`,
    `Since the server started: ${loop.late_ticks} of ${loop.ticks} ticks late, p99 ${loop.lateness_us.p99.toFixed(0)} µs, max ${loop.lateness_us.max.toFixed(0)} µs.`,
  ]
    .filter(Boolean)
    .join(" ");
  return { text, title, level };
}
