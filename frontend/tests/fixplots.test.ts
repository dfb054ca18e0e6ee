import { describe, expect, it } from "vitest";
import { stressColumns } from "../src/logic/stress";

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
