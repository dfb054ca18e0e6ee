/** Min/max-per-pixel decimation for display (the M4 idea: per pixel column keep the first,
 * the last, and each series' minimum and maximum row). A pulse-width trace keeps every peak
 * and trough a pixel holds, so a 200 ms PWM never aliases into a slower wave the way taking
 * every n-th row does. Pure: rows in, the indices to draw out. */

type V = number | null;

/** The row indices to keep, ascending: rows [start, end) of `t` (ascending, nulls skipped)
 * split into `buckets` equal spans of time; in each, its first and last row and every
 * series' min and max. All rows when there are no more than 4 per bucket. */
export function minMaxIndices(t: V[], series: V[][], buckets: number, start = 0, end = t.length): number[] {
  const n = end - start;
  const all = (): number[] => Array.from({ length: Math.max(n, 0) }, (_, i) => start + i);
  if (n <= 0) return [];
  const b = Math.max(1, Math.floor(buckets));
  if (n <= 4 * b) return all();
  const t0 = first(t, start, end);
  const t1 = last(t, start, end);
  if (t0 === null || t1 === null || t1 <= t0) return all();
  const span = (t1 - t0) / b;
  const keep = new Uint8Array(n); // a flag per row: one pass, no set, no sort
  const q = series.length;
  const lo = new Int32Array(q);
  const hi = new Int32Array(q);
  const loV = new Float64Array(q);
  const hiV = new Float64Array(q);
  const flush = (firstRow: number, lastRow: number): void => {
    keep[firstRow - start] = 1;
    keep[lastRow - start] = 1;
    for (let k = 0; k < q; k++) {
      if (lo[k]! >= 0) keep[lo[k]! - start] = 1;
      if (hi[k]! >= 0) keep[hi[k]! - start] = 1;
    }
  };
  let bucket = -1;
  let bucketEnd = -Infinity; // t at which the current bucket ends
  let firstRow = -1;
  let lastRow = -1;
  for (let i = start; i < end; i++) {
    const ti = t[i];
    if (ti === null || ti === undefined) continue;
    if (ti >= bucketEnd && bucket < b - 1) {
      if (firstRow >= 0) flush(firstRow, lastRow);
      bucket = Math.min(b - 1, Math.floor((ti - t0) / span));
      bucketEnd = bucket === b - 1 ? Infinity : t0 + (bucket + 1) * span;
      firstRow = i;
      lo.fill(-1);
      hi.fill(-1);
    }
    lastRow = i;
    for (let k = 0; k < q; k++) {
      const v = series[k]![i];
      if (v === null || v === undefined || v !== v) continue; // no value, or NaN
      if (lo[k]! < 0 || v < loV[k]!) {
        lo[k] = i;
        loV[k] = v;
      }
      if (hi[k]! < 0 || v > hiV[k]!) {
        hi[k] = i;
        hiV[k] = v;
      }
    }
  }
  if (firstRow >= 0) flush(firstRow, lastRow);
  const out: number[] = [];
  for (let i = 0; i < n; i++) if (keep[i]) out.push(start + i);
  return out;
}

/** Columns (t first) reduced to the rows `minMaxIndices` keeps for `buckets` pixel columns. */
export function decimateColumns(cols: V[][], buckets: number): V[][] {
  const t = cols[0] ?? [];
  const keep = minMaxIndices(t, cols.slice(1), buckets);
  if (keep.length === t.length) return cols;
  return cols.map((c) => keep.map((i) => c[i] ?? null));
}

function first(t: V[], start: number, end: number): number | null {
  for (let i = start; i < end; i++) if (t[i] !== null && t[i] !== undefined) return t[i] ?? null;
  return null;
}

function last(t: V[], start: number, end: number): number | null {
  for (let i = end - 1; i >= start; i--) if (t[i] !== null && t[i] !== undefined) return t[i] ?? null;
  return null;
}
