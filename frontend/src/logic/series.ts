/** The samples a plot shows: columns that grow with each telemetry batch. */

export const COLUMNS = ["t", "ref", "meas", "width", "strainModel", "strainMeas"] as const;
export type Column = (typeof COLUMNS)[number];
export type Columns = Record<Column, (number | null)[]>;

export function emptyColumns(): Columns {
  return { t: [], ref: [], meas: [], width: [], strainModel: [], strainMeas: [] };
}

export class SeriesStore {
  cols: Columns = emptyColumns();

  get length(): number {
    return this.cols.t.length;
  }

  clear(): void {
    this.cols = emptyColumns();
  }

  push(rows: Columns): void {
    const n = rows.t.length;
    for (const c of COLUMNS) {
      if (rows[c].length !== n) throw new Error(`column ${c} has ${rows[c].length} rows, t has ${n}`);
      for (const v of rows[c]) this.cols[c].push(v);
    }
  }

  /** Drop the rows before time t (an idle panel keeps a bounded window). */
  trimBefore(t: number): void {
    const i = lowerBound(this.cols.t, t);
    if (i > 0) for (const c of COLUMNS) this.cols[c].splice(0, i);
  }

  /** The last `seconds` (or everything, if null), thinned to at most maxPoints rows. */
  view(seconds: number | null, maxPoints = 4000): Columns {
    const t = this.cols.t;
    let start = 0;
    if (seconds !== null && t.length) {
      const last = t[t.length - 1] ?? 0;
      const from = last - seconds;
      start = lowerBound(t, from);
    }
    const n = t.length - start;
    const stride = Math.max(1, Math.ceil(n / maxPoints));
    const out = emptyColumns();
    for (let i = start; i < t.length; i += stride) {
      for (const c of COLUMNS) out[c].push(this.cols[c][i] ?? null);
    }
    return out;
  }
}

/** The first index whose value is >= x in an ascending array (nulls sort first). */
export function lowerBound(a: (number | null)[], x: number): number {
  let lo = 0;
  let hi = a.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if ((a[mid] ?? -Infinity) < x) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}
