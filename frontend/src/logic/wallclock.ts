/** Run time to wall-clock time for the plots' hover readout. The rig's clock can run faster
 * than the wall's (a simulated rig at --sim-speed 5), so the map is kept as samples (run time,
 * wall time) and interpolated between them, not as one offset. */

export class WallClock {
  private t: number[] = [];
  private wall: number[] = [];

  constructor(private readonly everyS = 0.5) {}

  clear(): void {
    this.t = [];
    this.wall = [];
  }

  /** A sample: run time t (s) was at wall time wallS (s since the epoch). Kept at most every
   * `everyS` of run time; a time before the last one (a new run) starts afresh. */
  push(t: number, wallS: number): void {
    if (t < (this.t[this.t.length - 1] ?? -Infinity)) this.clear();
    const lastT = this.t[this.t.length - 1];
    if (lastT !== undefined && t - lastT < this.everyS) return;
    this.t.push(t);
    this.wall.push(wallS);
  }

  /** The wall time (s since the epoch) of run time t, or null when nothing is known. */
  at(t: number): number | null {
    const n = this.t.length;
    if (n === 0) return null;
    let lo = 0;
    let hi = n - 1;
    if (t <= (this.t[0] ?? 0) || n === 1) return (this.wall[0] ?? 0) + (t - (this.t[0] ?? 0)) * this.rate(0);
    if (t >= (this.t[hi] ?? 0)) return (this.wall[hi] ?? 0) + (t - (this.t[hi] ?? 0)) * this.rate(hi - 1);
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if ((this.t[mid] ?? 0) <= t) lo = mid;
      else hi = mid;
    }
    return (this.wall[lo] ?? 0) + (t - (this.t[lo] ?? 0)) * this.rate(lo);
  }

  /** Wall seconds per run second between samples i and i+1 (1 when unknown). */
  private rate(i: number): number {
    const dt = (this.t[i + 1] ?? NaN) - (this.t[i] ?? NaN);
    const dw = (this.wall[i + 1] ?? NaN) - (this.wall[i] ?? NaN);
    return Number.isFinite(dt) && Number.isFinite(dw) && dt > 0 ? dw / dt : 1;
  }
}

/** "12.34 s · 17:58:03.120" (local time), or the run time alone when the wall time is unknown. */
export function hoverTime(t: number, wallS: number | null): string {
  const run = `${t.toFixed(2)} s`;
  if (wallS === null) return run;
  const d = new Date(wallS * 1000);
  const p = (x: number, w = 2): string => String(x).padStart(w, "0");
  return `${run} · ${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}.${p(d.getMilliseconds(), 3)}`;
}
