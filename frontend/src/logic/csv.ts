/** A run's CSV (GET /api/runs/{id}/data.csv) as the plot's columns, wire 0. */
import { emptyColumns, type Columns } from "./series";

export function runCsvToColumns(text: string): Columns {
  const lines = text.split(/\r?\n/).filter((l) => l !== "");
  const header = (lines[0] ?? "").split(",");
  const idx = (name: string): number => {
    const i = header.indexOf(name);
    if (i < 0) throw new Error(`the run's CSV has no column ${name}`);
    return i;
  };
  const c = {
    t: idx("t_s"),
    ref: idx("T_ref_C"),
    meas: idx("T_meas_C"),
    width: idx("width_ms"),
    strainModel: idx("strain_model"),
    strainMeas: idx("strain_measured"),
  };
  const out = emptyColumns();
  const num = (s: string | undefined): number | null => {
    if (s === undefined || s === "" || s === "nan") return null;
    const v = Number(s);
    return Number.isFinite(v) ? v : null;
  };
  for (let i = 1; i < lines.length; i++) {
    const f = (lines[i] ?? "").split(",");
    out.t.push(num(f[c.t]));
    out.ref.push(num(f[c.ref]));
    out.meas.push(num(f[c.meas]));
    out.width.push(num(f[c.width]));
    out.strainModel.push(num(f[c.strainModel]));
    out.strainMeas.push(num(f[c.strainMeas]));
  }
  return out;
}
