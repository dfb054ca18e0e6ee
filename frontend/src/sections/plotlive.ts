/** The live plots fed: telemetry into per-wire series (one row per PLOT_S of rig time), the
 * loop's events as markers, a run taken up mid-way (its data so far from its CSV), the run just
 * ended kept on the plots as if opened; the live time axis's readings for the other sections. */
import { api } from "../api";
import type { TelemetryMessage, WsMessage } from "../generated/ws";
import { runCsvToColumns } from "../logic/csv";
import { markerOf, markersOfEvents } from "../logic/markers";
import { WIRE_COLUMNS, emptyColumns, SeriesStore } from "../logic/series";
import { StressStore } from "../logic/stress";
import { store } from "../store";
import { PLOT_S, addLiveMarker, addViewMarker, clock, segmentMarkers, shared, wall } from "./plotstate";

const IDLE_KEEP_S = 120;
let segmentsOf: number | null = null; // the live calibration run whose segments are marked

/** The live series and plots for this many wires (the rig's, or the telemetry's). */
export function setWireCount(n: number): void {
  if (n === shared.live.wires && n === shared.stress.wires) return;
  shared.live = new SeriesStore(n);
  shared.stress = new StressStore(n);
  const names = store.get("rig")?.wire_names;
  shared.plots.setWires(Array.from({ length: n }, (_, w) => names?.[w] ?? `wire ${w}`));
}

/** The run just ended, kept on the plots as if opened (until the next run or Back to live). */
let keptEnded: number | null = null;

function clearLive(): void {
  if (keptEnded !== null && store.get("viewing")?.run.id === keptEnded) store.set("viewing", null);
  keptEnded = null;
  shared.live.clear();
  shared.stress.clear();
  wall.clear();
  shared.liveMarkers = [];
}

/** Sample i of each wire (null where the message has none: an older backend, fewer wires). */
function perWire(cols: (number | null)[][] | undefined, i: number, wires: number): (number | null)[] {
  return Array.from({ length: wires }, (_, w) => cols?.[w]?.[i] ?? null);
}

export function onTelemetry(m: TelemetryMessage): void {
  if (m.n_wires >= 1 && m.n_wires !== shared.live.wires) setWireCount(m.n_wires);
  shared.tickS = m.tick_s;
  const every = Math.max(1, Math.round(PLOT_S / m.tick_s));
  let rows = emptyColumns(shared.live.wires);
  for (let i = 0; i < m.tick.length; i++) {
    const tick = m.tick[i] ?? 0;
    if (tick % every !== 0) continue;
    if (clock.row(m.run_id[i] ?? 0, tick)) {
      clearLive();
      rows = emptyColumns(shared.live.wires); // this batch's rows of the run before go too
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
    shared.stress.push(t, perWire(m.stress_MPa, i, shared.stress.wires), perWire(m.stress_sd_MPa, i, shared.stress.wires));
  }
  shared.live.push(rows);
  if (store.get("health")?.run_id == null && shared.live.length) {
    const last = shared.live.cols.t[shared.live.length - 1] ?? 0;
    shared.live.trimBefore(last - IDLE_KEEP_S);
    shared.stress.trimBefore(last - IDLE_KEEP_S);
  }
  shared.dirty = true;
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
    if (clock.run !== rid || cols.wires.length !== shared.live.wires) return;
    const first = shared.live.cols.t[0] ?? Number.POSITIVE_INFINITY;
    const before = emptyColumns(shared.live.wires);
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
    const since = shared.live.cols;
    shared.live.clear();
    shared.live.push(before);
    shared.live.push(since);
    shared.dirty = true;
  } catch {
    /* no events or data yet: the axis stays where this page first saw the run */
  }
}

/** The loop's run_started: a new run clears the plots (unless its rows came first). */
export function onRunStarted(runId: number, tick: number): void {
  if (clock.started(runId, tick)) clearLive();
  shared.dirty = true;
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
      const marker = markerOf({ kind: "note", text: m.data.text }, clock.time(m.tick, shared.tickS));
      if (marker !== null) addLiveMarker(marker);
    }
    return;
  }
  if (m.type === "run_event" && m.kind === "planning") return; // before the run: nothing on its time axis
  if (m.type === "run_event" && m.kind === "run_ended" && m.run_id === clock.run) void keepEndedRun(m.run_id);
  const t = clock.tick0 === null ? 0 : clock.time(m.tick, shared.tickS);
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
    store.set("viewing", { run, cols: runCsvToColumns(text), csv: text });
  } catch {
    /* its data cannot be read: the live plots keep it until the idle window trims it */
  }
}

/** Live plot time (s) to the run's own time (s from its start): the live axis starts at the
 * first row this panel saw of the run, later than its start when the page was opened during it
 * (the run's run_started tick read from its events then). */
export async function liveToRunTime(t: number): Promise<number> {
  const rid = clock.run;
  if (rid === null || clock.tick0 === null) return t;
  const events = (await api.runEvents(rid)).data;
  const start = events.find((e) => e["kind"] === "run_started")?.["tick"];
  return typeof start === "number" ? t + (clock.tick0 - start) * shared.tickS : t;
}

/** The run time "now" on the live plots (the newest row), s. */
export function liveTime(): number | null {
  return shared.live.length ? (shared.live.cols.t[shared.live.length - 1] ?? null) : null;
}

/** The live run, once the runs list says it is a calibration: its segments marked. */
export async function markLiveSegments(): Promise<void> {
  const rid = clock.run;
  if (rid === null || segmentsOf === rid) return;
  const run = store.get("runs").find((r) => r.id === rid);
  if (run === undefined) return; // not listed yet: the next list
  segmentsOf = rid;
  for (const m of await segmentMarkers(rid)) if (clock.run === rid) addLiveMarker(m);
}

/** The run the live plots hold (null: none yet), for tests. */
export function liveRun(): number | null {
  return clock.run;
}

