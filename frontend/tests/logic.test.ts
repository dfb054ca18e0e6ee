import { describe, expect, it } from "vitest";
import { reconnectDelay } from "../src/logic/backoff";
import { runCsvToColumns } from "../src/logic/csv";
import { GAIN_FIELDS, PAPER_PRESET, parseGain, parsePresets } from "../src/logic/gains";
import { limitCurves, limitViolations } from "../src/logic/limits";
import { fieldsOf, metadataOf, metadataText, patchOf } from "../src/logic/metadata";
import { evaluate, parseCoefficients, polynomialSpec } from "../src/logic/poly";
import { SeriesStore, emptyColumns, lowerBound } from "../src/logic/series";

const RIG = { ambient_C: 22, a2_per_s: 0.047, quasi_static_C_per_s: 1.6, max_temperature_C: 90 };

function rows(t: number[]) {
  const c = emptyColumns();
  const w = c.wires[0]!;
  for (const x of t) {
    c.t.push(x);
    w.ref.push(40);
    w.meas.push(39 + x / 100);
    w.width.push(10);
    w.strainModel.push(0.01);
    w.strainMeas.push(null);
  }
  return c;
}

describe("series", () => {
  it("grows and windows the last seconds", () => {
    const s = new SeriesStore();
    s.push(rows([0, 1, 2, 3, 4, 5]));
    s.push(rows([6, 7, 8, 9]));
    expect(s.length).toBe(10);
    expect(s.view(3).t).toEqual([6, 7, 8, 9]);
    expect(s.view(null).t.length).toBe(10);
  });
  it("thins long runs to at most maxPoints", () => {
    const s = new SeriesStore();
    s.push(rows(Array.from({ length: 10000 }, (_, i) => i * 0.002)));
    const v = s.view(null, 1000);
    expect(v.t.length).toBeLessThanOrEqual(1000);
    expect(v.t[0]).toBe(0);
  });
  it("trims an idle window", () => {
    const s = new SeriesStore();
    s.push(rows([0, 1, 2, 3, 4]));
    s.trimBefore(2.5);
    expect(s.cols.t).toEqual([3, 4]);
    expect(s.cols.wires[0]!.meas.length).toBe(2);
  });
  it("refuses ragged batches", () => {
    const bad = rows([0, 1]);
    bad.wires[0]!.meas.pop();
    expect(() => new SeriesStore().push(bad)).toThrow(/meas/);
  });
  it("lowerBound", () => {
    expect(lowerBound([0, 1, 2, 3], 1.5)).toBe(2);
    expect(lowerBound([0, 1, 2, 3], -1)).toBe(0);
    expect(lowerBound([0, 1, 2, 3], 9)).toBe(4);
  });
});

describe("limits", () => {
  it("draws the quasi-static and passive-cooling bounds", () => {
    const { upper, lower } = limitCurves([0, 2], [40, 41], RIG);
    expect(upper[1]).toBeCloseTo(43.2);
    expect(lower[1]).toBeCloseTo(22 + 18 * Math.exp(-0.094));
  });
  it("names the samples that break them", () => {
    expect(limitViolations([0, 2, 4], [40, 41, 42], RIG)).toEqual([]);
    expect(limitViolations([0, 2], [40, 45], RIG)[0]).toMatch(/heating faster than 1.6/);
    expect(limitViolations([0, 2], [40, 45], RIG, true)).toEqual([]);
    expect(limitViolations([0, 2], [60, 50], RIG)[0]).toMatch(/passive cooling/);
  });
});

describe("polynomial editor", () => {
  it("parses coefficients in any separator", () => {
    expect(parseCoefficients("38, 0; 0.005  1e-6")).toEqual({ ok: true, value: [38, 0, 0.005, 1e-6] });
    expect(parseCoefficients(" 38, 2, ")).toEqual({ ok: true, value: [38, 2] });
  });
  it("takes a doubled comma as an empty coefficient, not as nothing", () => {
    const r = parseCoefficients("38,,0.001");
    expect(r.ok ? [] : r.errors).toContain("coefficient c1 is empty");
  });
  it("says what is wrong, in words", () => {
    const r = polynomialSpec({ coefficients: "38, x", duration_s: "-5", sample_s: "", variable: "temperature" });
    expect(r.ok).toBe(false);
    if (!r.ok) {
      expect(r.errors).toContain('coefficient c1: "x" is not a number');
      expect(r.errors).toContain("duration must be more than 0 s");
      expect(r.errors).toContain("sample interval is empty");
    }
    const deg = parseCoefficients(Array(14).fill("1").join(","));
    expect(deg.ok ? [] : deg.errors).toContain("degree 13 is above the limit 12");
  });
  it("builds the API's spec and evaluates", () => {
    const r = polynomialSpec({ coefficients: "38 0 0.005", duration_s: "120", sample_s: "2", variable: "temperature", name: " p " });
    expect(r).toEqual({
      ok: true,
      value: { kind: "polynomial", variable: "temperature", coefficients: [38, 0, 0.005], duration_s: 120, sample_s: 2, name: "p" },
    });
    expect(evaluate([38, 0, 0.005], 10)).toBeCloseTo(38.5);
  });
});

describe("gains", () => {
  const kp = GAIN_FIELDS.find((f) => f.key === "kp")!;
  it("checks range and number", () => {
    expect(parseGain(kp, "60")).toEqual({ ok: true, value: 60 });
    expect(parseGain(kp, "abc")).toEqual({ ok: false, error: 'Kp: "abc" is not a number' });
    expect(parseGain(kp, "5000")).toMatchObject({ ok: false });
  });
  it("keeps only well-formed presets", () => {
    const good = { name: "mine", gains: { ...PAPER_PRESET, kp: 60 } };
    const bad = { name: "bad", gains: { ...PAPER_PRESET, kp: -1 } };
    expect(parsePresets(JSON.stringify([good, bad, 3, null]))).toEqual([good]);
    expect(parsePresets("{not json")).toEqual([]);
    expect(parsePresets(null)).toEqual([]);
  });
});

describe("reconnect and CSV", () => {
  it("backs off to 5 s", () => {
    expect([0, 1, 2, 10].map(reconnectDelay)).toEqual([250, 500, 1000, 5000]);
  });
  it("reads a run's CSV", () => {
    const csv = "t_s,t_traj_s,T_ref_C,T_meas_C,T_true_C,width_ms,switch,strain_model,strain_measured,encoder_counts\n" +
      "0.000,0.000,35.0000,22.0000,22.0000,28,1,0.0195000,0.0194991,-1\n0.002,0.002,35.0000,22.0100,22.0,28,1,0.0195,nan,-1\n";
    const c = runCsvToColumns(csv);
    expect(c.t).toEqual([0, 0.002]);
    expect(c.wires[0]!.meas).toEqual([22, 22.01]);
    expect(c.wires[0]!.strainMeas).toEqual([0.0194991, null]);
    expect(() => runCsvToColumns("a,b\n1,2\n")).toThrow(/t_s/);
  });
});

describe("run metadata", () => {
  const blank = { sample: "", operator: "", notes: "", tags: "" };
  it("takes the filled fields and the tags once each", () => {
    expect(metadataOf(blank)).toBeNull();
    expect(metadataOf({ ...blank, sample: " W3 ", tags: "ramp, a,,ramp " })).toEqual({ sample: "W3", tags: ["ramp", "a"] });
  });
  it("edits as a merge patch: an emptied field is removed, others left alone", () => {
    const old = { sample: "W3", tags: ["a"], load: "150 MPa" };
    expect(patchOf({ ...blank, operator: "Ann" }, old)).toEqual({ sample: null, operator: "Ann", tags: null });
    expect(fieldsOf(old)).toEqual({ sample: "W3", operator: "", notes: "", tags: "a" });
    expect(metadataText({ sample: "W3", operator: "Ann", tags: ["a", "b"] })).toBe("W3 · Ann · #a · #b");
  });
});

describe("the run record's gain changes", () => {
  it("lists each change against the gains before it, with its run time", async () => {
    const { gainChanges } = await import("../src/logic/record");
    const start = { paper: { kp: 55, kd: 45000 }, model: { lead_s: 1 } };
    const ev = (t: number, kp: number, wire: number | null = null) => ({
      kind: "gains_applied", run_t_s: t, wire, paper: { kp, kd: 45000 }, model: { lead_s: 1 },
    });
    expect(
      gainChanges(start, [{ kind: "run_started", run_t_s: 0 }, ev(1.23, 60), ev(2, 60), ev(3.5, 65), ev(4, 70, 1)]),
    ).toEqual(["t = 1.2 s: Kp 60 (was 55)", "t = 3.5 s: Kp 65 (was 60)", "t = 4.0 s: wire 1: Kp 70 (was 65)"]);
    expect(gainChanges(null, [ev(1, 60)])).toEqual([]);
  });
});

describe("the live plots' clock", () => {
  it("starts afresh only for a newer run, whatever comes first", async () => {
    const { LiveClock } = await import("../src/logic/live");
    const c = new LiveClock();
    expect(c.row(0, 100)).toBe(false); // idle rows: time from the first
    expect(c.row(3, 200)).toBe(true); // a row of run 3 before its run_started
    expect(c.started(3, 198)).toBe(false); // its run_started after: the rows stay
    expect(c.time(300, 0.002)).toBeCloseTo(0.2);
    expect(c.row(0, 400)).toBe(false); // its end (rows of no run)
    expect(c.row(3, 390)).toBe(false); // a late row of it after the end: no restart
    expect(c.row(2, 410)).toBe(false); // an older run's late row: no restart
    expect(c.started(4, 500)).toBe(true); // the next run
    expect(c.row(4, 505)).toBe(false);
  });
});

describe("every problem of a trajectory", () => {
  it("lists the rate and the limit of 38 + 2 t, each over its times, and marks them", async () => {
    const { trajectoryProblems, polynomialSamples } = await import("../src/logic/problems");
    const { t, T } = polynomialSamples({ kind: "polynomial", variable: "temperature", coefficients: [38, 2], duration_s: 120, sample_s: 2 });
    const p = trajectoryProblems(t, T, RIG);
    expect(p.lines).toHaveLength(2);
    expect(p.lines[0]).toMatch(/^t = 0–118 s: heating at 2 °C\/s, above the quasi-static limit 1.6 °C\/s; tick "Allow fast heating"/);
    expect(p.lines[1]).toMatch(/above the rig's limit/);
    expect(p.marks.filter((v) => v !== null).length).toBeGreaterThan(50);
    expect(trajectoryProblems(t.slice(0, 10), T.slice(0, 10), RIG, true).lines).toEqual([]);
  });
  it("refuses a sample interval longer than the duration", async () => {
    const { polynomialSpec } = await import("../src/logic/poly");
    const r = polynomialSpec({ coefficients: "38", duration_s: "10", sample_s: "20", variable: "temperature" });
    expect(r.ok ? [] : r.errors).toEqual(["sample interval 20 s is longer than the duration 10 s"]);
  });
});

describe("the gains' ranges", () => {
  it("come from the API's schema", async () => {
    const { schemaRange } = await import("../src/logic/ranges");
    const kp = GAIN_FIELDS.find((f) => f.key === "kp")!;
    expect([kp.min, kp.max]).toEqual([0, 1000]);
    expect(GAIN_FIELDS.find((f) => f.key === "ki_coeff")!.max).toBe(0.01);
    expect(schemaRange({ G: { a: { min: 1, max: 2 } } }, "G", "a")).toEqual({ min: 1, max: 2 });
    expect(() => schemaRange({ G: {} }, "G", "b")).toThrow(/no range for G.b/);
  });
});

describe("the model controller's gain fields", () => {
  it("are every one the schema has, each with its range", async () => {
    const { MODEL_GAIN_FIELDS } = await import("../src/logic/gains");
    const { RANGES } = await import("../src/generated/ranges");
    expect(MODEL_GAIN_FIELDS.map((f) => f.key).sort()).toEqual(Object.keys(RANGES["ModelGainsUpdate"] ?? {}).sort());
    expect(MODEL_GAIN_FIELDS.find((f) => f.key === "lead_s")).toMatchObject({ label: "Model lead", min: 0, max: 5 });
  });
});
