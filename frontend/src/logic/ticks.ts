/** Axis tick labels that tell ticks apart: as few decimals as make every label distinct and
 * exact to the tick step (uPlot's default rounds 0.0185 and 0.0190 both to "0.019"). */

/** Labels for ascending tick values `splits`: the decimals of the step between ticks (at
 * most 8), plain notation, "-0" as "0". */
export function tickLabels(splits: number[]): string[] {
  const steps = splits.slice(1).map((v, i) => Math.abs(v - (splits[i] ?? v))).filter((d) => d > 0);
  const step = steps.length ? Math.min(...steps) : 0;
  let decimals = step > 0 ? Math.max(0, Math.ceil(-Math.log10(step) - 1e-9)) : 0;
  const label = (v: number, d: number): string => {
    const s = v.toFixed(d);
    return Number(s) === 0 ? (0).toFixed(d) : s;
  };
  for (; decimals < 8; decimals++) {
    const out = splits.map((v) => label(v, decimals));
    const distinct = new Set(out).size === out.length;
    const exact = splits.every((v, i) => Math.abs(Number(out[i]) - v) <= step * 1e-6 + 1e-12);
    if (distinct && exact) return out;
  }
  return splits.map((v) => label(v, 8));
}

/** The axis size (px) its labels need: the longest label at ~7 px a character, the tick
 * and gap, and the axis label's line. */
export function axisSize(labels: string[], withLabel: boolean): number {
  const longest = Math.max(1, ...labels.map((l) => l.length));
  return Math.ceil(longest * 7 + 18 + (withLabel ? 22 : 0));
}
