/** The samples the plots show, per wire: columns that grow with each telemetry batch.
 * One time column for the run, and per wire its reference and measured temperature,
 * its pulse width and its strain (model and encoder). */

type V = number | null;

export const WIRE_COLUMNS = ["ref", "meas", "width", "strainModel", "strainMeas"] as const;
export type WireColumn = (typeof WIRE_COLUMNS)[number];
export type WireColumns = Record<WireColumn, V[]>;
export type Columns = { t: V[]; wires: WireColumns[] };

export function emptyWire(): WireColumns {
  return { ref: [], meas: [], width: [], strainModel: [], strainMeas: [] };
}

export function emptyColumns(wires = 1): Columns {
  return { t: [], wires: Array.from({ length: wires }, emptyWire) };
}

export class SeriesStore {
  cols: Columns;

  constructor(readonly wires = 1) {
    if (!Number.isInteger(wires) || wires < 1) throw new Error(`a series needs at least one wire, not ${wires}`);
    this.cols = emptyColumns(wires);
  }

  get length(): number {
    return this.cols.t.length;
  }

  clear(): void {
    this.cols = emptyColumns(this.wires);
  }

  push(rows: Columns): void {
    const n = rows.t.length;
    if (rows.wires.length !== this.wires) {
      throw new Error(`the rows have ${rows.wires.length} wires, the series ${this.wires}`);
    }
    rows.wires.forEach((w, i) => {
      for (const c of WIRE_COLUMNS) {
        if (w[c].length !== n) throw new Error(`wire ${i} column ${c} has ${w[c].length} rows, t has ${n}`);
      }
    });
    for (const v of rows.t) this.cols.t.push(v);
    rows.wires.forEach((w, i) => {
      const into = this.cols.wires[i];
      if (into) for (const c of WIRE_COLUMNS) for (const v of w[c]) into[c].push(v);
    });
  }

  /** Drop the rows before time t (an idle panel keeps a bounded window). */
  trimBefore(t: number): void {
    const i = lowerBound(this.cols.t, t);
    if (i <= 0) return;
    this.cols.t.splice(0, i);
    for (const w of this.cols.wires) for (const c of WIRE_COLUMNS) w[c].splice(0, i);
  }

  /** The last `seconds` (or everything, if null), thinned to at most maxPoints rows. */
  view(seconds: number | null, maxPoints = 4000): Columns {
    const t = this.cols.t;
    let start = 0;
    if (seconds !== null && t.length) {
      const last = t[t.length - 1] ?? 0;
      start = lowerBound(t, last - seconds);
    }
    const stride = Math.max(1, Math.ceil((t.length - start) / maxPoints));
    if (stride === 1) {
      // every row (the plots decimate per pixel themselves): copied in one slice per column
      return {
        t: t.slice(start),
        wires: this.cols.wires.map((w) => ({
          ref: w.ref.slice(start),
          meas: w.meas.slice(start),
          width: w.width.slice(start),
          strainModel: w.strainModel.slice(start),
          strainMeas: w.strainMeas.slice(start),
        })),
      };
    }
    const out = emptyColumns(this.wires);
    for (let i = start; i < t.length; i += stride) {
      out.t.push(t[i] ?? null);
      this.cols.wires.forEach((w, k) => {
        const o = out.wires[k];
        if (o) for (const c of WIRE_COLUMNS) o[c].push(w[c][i] ?? null);
      });
    }
    return out;
  }
}

/** The first index whose value is >= x in an ascending array (nulls sort first). */
export function lowerBound(a: V[], x: number): number {
  let lo = 0;
  let hi = a.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if ((a[mid] ?? -Infinity) < x) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}
