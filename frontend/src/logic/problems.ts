/** Every rule a sampled temperature trajectory breaks, not only the first: the same rules the
 * server checks (backend/trajectories.py `_check_temperatures`), each as one line over the
 * times it holds ("t = 0–118 s: ..."), and the samples to mark on the preview. */
import type { RigLimits } from "./limits";
import { evaluate } from "./poly";
import type { PolySpec } from "./poly";

export interface Problems {
  lines: string[];
  /** per sample: its value where it breaks a rule, else null (the preview's "problem" marks) */
  marks: (number | null)[];
}

/** The words for the server's "set allow_fast": the panel's own control. */
export const ALLOW_FAST_WORDS = 'tick "Allow fast heating" to run it anyway';

export function panelWords(serverMessage: string): string {
  return serverMessage.replace("set allow_fast to run it anyway", ALLOW_FAST_WORDS);
}

const num = (v: number): string => String(Number(v.toPrecision(3)));

type Kind = "rate" | "high" | "low" | "cooling";

/** The samples of a polynomial as the server takes them: every sample_s from 0, and the end. */
export function polynomialSamples(spec: PolySpec): { t: number[]; T: number[] } {
  const n = Math.max(1, Math.ceil(spec.duration_s / spec.sample_s - 1e-9));
  const t = Array.from({ length: n }, (_, k) => k * spec.sample_s);
  t.push(spec.duration_s);
  return { t, T: t.map((x) => evaluate(spec.coefficients, x)) };
}

export function trajectoryProblems(t: number[], T: number[], rig: RigLimits, allowFast = false): Problems {
  const marks: (number | null)[] = T.map(() => null);
  type Hit = { from: number; to: number; worst: number; last: number };
  const hits: Record<Kind, Hit[]> = { rate: [], high: [], low: [], cooling: [] };
  const order: Kind[] = [];
  const hit = (kind: Kind, i: number, at: number, worst: number, better: (a: number, b: number) => number): void => {
    marks[i] = T[i] ?? null;
    const list = hits[kind];
    const last = list[list.length - 1];
    if (last && last.last === i - 1) {
      last.to = at;
      last.last = i;
      last.worst = better(last.worst, worst);
    } else {
      if (list.length === 0) order.push(kind);
      list.push({ from: at, to: at, worst, last: i });
    }
  };
  for (let i = 0; i < t.length; i++) {
    const v = T[i] ?? 0;
    const ti = t[i] ?? 0;
    if (v > rig.max_temperature_C) hit("high", i, ti, v, Math.max);
    if (v < rig.ambient_C) hit("low", i, ti, v, Math.min);
    if (i === 0) continue;
    const prev = T[i - 1] ?? 0;
    const t0 = t[i - 1] ?? 0;
    const dt = ti - t0;
    const rate = (v - prev) / dt;
    if (!allowFast && rate > rig.quasi_static_C_per_s * (1 + 1e-9)) hit("rate", i, t0, rate, Math.max);
    const floor = rig.ambient_C + (prev - rig.ambient_C) * Math.exp(-rig.a2_per_s * dt);
    if (v < floor - 1e-6) hit("cooling", i, t0, floor - v, Math.max);
  }
  const span = (h: { from: number; to: number }): string =>
    h.from === h.to ? `t = ${num(h.from)} s` : `t = ${num(h.from)}–${num(h.to)} s`;
  const words: Record<Kind, (h: Hit) => string> = {
    rate: (h) =>
      `${span(h)}: heating at ${num(h.worst)} °C/s, above the quasi-static limit ` +
      `${rig.quasi_static_C_per_s} °C/s; ${ALLOW_FAST_WORDS}`,
    high: (h) => `${span(h)}: above the rig's limit ${rig.max_temperature_C} °C (up to ${num(h.worst)} °C)`,
    low: (h) => `${span(h)}: below ambient ${rig.ambient_C} °C (down to ${num(h.worst)} °C); cooling is passive`,
    cooling: (h) => `${span(h)}: cooling faster than passive cooling can follow`,
  };
  const lines = order
    .flatMap((k) => hits[k].map((h) => ({ at: h.from, text: words[k](h) })))
    .sort((a, b) => a.at - b.at)
    .map((x) => x.text);
  return { lines, marks };
}
