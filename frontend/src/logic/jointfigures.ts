/** A finished joint run's figures per joint, in words, and its warnings (pure). The run's
 * `metrics` carry each joint's figures on both wires of its pair, under `joint`
 * (backend/instrument/joint_tables.py `figures`; the warnings are its `followed_warnings`:
 * the joint never moved, or its RMS angle error where the plan is at the reference, which
 * leaves out the planned rises to each step and the cooling waits, is over 2°). */

export interface JointFigure {
  joint: number;
  name: string;
  /** "joint 0 (proximal): RMS angle error 5.35° (0.98° where the plan is at the reference), 2 switches
   * (the plan's 2), 124.5 J, peak 54.3 °C" */
  text: string;
  /** each a sentence: "joint 0 (proximal): RMS angle error 3.3° where its plan is at the reference is over 2°: …" */
  warnings: string[];
}

function num(v: unknown): number | null {
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

function switches(n: number): string {
  return `${n} switch${n === 1 ? "" : "es"}`;
}

/** One line per joint (in joint order, each once though both wires of its pair carry it). */
export function jointFigures(metrics: readonly Record<string, unknown>[] | null | undefined): JointFigure[] {
  const byJoint = new Map<number, Record<string, unknown>>();
  for (const wire of metrics ?? []) {
    const fig = wire?.["joint"];
    if (fig === null || typeof fig !== "object") continue;
    const f = fig as Record<string, unknown>;
    const k = num(f["joint"]);
    if (k !== null && !byJoint.has(k)) byJoint.set(k, f);
  }
  return [...byJoint.entries()]
    .sort(([a], [b]) => a - b)
    .map(([k, f]) => {
      const name = typeof f["name"] === "string" ? f["name"] : String(k);
      const who = `joint ${k} (${name})`;
      const rms = num(f["rms_angle_error_deg"]);
      const tracking = num(f["rms_angle_error_tracking_deg"]);
      const used = num(f["switches_used"]);
      const planned = num(f["switches_planned"]);
      const energy = num(f["energy_J"]);
      const peak = num(f["peak_C"]);
      const parts = [
        rms === null
          ? "no RMS angle error (no reference to follow)"
          : `RMS angle error ${rms.toFixed(2)}°${tracking === null || tracking.toFixed(2) === rms.toFixed(2) ? "" : ` (${tracking.toFixed(2)}° where the plan is at the reference)`}`,
        ...(used === null ? [] : [`${switches(used)}${planned === null ? "" : ` (the plan's ${planned})`}`]),
        ...(energy === null ? [] : [`${energy.toFixed(1)} J`]),
        ...(peak === null ? [] : [`peak ${peak.toFixed(1)} °C`]),
      ];
      const warnings = Array.isArray(f["warnings"]) ? f["warnings"].filter((w): w is string => typeof w === "string" && w !== "") : [];
      return { joint: k, name, text: `${who}: ${parts.join(", ")}`, warnings: warnings.map((w) => `${who}: ${w}`) };
    });
}
