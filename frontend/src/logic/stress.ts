/** Force sensing in the live plots: each wire's stress (MPa) and its ±1 sd band,
 * from telemetry's stress_MPa / stress_sd_MPa. Null where not sensed (outside the
 * transformation, or no encoder): the plot leaves a gap there. */
import { lowerBound } from "./series";

type V = number | null;

export class StressStore {
  t: V[] = [];
  sigma: V[][];
  sd: V[][];

  constructor(readonly wires: number) {
    this.sigma = Array.from({ length: wires }, () => []);
    this.sd = Array.from({ length: wires }, () => []);
  }

  get length(): number {
    return this.t.length;
  }

  clear(): void {
    this.t = [];
    for (let w = 0; w < this.wires; w++) {
      this.sigma[w] = [];
      this.sd[w] = [];
    }
  }

  /** One row: the time and, per wire, σ and its sd (missing wires: null). */
  push(t: number, sigma: readonly V[], sd: readonly V[]): void {
    this.t.push(t);
    for (let w = 0; w < this.wires; w++) {
      const s = finite(sigma[w]);
      this.sigma[w]?.push(s);
      this.sd[w]?.push(s === null ? null : finite(sd[w]));
    }
  }

  trimBefore(t: number): void {
    const i = lowerBound(this.t, t);
    if (i <= 0) return;
    this.t.splice(0, i);
    for (let w = 0; w < this.wires; w++) {
      this.sigma[w]?.splice(0, i);
      this.sd[w]?.splice(0, i);
    }
  }

  /** uPlot's aligned data: [t, σ₀, σ₀−sd₀, σ₀+sd₀, σ₁, …] for the last `seconds`
   * (all, if null), thinned to at most maxPoints rows. */
  view(seconds: number | null, maxPoints = 4000): V[][] {
    let start = 0;
    if (seconds !== null && this.t.length) start = lowerBound(this.t, (this.t[this.t.length - 1] ?? 0) - seconds);
    const stride = Math.max(1, Math.ceil((this.t.length - start) / maxPoints));
    const out: V[][] = [[]];
    for (let w = 0; w < this.wires; w++) out.push([], [], []);
    for (let i = start; i < this.t.length; i += stride) {
      out[0]?.push(this.t[i] ?? null);
      for (let w = 0; w < this.wires; w++) {
        const [lo, hi] = band(this.sigma[w]?.[i] ?? null, this.sd[w]?.[i] ?? null);
        out[1 + 3 * w]?.push(this.sigma[w]?.[i] ?? null);
        out[2 + 3 * w]?.push(lo);
        out[3 + 3 * w]?.push(hi);
      }
    }
    return out;
  }
}

/** σ ± 1 sd; no band where σ or its sd is missing. */
export function band(sigma: V, sd: V): [V, V] {
  if (sigma === null || sd === null) return [null, null];
  return [sigma - sd, sigma + sd];
}

function finite(v: V | undefined): V {
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

/** A stored run's stress (GET /api/runs/{id}/stress: per wire σ and its sd, one row per PWM
 * period) as the stress plot's columns, as StressStore.view gives them. */
export function stressColumns(t: readonly number[], sigma: readonly (readonly V[])[], sd: readonly (readonly V[])[]): V[][] {
  const out: V[][] = [t.slice()];
  sigma.forEach((s, w) => {
    const lo: V[] = [];
    const hi: V[] = [];
    const mid: V[] = [];
    t.forEach((_, i) => {
      const v = finite(s[i]);
      const [a, b] = band(v, finite(sd[w]?.[i]));
      mid.push(v);
      lo.push(a);
      hi.push(b);
    });
    out.push(mid, lo, hi);
  });
  return out;
}
