import { describe, expect, it } from "vitest";
import { stressColumns } from "../src/logic/stress";
import { MODEL_GAIN_FIELDS } from "../src/logic/gains";

describe("a stored run's stress as the plot's columns", () => {
  it("gives per wire σ, σ − sd and σ + sd, no band where σ or its sd is missing", () => {
    const cols = stressColumns(
      [0, 0.2, 0.4],
      [
        [10, null, 12],
        [5, 6, 7],
      ],
      [
        [1, 1, null],
        [0.5, 0.5, 0.5],
      ],
    );
    expect(cols).toEqual([
      [0, 0.2, 0.4],
      [10, null, 12],
      [9, null, null],
      [11, null, null],
      [5, 6, 7],
      [4.5, 5.5, 6.5],
      [5.5, 6.5, 7.5],
    ]);
  });
});

describe("the model controller's gain fields", () => {
  it("have readable names and units, no raw keys", () => {
    for (const f of MODEL_GAIN_FIELDS) {
      expect(f.label).not.toMatch(/_/);
      expect(f.unit).not.toBe("");
    }
    expect(MODEL_GAIN_FIELDS.find((f) => f.key === "kick_max_step_C")?.label).toBe("Model kick steps up to");
  });
});
