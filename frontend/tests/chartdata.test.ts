import { describe, expect, it } from "vitest";
import { currentValues, fmt, tableRows } from "../src/logic/chartdata";

const plot = {
  labels: ["wire 0 reference (°C)", "wire 0 measured (°C)"],
  data: [
    [0, 0.5, 1, 1.5, 2],
    [40, 40, 45, 45, null],
    [22, 30.123456, 38, 44.5, 44.9],
  ],
};

describe("the plots as text", () => {
  it("formats numbers to 4 significant figures", () => {
    expect(fmt(30.123456)).toBe("30.12");
    expect(fmt(0.000123)).toBe("1.230e-4");
    expect(fmt(null)).toBe("—");
    expect(fmt(0)).toBe("0");
  });

  it("gives each series' last value with its time", () => {
    expect(currentValues(plot)).toEqual([
      "wire 0 reference (°C): 45 at t = 1.5 s",
      "wire 0 measured (°C): 44.9 at t = 2 s",
    ]);
    expect(currentValues({ labels: ["a"], data: [[], []] })).toEqual(["a: no data"]);
  });

  it("tabulates at most maxRows rows, evenly spaced, the last one kept", () => {
    const t = tableRows(plot, 2);
    expect(t.header).toEqual(["t (s)", "wire 0 reference (°C)", "wire 0 measured (°C)"]);
    expect(t.every).toBe(3);
    expect(t.rows.map((r) => r[0])).toEqual(["0", "1.5", "2"]);
    expect(t.rows[2]).toEqual(["2", "—", "44.9"]);
    expect(tableRows(plot).rows).toHaveLength(5);
  });
});
