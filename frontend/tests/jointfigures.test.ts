import { describe, expect, it } from "vitest";
import { jointFigures } from "../src/logic/jointfigures";

const STILL =
  "the joint never moved (within 0.01° of its start) while its reference moved 10.0°: its wires were never heated far enough";
const fig = (joint: number, name: string, wires: number[], extra: Record<string, unknown> = {}) => ({
  joint, name, wires, rms_angle_error_deg: 0.314, switches_used: 1, switches_planned: 1, energy_J: 2.44, peak_C: 61.26, warnings: [], ...extra,
}); // fmt: skip

describe("a joint run's figures", () => {
  it("says each joint once (both wires of its pair carry it), in joint order, with units", () => {
    const distal = fig(1, "distal", [2, 3], { switches_used: 0, switches_planned: 2 });
    const proximal = fig(0, "proximal", [0, 1]);
    const metrics = [{ joint: distal }, { joint: distal }, { joint: proximal }, { joint: proximal }];
    const out = jointFigures(metrics);
    expect(out.map((f) => f.joint)).toEqual([0, 1]);
    expect(out[0]?.text).toBe("joint 0 (proximal): RMS angle error 0.31°, 1 switch (the plan's 1), 2.4 J, peak 61.3 °C");
    expect(out[1]?.text).toContain("0 switches (the plan's 2)");
    expect(out.every((f) => f.warnings.length === 0)).toBe(true);
  });

  it("adds the figure where the plan is at the reference when it differs (a step reference's rises)", () => {
    const steps = jointFigures([{ joint: fig(0, "proximal", [0, 1], { rms_angle_error_deg: 5.354, rms_angle_error_tracking_deg: 0.981 }) }]);
    expect(steps[0]?.text).toContain("RMS angle error 5.35° (0.98° where the plan is at the reference), 1 switch");
    const same = jointFigures([{ joint: fig(0, "proximal", [0, 1], { rms_angle_error_tracking_deg: 0.3141 }) }]);
    expect(same[0]?.text).toContain("RMS angle error 0.31°, 1 switch");
  });

  it("names the joint in each of its warnings", () => {
    const over = "RMS angle error 5.1° is over 2°: the joint did not follow its reference";
    const out = jointFigures([{ joint: fig(0, "proximal", [0, 1], { rms_angle_error_deg: 5.1, warnings: [STILL, over] }) }, {}]);
    expect(out).toHaveLength(1);
    expect(out[0]?.warnings).toEqual([`joint 0 (proximal): ${STILL}`, `joint 0 (proximal): ${over}`]);
  });

  it("has nothing for a run without joint figures, and says a missing RMS in words", () => {
    expect(jointFigures(null)).toEqual([]);
    expect(jointFigures([{ rms_temperature_error_C: 0.2 }])).toEqual([]);
    const none = jointFigures([{ joint: fig(0, "p", [0, 1], { rms_angle_error_deg: null, warnings: ["", 3] }) }]);
    expect(none[0]?.text).toMatch(/^joint 0 \(p\): no RMS angle error/);
    expect(none[0]?.warnings).toEqual([]);
  });
});
