import { describe, expect, it } from "vitest";
import {
  heatingSpans,
  jointCsvColumns,
  jointPlotColumns,
  jointRequest,
  planMarkers,
  planTimelines,
  refusalOf,
  refusalWords,
  timeTicks,
  waitWires,
  type PlanLike,
} from "../src/logic/joints";

const PLAN: PlanLike = {
  execution_s: 1.0,
  period_ms: 200,
  joints: [
    {
      joint: 0,
      name: "proximal",
      wires: [0, 1],
      switches: [{ t_s: 0.6, to_wire: 1 }],
      waits: [{ start_s: 0.4, end_s: 0.6, reason: "wire 0 cooling below 28.0 °C" }],
      t_s: [0, 0.2, 0.4, 0.6, 0.8],
      T_ref_C: [
        [40, 41, null, null, null],
        [null, null, null, 45, 46],
      ],
      execution_s: 1.0,
      stretched_s: 0.2,
      min_switches: 1,
      warnings: [],
    },
  ],
};

describe("joint plans", () => {
  it("finds where a wire's program heats, each sample held one period", () => {
    expect(heatingSpans([0, 0.2, 0.4, 0.6], [null, 40, 41, null], 0.2)).toEqual([{ start: 0.2, end: 0.6 }]);
    expect(heatingSpans([0, 0.2], [40, 41], 0.2)).toEqual([{ start: 0, end: 0.4 }]);
    expect(heatingSpans([0, 0.2], [null, null], 0.2)).toEqual([]);
  });

  it("lays every wire of every joint on the timeline, each wait on its own wire's row", () => {
    const rows = planTimelines(PLAN);
    expect(rows.map((r) => r.wire)).toEqual([0, 1]);
    expect(rows[0]?.heats).toEqual([{ start: 0, end: 0.4 }]);
    expect(rows[1]?.heats).toEqual([{ start: 0.6, end: 1.0 }]);
    // a stored plan without `wires`: the reason's "wire 0" (the pair's a) is rig wire 0
    expect(rows[0]?.waits[0]?.reason).toContain("cooling");
    expect(rows[1]?.waits).toEqual([]);
  });

  it("maps a joint's waits to its rig wires (the distal pair: wires 2 and 3)", () => {
    const base = PLAN.joints[0];
    if (!base) throw new Error("no joint");
    const distal = {
      ...base,
      joint: 1,
      name: "distal",
      wires: [2, 3],
      waits: [
        { start_s: 0, end_s: 9.4, reason: "wire 0 preheating to 36.8 °C", wires: [2] },
        { start_s: 51, end_s: 62.4, reason: "wire 1 preheating to 36.8 °C", wires: [3] },
        { start_s: 40, end_s: 50, reason: "wire 1 cooling below 28.0 °C" },
      ],
    };
    const rows = planTimelines({ ...PLAN, joints: [distal] });
    expect(rows.map((r) => [r.wire, r.waits.map((w) => w.start)])).toEqual([
      [2, [0]],
      [3, [51, 40]],
    ]);
    expect(waitWires({ reason: "wire 0 and wire 1 cooling: left hot" }, [2, 3])).toEqual([2, 3]);
  });

  it("ticks the plan's bars at a 1-2-5 step in s", () => {
    expect(timeTicks(62.4)).toEqual([0, 10, 20, 30, 40, 50, 60]);
    expect(timeTicks(9)).toEqual([0, 2, 4, 6, 8]);
    expect(timeTicks(0)).toEqual([0]);
  });

  it("marks the switches and the waits in time order", () => {
    const m = planMarkers(PLAN);
    expect(m.map((k) => [k.t, k.kind])).toEqual([
      [0.4, "wait"],
      [0.6, "switch"],
    ]);
    expect(m[1]?.text).toBe("joint proximal: switch to wire 1");
  });

  it("says a refusal in words with its time and the nearest version", () => {
    const r = refusalOf({ detail: "joint 0's angle reverses sooner than the cooling allows", t_s: 15, nearest: PLAN });
    expect(refusalWords(r)).toEqual([
      "Refused at t = 15.0 s: joint 0's angle reverses sooner than the cooling allows",
      "The nearest feasible version takes 1.0 s (held 0.2 s longer at its reversals).",
    ]);
    const none = refusalOf({ detail: "too long", nearest: null, waypoint: 2, t_s: 4 });
    expect(none.nearest).toBeNull();
    expect(none.waypoint).toBe(2);
    expect(refusalWords(refusalOf("nonsense"))).toEqual(["Refused: the plan was refused"]);
  });
});

describe("the joint editor's request", () => {
  it("sends an angle trajectory or a tip path, with the rule", () => {
    expect(jointRequest("angles", '{"joints": []}', "paper", null, false)).toEqual({
      trajectory: { joints: [] },
      rule: "paper",
      stretch: false,
    });
    const tip = jointRequest("tip", '{"waypoints_mm": [[92, 0], [91, 5]], "t_s": [0, 10]}', "early", 36, true);
    expect(tip).toEqual({ tip_path: { waypoints_mm: [[92, 0], [91, 5]], t_s: [0, 10] }, rule: "early", early_C: 36, stretch: true });
  });

  it("refuses what is not a JSON object, and the early switch without its threshold", () => {
    expect(() => jointRequest("angles", "{", "paper", null, false)).toThrow(/not JSON/);
    expect(() => jointRequest("angles", "[1]", "paper", null, false)).toThrow(/JSON object/);
    expect(() => jointRequest("angles", "{}", "early", null, false)).toThrow(/threshold/);
  });
});

describe("a stored joint run's CSV", () => {
  const CSV = [
    "t_s,T_meas_C,angle_deg_j0,angle_ref_deg_j0,moment_Nmm_j0,moment_u_Nmm_j0,angle_deg_j1,angle_ref_deg_j1,moment_Nmm_j1,moment_u_Nmm_j1",
    "0,22,0.1,nan,0.5,0.2,0,,nan,nan",
    "0.2,23,1.5,2,0.4,0.1,-0.1,0,0,0.3",
  ].join("\n");

  it("reads every joint's angle, reference and moment, null where empty or nan", () => {
    const c = jointCsvColumns(CSV);
    expect(c.t).toEqual([0, 0.2]);
    expect(c.joints).toHaveLength(2);
    expect(c.joints[0]?.ref).toEqual([null, 2]);
    expect(c.joints[1]?.moment).toEqual([null, 0]);
  });

  it("gives a joint's plot columns with the moment's band", () => {
    const c = jointCsvColumns(CSV);
    const j = c.joints[0];
    if (!j) throw new Error("no joint");
    const cols = jointPlotColumns(c.t, j);
    expect(cols[0]).toEqual([0, 0.2]);
    expect(cols[2]).toEqual([0.1, 1.5]);
    expect(cols[4]?.map((v) => (v === null ? null : Number(v.toFixed(6))))).toEqual([0.3, 0.3]);
    expect(cols[5]?.map((v) => (v === null ? null : Number(v.toFixed(6))))).toEqual([0.7, 0.5]);
  });

  it("has no joints in a single-wire run's CSV", () => {
    expect(jointCsvColumns("t_s,T_meas_C\n0,22").joints).toEqual([]);
  });
});
