/** A run's CSV (GET /api/runs/{id}/data.csv) as the plots' columns, every wire:
 * wire 0's columns have the plain names, wire w's the suffix _w (T_ref_C_1, ...). */
import { type Columns, type WireColumn, emptyColumns } from "./series";

/** A run CSV's cell as a number: null when empty, "nan" or not finite. */
export function csvNumber(s: string | undefined): number | null {
  if (s === undefined || s === "" || s === "nan") return null;
  const v = Number(s);
  return Number.isFinite(v) ? v : null;
}

const CSV_NAMES: Record<WireColumn, string> = {
  ref: "T_ref_C",
  meas: "T_meas_C",
  width: "width_ms",
  strainModel: "strain_model",
  strainMeas: "strain_measured",
};

export function runCsvToColumns(text: string): Columns {
  const lines = text.split(/\r?\n/).filter((l) => l !== "");
  const header = (lines[0] ?? "").split(",");
  const idx = (name: string): number => {
    const i = header.indexOf(name);
    if (i < 0) throw new Error(`the run's CSV has no column ${name}`);
    return i;
  };
  const t = idx("t_s");
  let wires = 1;
  while (header.includes(`T_meas_C_${wires}`)) wires++;
  const cols = Array.from({ length: wires }, (_, w) => {
    const at = {} as Record<WireColumn, number>;
    for (const [c, name] of Object.entries(CSV_NAMES) as [WireColumn, string][]) {
      at[c] = idx(w === 0 ? name : `${name}_${w}`);
    }
    return at;
  });
  const out = emptyColumns(wires);
  const num = csvNumber;
  for (let i = 1; i < lines.length; i++) {
    const f = (lines[i] ?? "").split(",");
    out.t.push(num(f[t]));
    cols.forEach((at, w) => {
      const o = out.wires[w];
      if (o) for (const c of Object.keys(at) as WireColumn[]) o[c].push(num(f[at[c]]));
    });
  }
  return out;
}
