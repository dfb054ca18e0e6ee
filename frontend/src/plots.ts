/** The live plots (uPlot): temperature, pulse width, strain, stress (force
 * sensing), each with its series per wire ("wire 0", "wire 1", ... in the legend,
 * one colour per wire). Values under the cursor show in each legend; every axis
 * says its unit. */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Columns, WireColumns } from "./logic/series";

type Data = uPlot.AlignedData;

function chart(
  el: HTMLElement,
  title: string,
  yLabel: string,
  series: uPlot.Series[],
  extra: Partial<uPlot.Options> = {},
): uPlot {
  const opts: uPlot.Options = {
    title,
    width: Math.max(el.clientWidth - 4, 300),
    height: 200,
    scales: { x: { time: false } },
    axes: [{ label: "time (s)" }, { label: yLabel }],
    series: [{ label: "t (s)" }, ...series],
    cursor: { drag: { x: true, y: false } },
    ...extra,
  };
  return new uPlot(opts, [[]], el);
}

const WIRE_COLOURS = ["#c2410c", "#2b6cd0", "#2b9a4a", "#8a4ad0", "#b8860b", "#0e7490"];

function colour(w: number): string {
  return WIRE_COLOURS[w % WIRE_COLOURS.length] ?? "#555";
}

/** "wire 1", or "wire 1 (left)" when the rig file names it. */
export function wireLabel(w: number, name: string | undefined): string {
  return name === undefined || name === `wire ${w}` ? `wire ${w}` : `wire ${w} (${name})`;
}

/** The per-wire plots: which columns each draws, and how. */
type Line = { column: keyof WireColumns; label: string; style: (c: string) => Partial<uPlot.Series> };
const stepped = uPlot.paths.stepped?.({ align: 1 });
const PER_WIRE: Record<"temp" | "width" | "strain", { title: string; y: string; lines: Line[] }> = {
  temp: {
    title: "Temperature",
    y: "°C",
    lines: [
      { column: "ref", label: "reference (°C)", style: (c) => ({ stroke: `${c}99`, dash: [6, 4] }) },
      { column: "meas", label: "measured (°C)", style: (c) => ({ stroke: c, width: 1.5 }) },
    ],
  },
  width: {
    title: "Pulse width",
    y: "ms per 200 ms period",
    lines: [{ column: "width", label: "width (ms)", style: (c) => ({ stroke: c, paths: stepped }) }],
  },
  strain: {
    title: "Strain still to recover",
    y: "strain (1)",
    lines: [
      { column: "strainModel", label: "model", style: (c) => ({ stroke: c, width: 1.5 }) },
      { column: "strainMeas", label: "encoder", style: (c) => ({ stroke: `${c}99`, dash: [2, 3] }) },
    ],
  },
};
type PerWire = keyof typeof PER_WIRE;
const PER_WIRE_PLOTS = Object.keys(PER_WIRE) as PerWire[];

function wireChart(el: HTMLElement, which: PerWire, labels: string[]): uPlot {
  const spec = PER_WIRE[which];
  const series = labels.flatMap((label, w) =>
    spec.lines.map((line) => ({ label: `${label} ${line.label}`, ...line.style(colour(w)) })),
  );
  el.replaceChildren();
  el.dataset.wires = String(labels.length);
  return chart(el, spec.title, spec.y, series);
}

/** What a plot holds, for tests and for anyone curious (window.__smalab.plot). */
export type PlotData = { labels: string[]; data: (number | null)[][] };

/** Per wire: σ, and σ − sd, σ + sd drawn faint with the band between them filled. */
function stressChart(el: HTMLElement, wires: string[]): uPlot {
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
  return chart(el, "Stress — force sensing (σ from encoder strain and T)", "stress (MPa)", series, { bands });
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

function plotData(p: uPlot): PlotData {
  return {
    labels: p.series.slice(1).map((s) => String(s.label ?? "")),
    data: p.data.map((col) => Array.from(col as ArrayLike<number | null | undefined>, (v) => v ?? null)),
  };
}

export class Plots {
  private charts: Record<PerWire, uPlot>;
  private stress: uPlot;
  private wires: string[] = ["wire 0"];

  constructor(
    private readonly els: {
      temp: HTMLElement;
      width: HTMLElement;
      strain: HTMLElement;
      stress: HTMLElement;
    },
  ) {
    this.charts = this.wireCharts();
    this.stress = stressChart(els.stress, this.wires);
    addEventListener("resize", () => this.resize());
  }

  private wireCharts(): Record<PerWire, uPlot> {
    const labels = this.wires.map((name, w) => wireLabel(w, name));
    return {
      temp: wireChart(this.els.temp, "temp", labels),
      width: wireChart(this.els.width, "width", labels),
      strain: wireChart(this.els.strain, "strain", labels),
    };
  }

  resize(): void {
    for (const [p, el] of [
      [this.charts.temp, this.els.temp],
      [this.charts.width, this.els.width],
      [this.charts.strain, this.els.strain],
      [this.stress, this.els.stress],
    ] as const) {
      p.setSize({ width: Math.max(el.clientWidth - 4, 300), height: p.height });
    }
  }

  /** Plot these columns, every wire; `samples` is how many the whole series holds (shown thinned).
   * Columns of another wire count (an old run from another rig) redraw the plots for it. */
  show(cols: Columns, samples: number): void {
    if (cols.wires.length !== this.wires.length) {
      this.setWires(Array.from({ length: cols.wires.length }, (_, w) => this.wires[w] ?? `wire ${w}`));
    }
    const t = cols.t as number[];
    for (const which of PER_WIRE_PLOTS) {
      const lines = PER_WIRE[which].lines;
      this.charts[which].setData([t, ...cols.wires.flatMap((w) => lines.map((l) => w[l.column]))] as Data);
      // For tests and for anyone curious: how many points each plot holds.
      this.els[which].dataset.points = String(t.length);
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
    this.stress = stressChart(this.els.stress, names);
  }

  /** A plot's series labels and data, as drawn (the test handle). */
  plot(which: PerWire | "stress"): PlotData {
    return plotData(which === "stress" ? this.stress : this.charts[which]);
  }

  /** Stress columns as StressStore.view gives them; none (an old run): empty. */
  showStress(data: (number | null)[][] | null): void {
    const empty: (number | null)[][] = [[], ...this.wires.flatMap(() => [[], [], []])];
    const d = data && data.length === 1 + 3 * this.wires.length ? data : empty;
    this.stress.setData(d as Data);
    this.els.stress.dataset.points = String(d[0]?.length ?? 0);
    this.els.stress.dataset.sensed = String(d[1]?.filter((v) => v !== null).length ?? 0);
  }
}
