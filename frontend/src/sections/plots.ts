/** The live plots: telemetry into per-wire series (one row per PLOT_S of rig time), drawn at
 * most every REDRAW_MS; the window (last 60 s or the whole run); one linked time axis and
 * cursor ("Follow live", wheel zoom, drag pan; the store's cursorS); event markers (the loop's
 * events live, a stored run's from its file, set-point steps from the reference, notes); big
 * live readouts per wire; an old run shown instead of the live data (store "viewing") with
 * "Back to live". */
import { api } from "../api";
import type { TelemetryMessage, WsMessage } from "../generated/ws";
import { $, button } from "../dom";
import { LiveClock } from "../logic/live";
import { type Marker, calibrationSegments, markerOf, markersOfEvents, setpointSteps } from "../logic/markers";
import { type Columns, SeriesStore, WIRE_COLUMNS, emptyColumns } from "../logic/series";
import { runCsvToColumns } from "../logic/csv";
import { StressStore, stressColumns } from "../logic/stress";
import { WallClock } from "../logic/wallclock";
import { PlotLink } from "../plotlink";
import { type PlotData, type PlotName, Plots } from "../plots";
import { store, type Viewing } from "../store";
import { mountLayout } from "./layout";
import { mountReadouts, showReadouts } from "./readouts";
import { mountTheme } from "./theme";

/** The panel keeps one row per PLOT_S of rig time: telemetry carries every tick, the plots
 * need far fewer (the PWM period is 200 ms), and a long run must fit. */
const PLOT_S = 0.01;
const IDLE_KEEP_S = 120;
const REDRAW_MS = 100;
const ALL_ROWS = Number.MAX_SAFE_INTEGER; // the plots decimate per pixel themselves

const clock = new LiveClock();
const wall = new WallClock();
let viewWall = new WallClock();
let tickS = 0.002; // s, the loop's tick (from telemetry)
let live = new SeriesStore(1); // per wire, as is stress: rebuilt when the rig's wires are known
let stress = new StressStore(1);
let windowS: number | null = 60;
let dirty = false;
let plots: Plots;
let link: PlotLink;
let liveMarkers: Marker[] = []; // the loop's events of the run on the plots (and notes)
let viewMarkers: Marker[] = []; // an opened stored run's
let segmentsOf: number | null = null; // the live calibration run whose segments are marked

/** The live series and plots for this many wires (the rig's, or the telemetry's). */
function setWireCount(n: number): void {
  if (n === live.wires && n === stress.wires) return;
  live = new SeriesStore(n);
  stress = new StressStore(n);
  const names = store.get("rig")?.wire_names;
  plots.setWires(Array.from({ length: n }, (_, w) => names?.[w] ?? `wire ${w}`));
}

/** The run just ended, kept on the plots as if opened (until the next run or Back to live). */
let keptEnded: number | null = null;

function clearLive(): void {
  if (keptEnded !== null && store.get("viewing")?.run.id === keptEnded) store.set("viewing", null);
  keptEnded = null;
  live.clear();
  stress.clear();
  wall.clear();
  liveMarkers = [];
}

/** Sample i of each wire (null where the message has none: an older backend, fewer wires). */
function perWire(cols: (number | null)[][] | undefined, i: number, wires: number): (number | null)[] {
  return Array.from({ length: wires }, (_, w) => cols?.[w]?.[i] ?? null);
}

export function onTelemetry(m: TelemetryMessage): void {
  if (m.n_wires >= 1 && m.n_wires !== live.wires) setWireCount(m.n_wires);
  tickS = m.tick_s;
  const every = Math.max(1, Math.round(PLOT_S / m.tick_s));
  let rows = emptyColumns(live.wires);
  for (let i = 0; i < m.tick.length; i++) {
    const tick = m.tick[i] ?? 0;
    if (tick % every !== 0) continue;
    if (clock.row(m.run_id[i] ?? 0, tick)) {
      clearLive();
      rows = emptyColumns(live.wires); // this batch's rows of the run before go too
      void joinRun(clock.run ?? 0);
    }
    const t = clock.time(tick, m.tick_s);
    const w = m.wall_s[i];
    if (w !== undefined) wall.push(t, w);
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

/** The live plots took up run `rid` from a telemetry row, not its run_started (the page was
 * opened, or reloaded, during it): the axis moves to the run's time (t = 0 s at its run_started
 * tick, from its events), its earlier events become markers, and its data so far (its CSV, as
 * Open reads it) fills the axis before the first row this page saw. One read of the events: a
 * running run's are whole (the server adds those its recorder has not yet flushed). */
async function joinRun(rid: number): Promise<void> {
  try {
    const events = (await api.runEvents(rid)).data;
    const start = events.find((e) => e["kind"] === "run_started")?.["tick"];
    if (clock.run !== rid || typeof start !== "number") return;
    if (clock.rebase(rid, start)) clearLive(); // the few rows on the old axis: the CSV has them
    for (const mk of markersOfEvents(events)) addLiveMarker(mk);
    const cols = runCsvToColumns(await api.runCsv(rid));
    if (clock.run !== rid || cols.wires.length !== live.wires) return;
    const first = live.cols.t[0] ?? Number.POSITIVE_INFINITY;
    const before = emptyColumns(live.wires);
    let last = Number.NEGATIVE_INFINITY;
    cols.t.forEach((t, i) => {
      if (t === null || t >= first || t - last < PLOT_S - 1e-9) return; // one row per PLOT_S, as live
      last = t;
      before.t.push(t);
      cols.wires.forEach((w, k) => {
        const into = before.wires[k];
        if (into) for (const c of WIRE_COLUMNS) into[c].push(w[c][i] ?? null);
      });
    });
    const since = live.cols;
    live.clear();
    live.push(before);
    live.push(since);
    dirty = true;
  } catch {
    /* no events or data yet: the axis stays where this page first saw the run */
  }
}

/** The loop's run_started: a new run clears the plots (unless its rows came first). */
export function onRunStarted(runId: number, tick: number): void {
  if (clock.started(runId, tick)) clearLive();
  dirty = true;
}

/** A loop event (run or safety): a marker on the live plots where it has one. */
export function onPlotEvent(m: WsMessage): void {
  if (m.type !== "run_event" && m.type !== "safety_event") return;
  if (m.type === "run_event" && m.kind === "note") {
    // A note (this panel's or another client's): on the run it was added to, if shown.
    if (store.get("viewing")?.run.id === m.run_id) {
      const marker = markerOf({ kind: "note", text: m.data.text }, m.data.run_t_s);
      if (marker !== null) addViewMarker(marker);
    } else if (m.run_id === clock.run) {
      // at its tick on the live time axis (which starts where this panel first saw the run)
      const marker = markerOf({ kind: "note", text: m.data.text }, clock.time(m.tick, tickS));
      if (marker !== null) addLiveMarker(marker);
    }
    return;
  }
  if (m.type === "run_event" && m.kind === "planning") return; // before the run: nothing on its time axis
  if (m.type === "run_event" && m.kind === "run_ended" && m.run_id === clock.run) void keepEndedRun(m.run_id);
  const t = clock.tick0 === null ? 0 : clock.time(m.tick, tickS);
  const record: Record<string, unknown> = { ...m, ...("data" in m ? m.data : {}) };
  const marker = markerOf(record, t);
  if (marker !== null) addLiveMarker(marker);
}

/** The live run ended: it stays on the plots as if opened from the runs table (its whole data,
 * its markers, notes go on it), until the next run starts or the operator chooses Back to live. */
async function keepEndedRun(rid: number): Promise<void> {
  try {
    const [runs, text] = await Promise.all([api.runs(), api.runCsv(rid)]);
    const run = runs.data.find((r) => r.id === rid);
    if (run === undefined || clock.run !== rid || store.get("viewing") !== null) return; // a newer run, or one opened
    keptEnded = rid;
    store.set("viewing", { run, cols: runCsvToColumns(text) });
  } catch {
    /* its data cannot be read: the live plots keep it until the idle window trims it */
  }
}

/** A marker on the live plots (a loop event, or a note just added). */
export function addLiveMarker(marker: Marker): void {
  if (liveMarkers.some((k) => same(k, marker))) return; // the note's own event after its POST
  liveMarkers = [...liveMarkers, marker];
  dirty = true;
}

/** A marker on the opened stored run (a note just added to it). */
export function addViewMarker(marker: Marker): void {
  if (viewMarkers.some((k) => same(k, marker))) return;
  viewMarkers = [...viewMarkers, marker].sort((a, b) => a.t - b.t);
  const v = store.get("viewing");
  if (v !== null) link.setMarkers(withSteps(viewMarkers, v.cols));
}

function same(a: Marker, b: Marker): boolean {
  return a.kind === b.kind && a.text === b.text && Math.abs(a.t - b.t) < 1e-6;
}

/** Live plot time (s) to the run's own time (s from its start): the live axis starts at the
 * first row this panel saw of the run, later than its start when the page was opened during it
 * (the run's run_started tick read from its events then). */
export async function liveToRunTime(t: number): Promise<number> {
  const rid = clock.run;
  if (rid === null || clock.tick0 === null) return t;
  const events = (await api.runEvents(rid)).data;
  const start = events.find((e) => e["kind"] === "run_started")?.["tick"];
  return typeof start === "number" ? t + (clock.tick0 - start) * tickS : t;
}

/** The run time "now" on the live plots (the newest row), s. */
export function liveTime(): number | null {
  return live.length ? (live.cols.t[live.length - 1] ?? null) : null;
}

/** The time (s, the plots' axis) of the cursor a click pinned; null when none is. */
export function pinnedTime(): number | null {
  return link.pinnedAt;
}

/** The run the plots show: the opened stored run's id, else the live run's (null: none). */
export function shownRun(): number | null {
  return store.get("viewing")?.run.id ?? store.get("health")?.run_id ?? null;
}

/** A calibration run's segments (its job's plan), as markers; none for another run. */
async function segmentMarkers(rid: number): Promise<Marker[]> {
  const run = store.get("runs").find((r) => r.id === rid) ?? store.get("viewing")?.run;
  if (run?.id !== rid || run.purpose !== "calibration_thermal") return [];
  try {
    return calibrationSegments((await api.calibrationJob(rid)).segments);
  } catch {
    return [];
  }
}

/** The live run, once the runs list says it is a calibration: its segments marked. */
async function markLiveSegments(): Promise<void> {
  const rid = clock.run;
  if (rid === null || segmentsOf === rid) return;
  const run = store.get("runs").find((r) => r.id === rid);
  if (run === undefined) return; // not listed yet: the next list
  segmentsOf = rid;
  for (const m of await segmentMarkers(rid)) if (clock.run === rid) addLiveMarker(m);
}

/** The markers with the set-point steps of every wire's reference in `cols`. */
function withSteps(markers: Marker[], cols: Columns): Marker[] {
  const steps = cols.wires.flatMap((w, k) => setpointSteps(cols.t, w.ref, k));
  return [...markers, ...steps].sort((a, b) => a.t - b.t);
}

function showViewing(v: Viewing | null): void {
  viewMarkers = [];
  link.unpin(); // a cursor pinned on other data means nothing here
  if (v === null) {
    $("viewing").textContent = "";
    dirty = true;
    return;
  }
  viewWall = new WallClock(0);
  link.setFollow(true);
  plots.show(v.cols, v.cols.t.length);
  plots.showStress(null); // until its file's stress comes
  link.setMarkers(withSteps([], v.cols));
  $("viewing").replaceChildren(
    document.createTextNode(`Showing run ${v.run.id} (${v.run.state}). `),
    button("Back to live", () => store.set("viewing", null)),
  );
  void loadViewEvents(v);
  void loadViewStress(v);
}

/** The opened run's force sensing from its file (one row per PWM period). */
async function loadViewStress(v: Viewing): Promise<void> {
  try {
    const s = await api.runStress(v.run.id);
    if (store.get("viewing") !== v) return;
    plots.showStress(stressColumns(s.t_s, s.stress_MPa, s.stress_sd_MPa));
  } catch {
    /* no stress to show (no data): the plot keeps its axes */
  }
}

/** The opened run's events from its file: its markers, and its wall clock (each event has
 * its run time and its wall time). */
async function loadViewEvents(v: Viewing): Promise<void> {
  try {
    const events = (await api.runEvents(v.run.id)).data;
    if (store.get("viewing") !== v) return;
    const clockOf = new WallClock(0);
    for (const e of events) {
      const t = e["run_t_s"];
      const w = e["wall_s"];
      if (typeof t === "number" && typeof w === "number" && e["kind"] !== "note") clockOf.push(t, w);
    }
    viewWall = clockOf;
    viewMarkers = [...markersOfEvents(events), ...(await segmentMarkers(v.run.id)), ...viewMarkers];
    link.setMarkers(withSteps(viewMarkers, v.cols));
    if (link.following) plots.show(v.cols, v.cols.t.length);
  } catch {
    /* the run has no events to show: the plots still show its data */
  }
}

let lastDraw = 0;
let drawCost = 0; // ms the last redraw took: a long whole run waits longer between redraws
function redraw(now: number): void {
  if (dirty && store.get("viewing") === null && now - lastDraw >= Math.max(REDRAW_MS, 3 * drawCost)) {
    lastDraw = now;
    const cols = live.view(windowS, ALL_ROWS);
    plots.show(cols, live.length);
    plots.showStress(stress.view(windowS, ALL_ROWS));
    link.setMarkers(withSteps(liveMarkers, cols));
    showReadouts(live, stress);
    dirty = false;
    drawCost = performance.now() - now;
  }
  requestAnimationFrame(redraw);
}

/** The plots' contents, for tests and the curious (window.__smalab.plot). */
export function plotData(which: PlotName): PlotData {
  return plots.plot(which);
}

/** A plot's cursor and x range, for tests and the curious (window.__smalab.cursor). */
export function plotCursor(which: PlotName): ReturnType<Plots["cursor"]> {
  return plots.cursor(which);
}

/** The run the live plots hold (null: none yet), for tests. */
export function liveRun(): number | null {
  return clock.run;
}

/** The element of the tracking-error plot, made after the temperature plot. */
function errorChartElement(): HTMLElement {
  const found = document.getElementById("chart-error");
  if (found) return found;
  const el = document.createElement("div");
  el.id = "chart-error";
  el.className = "chart";
  el.setAttribute("aria-label", "Tracking error plot");
  $("chart-temp").after(el);
  return el;
}

function followButton(): HTMLButtonElement {
  const b = button("Follow live", () => link.setFollow(!link.following));
  b.id = "follow-live";
  b.setAttribute("aria-pressed", "true");
  b.title = "On: the time axis follows the newest data. A wheel zoom or a drag pan turns it off.";
  $("viewing").before(b);
  return b;
}

export function mountPlots(): void {
  let follow: HTMLButtonElement | null = null;
  link = new PlotLink(
    (t) => store.set("cursorS", t),
    (on) => {
      follow?.setAttribute("aria-pressed", String(on));
      dirty = true;
      const v = store.get("viewing");
      if (on && v !== null) plots.show(v.cols, v.cols.t.length); // its whole time range again
    },
  );
  follow = followButton();
  const wallAt = (t: number): number | null => (store.get("viewing") === null ? wall : viewWall).at(t);
  const els = {
    temp: $("chart-temp"),
    error: errorChartElement(),
    width: $("chart-width"),
    strain: $("chart-strain"),
    stress: $("chart-stress"),
  };
  plots = new Plots(els, link, wallAt);
  const toolbar = follow.parentElement ?? $("plots");
  mountTheme(toolbar, () => plots.redraw());
  mountLayout(plots, els, toolbar);
  mountReadouts($("chart-temp"));
  for (const r of document.querySelectorAll<HTMLInputElement>('input[name="window"]')) {
    r.addEventListener("change", () => {
      windowS = r.value === "all" ? null : Number(r.value);
      dirty = true;
    });
  }
  store.on("rig", (rig) => rig && setWireCount(rig.n_wires));
  store.on("viewing", showViewing);
  store.on("runs", () => void markLiveSegments());
  store.on("cursorS", (t) => link.showCursor(t));
  requestAnimationFrame(redraw);
}

/** What the joint plots (sections/joints.ts) share with these: the link (one time axis, cursor
 * and markers), the live clock (the same t = 0 s), and the window (s; null: the whole run). */
export function sharedPlots(): { link: PlotLink; clock: LiveClock; windowS: number | null } {
  return { link, clock, windowS };
}
