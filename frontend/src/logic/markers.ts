/** Event markers on the plots: what happened at which run time (s), in words for the marker's
 * title. From a run's stored events (GET /api/runs/{id}/events: `run_t_s`), from the loop's
 * live events, and set-point steps found in the reference column (the loop emits no event
 * for them: a step is where the reference jumps). */

type V = number | null;

export const MARKER_KINDS = ["gains", "preheat", "setpoint", "trip", "estop", "end", "calibration", "note", "switch", "wait"] as const;
export type MarkerKind = (typeof MARKER_KINDS)[number];

export interface Marker {
  t: number; // run time, s
  kind: MarkerKind;
  text: string;
}

type Rec = Record<string, unknown>;

function num(v: unknown): number | null {
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

function gainsText(paper: unknown, model: unknown, wire: unknown): string {
  const fmt = (g: unknown): string =>
    g && typeof g === "object"
      ? Object.entries(g as Rec)
          .map(([k, v]) => `${k} ${typeof v === "number" ? Number(v.toPrecision(6)) : String(v)}`)
          .join(", ")
      : "";
  const who = typeof wire === "number" ? `wire ${wire}` : "every wire";
  return `gains applied (${who}): paper ${fmt(paper)}; model ${fmt(model)}`;
}

/** The marker for one event at run time `t` (s), or null for kinds not marked. */
export function markerOf(e: Rec, t: number | null): Marker | null {
  if (t === null) return null;
  switch (e["kind"]) {
    case "gains_applied":
      return { t, kind: "gains", text: gainsText(e["paper"], e["model"], e["wire"]) };
    case "preheat_done":
      return { t, kind: "preheat", text: "preheat done: the trajectory's clock starts" };
    case "tripped":
      return e["estop"] === true
        ? { t, kind: "estop", text: `emergency stop (${String(e["reason"] ?? "")})` }
        : { t, kind: "trip", text: `tripped: ${String(e["reason"] ?? "")}` };
    case "run_ended":
      return { t, kind: "end", text: `run ended ${String(e["state"] ?? "")}${e["reason"] ? `: ${String(e["reason"])}` : ""}` };
    case "note":
      return { t, kind: "note", text: `note: ${String(e["text"] ?? "")}` };
    default:
      return null;
  }
}

/** A stored run's events (each with its `run_t_s`) as markers, in time order. */
export function markersOfEvents(events: Rec[]): Marker[] {
  return events
    .map((e) => markerOf(e, num(e["run_t_s"])))
    .filter((m): m is Marker => m !== null)
    .sort((a, b) => a.t - b.t);
}

/** Set-point steps: where a wire's reference jumps by at least `minStepC` (°C) from one row
 * to the next (a ramp's small steps are not marked). */
export function setpointSteps(t: V[], ref: V[], wire: number, minStepC = 1): Marker[] {
  const out: Marker[] = [];
  let prev: number | null = null;
  for (let i = 0; i < ref.length; i++) {
    const r = ref[i];
    const ti = t[i];
    if (r === null || r === undefined || ti === null || ti === undefined) continue;
    if (prev !== null && Math.abs(r - prev) >= minStepC) {
      out.push({ t: ti, kind: "setpoint", text: `set point wire ${wire}: ${prev.toFixed(1)} → ${r.toFixed(1)} °C` });
    }
    prev = r;
  }
  return out;
}

/** A calibration run's segments (its job's plan: each width on from t_on_s to t_off_s on the
 * trajectory's clock, s): a marker where each width starts. */
export function calibrationSegments(segments: unknown): Marker[] {
  if (!Array.isArray(segments)) return [];
  return segments.flatMap((s: unknown, k): Marker[] => {
    const seg = (s ?? {}) as Rec;
    const on = num(seg["t_on_s"]);
    const width = num(seg["width_ms"]);
    if (on === null) return [];
    const what = width !== null ? `: ${width} ms` : "";
    return [{ t: on, kind: "calibration", text: `calibration segment ${k + 1} of ${segments.length}${what}` }];
  });
}
