/** The gains form: what the inputs hold, their ranges, and saved presets. */
import { RANGES } from "../generated/ranges";
import { schemaRange } from "./ranges";

export type PaperGainKey =
  | "kp"
  | "kd"
  | "ki_coeff"
  | "kt"
  | "band_ms"
  | "boost_C"
  | "overshoot_factor"
  | "integral_enable_C";

export interface GainField<K extends string = PaperGainKey> {
  key: K;
  label: string;
  unit: string;
  min: number;
  max: number;
}

const FIELDS: Omit<GainField, "min" | "max">[] = [
  { key: "kp", label: "Kp", unit: "ms/°C" },
  { key: "kd", label: "KD", unit: "ms per °C/ms" },
  { key: "ki_coeff", label: "KI", unit: "× T_d" },
  { key: "kt", label: "KT", unit: "ms/°C²" },
  { key: "band_ms", label: "Width band", unit: "ms above Δt_h" },
  { key: "overshoot_factor", label: "Overshoot factor", unit: "× Δt_h" },
  { key: "boost_C", label: "Boost error", unit: "°C" },
  { key: "integral_enable_C", label: "Integral on within", unit: "°C" },
];

/** The form's fields, each with the range the API enforces, from its OpenAPI schema
 * (generated from the backend's), not copied by hand. */
export const GAIN_FIELDS: GainField[] = FIELDS.map((f) => ({ ...f, ...schemaRange(RANGES, "PaperGainsUpdate", f.key) }));

export type PaperGains = Record<PaperGainKey, number>;

/** The paper's preset (section 3.2). */
export const PAPER_PRESET: PaperGains = {
  kp: 55,
  kd: 45000,
  ki_coeff: 0.0001,
  kt: 700,
  band_ms: 20,
  boost_C: 2,
  overshoot_factor: 0.2,
  integral_enable_C: 1,
};

/** The model controller's gains (backend/control/model.py): every one the API's schema has
 * (ModelGainsUpdate), with its range; these named, any other by its key. */
const MODEL: Omit<GainField<string>, "min" | "max">[] = [
  { key: "lead_s", label: "Model lead", unit: "s ahead" },
  { key: "ki_per_s", label: "Model KI", unit: "1/s" },
  { key: "observer_gain", label: "Observer gain", unit: "per period" },
  { key: "integral_enable_C", label: "Model integral on within", unit: "°C" },
  { key: "integral_max_C", label: "Model integral clamp", unit: "± °C" },
  { key: "max_rate_C_per_s", label: "Model max heating rate", unit: "°C/s" },
  // the small-step kick (backend/control/model.py): aim past a step up to kick_max_step_C
  { key: "kick_gain", label: "Model step kick", unit: "× the step" },
  { key: "kick_window_s", label: "Model kick time", unit: "s" },
  { key: "kick_max_step_C", label: "Model kick steps up to", unit: "°C" },
];
export const MODEL_GAIN_FIELDS: GainField<string>[] = [
  ...MODEL.filter((f) => RANGES["ModelGainsUpdate"]?.[f.key]),
  ...Object.keys(RANGES["ModelGainsUpdate"] ?? {})
    .filter((k) => !MODEL.some((f) => f.key === k))
    .map((k) => ({ key: k, label: `Model ${k}`, unit: "" })),
].map((f) => ({ ...f, ...schemaRange(RANGES, "ModelGainsUpdate", f.key) }));

export function parseGain<K extends string>(field: GainField<K>, text: string): { ok: true; value: number } | { ok: false; error: string } {
  const s = text.trim();
  const v = Number(s);
  if (s === "" || !Number.isFinite(v)) return { ok: false, error: `${field.label}: "${s}" is not a number` };
  if (v < field.min || v > field.max) {
    return { ok: false, error: `${field.label} must be between ${field.min} and ${field.max} ${field.unit}` };
  }
  return { ok: true, value: v };
}

export interface Preset {
  name: string;
  gains: PaperGains;
}

/** Presets as stored (localStorage): refuses anything malformed or out of range. */
export function parsePresets(text: string | null): Preset[] {
  if (!text) return [];
  let data: unknown;
  try {
    data = JSON.parse(text);
  } catch {
    return [];
  }
  if (!Array.isArray(data)) return [];
  const out: Preset[] = [];
  for (const item of data) {
    if (!item || typeof item !== "object") continue;
    const { name, gains } = item as { name?: unknown; gains?: unknown };
    if (typeof name !== "string" || !gains || typeof gains !== "object") continue;
    const g = gains as Record<string, unknown>;
    const ok = GAIN_FIELDS.every((f) => {
      const v = g[f.key];
      return typeof v === "number" && Number.isFinite(v) && v >= f.min && v <= f.max;
    });
    if (ok) out.push({ name, gains: Object.fromEntries(GAIN_FIELDS.map((f) => [f.key, g[f.key]])) as PaperGains });
  }
  return out;
}
