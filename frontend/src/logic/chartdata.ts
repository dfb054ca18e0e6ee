/** A plot's data as text: each series' current (last) value, and a table of the plotted rows
 * thinned to at most a few hundred (the charts' text alternative). Pure. */
import type { PlotData } from "../plots";

/** A number to 4 significant figures, "—" for none. */
export function fmt(v: number | null | undefined): string {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 1e5 || a < 1e-3 ? v.toExponential(3) : String(Number(v.toPrecision(4)));
}

/** Each series' last value and the time it was at: "wire 0 measured (°C) 44.9 at t = 12.3 s". */
export function currentValues(p: PlotData): string[] {
  const t = p.data[0] ?? [];
  return p.labels.map((label, i) => {
    const col = p.data[i + 1] ?? [];
    for (let k = col.length - 1; k >= 0; k--) {
      const v = col[k];
      if (v !== null && v !== undefined && Number.isFinite(v)) return `${label}: ${fmt(v)} at t = ${fmt(t[k])} s`;
    }
    return `${label}: no data`;
  });
}

/** The table: a header (t and each series) and at most `maxRows` rows (and the last), evenly spaced over the
 * plotted rows (the last one always in). */
export function tableRows(p: PlotData, maxRows = 200): { header: string[]; rows: string[][]; every: number; total: number } {
  const t = p.data[0] ?? [];
  const total = t.length;
  const every = Math.max(1, Math.ceil(total / maxRows));
  const picks: number[] = [];
  for (let k = 0; k < total; k += every) picks.push(k);
  if (total && picks[picks.length - 1] !== total - 1) picks.push(total - 1);
  return {
    header: ["t (s)", ...p.labels],
    rows: picks.map((k) => [fmt(t[k]), ...p.labels.map((_, i) => fmt(p.data[i + 1]?.[k]))]),
    every,
    total,
  };
}
