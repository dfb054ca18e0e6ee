/** A run's per-wire programs in the panel: the Run form's body, and the runs table's text. */
import type { components } from "../generated/openapi";

type S = components["schemas"];

export type Controller = "paper" | "model";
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

/** "0: paper #3 · 1: off", or the one controller when every wire runs the same. */
export function programsText(run: RunPublic): string {
  const ws = run.wires;
  const first = ws[0];
  if (
    ws.length <= 1 ||
    ws.every(
      (w) =>
        w.controller === first?.controller &&
        w.trajectory_id === first?.trajectory_id,
    )
  ) {
    return run.controller;
  }
  return ws
    .map(
      (w) =>
        `${w.wire}: ${w.controller === "off" ? "off" : `${w.controller} ${w.trajectory_id ? `#${w.trajectory_id}` : (w.kind ?? "")}`}`,
    )
    .join(" · ");
}

/** One figure per wire, "0.071 / —" (a held-off wire has none). */
export function metricPerWire(
  run: RunPublic,
  key: string,
  digits: number,
): string {
  const ms = run.metrics ?? [];
  const one = (m: Record<string, unknown> | undefined): string => {
    const v = m?.[key];
    return typeof v === "number" ? v.toPrecision(digits) : "—";
  };
  return ms.length <= 1 ? one(ms[0]) : ms.map(one).join(" / ");
}
