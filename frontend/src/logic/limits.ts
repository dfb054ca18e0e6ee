/** What a trajectory may do between samples: the quasi-static heating limit
 * and passive cooling (the same rules the server validates, drawn for the eye). */

export interface RigLimits {
  ambient_C: number;
  a2_per_s: number;
  quasi_static_C_per_s: number;
  max_temperature_C: number;
}

export interface LimitCurves {
  /** the highest the next sample may be: T_i + rate * dt */
  upper: (number | null)[];
  /** the lowest passive cooling reaches by the next sample: T_amb + (T_i - T_amb) e^(-a2 dt) */
  lower: (number | null)[];
}

export function limitCurves(t: number[], T: number[], rig: RigLimits): LimitCurves {
  const upper: (number | null)[] = [null];
  const lower: (number | null)[] = [null];
  for (let i = 1; i < t.length; i++) {
    const dt = (t[i] ?? 0) - (t[i - 1] ?? 0);
    const prev = T[i - 1] ?? rig.ambient_C;
    upper.push(Math.min(prev + rig.quasi_static_C_per_s * dt, rig.max_temperature_C));
    lower.push(rig.ambient_C + (prev - rig.ambient_C) * Math.exp(-rig.a2_per_s * dt));
  }
  return { upper, lower };
}

/** Samples that break either limit, as readable lines (the server says the same, once). */
export function limitViolations(t: number[], T: number[], rig: RigLimits, allowFast = false): string[] {
  const { upper, lower } = limitCurves(t, T, rig);
  const out: string[] = [];
  for (let i = 1; i < t.length; i++) {
    const v = T[i] ?? 0;
    const hi = upper[i];
    const lo = lower[i];
    if (!allowFast && hi !== null && hi !== undefined && v > hi + 1e-9 && v <= rig.max_temperature_C) {
      out.push(`t = ${t[i - 1]} s: heating faster than ${rig.quasi_static_C_per_s} °C/s`);
    }
    if (lo !== null && lo !== undefined && v < lo - 1e-6) {
      out.push(`t = ${t[i - 1]} s: cooling faster than passive cooling can follow`);
    }
  }
  return out;
}
