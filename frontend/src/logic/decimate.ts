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
  const keep = new Set<number>();
  let i = start;
  while (i < end) {
    const ti = t[i];
    if (ti === null || ti === undefined) {
      i++;
      continue;
    }
    const k = Math.min(b - 1, Math.floor((ti - t0) / span));
    let j = i;
    const lo = series.map(() => -1);
    const hi = series.map(() => -1);
    for (; j < end; j++) {
      const tj = t[j];
      if (tj !== null && tj !== undefined && Math.min(b - 1, Math.floor((tj - t0) / span)) !== k) break;
      series.forEach((s, q) => {
        const v = s[j];
        if (v === null || v === undefined || Number.isNaN(v)) return;
        const l = lo[q] ?? -1;
        const h = hi[q] ?? -1;
        if (l < 0 || v < (s[l] ?? Infinity)) lo[q] = j;
        if (h < 0 || v > (s[h] ?? -Infinity)) hi[q] = j;
      });
    }
    keep.add(i);
    keep.add(j - 1);
    for (const x of [...lo, ...hi]) if (x >= 0) keep.add(x);
    i = j;
  }
  return [...keep].sort((a, c) => a - c);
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
