/** The live plots (uPlot): temperature, pulse width, strain. Values under the
 * cursor show in each legend; every axis says its unit. */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Columns } from "./logic/series";

type Data = uPlot.AlignedData;

function chart(el: HTMLElement, title: string, yLabel: string, series: uPlot.Series[]): uPlot {
  const opts: uPlot.Options = {
    title,
    width: Math.max(el.clientWidth - 4, 300),
    height: 200,
    scales: { x: { time: false } },
    axes: [{ label: "time (s)" }, { label: yLabel }],
    series: [{ label: "t (s)" }, ...series],
    cursor: { drag: { x: true, y: false } },
  };
  return new uPlot(opts, [[]], el);
}

export class Plots {
  readonly temp: uPlot;
  readonly width: uPlot;
  readonly strain: uPlot;
  readonly preview: uPlot;

  constructor(
    private readonly els: { temp: HTMLElement; width: HTMLElement; strain: HTMLElement; preview: HTMLElement },
  ) {
    this.temp = chart(els.temp, "Temperature", "°C", [
      { label: "reference (°C)", stroke: "#555", dash: [6, 4] },
      { label: "measured (°C)", stroke: "#d0402b", width: 1.5 },
    ]);
    this.width = chart(els.width, "Pulse width", "ms per 200 ms period", [
      { label: "width (ms)", stroke: "#2b6cd0", paths: uPlot.paths.stepped?.({ align: 1 }) },
    ]);
    this.strain = chart(els.strain, "Strain still to recover", "strain (1)", [
      { label: "model", stroke: "#2b9a4a", width: 1.5 },
      { label: "encoder", stroke: "#8a4ad0" },
    ]);
    this.preview = chart(els.preview, "Trajectory preview", "°C", [
      { label: "reference (°C)", stroke: "#d0402b", paths: uPlot.paths.stepped?.({ align: 1 }) },
      { label: "quasi-static limit", stroke: "#c9a200", dash: [4, 4] },
      { label: "passive cooling limit", stroke: "#2b6cd0", dash: [4, 4] },
    ]);
    addEventListener("resize", () => this.resize());
  }

  resize(): void {
    for (const [p, el] of [
      [this.temp, this.els.temp],
      [this.width, this.els.width],
      [this.strain, this.els.strain],
      [this.preview, this.els.preview],
    ] as const) {
      p.setSize({ width: Math.max(el.clientWidth - 4, 300), height: p.height });
    }
  }

  /** Plot these columns; `samples` is how many the whole series holds (shown thinned). */
  show(cols: Columns, samples: number): void {
    const t = cols.t as number[];
    this.temp.setData([t, cols.ref, cols.meas] as Data);
    this.width.setData([t, cols.width] as Data);
    this.strain.setData([t, cols.strainModel, cols.strainMeas] as Data);
    // For tests and for anyone curious: how many points each plot holds.
    for (const el of [this.els.temp, this.els.width, this.els.strain]) {
      el.dataset.points = String(t.length);
      el.dataset.samples = String(samples);
    }
  }

  showPreview(t: number[], T: number[], upper: (number | null)[], lower: (number | null)[]): void {
    this.preview.setData([t, T, upper, lower] as Data);
    this.els.preview.dataset.points = String(t.length);
  }
}
