import { describe, expect, it } from "vitest";
import { midC, show3dDefault, webglVerdict } from "../src/logic/webgl";

describe("the 3D view's default", () => {
  it("calls SwiftShader, llvmpipe, softpipe and no WebGL software", () => {
    expect(webglVerdict("ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)").software).toBe(true);
    expect(webglVerdict("llvmpipe (LLVM 15.0.6, 256 bits)").why).toContain("llvmpipe");
    expect(webglVerdict("softpipe").software).toBe(true);
    expect(webglVerdict(null)).toEqual({ software: true, why: "this browser has no WebGL" });
    expect(webglVerdict("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)").software).toBe(false);
  });

  it("keeps the user's own choice, else starts off in software", () => {
    const soft = webglVerdict("llvmpipe");
    const gpu = webglVerdict("Apple M2");
    expect(show3dDefault(null, soft)).toBe(false);
    expect(show3dDefault(null, gpu)).toBe(true);
    expect(show3dDefault("on", soft)).toBe(true);
    expect(show3dDefault("off", gpu)).toBe(false);
    expect(midC({ cold_C: 22, hot_C: 75 })).toBe(48.5);
  });
});
