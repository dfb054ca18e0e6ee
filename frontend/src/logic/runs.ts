/** The runs table's rows in words, and its search and filters (text, state, controller). Pure. */
import type { components } from "../generated/openapi";
import { metadataText } from "./metadata";
import { planningText } from "./progress";
import { wireProgramText } from "./wires";

type Run = components["schemas"]["RunPublic"];

/** Every state a run can be in, in the order a run goes (the state filter's choices). */
export const RUN_STATES = [
  "queued",
  "planning",
  "running",
  "complete",
  "stopped",
  "tripped",
  "incomplete",
] as const satisfies readonly Run["state"][];

/** The controller filter's choices: each controller a run can be started with, and "open loop"
 * (a thermal calibration). */
export const RUN_CONTROLLERS = ["paper", "model", "planned", "open loop"] as const;

/** true only when `Listed` holds every member of `All`: a state or controller the API adds
 * fails to compile below until it is a choice. */
type Lists<All, Listed> = [Exclude<All, Listed>] extends [never] ? true : false;
const everyState: Lists<Run["state"], (typeof RUN_STATES)[number]> = true;
const everyController: Lists<
  NonNullable<components["schemas"]["RunCreate"]["controller"]>,
  (typeof RUN_CONTROLLERS)[number]
> = true;
void [everyState, everyController];

export type ControllerFilter = "" | (typeof RUN_CONTROLLERS)[number];

export interface RunFilter {
  text: string; // words that must all appear (id, date, trajectory, controller, state, reason, metadata)
  state: "" | Run["state"];
  controller: ControllerFilter;
}

/** What controls a run: "open loop" for a thermal calibration, else each wire's controller. */
export function controllersOf(run: Run): string[] {
  if (run.purpose === "calibration_thermal") return ["open loop"];
  const used = run.wires.map((w) => w.controller).filter((c) => c !== "off");
  return used.length ? [...new Set(used)] : [run.controller];
}

/** Its start (else its creation) as a local date and time, "2026-12-15 17:58". */
export function runDate(run: Run): string {
  const s = run.started_s ?? run.created_s;
  const d = new Date(s * 1000);
  const p = (n: number) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())} ${p(d.getHours())}:${p(d.getMinutes())}`;
}

/** "120 s", or how far a run that ended early got: "38 of 120 s". */
export function durationText(run: Run): string {
  const T = run.duration_s;
  const done = ["stopped", "tripped", "incomplete"].includes(run.state) || run.state === "running";
  return done && run.progress < 1 ? `${(run.progress * T).toFixed(0)} of ${T.toFixed(0)} s` : `${T.toFixed(0)} s`;
}

/** The run card's line about its state: a tripped run says so, with why. */
export function runStateText(run: Run): string {
  switch (run.state) {
    case "tripped":
      return `Run ${run.id} tripped${run.reason ? `: ${run.reason}` : ""} — the outputs were switched off.`;
    case "stopped":
      return `Run ${run.id} was stopped${run.reason ? `: ${run.reason}` : ""}.`;
    case "incomplete":
      return `Run ${run.id} is incomplete${run.reason ? `: ${run.reason}` : ""}.`;
    case "planning":
      return planningText(run.id, run.plan, Date.now() / 1000);
    default:
      return `Run ${run.id}: ${run.state}.`;
  }
}

/** Whether the tracking figures mean something for this run: an open-loop calibration run
 * tracks no reference, so neither its temperature nor its strain error is a figure of merit. */
export function figuresMeaningful(run: Run): boolean {
  return run.purpose !== "calibration_thermal";
}

/** Everything the text search looks in, lower case. */
export function searchText(run: Run): string {
  const programs = run.purpose === "calibration_thermal" ? "thermal calibration" : run.wires.map(wireProgramText).join(" ");
  return [
    `run ${run.id}`,
    `#${run.id}`,
    runDate(run),
    programs,
    controllersOf(run).join(" "),
    run.state,
    run.reason ?? "",
    metadataText(run.metadata),
    typeof run.metadata["notes"] === "string" ? run.metadata["notes"] : "",
  ]
    .join(" ")
    .toLowerCase();
}

export function matches(run: Run, f: RunFilter): boolean {
  if (f.state && run.state !== f.state) return false;
  if (f.controller && !controllersOf(run).includes(f.controller)) return false;
  const hay = searchText(run);
  return f.text
    .toLowerCase()
    .split(/\s+/)
    .filter((w) => w !== "")
    .every((w) => hay.includes(w));
}
