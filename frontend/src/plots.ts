/** The live plots (uPlot): temperature, tracking error, pulse width, strain, stress (force
 * sensing), each with its series per wire ("wire 0", "wire 1", ... in the legend, one colour
 * per wire). Values under the cursor show in each legend, the time as run time and wall
 * clock; every axis says its unit, with tick labels that tell ticks apart; an empty plot keeps
 * its axes. The live plots share one time axis and cursor (PlotLink) and draw min/max per
 * pixel column (logic/decimate), so a pulse-width trace never aliases. */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { decimateColumns } from "./logic/decimate";
import type { Columns, WireColumns } from "./logic/series";
import { axisSize, tickLabels } from "./logic/ticks";
import { hoverTime } from "./logic/wallclock";
import type { PlotLink } from "./plotlink";

type Data = uPlot.AlignedData;
type V = number | null;

/** Run time to wall clock (s since the epoch), null when unknown. */
export type WallAt = (t: number) => number | null;

const EMPTY_X: [number, number] = [0, 60]; // s: the time axis of a plot with no data yet

function xRange(_u: uPlot, min: number | null, max: number | null): uPlot.Range.MinMax {
  if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return EMPTY_X;
  return min === max ? [min - 1, max + 1] : [min, max];
}

function yRange(_u: uPlot, min: number | null, max: number | null): uPlot.Range.MinMax {
  if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [0, 1];
  return uPlot.rangeNum(min, max, 0.1, true);
}

/** A colour of the page's theme (a CSS variable on :root), read when the plot draws. */
function themed(name: string, fallback: string): () => string {
  return () => getComputedStyle(document.documentElement).getPropertyValue(name).trim() || fallback;
}

export function axis(label: string, extra: Partial<uPlot.Axis> = {}): uPlot.Axis {
  return {
    label,
    stroke: themed("--plot-text", "#1b1f24"),
    grid: { stroke: themed("--plot-grid", "rgba(0,0,0,0.07)"), width: 1 },
    ticks: { stroke: themed("--plot-grid", "rgba(0,0,0,0.07)"), width: 1 },
    values: (_u, splits) => tickLabels(splits),
    ...extra,
  };
}

export function chart(
  el: HTMLElement,
  title: string,
  yLabel: string,
  series: uPlot.Series[],
  extra: Partial<uPlot.Options> = {},
  link?: PlotLink,
  wallAt?: WallAt,
): uPlot {
  const opts: uPlot.Options = {
    title,
    width: Math.max(el.clientWidth - 4, 300),
    height: Number(el.dataset.height ?? "") || 200,
    scales: { x: { time: false, range: xRange }, y: { range: yRange } },
    // A linked plot's y axis is as wide as every linked plot's (one time at one x on all).
    axes: [
      axis("time (s)"),
      axis(yLabel, { size: (u, values) => (link ? link.yAxisSize(u, values ?? []) : axisSize(values ?? [], true)) }),
    ],
    series: [
      wallAt
        ? { label: "run time · wall clock", value: (_u, v) => (v == null ? "—" : hoverTime(v, wallAt(v))) }
        : { label: "t (s)" },
      ...series,
    ],
    cursor: link ? link.cursor() : { drag: { x: true, y: false } },
    plugins: link ? [link.plugin()] : [],
    ...extra,
  };
  return new uPlot(opts, [[]], el);
}

const WIRE_COLOURS = ["#c2410c", "#2b6cd0", "#2b9a4a", "#8a4ad0", "#b8860b", "#0e7490"];

export function colour(w: number): string {
  return WIRE_COLOURS[w % WIRE_COLOURS.length] ?? "#555";
}

/** "wire 1", or "wire 1 (left)" when the rig file names it. */
export function wireLabel(w: number, name: string | undefined): string {
  return name === undefined || name === `wire ${w}` ? `wire ${w}` : `wire ${w} (${name})`;
}

/** Reference minus measured temperature (°C) per row: the tracking error. */
export function trackingError(w: WireColumns): V[] {
  return w.ref.map((r, i) => {
    const m = w.meas[i];
    return r === null || m === null || m === undefined ? null : r - m;
  });
}

/** The per-wire plots: which columns each draws, and how. */
type Line = { values: (w: WireColumns) => V[]; label: string; style: (c: string) => Partial<uPlot.Series> };
const col = (c: keyof WireColumns) => (w: WireColumns) => w[c];
const stepped = uPlot.paths.stepped?.({ align: 1 });
const PER_WIRE = {
  temp: {
    title: "Temperature",
    y: "°C",
    lines: [
      { values: col("ref"), label: "reference (°C)", style: (c) => ({ stroke: `${c}99`, dash: [6, 4] }) },
      { values: col("meas"), label: "measured (°C)", style: (c) => ({ stroke: c, width: 1.5 }) },
    ],
  },
  error: {
    title: "Tracking error (reference − measured)",
    y: "°C",
    lines: [{ values: trackingError, label: "error (°C)", style: (c) => ({ stroke: c, width: 1.2 }) }],
  },
  width: {
    title: "Pulse width",
    y: "width (ms / 200 ms)",
    lines: [{ values: col("width"), label: "width (ms)", style: (c) => ({ stroke: c, paths: stepped }) }],
  },
  strain: {
    title: "Strain still to recover",
    y: "strain (1)",
    lines: [
      { values: col("strainModel"), label: "model", style: (c) => ({ stroke: c, width: 1.5 }) },
      { values: col("strainMeas"), label: "encoder", style: (c) => ({ stroke: `${c}99`, dash: [2, 3] }) },
    ],
  },
} satisfies Record<string, { title: string; y: string; lines: Line[] }>;
export type PerWire = keyof typeof PER_WIRE;
export type PlotName = PerWire | "stress";
export const PER_WIRE_PLOTS = Object.keys(PER_WIRE) as PerWire[];
export const PLOT_NAMES: PlotName[] = [...PER_WIRE_PLOTS, "stress"];

function wireChart(el: HTMLElement, which: PerWire, labels: string[], link: PlotLink, wallAt: WallAt): uPlot {
  const spec = PER_WIRE[which];
  const lines: Line[] = spec.lines;
  const series = labels.flatMap((label, w) =>
    lines.map((line) => ({ label: `${label} ${line.label}`, ...line.style(colour(w)) })),
  );
  el.replaceChildren();
  el.dataset.wires = String(labels.length);
  return chart(el, spec.title, spec.y, series, {}, link, wallAt);
}

/** What a plot holds, for tests and for anyone curious (window.__smalab.plot). */
export type PlotData = { labels: string[]; data: (number | null)[][] };

/** Per wire: σ, and σ − sd, σ + sd drawn faint with the band between them filled. */
function stressChart(el: HTMLElement, wires: string[], link: PlotLink, wallAt: WallAt): uPlot {
  const series: uPlot.Series[] = [];
  const bands: uPlot.Band[] = [];
  wires.forEach((name, w) => {
    const c = colour(w);
    series.push(
      { label: `σ ${wireLabel(w, name)} (MPa)`, stroke: c, width: 1.5 },
      { label: `σ − 1 sd (MPa)`, stroke: `${c}55`, width: 0.5 },
      { label: `σ + 1 sd (MPa)`, stroke: `${c}55`, width: 0.5 },
    );
    bands.push({ series: [3 + 3 * w, 2 + 3 * w], fill: `${c}22` });
  });
  el.replaceChildren();
  el.dataset.wires = String(wires.length);
  return chart(el, "Stress — force sensing (σ from encoder strain and T)", "stress (MPa)", series, { bands }, link, wallAt);
}

/** The trajectory preview: the sampled reference between the quasi-static heating limit and
 * the passive-cooling limit, and the samples that break a rule marked ("problem"). */
export class PreviewPlot {
  private readonly chart: uPlot;

  constructor(private readonly el: HTMLElement) {
    this.chart = chart(el, "Trajectory preview", "°C", [
      { label: "reference (°C)", stroke: "#d0402b", paths: uPlot.paths.stepped?.({ align: 1 }) },
      { label: "quasi-static limit", stroke: "#c9a200", dash: [4, 4] },
      { label: "passive cooling limit", stroke: "#2b6cd0", dash: [4, 4] },
      { label: "problem", stroke: "#a1261b", width: 0, paths: () => null, points: { show: true, size: 7, fill: "#a1261b" } },
    ]);
    addEventListener("resize", () =>
      this.chart.setSize({ width: Math.max(el.clientWidth - 4, 300), height: this.chart.height }),
    );
  }

  show(t: number[], T: number[], upper: (number | null)[], lower: (number | null)[], marks: (number | null)[]): void {
    this.chart.setData([t, T, upper, lower, marks] as Data);
    this.el.dataset.points = String(t.length);
  }

  data(): PlotData {
    return plotData(this.chart);
  }
}

export function plotData(p: uPlot): PlotData {
  return {
    labels: p.series.slice(1).map((s) => String(s.label ?? "")),
    data: p.data.map((col) => Array.from(col as ArrayLike<number | null | undefined>, (v) => v ?? null)),
  };
}

/** The plot's width in pixel columns (what the decimation keeps min and max for). */
function pixels(u: uPlot): number {
  return Math.max(100, Math.round(u.over.clientWidth || u.width));
}

export class Plots {
  private charts: Record<PerWire, uPlot>;
  private stress: uPlot;
  private wires: string[] = ["wire 0"];

  constructor(
    private readonly els: Record<PlotName, HTMLElement>,
    private readonly link: PlotLink,
    private readonly wallAt: WallAt,
  ) {
    this.charts = this.wireCharts();
    this.stress = stressChart(els.stress, this.wires, link, wallAt);
    addEventListener("resize", () => this.resize());
  }

  private wireCharts(): Record<PerWire, uPlot> {
    const labels = this.wires.map((name, w) => wireLabel(w, name));
    const make = (which: PerWire): uPlot => wireChart(this.els[which], which, labels, this.link, this.wallAt);
    return { temp: make("temp"), error: make("error"), width: make("width"), strain: make("strain") };
  }

  private all(): [uPlot, HTMLElement][] {
    return PLOT_NAMES.map((n) => [n === "stress" ? this.stress : this.charts[n], this.els[n]]);
  }

  resize(): void {
    for (const [p, el] of this.all()) {
      p.setSize({ width: Math.max(el.clientWidth - 4, 300), height: Number(el.dataset.height ?? "") || p.height });
    }
  }

  /** Draw every plot again (a new theme's colours). */
  redraw(): void {
    for (const [p] of this.all()) p.redraw(false, true);
  }

  /** A plot's height, px (the layout's). */
  setHeight(which: PlotName, px: number): void {
    const el = this.els[which];
    el.dataset.height = String(px);
    const p = which === "stress" ? this.stress : this.charts[which];
    p.setSize({ width: Math.max(el.clientWidth - 4, 300), height: px });
  }

  /** Plot these columns, every wire, min/max per pixel column; `samples` is how many the whole
   * series holds. Columns of another wire count (an old run from another rig) redraw the
   * plots for it. */
  show(cols: Columns, samples: number): void {
    if (cols.wires.length !== this.wires.length) {
      this.setWires(Array.from({ length: cols.wires.length }, (_, w) => this.wires[w] ?? `wire ${w}`));
    }
    for (const which of PER_WIRE_PLOTS) {
      const lines: Line[] = PER_WIRE[which].lines;
      const u = this.charts[which];
      const data = decimateColumns([cols.t, ...cols.wires.flatMap((w) => lines.map((l) => l.values(w)))], pixels(u));
      u.setData(data as Data);
      this.link.applyRange(u);
      // For tests and for anyone curious: how many points each plot holds.
      this.els[which].dataset.points = String(data[0]?.length ?? 0);
      this.els[which].dataset.samples = String(samples);
    }
  }

  /** The plots have their series per wire: rebuilt when the rig's wires are known. */
  setWires(names: string[]): void {
    if (names.length === 0 || names.join("\n") === this.wires.join("\n")) return;
    this.wires = names;
    for (const which of PER_WIRE_PLOTS) this.charts[which].destroy();
    this.charts = this.wireCharts();
    this.stress.destroy();
    this.stress = stressChart(this.els.stress, names, this.link, this.wallAt);
  }

  private chartOf(which: PlotName): uPlot {
    return which === "stress" ? this.stress : this.charts[which];
  }

  /** A plot's series labels and data, as drawn (the test handle). */
  plot(which: PlotName): PlotData {
    return plotData(this.chartOf(which));
  }

  /** Where a plot's cursor is (px from the plot area's left; < 0: none), the time there (s),
   * and its x range (the test handle). */
  cursor(which: PlotName): { left: number; t: number | null; min: number | null; max: number | null } {
    const u = this.chartOf(which);
    const left = u.cursor.left ?? -10;
    return { left, t: left < 0 ? null : u.posToVal(left, "x"), min: u.scales.x?.min ?? null, max: u.scales.x?.max ?? null };
  }

  /** Stress columns as StressStore.view gives them; none (an old run): empty. */
  showStress(data: (number | null)[][] | null): void {
    const empty: (number | null)[][] = [[], ...this.wires.flatMap(() => [[], [], []])];
    const d = data && data.length === 1 + 3 * this.wires.length ? decimateColumns(data, pixels(this.stress)) : empty;
    this.stress.setData(d as Data);
    this.link.applyRange(this.stress);
    this.els.stress.dataset.points = String(d[0]?.length ?? 0);
    this.els.stress.dataset.sensed = String(d[1]?.filter((v) => v !== null).length ?? 0);
  }
}
