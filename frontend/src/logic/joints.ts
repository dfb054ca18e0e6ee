/** Joint runs in the panel, the pure part: a plan (POST /api/plans) as per-wire heating bars
 * and markers (switches, cooling waits), a refused plan's body in words, the joint request the
 * editor sends, and a stored joint run's columns from its CSV (`angle_deg_jK`, ...). */
import { csvNumber } from "./csv";
import type { Marker } from "./markers";

type V = number | null;

/** The parts of a joint's plan the panel draws (schemas.joints.JointPlanPublic). */
export interface JointPlanLike {
  joint: number;
  name: string;
  wires: number[];
  switches: { t_s: number; to_wire: number }[];
  waits: { start_s: number; end_s: number; reason: string; wires?: number[] }[];
  t_s: number[];
  T_ref_C: V[][];
  execution_s: number;
  stretched_s: number;
  min_switches: number;
  warnings: string[];
}

export interface PlanLike {
  joints: JointPlanLike[];
  execution_s: number;
  period_ms: number;
}

/** A span of time, s. */
export interface Span {
  start: number;
  end: number;
}

/** Where a wire's program heats (its temperature not null), as spans of the plan's time, s:
 * each sample holds until the next (one PWM period). */
export function heatingSpans(t: number[], T: V[], periodS: number): Span[] {
  const out: Span[] = [];
  let open: number | null = null;
  for (let i = 0; i < t.length; i++) {
    const ti = t[i] ?? 0;
    const on = T[i] !== null && T[i] !== undefined;
    if (on && open === null) open = ti;
    if (!on && open !== null) {
      out.push({ start: open, end: ti });
      open = null;
    }
  }
  if (open !== null) out.push({ start: open, end: (t[t.length - 1] ?? open) + periodS });
  return out;
}

/** One row of the plan's timeline: a wire, when it heats, and its joint's cooling waits. */
export interface WireTimeline {
  wire: number;
  joint: string;
  heats: Span[];
  waits: (Span & { reason: string })[];
}

export function planTimelines(plan: PlanLike): WireTimeline[] {
  const periodS = plan.period_ms / 1000;
  return plan.joints.flatMap((j) =>
    j.wires.map((wire, side) => ({
      wire,
      joint: j.name,
      heats: heatingSpans(j.t_s, j.T_ref_C[side] ?? [], periodS),
      waits: j.waits
        .filter((w) => waitWires(w, j.wires).includes(wire))
        .map((w) => ({ start: w.start_s, end: w.end_s, reason: w.reason })),
    })),
  );
}

/** The rig wires a wait is for: its `wires`, or (a plan stored before they were named) the
 * pair's "wire N" (N = 0 a, 1 b) its reason names. */
export function waitWires(w: { reason: string; wires?: number[] }, pair: number[]): number[] {
  if (w.wires && w.wires.length) return w.wires;
  return [...w.reason.matchAll(/wire (\d)/g)].map((m) => pair[Number(m[1])]).filter((v): v is number => v !== undefined);
}

/** Tick times (s) for a 0..total s bar, at a 1-2-5 step giving at most `most` intervals. */
export function timeTicks(total: number, most = 8): number[] {
  if (!(total > 0)) return [0];
  const raw = total / most;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((k) => k * mag).find((s) => s >= raw - 1e-12) ?? 10 * mag;
  const out: number[] = [];
  for (let t = 0; t <= total + 1e-9; t += step) out.push(Math.round(t / step) * step);
  return out;
}

/** The plan's switches and waits as plot markers (plan time = run time: a joint run has no
 * preheat of its own before the plan's clock). */
export function planMarkers(plan: PlanLike): Marker[] {
  const out: Marker[] = [];
  for (const j of plan.joints) {
    for (const s of j.switches) {
      out.push({ t: s.t_s, kind: "switch", text: `joint ${j.name}: switch to wire ${s.to_wire}` });
    }
    for (const w of j.waits) {
      out.push({ t: w.start_s, kind: "wait", text: `joint ${j.name}: wait ${(w.end_s - w.start_s).toFixed(1)} s (${w.reason})` });
    }
  }
  return out.sort((a, b) => a.t - b.t);
}

/** A refused plan (422 of /api/plans or /api/runs): its reason, time and nearest version. */
export interface Refusal {
  detail: string;
  t_s: number | null;
  nearest: PlanLike | null;
  waypoint: number | null;
}

export function refusalOf(body: unknown): Refusal {
  const b = (body && typeof body === "object" ? body : {}) as Record<string, unknown>;
  const num = (v: unknown): number | null => (typeof v === "number" && Number.isFinite(v) ? v : null);
  const nearest = b["nearest"] && typeof b["nearest"] === "object" ? (b["nearest"] as PlanLike) : null;
  return {
    detail: typeof b["detail"] === "string" ? b["detail"] : "the plan was refused",
    t_s: num(b["t_s"]),
    nearest,
    waypoint: num(b["waypoint"]),
  };
}

/** The refusal in words: when, why, and what the nearest version would take. */
export function refusalWords(r: Refusal): string[] {
  const when = r.t_s === null ? "" : ` at t = ${r.t_s.toFixed(1)} s`;
  const lines = [`Refused${when}: ${r.detail}`];
  if (r.nearest) {
    const stretched = Math.max(0, ...r.nearest.joints.map((j) => j.stretched_s));
    lines.push(
      `The nearest feasible version takes ${r.nearest.execution_s.toFixed(1)} s` +
        (stretched > 0 ? ` (held ${stretched.toFixed(1)} s longer at its reversals).` : "."),
    );
  }
  return lines;
}

/** What the editor sends: an angle trajectory or a tip path (as the API's JointRunCreate). */
export type JointInput = "angles" | "tip";
export interface JointRequestBody {
  trajectory?: Record<string, unknown>;
  tip_path?: { waypoints_mm: [number, number][]; t_s: number[]; sample_s?: number };
  rule: "paper" | "early";
  early_C?: number;
  stretch: boolean;
}

/** The editor's text as a request; an Error in words when it is not JSON of the right shape. */
export function jointRequest(kind: JointInput, text: string, rule: "paper" | "early", earlyC: number | null, stretch: boolean): JointRequestBody {
  let spec: unknown;
  try {
    spec = JSON.parse(text);
  } catch (err) {
    throw new Error(`the joint trajectory is not JSON: ${err instanceof Error ? err.message : String(err)}`);
  }
  if (!spec || typeof spec !== "object" || Array.isArray(spec)) throw new Error("the joint trajectory must be a JSON object");
  const out: JointRequestBody = { rule, stretch };
  if (rule === "early") {
    if (earlyC === null || !Number.isFinite(earlyC)) throw new Error("the early switch needs its threshold, °C");
    out.early_C = earlyC;
  }
  if (kind === "tip") out.tip_path = spec as JointRequestBody["tip_path"];
  else out.trajectory = spec as Record<string, unknown>;
  return out;
}

/** A stored joint run's columns from its CSV: time and, per joint, angle, its reference, the
 * moment estimate and its uncertainty (null where empty or nan). */
export interface JointColumns {
  t: V[];
  joints: { angle: V[]; ref: V[]; moment: V[]; momentU: V[] }[];
}

export function jointCsvColumns(text: string): JointColumns {
  const lines = text.split(/\r?\n/).filter((l) => l !== "");
  const header = (lines[0] ?? "").split(",");
  const t = header.indexOf("t_s");
  const out: JointColumns = { t: [], joints: [] };
  if (t < 0) return out;
  const at: { angle: number; ref: number; moment: number; momentU: number }[] = [];
  for (let k = 0; header.includes(`angle_deg_j${k}`); k++) {
    at.push({
      angle: header.indexOf(`angle_deg_j${k}`),
      ref: header.indexOf(`angle_ref_deg_j${k}`),
      moment: header.indexOf(`moment_Nmm_j${k}`),
      momentU: header.indexOf(`moment_u_Nmm_j${k}`),
    });
    out.joints.push({ angle: [], ref: [], moment: [], momentU: [] });
  }
  const num = csvNumber;
  for (let i = 1; i < lines.length; i++) {
    const f = (lines[i] ?? "").split(",");
    out.t.push(num(f[t]));
    at.forEach((a, k) => {
      const j = out.joints[k];
      if (!j) return;
      j.angle.push(a.angle < 0 ? null : num(f[a.angle]));
      j.ref.push(a.ref < 0 ? null : num(f[a.ref]));
      j.moment.push(a.moment < 0 ? null : num(f[a.moment]));
      j.momentU.push(a.momentU < 0 ? null : num(f[a.momentU]));
    });
  }
  return out;
}

/** One joint's plot columns: t, reference, measured, moment, moment − u, moment + u. */
export function jointPlotColumns(t: V[], j: JointColumns["joints"][number]): V[][] {
  const band = (sign: number): V[] =>
    j.moment.map((m, i) => {
      const u = j.momentU[i];
      return m === null || u === null || u === undefined ? null : m + sign * u;
    });
  return [t, j.ref, j.angle, j.moment, band(-1), band(1)];
}

/** The Joints section's message for the run it started: it follows the run's state (the
 * runs list's), with the run's warnings once it has ended; "" once the run is gone. */
export function runMessage(run: { id: number; state: string; warnings?: string[] | null } | undefined): string {
  if (run === undefined) return "";
  const warn = (run.warnings ?? []).filter((w) => w);
  return `Joint run ${run.id} ${run.state}.` + (warn.length ? ` Warning: ${warn.join("; ")}` : "");
}
