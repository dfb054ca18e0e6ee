/** Whether this browser draws WebGL in software (SwiftShader, llvmpipe, softpipe) or not at all:
 * the 3D view then starts off, since a software renderer at 60 frames a second loads the CPU that
 * the panel, and on a small machine the instrument, need. Pure: the renderer string is passed in. */

const SOFTWARE = /swiftshader|llvmpipe|softpipe|software rasterizer|microsoft basic render/i;

export interface WebGLVerdict {
  software: boolean; // software or none: start the 3D view off
  why: string;
}

/** `renderer`: WEBGL_debug_renderer_info's unmasked renderer (else gl.RENDERER); null: no WebGL. */
export function webglVerdict(renderer: string | null): WebGLVerdict {
  if (renderer === null) return { software: true, why: "this browser has no WebGL" };
  const m = SOFTWARE.exec(renderer);
  if (m) return { software: true, why: `this browser draws WebGL in software (${m[0]})` };
  return { software: false, why: `WebGL on ${renderer}` };
}

/** Whether to show the 3D view: the user's own choice if made ("on" / "off"), else not in software. */
export function show3dDefault(stored: string | null, verdict: WebGLVerdict): boolean {
  if (stored === "on") return true;
  if (stored === "off") return false;
  return !verdict.software;
}

/** The legend's middle (white) temperature, °C: half way between cold and hot. */
export const midC = (scale: { cold_C: number; hot_C: number }): number => (scale.cold_C + scale.hot_C) / 2;
