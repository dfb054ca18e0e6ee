/** The calibration section: values with their uncertainty, the thermal plan's
 * form checked before it is sent, and the fits' records (GET /api/calibration)
 * read into table rows. The records are untyped in the API (free dicts), so they
 * are read here defensively: a missing or non-numeric entry shows as "—". */
import { RANGES } from "../generated/ranges";
import { schemaRange } from "./ranges";
import { type Checked, parseNumber } from "./poly";

/** A number to `sig` significant figures, without trailing zeros' noise. */
export function formatValue(v: unknown, sig = 4): string {
  if (typeof v !== "number" || !Number.isFinite(v)) return "—";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-4) return v.toExponential(sig - 1);
  return String(Number(v.toPrecision(sig)));
}

/** "value ± sd", the sd to two significant figures and the value to the same
 * decimal place (0.0469902 ± 0.0000078). No sd, or sd 0: the value alone. */
export function formatSd(v: unknown, sd: unknown, unit = ""): string {
  const u = unit ? ` ${unit}` : "";
  if (typeof v !== "number" || !Number.isFinite(v)) return "—";
  if (typeof sd !== "number" || !Number.isFinite(sd) || sd <= 0) return formatValue(v) + u;
  const decimals = 1 - Math.floor(Math.log10(sd));
  if (decimals > 12) return `${v.toExponential(3)} ± ${sd.toExponential(1)}${u}`;
  if (decimals >= 0) return `${v.toFixed(decimals)} ± ${sd.toFixed(decimals)}${u}`;
  const step = 10 ** -decimals; // an sd of 100 or more: round both to its tens, hundreds…
  return `${Math.round(v / step) * step} ± ${Math.round(sd / step) * step}${u}`;
}

// -- the thermal plan -------------------------------------------------------------
/** The API's ranges (ThermalCalibrationCreate). */
/** The plan's ranges: hold and cool from the API's schema (ThermalCalibrationCreate). */
export const PLAN_LIMITS = {
  hold_s: { label: "hold", ...schemaRange(RANGES, "ThermalCalibrationCreate", "hold_s") },
  cool_s: { label: "cool", ...schemaRange(RANGES, "ThermalCalibrationCreate", "cool_s") },
  maxWidths: 30,
} as const;

/** The widths list, ms, comma (or space) separated; empty: the default plan (null). */
export function parseWidths(text: string, periodMs: number): Checked<number[] | null> {
  const parts = text.split(/[\s,;]+/).filter((p) => p !== "");
  if (parts.length === 0) return { ok: true, value: null };
  const errors: string[] = [];
  const values: number[] = [];
  parts.forEach((p, i) => {
    const r = parseNumber(`width ${i + 1}`, p);
    if (!r.ok) errors.push(...r.errors);
    else if (r.value <= 0 || r.value > periodMs) {
      errors.push(`width ${i + 1} (${p} ms) must be more than 0 and at most ${periodMs} ms (the PWM period)`);
    } else values.push(r.value);
  });
  if (parts.length > PLAN_LIMITS.maxWidths) {
    errors.push(`${parts.length} widths: at most ${PLAN_LIMITS.maxWidths}`);
  }
  return errors.length ? { ok: false, errors } : { ok: true, value: values };
}

export interface PlanForm {
  widths_ms: string;
  hold_s: string;
  cool_s: string;
}

export interface ThermalPlan {
  widths_ms?: number[];
  hold_s?: number;
  cool_s?: number;
}

function parseSeconds(key: "hold_s" | "cool_s", text: string): Checked<number | undefined> {
  const lim = PLAN_LIMITS[key];
  if (text.trim() === "") return { ok: true, value: undefined }; // the API's default
  const r = parseNumber(`${lim.label} time`, text);
  if (!r.ok) return r;
  if (r.value < lim.min || r.value > lim.max) {
    return { ok: false, errors: [`${lim.label} time must be between ${lim.min} and ${lim.max} s`] };
  }
  return r;
}

/** The POST /api/calibration/thermal body, or what is wrong with the form. */
export function thermalPlan(form: PlanForm, periodMs: number): Checked<ThermalPlan> {
  const widths = parseWidths(form.widths_ms, periodMs);
  const hold = parseSeconds("hold_s", form.hold_s);
  const cool = parseSeconds("cool_s", form.cool_s);
  const errors = [widths, hold, cool].flatMap((r) => (r.ok ? [] : r.errors));
  if (errors.length || !widths.ok || !hold.ok || !cool.ok) return { ok: false, errors };
  const plan: ThermalPlan = {};
  if (widths.value) plan.widths_ms = widths.value;
  if (hold.value !== undefined) plan.hold_s = hold.value;
  if (cool.value !== undefined) plan.cool_s = cool.value;
  return { ok: true, value: plan };
}

// -- the job ------------------------------------------------------------------------
export type JobState = "queued" | "running" | "fitting" | "done" | "failed" | "stopped" | "tripped" | "incomplete";

export function jobFinished(state: JobState): boolean {
  return !["queued", "running", "fitting"].includes(state);
}

export function jobText(job: {
  run_id: number;
  state: JobState;
  progress: number;
  duration_s: number;
  version: number | null;
  error: string | null;
}): string {
  const head = `Calibration run ${job.run_id}`;
  switch (job.state) {
    case "queued":
      return `${head}: queued (${job.duration_s} s of rig time).`;
    case "running":
      return `${head}: running, ${Math.round(job.progress * 100)} % of ${job.duration_s} s.`;
    case "fitting":
      return `${head}: the run is done; fitting…`;
    case "done":
      return `${head}: done, calibration version ${job.version ?? "—"} is now in use.`;
    case "failed":
      return `${head}: the fit failed: ${job.error ?? "no reason given"}`;
    default:
      return `${head}: ${job.state}${job.error ? `: ${job.error}` : ""}; nothing was fitted.`;
  }
}

// -- the records as table rows --------------------------------------------------------
export interface Row {
  name: string;
  value: string;
  note?: string;
}

type Dict = Record<string, unknown>;
const dict = (v: unknown): Dict => (v && typeof v === "object" && !Array.isArray(v) ? (v as Dict) : {});
const text = (v: unknown): string => (typeof v === "string" ? v : "—");

/** The thermal fit (section 3.1): a2, the sensor lag, ambient, a1, Eq. 13. */
export function thermalRows(thermal: unknown): Row[] {
  const t = dict(thermal);
  const p = dict(t["params"]);
  const a1sd = dict(t["a1_sd"]);
  const a1: string[] = [];
  for (const [k, sdKey, label, unit] of [
    ["a1_c1", "c1", "c1", "°C/J"],
    ["a1_k1_per_A2", "k1_per_A2", "k1", "1/A²"],
    ["a1_c2", "c2", "c2", "°C/J"],
    ["a1_k2_per_A2", "k2_per_A2", "k2", "1/A²"],
  ] as const) {
    if (typeof p[k] === "number" && p[k] !== 0) a1.push(`${label} = ${formatSd(p[k], a1sd[sdKey], unit)}`);
  }
  return [
    { name: "a2 (cooling rate)", value: formatSd(p["a2_per_s"], t["a2_sd_per_s"], "1/s") },
    { name: "sensor lag", value: formatSd(t["lag_s"], t["lag_sd_s"], "s") },
    { name: "ambient", value: formatSd(t["ambient_C"], t["ambient_sd_C"], "°C") },
    {
      name: "ambient offset",
      value: formatSd(t["ambient_offset_C"], t["ambient_sd_C"], "°C"),
      note: "from the rig file's ambient",
    },
    { name: "a1 form", value: text(t["a1_form"]), note: text(t["a1_reason"]) },
    { name: "a1 (Eq. 12)", value: a1.length ? a1.join(", ") : "0" },
    { name: "Eq. 13 slope", value: formatSd(t["eq13_slope_A2_per_C"], t["eq13_slope_sd_A2_per_C"], "A²/°C") },
    { name: "Eq. 13 intercept", value: formatSd(t["eq13_intercept_A2"], t["eq13_intercept_sd_A2"], "A²") },
  ];
}

/** The constitutive parameters shown, with their units. */
export const CONSTITUTIVE_PARAMS = [
  { key: "A_s_C", name: "A_s", unit: "°C" },
  { key: "A_f_C", name: "A_f", unit: "°C" },
  { key: "eps_L", name: "eps_L", unit: "" },
  { key: "C_A_MPa_per_C", name: "C_A", unit: "MPa/°C" },
] as const;

export const LAW_NAMES = { tanaka: "Tanaka", liang_rogers: "Liang-Rogers" } as const;
export type Law = keyof typeof LAW_NAMES;

export interface ConstitutiveTable {
  better: Law | null;
  summary: string;
  deltaAic: string;
  /** One row per parameter: its value ± sd in each law, and "fitted"/"fixed" with the note. */
  rows: { name: string; cells: Record<Law, string>; notes: Record<Law, string> }[];
  residual: Record<Law, string>;
}

export function constitutiveTable(constitutive: unknown): ConstitutiveTable {
  const c = dict(constitutive);
  const better = c["better"] === "tanaka" || c["better"] === "liang_rogers" ? c["better"] : null;
  const laws = { tanaka: dict(c["tanaka"]), liang_rogers: dict(c["liang_rogers"]) };
  const rows = CONSTITUTIVE_PARAMS.map((p) => {
    const cells = {} as Record<Law, string>;
    const notes = {} as Record<Law, string>;
    for (const law of ["tanaka", "liang_rogers"] as const) {
      const q = dict(dict(laws[law]["params"])[p.key]);
      cells[law] = formatSd(q["value"], q["fitted"] === true ? q["sd"] : undefined, p.unit);
      const how = q["fitted"] === true ? "fitted" : q["fitted"] === false ? "fixed" : "—";
      const note = typeof q["note"] === "string" ? q["note"].trim() : "";
      notes[law] = !note ? how : note.startsWith(how) ? note : `${how}: ${note}`;
    }
    return { name: p.name, cells, notes };
  });
  return {
    better,
    summary: text(c["summary"]),
    deltaAic: typeof c["delta_aic"] === "number" && Number.isFinite(c["delta_aic"]) ? c["delta_aic"].toFixed(1) : "—",
    rows,
    residual: {
      tanaka: formatValue(laws.tanaka["residual_rms"], 3),
      liang_rogers: formatValue(laws.liang_rogers["residual_rms"], 3),
    },
  };
}
