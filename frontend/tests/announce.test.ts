import { describe, expect, it } from "vitest";
import { healthChanges, onlineChange, runChanges } from "../src/logic/announce";

const armed = { tripped: false, reason: null, holder: null, mine: false };

describe("the status region's announcements", () => {
  it("says nothing at load or when nothing changed", () => {
    expect(healthChanges(null, armed)).toEqual([]);
    expect(healthChanges(armed, { ...armed })).toEqual([]);
    expect(runChanges(null, [{ id: 1, state: "running", reason: null }])).toEqual([]);
    expect(onlineChange(null, true)).toEqual([]);
    expect(onlineChange(true, true)).toEqual([]);
  });

  it("says a trip, the re-arm and who holds control", () => {
    const tripped = { ...armed, tripped: true, reason: "emergency stop" };
    expect(healthChanges(armed, tripped)).toEqual(["Safety tripped: emergency stop. Outputs are off."]);
    expect(healthChanges(tripped, armed)).toEqual(["Safety armed again."]);
    expect(healthChanges(armed, { ...armed, holder: "Ann" })).toEqual(["Control taken by Ann."]);
    expect(healthChanges(armed, { ...armed, holder: "Ann", mine: true })).toEqual(["You hold control."]);
    expect(healthChanges({ ...armed, holder: "Ann" }, armed)).toEqual(["Control is free."]);
    expect(onlineChange(true, false)).toEqual(["The instrument cannot be reached; reconnecting."]);
  });

  it("says a run started and how it ended", () => {
    const before = new Map([
      [1, "complete"],
      [2, "running"],
    ]);
    expect(
      runChanges(before, [
        { id: 1, state: "complete", reason: null },
        { id: 2, state: "tripped", reason: "emergency stop" },
        { id: 3, state: "running", reason: null },
      ]),
    ).toEqual(["Run 2 ended: tripped (emergency stop).", "Run 3 started."]);
    // a short run that started and ended between two lists: still said; an old one first seen: not
    expect(runChanges(new Map([[5, "complete"]]), [{ id: 6, state: "complete", reason: null }])).toEqual([
      "Run 6 ended: complete.",
    ]);
    expect(runChanges(new Map([[5, "complete"]]), [{ id: 4, state: "complete", reason: null }])).toEqual([]);
  });
});
