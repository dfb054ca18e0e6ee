/** A run's per-wire programs in the panel: the Run form's body, and the runs table's text. */
import type { components } from "../generated/openapi";

type S = components["schemas"];

export type Controller = "paper" | "model" | "planned";
/** What the form holds for one wire after the first: wire 0's trajectory, held off, or another. */
export type WireChoice = {
  trajectory: "same" | "off" | number;
  controller: Controller;
};
type RunCreate = S["RunCreate"];
type RunPublic = S["RunPublic"];

/** The POST /api/runs body: the shorthand on a one-wire rig (or every wire the same), else one program per wire. */
export function runBody(
  trajectoryId: number,
  controller: Controller,
  others: WireChoice[],
  preheat: boolean,
): RunCreate {
  if (
    others.every((o) => o.trajectory === "same" && o.controller === controller)
  ) {
    return { trajectory_id: trajectoryId, controller, preheat };
  }
  const wires = [
    { wire: 0, trajectory_id: trajectoryId, controller },
    ...others.map((o, k) => ({
      wire: k + 1,
      trajectory_id:
        o.trajectory === "same"
          ? trajectoryId
          : o.trajectory === "off"
            ? null
            : o.trajectory,
      controller: o.controller,
    })),
  ];
  return { wires, controller, preheat };
}

type WirePublic = S["WirePublic"];

/** One wire's program in words: "rising polynomial (#3), paper", "held off". */
export function wireProgramText(w: WirePublic): string {
  return w.controller === "off" ? "held off" : `${wireTrajectoryText(w)}, ${w.controller}`;
}

/** A wire's trajectory alone (the runs table has the controller in its own column): its name or
 * kind and stored id, "paper-like steps (#2)"; "held off" for a wire held off. */
export function wireTrajectoryText(w: WirePublic): string {
  if (w.controller === "off") return "held off";
  const name = w.trajectory?.["name"];
  const what = typeof name === "string" && name !== "" ? name : (w.kind ?? "trajectory");
  return `${what}${w.trajectory_id ? ` (#${w.trajectory_id})` : ""}`;
}

/** One wire's figure, or "—" (held off, not finished, or none). */
export function wireMetric(run: RunPublic, wire: number, key: string, digits: number): string {
  const v = (run.metrics ?? [])[wire]?.[key];
  return typeof v === "number" ? v.toPrecision(digits) : "—";
}

/** The run record, one line per wire: its program, and its figures once the run has them. */
export function runRecordLines(run: RunPublic): string[] {
  return run.wires.map((w) => {
    const figures = run.metrics
      ? ` — RMS T error ${wireMetric(run, w.wire, "rms_temperature_error_C", 3)} °C, ` +
        `RMS strain error ${wireMetric(run, w.wire, "rms_strain_error", 3)}`
      : "";
    return `wire ${w.wire}: ${wireProgramText(w)}${figures}`;
  });
}
