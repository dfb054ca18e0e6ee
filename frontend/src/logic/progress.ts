/** A run's and a calibration job's progress in words and numbers: the phase (preheat /
 * tracking / cooling), "t of T s", and the time left in wall-clock terms at the rig's clock
 * speed (a simulated rig runs faster than real time). Pure: everything is passed in. */

/** The latest telemetry row as the health reports it (an open record: read defensively). */
export type LatestRow = Record<string, unknown>;

export type Phase = "preheat" | "tracking" | "cooling";

const PREHEATING_FLAG = 4; // backend/loop/ring.py: PREHEATING
const COOLING_MARGIN_C = 1; // measured above the reference by more than this: the wire is cooling to it

/** "45 s", "6 min 20 s", "1 h 05 min" (wall clock). */
export function formatDuration(s: number): string {
  if (!Number.isFinite(s) || s < 0) return "—";
  const r = Math.round(s);
  if (r < 60) return `${r} s`;
  if (r < 3600) {
    const sec = r % 60;
    return `${Math.floor(r / 60)} min${sec ? ` ${sec} s` : ""}`;
  }
  return `${Math.floor(r / 3600)} h ${String(Math.floor((r % 3600) / 60)).padStart(2, "0")} min`;
}

const nums = (v: unknown): number[] =>
  Array.isArray(v) ? v.filter((x): x is number => typeof x === "number" && Number.isFinite(x)) : [];
const num = (v: unknown): number | null => (typeof v === "number" && Number.isFinite(v) ? v : null);

/** The phase of the run in the latest row: preheat while the loop preheats; cooling while every
 * wire with a reference reads more than 1 °C above it (it is let cool toward a lower set-point);
 * else tracking. */
export function phaseOf(latest: LatestRow): Phase {
  const flags = num(latest["flags"]) ?? 0;
  if (flags & PREHEATING_FLAG) return "preheat";
  const ref = Array.isArray(latest["T_ref_C"]) ? (latest["T_ref_C"] as unknown[]) : [];
  const meas = Array.isArray(latest["T_meas_C"]) ? (latest["T_meas_C"] as unknown[]) : [];
  const pairs = ref
    .map((r, w) => [num(r), num(meas[w])] as const)
    .filter((p): p is readonly [number, number] => p[0] !== null && p[1] !== null);
  if (pairs.length && pairs.every(([r, m]) => m - r > COOLING_MARGIN_C)) return "cooling";
  return "tracking";
}

/** The rig clock's speed, x real time: the simulated clock's measured speed, else the asked one;
 * 1 on hardware. */
export function clockSpeed(health: {
  driver: string;
  sim_speed: number;
  loop: { sim_clock?: { actual_x: number | null } | null };
}): number {
  if (health.driver !== "sim") return 1;
  const actual = health.loop.sim_clock?.actual_x ?? null;
  const x = actual !== null && actual > 0 ? actual : health.sim_speed;
  return x > 0 ? x : 1;
}

const speedText = (x: number): string => (Math.abs(x - 1) < 0.05 ? "" : ` at ${x.toPrecision(2).replace(/\.0$/, "")}x`);

/** A run's heating plans being made (the `planned` controller), as GET /api/runs/{id} gives them. */
export interface PlanningPhase {
  phase: string;
  started_s?: number | null;
  estimate_s?: number | null;
  elapsed_s?: number | null;
}

/** "Run 5: Planning the heating: about 12 s (4 s so far); it starts when the plan is made."
 * now_s: the wall clock, s since the epoch (the time so far counts from the plan's start). */
export function planningText(runId: number, plan: PlanningPhase | null | undefined, now_s: number): string {
  const est = plan?.estimate_s ?? null;
  const started = plan?.started_s ?? null;
  const so = started !== null ? Math.max(0, now_s - started) : (plan?.elapsed_s ?? null);
  if (est !== null && so !== null && so > est + 1) {
    // the estimate was this machine's pace at the last plan: say it is taking longer, not "about 14 s" at 30 s
    return `Run ${runId}: Planning the heating: ${formatDuration(so)} so far, longer than the ${formatDuration(Math.max(est, 1))} expected (a busy machine plans slower); it starts when the plan is made.`;
  }
  const about = est !== null ? `about ${formatDuration(Math.max(est, 1))}` : "a moment";
  const sofar = so !== null ? ` (${formatDuration(so)} so far)` : "";
  return `Run ${runId}: Planning the heating: ${about}${sofar}; it starts when the plan is made.`;
}

/** "Run 5 is running: tracking, t = 12.3 of 120.0 s; about 22 s left at 5x." */
export function runProgressText(
  run: { id: number; progress: number; duration_s: number; purpose?: string },
  latest: LatestRow,
  speed: number,
): string {
  // an open-loop calibration run tracks nothing: its segments are the Calibration section's
  const phase = run.purpose === "calibration_thermal" ? "thermal calibration (open loop)" : phaseOf(latest);
  const T = run.duration_s;
  if (phase === "preheat") {
    const meas = nums(latest["T_meas_C"]).map((t) => t.toFixed(1));
    return `Run ${run.id} is running: preheating to the first value (now ${meas.join(", ") || "—"} °C); then ${T.toFixed(1)} s of tracking.`;
  }
  const tRow = num(latest["t_traj_s"]);
  const t = Math.min(Math.max(tRow ?? run.progress * T, 0), T);
  const left = (T - t) / speed;
  return `Run ${run.id} is running: ${phase}, t = ${t.toFixed(1)} of ${T.toFixed(1)} s; about ${formatDuration(left)} left${speedText(speed)}.`;
}

export interface Segment {
  width_ms: number;
  x_A2: number;
  t_on_s: number;
  t_off_s: number;
  after_s: number;
}

/** Where a thermal calibration's plan is at trajectory time `t` (s): segment k (1-based) of n,
 * and whether that width is on or the wire cools before or after it. */
export function segmentAt(segments: readonly Segment[], t: number): { k: number; seg: Segment; phase: "heating" | "cooling" } | null {
  const n = segments.length;
  if (n === 0) return null;
  let k = segments.findIndex((s) => t < s.t_off_s + s.after_s);
  if (k < 0) k = n - 1;
  const seg = segments[k];
  if (seg === undefined) return null;
  return { k: k + 1, seg, phase: t >= seg.t_on_s && t < seg.t_off_s ? "heating" : "cooling" };
}

/** "Calibration run 7: segment 3 of 11, 60 ms (x = 0.36 A²) on, t = 500 of 2400 s; about 6 min 20 s left at 5x." */
export function calibrationProgressText(
  job: { run_id: number; progress: number; duration_s: number; segments: readonly Segment[] },
  speed: number,
): string {
  const T = job.duration_s;
  const t = Math.min(Math.max(job.progress * T, 0), T);
  const at = segmentAt(job.segments, t);
  const where = at
    ? `segment ${at.k} of ${job.segments.length}, ${at.seg.width_ms} ms (x = ${at.seg.x_A2.toPrecision(2)} A²) ` +
      (at.phase === "heating" ? "on" : t < at.seg.t_on_s ? "waiting (outputs off)" : "cooling (outputs off)")
    : "no segments";
  return `Calibration run ${job.run_id}: ${where}, t = ${t.toFixed(0)} of ${T.toFixed(0)} s; about ${formatDuration((T - t) / speed)} left${speedText(speed)}.`;
}
