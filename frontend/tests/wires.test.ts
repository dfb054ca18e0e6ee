import { describe, expect, it } from "vitest";
import { runCsvToColumns } from "../src/logic/csv";
import { type Columns, SeriesStore, emptyColumns } from "../src/logic/series";
import { runRecordLines, wireMetric, wireProgramText, wireTrajectoryText } from "../src/logic/wires";
import type { components } from "../src/generated/openapi";

type Run = components["schemas"]["RunPublic"];

/** Two wires: wire 0 at 40 °C, wire 1 at 30 °C + t, each with its own width. */
function twoWires(t: number[]): Columns {
  const c = emptyColumns(2);
  for (const x of t) {
    c.t.push(x);
    c.wires.forEach((w, k) => {
      w.ref.push(k === 0 ? 40 : 30 + x);
      w.meas.push(k === 0 ? 39 : 29 + x);
      w.width.push(k === 0 ? 10 : 20);
      w.strainModel.push(0.01 * (k + 1));
      w.strainMeas.push(null);
    });
  }
  return c;
}

describe("the series, per wire", () => {
  it("keeps each wire's columns apart", () => {
    const s = new SeriesStore(2);
    s.push(twoWires([0, 1, 2]));
    s.push(twoWires([3, 4]));
    expect(s.length).toBe(5);
    expect(s.cols.wires[0]!.ref).toEqual([40, 40, 40, 40, 40]);
    expect(s.cols.wires[1]!.ref).toEqual([30, 31, 32, 33, 34]);
    expect(s.cols.wires[1]!.width).toEqual([20, 20, 20, 20, 20]);
  });
  it("windows, thins and trims every wire alike", () => {
    const s = new SeriesStore(2);
    s.push(twoWires(Array.from({ length: 100 }, (_, i) => i)));
    const v = s.view(9.5);
    expect(v.t).toEqual([90, 91, 92, 93, 94, 95, 96, 97, 98, 99]);
    expect(v.wires[1]!.meas).toEqual(v.t.map((x) => 29 + (x ?? 0)));
    const thin = s.view(null, 10);
    expect(thin.t.length).toBeLessThanOrEqual(10);
    expect(thin.wires[1]!.ref).toEqual(thin.t.map((x) => 30 + (x ?? 0)));
    s.trimBefore(50);
    expect(s.cols.t[0]).toBe(50);
    expect(s.cols.wires[0]!.meas.length).toBe(50);
    expect(s.cols.wires[1]!.strainModel.length).toBe(50);
  });
  it("refuses rows of another wire count or ragged wires", () => {
    expect(() => new SeriesStore(1).push(twoWires([0]))).toThrow(/2 wires/);
    const bad = twoWires([0, 1]);
    bad.wires[1]!.width.pop();
    expect(() => new SeriesStore(2).push(bad)).toThrow(/wire 1 column width/);
    expect(() => new SeriesStore(0)).toThrow(/at least one wire/);
  });
});

describe("a two-wire run's CSV", () => {
  it("reads each wire's columns (wire 1 suffixed _1)", () => {
    const cols = ["T_ref_C", "T_meas_C", "T_true_C", "width_ms", "switch", "strain_model", "strain_measured", "encoder_counts"];
    const header = ["t_s", "t_traj_s", ...cols, ...cols.map((c) => `${c}_1`)].join(",");
    const csv = `${header}\n0.0,0.0,35,22,22,28,1,0.0195,nan,-1,30,21,21,5,0,0.02,0.019,-1\n` +
      `0.002,0.002,35,22.5,22.5,28,1,0.0194,nan,-1,31,21.5,21.5,6,0,0.0199,0.0189,-1\n`;
    const c = runCsvToColumns(csv);
    expect(c.wires.length).toBe(2);
    expect(c.wires[0]!.ref).toEqual([35, 35]);
    expect(c.wires[1]!.ref).toEqual([30, 31]);
    expect(c.wires[1]!.width).toEqual([5, 6]);
    expect(c.wires[1]!.strainMeas).toEqual([0.019, 0.0189]);
    expect(c.wires[0]!.strainMeas).toEqual([null, null]);
    expect(() => runCsvToColumns(`${header.replace("width_ms_1", "w")}\n`)).toThrow(/width_ms_1/);
  });
});

describe("the run record, per wire", () => {
  const wire = (w: number, id: number | null, controller: string, name?: string) => ({
    wire: w,
    trajectory_id: id,
    controller,
    kind: id === null ? "off" : "steps",
    duration_s: id === null ? 0 : 60,
    trajectory: id === null ? null : { kind: "steps", ...(name ? { name } : {}) },
    gains: null,
  });
  const run = {
    id: 7,
    state: "complete",
    controller: "paper",
    wires: [wire(0, 3, "paper", "slow steps"), wire(1, 4, "model"), wire(2, null, "off")],
    metrics: [{ rms_temperature_error_C: 0.07123, rms_strain_error: 0.00231 }, { rms_temperature_error_C: 0.2 }, {}],
  } as unknown as Run;
  it("names each wire's trajectory and controller", () => {
    expect(run.wires.map(wireProgramText)).toEqual(["slow steps (#3), paper", "steps (#4), model", "held off"]);
  });
  it("names each wire's trajectory alone for the runs table (its controller has a column)", () => {
    expect(run.wires.map(wireTrajectoryText)).toEqual(["slow steps (#3)", "steps (#4)", "held off"]);
  });
  it("gives each wire's figures", () => {
    expect(wireMetric(run, 0, "rms_temperature_error_C", 3)).toBe("0.0712");
    expect(wireMetric(run, 1, "rms_strain_error", 3)).toBe("—");
    expect(runRecordLines(run)[1]).toBe("wire 1: steps (#4), model — RMS T error 0.200 °C, RMS strain error —");
    expect(runRecordLines({ ...run, metrics: null })[0]).toBe("wire 0: slow steps (#3), paper");
  });
});
