import { describe, expect, it } from "vitest";
import type { components } from "../src/generated/openapi";
import {
  RUN_CONTROLLERS,
  RUN_STATES,
  controllersOf,
  durationText,
  figuresMeaningful,
  matches,
  runStateText,
} from "../src/logic/runs";

type Run = components["schemas"]["RunPublic"];

const wire = (w: number, controller: string, name: string) => ({
  wire: w,
  trajectory_id: 3,
  controller,
  kind: "steps",
  duration_s: 120,
  trajectory: { kind: "steps", name },
  gains: null,
});

const run = (over: Partial<Run>): Run =>
  ({
    id: 4,
    created_s: 1.7e9,
    started_s: 1.7e9,
    state: "complete",
    controller: "paper",
    reason: null,
    progress: 1,
    duration_s: 120,
    purpose: "run",
    wires: [wire(0, "paper", "slow steps")],
    metadata: { sample: "W3 nitinol", tags: ["ramp"] },
    ...over,
  }) as unknown as Run;

const none = { text: "", state: "", controller: "" } as const;

describe("the runs table", () => {
  it("says what controls a run: open loop for a calibration, each wire's controller else", () => {
    expect(controllersOf(run({}))).toEqual(["paper"]);
    expect(controllersOf(run({ wires: [wire(0, "paper", "a"), wire(1, "model", "b"), wire(2, "off", "")] }))).toEqual([
      "paper",
      "model",
    ]);
    expect(controllersOf(run({ purpose: "calibration_thermal", controller: "open_loop" }))).toEqual(["open loop"]);
  });

  it("gives how far a run that ended early got", () => {
    expect(durationText(run({}))).toBe("120 s");
    expect(durationText(run({ state: "stopped", progress: 0.25 }))).toBe("30 of 120 s");
  });

  it("says tripped in the run card, with why", () => {
    expect(runStateText(run({ state: "tripped", reason: "over temperature" }))).toBe(
      "Run 4 tripped: over temperature — the outputs were switched off.",
    );
    expect(runStateText(run({}))).toBe("Run 4: complete.");
  });

  it("shows no tracking figures for an open-loop calibration run", () => {
    expect(figuresMeaningful(run({}))).toBe(true);
    expect(figuresMeaningful(run({ purpose: "calibration_thermal" }))).toBe(false);
  });

  it("searches every word and filters by state and controller", () => {
    const r = run({});
    expect(matches(r, none)).toBe(true);
    expect(matches(r, { ...none, text: "SLOW nitinol" })).toBe(true);
    expect(matches(r, { ...none, text: "#ramp" })).toBe(true);
    expect(matches(r, { ...none, text: "slow fast" })).toBe(false);
    expect(matches(r, { ...none, state: "tripped" })).toBe(false);
    expect(matches(r, { ...none, state: "complete", controller: "paper" })).toBe(true);
    expect(matches(r, { ...none, controller: "model" })).toBe(false);
    expect(matches(run({ purpose: "calibration_thermal" }), { ...none, text: "calibration", controller: "open loop" })).toBe(true);
  });

  it("offers every state and controller as a filter, planning and planned too", () => {
    expect(RUN_STATES).toContain("planning");
    expect(RUN_CONTROLLERS).toContain("planned");
    const planning = run({ state: "planning", controller: "planned", wires: [wire(0, "planned", "ramp")] });
    expect(matches(planning, { ...none, state: "planning", controller: "planned" })).toBe(true);
    expect(matches(planning, { ...none, state: "running" })).toBe(false);
    expect(matches(run({}), { ...none, controller: "planned" })).toBe(false);
  });
});
