/** The live plots: telemetry into per-wire series (one row per PLOT_S of rig time), drawn at
 * most every REDRAW_MS; the window (last 60 s or the whole run); an old run shown instead of
 * the live data (store "viewing") with "Back to live". */
import type { TelemetryMessage } from "../generated/ws";
import { $, button } from "../dom";
import { LiveClock } from "../logic/live";
import { SeriesStore, emptyColumns } from "../logic/series";
import { StressStore } from "../logic/stress";
import { type PlotData, Plots } from "../plots";
import { store, type Viewing } from "../store";

/** The panel keeps one row per PLOT_S of rig time: telemetry carries every tick, the plots
 * need far fewer (the PWM period is 200 ms), and a long run must fit. */
const PLOT_S = 0.01;
const IDLE_KEEP_S = 120;
const REDRAW_MS = 100;

const clock = new LiveClock();
let live = new SeriesStore(1); // per wire, as is stress: rebuilt when the rig's wires are known
let stress = new StressStore(1);
let windowS: number | null = 60;
let dirty = false;
let plots: Plots;

/** The live series and plots for this many wires (the rig's, or the telemetry's). */
function setWireCount(n: number): void {
  if (n === live.wires && n === stress.wires) return;
  live = new SeriesStore(n);
  stress = new StressStore(n);
  const names = store.get("rig")?.wire_names;
  plots.setWires(Array.from({ length: n }, (_, w) => names?.[w] ?? `wire ${w}`));
}

function clearLive(): void {
  live.clear();
  stress.clear();
}

/** Sample i of each wire (null where the message has none: an older backend, fewer wires). */
function perWire(cols: (number | null)[][] | undefined, i: number, wires: number): (number | null)[] {
  return Array.from({ length: wires }, (_, w) => cols?.[w]?.[i] ?? null);
}

export function onTelemetry(m: TelemetryMessage): void {
  if (m.n_wires >= 1 && m.n_wires !== live.wires) setWireCount(m.n_wires);
  const every = Math.max(1, Math.round(PLOT_S / m.tick_s));
  let rows = emptyColumns(live.wires);
  for (let i = 0; i < m.tick.length; i++) {
    const tick = m.tick[i] ?? 0;
    if (tick % every !== 0) continue;
    if (clock.row(m.run_id[i] ?? 0, tick)) {
      clearLive();
      rows = emptyColumns(live.wires); // this batch's rows of the run before go too
    }
    const t = clock.time(tick, m.tick_s);
    rows.t.push(t);
    rows.wires.forEach((w, k) => {
      w.ref.push(m.T_ref_C[k]?.[i] ?? null);
      w.meas.push(m.T_meas_C[k]?.[i] ?? null);
      w.width.push(m.width_ms[k]?.[i] ?? 0);
      w.strainModel.push(m.strain_model[k]?.[i] ?? null);
      w.strainMeas.push(m.strain_measured[k]?.[i] ?? null);
    });
    stress.push(t, perWire(m.stress_MPa, i, stress.wires), perWire(m.stress_sd_MPa, i, stress.wires));
  }
  live.push(rows);
  if (store.get("health")?.run_id == null && live.length) {
    const last = live.cols.t[live.length - 1] ?? 0;
    live.trimBefore(last - IDLE_KEEP_S);
    stress.trimBefore(last - IDLE_KEEP_S);
  }
  dirty = true;
}

/** The loop's run_started: a new run clears the plots (unless its rows came first). */
export function onRunStarted(runId: number, tick: number): void {
  if (clock.started(runId, tick)) clearLive();
  dirty = true;
}

function showViewing(v: Viewing | null): void {
  if (v === null) {
    $("viewing").textContent = "";
    dirty = true;
    return;
  }
  const old = new SeriesStore(v.cols.wires.length);
  old.push(v.cols);
  plots.show(old.view(null), old.length);
  plots.showStress(null); // a run's file has no stress: force sensing is live only
  $("viewing").replaceChildren(
    document.createTextNode(`Showing run ${v.run.id} (${v.run.state}). `),
    button("Back to live", () => store.set("viewing", null)),
  );
}

let lastDraw = 0;
function redraw(now: number): void {
  if (dirty && store.get("viewing") === null && now - lastDraw >= REDRAW_MS) {
    lastDraw = now;
    plots.show(live.view(windowS), live.length);
    plots.showStress(stress.view(windowS));
    dirty = false;
  }
  requestAnimationFrame(redraw);
}

/** The plots' contents, for tests and the curious (window.__smalab.plot). */
export function plotData(which: "temp" | "width" | "strain" | "stress"): PlotData {
  return plots.plot(which);
}

export function mountPlots(): void {
  plots = new Plots({ temp: $("chart-temp"), width: $("chart-width"), strain: $("chart-strain"), stress: $("chart-stress") });
  for (const r of document.querySelectorAll<HTMLInputElement>('input[name="window"]')) {
    r.addEventListener("change", () => {
      windowS = r.value === "all" ? null : Number(r.value);
      dirty = true;
    });
  }
  store.on("rig", (rig) => rig && setWireCount(rig.n_wires));
  store.on("viewing", showViewing);
  requestAnimationFrame(redraw);
}
