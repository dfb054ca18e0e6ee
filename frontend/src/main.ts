/** The SMA Lab panel: wires the page to the API and the telemetry. */
import "./style.css";
import {
  ApiError,
  api,
  lease,
  setLease,
  type Calibration,
  type CalibrationJob,
  type Calibrations,
  type Health,
  type Rig,
  type Run,
  type Trajectory,
  type TrajectorySummary,
} from "./api";
import { mountTune } from "./tune";
import type { TelemetryMessage, WsMessage } from "./generated/ws";
import {
  LAW_NAMES,
  constitutiveTable,
  formatValue,
  jobFinished,
  jobText,
  thermalPlan,
  thermalRows,
} from "./logic/calibration";
import { runCsvToColumns } from "./logic/csv";
import { GAIN_FIELDS, PAPER_PRESET, type PaperGains, parseGain, parsePresets } from "./logic/gains";
import { limitCurves, limitViolations } from "./logic/limits";
import { type MetaFields, fieldsOf, metadataOf, metadataText, patchOf } from "./logic/metadata";
import { type PolyForm, polynomialSpec } from "./logic/poly";
import { type Columns, SeriesStore, emptyColumns } from "./logic/series";
import { StressStore } from "./logic/stress";
import { type Controller, type WireChoice, runBody, runRecordLines, wireMetric, wireProgramText } from "./logic/wires";
import { type PlotData, Plots, wireLabel } from "./plots";
import { mountSignIn, socketProtocols, viewSession } from "./signin";
import { TelemetrySocket, socketUrl } from "./telemetry";

const PRESETS_KEY = "smalab.presets";
const SHOW3D_KEY = "smalab.show3d";

function $(id: string): HTMLElement {
  const el = document.getElementById(id);
  if (!el) throw new Error(`the page has no #${id}`);
  return el;
}
const input = (id: string) => $(id) as HTMLInputElement;
const select = (id: string) => $(id) as HTMLSelectElement;

const state = {
  rig: null as Rig | null,
  health: null as Health | null,
  trajectories: [] as TrajectorySummary[],
  selected: null as Trajectory | null,
  liveRun: null as number | null,
  runTick0: null as number | null,
  plotRun: null as number | null, // the run the live plots hold (health may say it ended before its last rows come)
  viewing: null as number | null, // an old run shown instead of the live data
  windowS: 60 as number | null,
  dirty: false,
};
let live = new SeriesStore(1); // per wire, as is stress: rebuilt when the rig's wires are known
let stress = new StressStore(1);
let oldRun: Columns | null = null;

const plots = new Plots({
  temp: $("chart-temp"),
  width: $("chart-width"),
  strain: $("chart-strain"),
  stress: $("chart-stress"),
  preview: $("preview"),
});

/** The live series and plots for this many wires (the rig's, or the telemetry's). */
function setWireCount(n: number): void {
  if (n === live.wires && n === stress.wires) return;
  live = new SeriesStore(n);
  stress = new StressStore(n);
  plots.setWires(Array.from({ length: n }, (_, w) => state.rig?.wire_names[w] ?? `wire ${w}`));
}

/** A handle for tests (and the curious): what each plot draws, per wire. */
declare global {
  interface Window {
    __smalab?: { plot: (which: "temp" | "width" | "strain" | "stress") => PlotData };
  }
}
window.__smalab = { plot: (which) => plots.plot(which) };

// -- messages ------------------------------------------------------------------
function showError(err: unknown): void {
  const el = $("errors");
  el.textContent = err instanceof Error ? err.message : String(err);
  el.hidden = false;
}
function clearError(): void {
  const el = $("errors");
  el.hidden = true;
  el.textContent = ""; // hidden is not enough: a screen reader or a test reads it
}
async function act<T>(what: () => Promise<T>): Promise<T | undefined> {
  try {
    const out = await what();
    clearError();
    return out;
  } catch (err) {
    showError(err);
    return undefined;
  }
}

// -- status ------------------------------------------------------------------------
function setPill(id: string, text: string, good: boolean | null): void {
  const el = $(id);
  el.textContent = text;
  el.classList.toggle("ok", good === true);
  el.classList.toggle("bad", good === false);
}

function showHealth(h: Health): void {
  state.health = h;
  const s = h.safety;
  setPill("safety", s.tripped ? "safety: TRIPPED" : "safety: armed", !s.tripped);
  const trip = $("trip");
  trip.hidden = !s.tripped;
  trip.textContent = s.tripped ? `Tripped: ${s.reason ?? "unknown"} — outputs are off. Press Reset once it is safe.` : "";
  const l = h.loop;
  setPill(
    "loop",
    `loop: ${l.rate_hz} Hz, p99 ${l.lateness_us.p99.toFixed(0)} µs, late ${l.late_ticks}/${l.ticks}`,
    h.status === "ok",
  );
  const holder = h.lease ? h.lease.holder : null;
  const mine = lease() !== null && holder !== null;
  setPill("control", holder ? `control: ${holder}${mine ? " (you)" : ""}` : "control: free", holder ? mine : null);
  ($("take") as HTMLButtonElement).textContent = mine ? "Release control" : "Take control";
  show3d(h.viser_url ?? null);
  state.liveRun = h.run_id ?? null;
  $("progress").textContent = h.run_id ? `Run ${h.run_id} is running.` : "No run.";
}

/** The 3D view is viser's page, served by this server at a path of its own (/view/, proxied
 * to viser on loopback: same origin, same token), framed here. On a server with a token it
 * shows only when signed in (its cookie comes with the sign-in), and reloads at every sign-in
 * and sign-out. It renders continuously, so it can be switched off (remembered). */
function show3d(url: string | null): void {
  const frame = $("view3d") as HTMLIFrameElement;
  const session = viewSession();
  const on = input("show3d").checked && session.allowed;
  frame.hidden = !on;
  const want = on && url ? new URL(url, location.href).toString() : "about:blank";
  const key = `${want} ${session.generation}`;
  if (frame.dataset.src !== key) {
    frame.dataset.src = key;
    frame.src = want;
  }
}

function setOnline(online: boolean): void {
  $("offline").hidden = online;
  setPill("conn", online ? "connected" : "offline", online);
}

async function pollHealth(): Promise<void> {
  try {
    showHealth(await api.health());
    setOnline(true);
  } catch {
    setOnline(false);
  }
}

// -- telemetry ----------------------------------------------------------------------
/** The panel keeps one row per PLOT_S of rig time: telemetry carries every tick,
 * the plots need far fewer (the PWM period is 200 ms), and a long run must fit. */
const PLOT_S = 0.01;
const IDLE_KEEP_S = 120;
const REDRAW_MS = 100;

function clearLive(): void {
  live.clear();
  stress.clear();
}

/** Sample i of each wire (null where the message has none: an older backend, fewer wires). */
function perWire(cols: (number | null)[][] | undefined, i: number, wires: number): (number | null)[] {
  return Array.from({ length: wires }, (_, w) => cols?.[w]?.[i] ?? null);
}

function onTelemetry(m: TelemetryMessage): void {
  if (m.n_wires >= 1 && m.n_wires !== live.wires) setWireCount(m.n_wires);
  const rows = emptyColumns(live.wires);
  const every = Math.max(1, Math.round(PLOT_S / m.tick_s));
  for (let i = 0; i < m.tick.length; i++) {
    if ((m.tick[i] ?? 0) % every !== 0) continue;
    const rid = m.run_id[i] ?? 0;
    if (rid !== 0 && rid !== state.plotRun) {
      state.liveRun = state.plotRun = rid;
      state.runTick0 = m.tick[i] ?? 0;
      clearLive();
    }
    if (state.runTick0 === null) state.runTick0 = m.tick[i] ?? 0;
    rows.t.push(((m.tick[i] ?? 0) - state.runTick0) * m.tick_s);
    rows.wires.forEach((w, k) => {
      w.ref.push(m.T_ref_C[k]?.[i] ?? null);
      w.meas.push(m.T_meas_C[k]?.[i] ?? null);
      w.width.push(m.width_ms[k]?.[i] ?? 0);
      w.strainModel.push(m.strain_model[k]?.[i] ?? null);
      w.strainMeas.push(m.strain_measured[k]?.[i] ?? null);
    });
    stress.push(
      rows.t[rows.t.length - 1] ?? 0,
      perWire(m.stress_MPa, i, stress.wires),
      perWire(m.stress_sd_MPa, i, stress.wires),
    );
  }
  live.push(rows);
  if (state.liveRun === null && live.length) {
    const last = live.cols.t[live.length - 1] ?? 0;
    live.trimBefore(last - IDLE_KEEP_S);
    stress.trimBefore(last - IDLE_KEEP_S);
  }
  state.dirty = true;
}

function onMessage(m: WsMessage): void {
  switch (m.type) {
    case "telemetry":
      onTelemetry(m);
      break;
    case "status":
      break;
    case "safety_event":
      void pollHealth();
      void refreshRuns();
      break;
    case "run_event":
      if (m.kind === "run_started") {
        state.liveRun = state.plotRun = m.run_id;
        state.runTick0 = m.tick;
        clearLive();
      }
      if (m.kind === "gains_applied") void refreshGains();
      if (m.kind === "run_ended" || m.kind === "refused") void refreshRuns();
      void pollHealth();
      break;
    default: {
      const never: never = m;
      void never;
    }
  }
}

let lastDraw = 0;
function redraw(now: number): void {
  if (state.dirty && state.viewing === null && now - lastDraw >= REDRAW_MS) {
    lastDraw = now;
    plots.show(live.view(state.windowS), live.length);
    plots.showStress(stress.view(state.windowS));
    state.dirty = false;
  }
  requestAnimationFrame(redraw);
}

// -- trajectories -----------------------------------------------------------------
function showPreview(t: number[], T: number[]): string[] {
  if (!state.rig || T.length === 0) return [];
  const { upper, lower } = limitCurves(t, T, state.rig);
  plots.showPreview(t, T, upper, lower);
  return limitViolations(t, T, state.rig);
}

function select_(traj: Trajectory): void {
  state.selected = traj;
  $("selected").textContent = `${traj.name ?? traj.kind} (#${traj.id}, ${traj.duration_s} s)`;
  select("trajectories").value = String(traj.id);
  showPreview(traj.preview.t_s, traj.preview.T_C);
  ($("start") as HTMLButtonElement).disabled = false;
}

async function refreshTrajectories(): Promise<void> {
  const list = await api.trajectories();
  state.trajectories = list.data;
  const sel = select("trajectories");
  // Until one is chosen the list shows a placeholder, so what it shows is what is selected
  // (choosing the shown first trajectory would otherwise fire no change).
  const none = new Option("choose a trajectory…", "");
  none.disabled = true;
  sel.replaceChildren(
    ...(state.selected ? [] : [none]),
    ...list.data.map((t) => new Option(`#${t.id} ${t.name ?? t.kind} (${t.duration_s} s)`, String(t.id))),
  );
  sel.value = state.selected ? String(state.selected.id) : "";
  showWirePrograms();
}

/** The Run form's program for each wire after the first (a one-wire rig has none). */
function showWirePrograms(): void {
  const n = state.rig?.n_wires ?? 1;
  const kept = wireChoices();
  $("wire-programs").replaceChildren(
    ...Array.from({ length: n - 1 }, (_, k) => {
      const w = k + 1;
      const traj = document.createElement("select");
      traj.id = `wire-traj-${w}`;
      traj.setAttribute("aria-label", `wire ${w} trajectory`);
      traj.append(new Option("as wire 0", "same"), new Option("held off", "off"));
      traj.append(...state.trajectories.map((t) => new Option(`#${t.id} ${t.name ?? t.kind}`, String(t.id))));
      const ctl = document.createElement("select");
      ctl.id = `wire-ctl-${w}`;
      ctl.setAttribute("aria-label", `wire ${w} controller`);
      ctl.append(new Option("paper", "paper"), new Option("model", "model"));
      const was = kept[k];
      traj.value = was === undefined ? "same" : String(was.trajectory);
      ctl.value = was?.controller ?? select("controller").value;
      const row = document.createElement("p");
      row.append(document.createTextNode(`${state.rig?.wire_names[w] ?? `wire ${w}`}: `), traj, ctl);
      return row;
    }),
  );
}

function wireChoices(): WireChoice[] {
  const out: WireChoice[] = [];
  for (let w = 1; ; w++) {
    const traj = document.getElementById(`wire-traj-${w}`) as HTMLSelectElement | null;
    const ctl = document.getElementById(`wire-ctl-${w}`) as HTMLSelectElement | null;
    if (!traj || !ctl) return out;
    const v = traj.value;
    out.push({ trajectory: v === "same" || v === "off" ? v : Number(v), controller: ctl.value as Controller });
  }
}

async function upload(file: File): Promise<void> {
  const traj = await act(() => api.uploadTrajectory(file));
  if (traj) {
    await refreshTrajectories();
    select_(traj);
  }
}

function polyForm(): PolyForm {
  return {
    coefficients: input("poly-coefs").value,
    duration_s: input("poly-duration").value,
    sample_s: input("poly-sample").value,
    variable: select("poly-variable").value as PolyForm["variable"],
    name: "polynomial (editor)",
  };
}

function showPolyErrors(errors: string[]): void {
  $("poly-errors").replaceChildren(
    ...errors.map((e) => {
      const li = document.createElement("li");
      li.textContent = e;
      return li;
    }),
  );
}

async function polyPreview(): Promise<boolean> {
  const spec = polynomialSpec(polyForm());
  if (!spec.ok) {
    showPolyErrors(spec.errors);
    return false;
  }
  try {
    const p = await api.preview(spec.value);
    showPolyErrors([...showPreview(p.preview.t_s, p.preview.T_C), ...p.warnings]);
    return true;
  } catch (err) {
    showPolyErrors([err instanceof Error ? err.message : String(err)]);
    return false;
  }
}

// -- runs ------------------------------------------------------------------------------
function fmt(v: unknown, digits: number): string {
  return typeof v === "number" ? v.toPrecision(digits) : "—";
}

function link(text: string, href: string): HTMLAnchorElement {
  const a = document.createElement("a");
  a.textContent = text;
  a.href = href;
  a.download = "";
  return a;
}

function button(text: string, onClick: () => void): HTMLButtonElement {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = text;
  b.onclick = onClick;
  return b;
}

async function openRun(run: Run): Promise<void> {
  const text = await act(() => api.runCsv(run.id));
  if (text === undefined) return;
  oldRun = runCsvToColumns(text);
  state.viewing = run.id;
  const store = new SeriesStore(oldRun.wires.length);
  store.push(oldRun);
  plots.show(store.view(null), store.length);
  plots.showStress(null); // a run's file has no stress: force sensing is live only
  $("viewing").replaceChildren(
    document.createTextNode(`Showing run ${run.id} (${run.state}). `),
    button("Back to live", () => {
      state.viewing = null;
      oldRun = null;
      state.dirty = true;
      $("viewing").textContent = "";
    }),
  );
}

function metaFields(prefix: "meta" | "edit"): MetaFields {
  const value = (k: string): string => (document.getElementById(`${prefix}-${k}`) as HTMLInputElement).value;
  return { sample: value("sample"), operator: value("operator"), notes: value("notes"), tags: value("tags") };
}

/** The runs table's edit: a dialog with the run's fields; Save sends them as a merge patch. */
function editMetadata(run: Run): void {
  const f = fieldsOf(run.metadata);
  for (const k of ["sample", "operator", "notes", "tags"] as const) {
    (document.getElementById(`edit-${k}`) as HTMLInputElement).value = f[k];
  }
  $("meta-title").textContent = `Run ${run.id} metadata`;
  const dialog = $("meta-dialog") as HTMLDialogElement;
  dialog.onclose = () => {
    if (dialog.returnValue !== "save") return;
    void act(() => api.patchRun(run.id, patchOf(metaFields("edit"), run.metadata))).then(() => refreshRuns());
  };
  dialog.returnValue = "";
  dialog.showModal();
}

/** A runs-table cell with one line per wire ("wire 1: …"), or the one text of a one-wire run. */
function perWireCell(r: Run, text: (wire: number) => string, key?: string): HTMLTableCellElement {
  const td = document.createElement("td");
  if (key) td.dataset.metric = key;
  if (r.wires.length <= 1) {
    td.textContent = text(0);
    return td;
  }
  td.append(
    ...r.wires.map((w) => {
      const line = document.createElement("div");
      line.dataset.wire = String(w.wire);
      line.textContent = `${wireLabel(w.wire, state.rig?.wire_names[w.wire])}: ${text(w.wire)}`;
      return line;
    }),
  );
  return td;
}

/** The live run's (else the latest run's) record: each wire's program and, once ended, its figures. */
function showRunRecord(runs: Run[]): void {
  const run = runs.find((r) => r.id === state.liveRun) ?? runs.find((r) => r.state !== "queued");
  const el = $("run-wires");
  el.dataset.run = run ? String(run.id) : "";
  el.dataset.state = run?.state ?? "";
  listItems(el, run ? runRecordLines(run) : []);
}

async function refreshRuns(): Promise<void> {
  const runs = (await api.runs()).data.slice().reverse();
  $("runs").replaceChildren(
    ...runs.map((r) => {
      const tr = document.createElement("tr");
      const text = (c: string) => {
        const td = document.createElement("td");
        td.textContent = c;
        return td;
      };
      const program = (w: number) => {
        const p = r.wires[w];
        return p ? wireProgramText(p) : r.controller;
      };
      tr.append(
        text(String(r.id)),
        text(r.state),
        r.purpose === "calibration_thermal" ? text("open loop (thermal calibration)") : perWireCell(r, program),
        text(r.calibration_version === null ? "rig file" : `version ${r.calibration_version}`),
        perWireCell(r, (w) => wireMetric(r, w, "rms_temperature_error_C", 3), "rms_temperature_error_C"),
        perWireCell(r, (w) => wireMetric(r, w, "rms_strain_error", 3), "rms_strain_error"),
        text(r.reason ?? ""),
        text(metadataText(r.metadata)),
      );
      const actions = document.createElement("td");
      if (r.state !== "queued") {
        actions.append(
          link("CSV", r.links.csv),
          document.createTextNode(" "),
          link("HDF5", r.links.h5),
          document.createTextNode(" "),
          button("Open", () => void openRun(r)),
          button("Replay 3D", () => void act(() => api.replay(r.id, 5))),
        );
      }
      const edit = button("Edit metadata", () => editMetadata(r));
      edit.setAttribute("aria-label", `Edit run ${r.id} metadata`);
      actions.append(edit);
      tr.append(actions);
      return tr;
    }),
  );
  showFitRuns(runs);
  showRunRecord(runs);
  const job = runs.find((r) => r.purpose === "calibration_thermal" && (r.state === "queued" || r.state === "running"));
  if (job && cal.job === null) watchJob(job.id); // started elsewhere, or before a reload
}

// -- calibration -----------------------------------------------------------------------
const FIGURES: Record<string, string> = {
  "fig9.png": "Fig. 9: each width's temperature and its fit",
  "fig11.png": "Fig. 11: steady rise against x = I² s (Eqs. 11, 12)",
  "fig12.png": "Fig. 12: a1(x) (Eq. 12) and the Eq. 13 line",
  "fig7.png": "Fig. 7: strain against T, Tanaka and Liang-Rogers",
};

const cal = {
  job: null as number | null,
  timer: undefined as ReturnType<typeof setInterval> | undefined,
  shown: "", // the calibration on the page, to redraw only when it changes
};

function listItems(el: HTMLElement, lines: string[]): void {
  el.replaceChildren(
    ...lines.map((e) => {
      const li = document.createElement("li");
      li.textContent = e;
      return li;
    }),
  );
}

function cell(tag: "td" | "th", text: string, note?: string, cls?: string): HTMLElement {
  const el = document.createElement(tag);
  el.textContent = text;
  if (note) {
    el.append(document.createElement("br"));
    const small = document.createElement("small");
    small.textContent = note;
    el.append(small);
  }
  if (cls) el.className = cls;
  return el;
}

function row(...cells: HTMLElement[]): HTMLTableRowElement {
  const tr = document.createElement("tr");
  tr.append(...cells);
  return tr;
}

function showThermal(c: Calibration): void {
  const body = $("cal-thermal").querySelector("tbody")!;
  if (!c.thermal) {
    body.replaceChildren(row(cell("td", "No thermal fit: the rig file's thermal values are used.")));
    return;
  }
  const rows = thermalRows(c.thermal).map((r) => row(cell("th", r.name), cell("td", r.value, r.note, "num")));
  body.replaceChildren(...rows);
}

function showConstitutive(c: Calibration): void {
  const table = $("cal-constitutive") as HTMLTableElement;
  const summary = $("cal-const-summary");
  table.hidden = !c.constitutive;
  if (!c.constitutive) {
    summary.textContent = "No constitutive fit in this calibration (the rig file's A_s, A_f, eps_L, C_A are used).";
    return;
  }
  const t = constitutiveTable(c.constitutive);
  summary.replaceChildren(t.better ? `${LAW_NAMES[t.better]} fits better (ΔAIC ${t.deltaAic}).` : "No law preferred.");
  if (t.summary !== "—") {
    const small = document.createElement("small");
    small.textContent = t.summary;
    summary.append(document.createElement("br"), small);
  }
  for (const th of table.querySelectorAll<HTMLElement>("th[data-law]")) {
    th.classList.toggle("better", th.dataset.law === t.better);
  }
  const laws = ["tanaka", "liang_rogers"] as const;
  const mark = (law: string) => (law === t.better ? "num better" : "num");
  table.querySelector("tbody")!.replaceChildren(
    ...t.rows.map((r) => row(cell("th", r.name), ...laws.map((l) => cell("td", r.cells[l], r.notes[l], mark(l))))),
    row(cell("th", "residual RMS (strain)"), ...laws.map((l) => cell("td", t.residual[l], undefined, mark(l)))),
  );
}

function showFigures(c: Calibration): void {
  $("cal-figures").replaceChildren(
    ...Object.entries(c.figures)
      .sort(([a], [b]) => a.localeCompare(b, undefined, { numeric: true }))
      .map(([name, url]) => {
        const fig = document.createElement("figure");
        const a = document.createElement("a");
        a.href = url;
        a.target = "_blank";
        a.rel = "noopener";
        a.title = "open full size";
        const img = document.createElement("img");
        img.src = url;
        img.alt = FIGURES[name] ?? name;
        img.loading = "lazy";
        a.append(img);
        const caption = document.createElement("figcaption");
        caption.textContent = FIGURES[name] ?? name;
        fig.append(a, caption);
        return fig;
      }),
  );
}

function when(s: number | null): string {
  return s === null ? "—" : new Date(s * 1000).toLocaleString();
}

function showCalibration(c: Calibration): void {
  const active = $("cal-active");
  active.textContent = c.version === null ? "rig file values" : `version ${c.version}`;
  active.dataset.version = c.version === null ? "" : String(c.version);
  active.title = c.version === null ? "no calibration: the rig file's own values" : `created ${when(c.created_s)}`;
  ($("cal-rig") as HTMLButtonElement).disabled = c.version === null;
  showThermal(c);
  showConstitutive(c);
  showFigures(c);
}

function showVersions(list: Calibrations): void {
  const versions = list.data.slice().sort((a, b) => (b.version ?? 0) - (a.version ?? 0));
  $("cal-versions").querySelector("tbody")!.replaceChildren(
    ...versions.map((v) => {
      const parts = [v.thermal ? "thermal" : "", v.constitutive ? "constitutive" : ""].filter(Boolean).join(", ");
      const use = button(v.active ? "In use" : "Use", () => void useCalibration(v.version));
      use.disabled = v.active;
      const tr = row(
        cell("td", String(v.version)),
        cell("td", when(v.created_s)),
        cell("td", parts || "—"),
        cell("td", v.parent_version === null ? "rig file" : `version ${v.parent_version}`),
        document.createElement("td"),
      );
      tr.lastElementChild!.append(use);
      tr.classList.toggle("active", v.active);
      return tr;
    }),
  );
}

async function refreshCalibration(): Promise<void> {
  try {
    const [current, list] = await Promise.all([api.calibration(), api.calibrations()]);
    const key = JSON.stringify([current, list]);
    if (key === cal.shown) return;
    cal.shown = key;
    showCalibration(current);
    showVersions(list);
  } catch {
    /* the offline banner says it */
  }
}

async function useCalibration(version: number | null): Promise<void> {
  if ((await act(() => api.useCalibration(version))) !== undefined) await refreshCalibration();
}

function showJob(job: CalibrationJob): void {
  $("cal-job").textContent = jobText(job);
  $("cal-job").dataset.state = job.state;
  ($("cal-stop") as HTMLButtonElement).disabled = jobFinished(job.state) || job.state === "fitting";
  ($("cal-start") as HTMLButtonElement).disabled = !jobFinished(job.state);
}

/** Poll the job every second until it has finished (and been fitted). */
function watchJob(runId: number): void {
  clearInterval(cal.timer);
  cal.job = runId;
  cal.timer = setInterval(() => void pollJob(), 1000);
  void pollJob();
}

async function pollJob(): Promise<void> {
  const id = cal.job;
  if (id === null) return;
  try {
    const job = await api.calibrationJob(id);
    if (cal.job !== id) return;
    showJob(job);
    if (jobFinished(job.state)) {
      clearInterval(cal.timer);
      cal.job = null;
      await refreshCalibration();
      void refreshRuns();
    }
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) {
      clearInterval(cal.timer);
      cal.job = null;
    }
    $("cal-job").textContent = `Calibration run ${id}: ${err instanceof Error ? err.message : String(err)}`;
  }
}

async function startCalibration(): Promise<void> {
  const plan = thermalPlan(
    { widths_ms: input("cal-widths").value, hold_s: input("cal-hold").value, cool_s: input("cal-cool").value },
    state.rig?.period_ms ?? 200,
  );
  if (!plan.ok) return listItems($("cal-errors"), plan.errors);
  try {
    const job = await api.calibrateThermal(plan.value);
    listItems($("cal-errors"), []);
    state.viewing = null; // the run shows in the live plots
    $("viewing").textContent = "";
    showJob(job);
    watchJob(job.run_id);
    void pollHealth();
    void refreshRuns();
  } catch (err) {
    listItems($("cal-errors"), [err instanceof Error ? err.message : String(err)]);
  }
}

async function stopCalibration(): Promise<void> {
  const id = cal.job;
  if (id === null) return;
  try {
    showJob(await api.stopCalibrationJob(id));
  } catch (err) {
    listItems($("cal-errors"), [err instanceof Error ? err.message : String(err)]);
  }
}

/** Runs a constitutive fit may use: finished ones (the API says if one cannot be used). */
function showFitRuns(runs: Run[]): void {
  const sel = select("cal-run");
  const keep = sel.value;
  const done = runs.filter((r) => r.state !== "queued" && r.state !== "running");
  sel.replaceChildren(
    ...done.map((r) => {
      const what = r.purpose === "calibration_thermal" ? "thermal calibration" : r.controller;
      return new Option(`run ${r.id}: ${what}, ${r.state}`, String(r.id));
    }),
  );
  if (done.some((r) => String(r.id) === keep)) sel.value = keep;
  ($("cal-fit") as HTMLButtonElement).disabled = done.length === 0;
}

async function fitConstitutive(): Promise<void> {
  const id = Number(select("cal-run").value);
  const out = $("cal-fit-result");
  if (!Number.isInteger(id) || id < 1) {
    out.textContent = "choose a finished run first";
    out.className = "errors";
    return;
  }
  out.textContent = `Fitting run ${id}…`;
  out.className = "";
  try {
    const c = await api.calibrateConstitutive(id);
    const t = constitutiveTable(c.constitutive);
    const better = t.better ? `${LAW_NAMES[t.better]} fits better (ΔAIC ${t.deltaAic})` : "fitted";
    out.textContent = `Run ${id}: ${better}; now calibration version ${formatValue(c.version)}.`;
    await refreshCalibration();
  } catch (err) {
    out.textContent = `Run ${id}: ${err instanceof Error ? err.message : String(err)}`;
    out.className = "errors";
  }
}

// -- gains -----------------------------------------------------------------------------
function buildGains(): void {
  const form = $("gains");
  form.replaceChildren();
  for (const f of GAIN_FIELDS) {
    const id = `gain-${f.key}`;
    const label = document.createElement("label");
    const name = document.createElement("span");
    name.textContent = f.label;
    const inp = document.createElement("input");
    inp.id = id;
    inp.inputMode = "decimal";
    inp.setAttribute("aria-label", f.label);
    const unit = document.createElement("small");
    unit.textContent = f.unit;
    label.htmlFor = id;
    label.append(name, inp, unit);
    form.append(label);
    // `change` fires when an edit is committed: Enter, or leaving the field.
    inp.addEventListener("change", () => void commitGain(f.key, inp));
    inp.addEventListener("keydown", (e) => {
      if (e.key === "Enter") {
        e.preventDefault();
        inp.blur();
      }
    });
  }
  form.addEventListener("submit", (e) => e.preventDefault());
}

async function commitGain(key: (typeof GAIN_FIELDS)[number]["key"], inp: HTMLInputElement): Promise<void> {
  const field = GAIN_FIELDS.find((f) => f.key === key);
  if (!field) return;
  const parsed = parseGain(field, inp.value);
  if (!parsed.ok) {
    showError(parsed.error);
    await refreshGains();
    return;
  }
  const g = await act(() => api.patchGains({ paper: { [key]: parsed.value } }));
  if (g) showGains(g.paper as PaperGains);
}

function showGains(g: PaperGains): void {
  for (const f of GAIN_FIELDS) {
    const inp = input(`gain-${f.key}`);
    if (document.activeElement !== inp) inp.value = String(g[f.key]);
  }
}

async function refreshGains(): Promise<void> {
  try {
    showGains((await api.gains()).paper as PaperGains);
  } catch {
    /* the offline banner says it */
  }
}

function presets(): { name: string; gains: PaperGains }[] {
  return [{ name: "paper", gains: PAPER_PRESET }, ...parsePresets(localStorage.getItem(PRESETS_KEY))];
}

function showPresets(): void {
  select("presets").replaceChildren(...presets().map((p) => new Option(p.name, p.name)));
}

// -- wiring -----------------------------------------------------------------------------
function wire(): void {
  $("estop").onclick = () => void act(() => api.estop()).then(() => pollHealth());
  $("reset").onclick = () => void act(() => api.reset()).then(() => pollHealth());
  $("start").onclick = () => {
    if (!state.selected) return showError("choose or upload a trajectory first");
    const body = runBody(state.selected!.id, select("controller").value as Controller, wireChoices(), input("preheat").checked);
    const metadata = metadataOf(metaFields("meta"));
    void act(() => api.startRun(metadata ? { ...body, metadata } : body)).then(() => {
      state.viewing = null;
      void pollHealth();
      void refreshRuns();
    });
  };
  $("stop").onclick = () => {
    const id = state.health?.run_id;
    if (id) void act(() => api.stopRun(id)).then(() => refreshRuns());
  };
  $("take").onclick = () => {
    if (lease()) {
      void act(() => api.releaseLease()).then(() => setLease(null)).then(() => pollHealth());
    } else {
      void act(() => api.takeLease("panel")).then((l) => {
        if (l) setLease(l.token);
        void pollHealth();
      });
    }
  };
  input("trajfile").addEventListener("change", () => {
    const el = input("trajfile");
    const f = el.files?.[0];
    if (f) void upload(f).finally(() => (el.value = "")); // the same file again is a new upload
  });
  const drop = $("drop");
  drop.addEventListener("dragover", (e) => {
    e.preventDefault();
    drop.classList.add("over");
  });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    const f = e.dataTransfer?.files[0];
    if (f) void upload(f);
  });
  select("trajectories").addEventListener("change", () => {
    const t = state.trajectories.find((x) => String(x.id) === select("trajectories").value);
    if (t) void act(() => api.trajectory(t.id)).then((full) => full && select_(full));
  });
  input("show3d").checked = localStorage.getItem(SHOW3D_KEY) !== "off";
  input("show3d").addEventListener("change", () => {
    localStorage.setItem(SHOW3D_KEY, input("show3d").checked ? "on" : "off");
    show3d(state.health?.viser_url ?? null);
  });
  $("poly-preview").onclick = () => void polyPreview();
  $("poly-upload").onclick = async () => {
    if (!(await polyPreview())) return;
    const spec = polynomialSpec(polyForm());
    if (!spec.ok) return;
    const traj = await act(() => api.createTrajectory(spec.value));
    if (traj) {
      await refreshTrajectories();
      select_(traj);
    }
  };
  $("cal-form").addEventListener("submit", (e) => {
    e.preventDefault();
    void startCalibration();
  });
  $("cal-stop").onclick = () => void stopCalibration();
  $("cal-rig").onclick = () => void useCalibration(null);
  $("cal-fit").onclick = () => void fitConstitutive();
  for (const r of document.querySelectorAll<HTMLInputElement>('input[name="window"]')) {
    r.addEventListener("change", () => {
      state.windowS = r.value === "all" ? null : Number(r.value);
      state.dirty = true;
    });
  }
  $("preset-load").onclick = () => {
    const p = presets().find((x) => x.name === select("presets").value);
    if (p) void act(() => api.patchGains({ paper: p.gains })).then((g) => g && showGains(g.paper as PaperGains));
  };
  $("preset-save").onclick = () => {
    const name = prompt("Name of the preset")?.trim();
    if (!name) return;
    const gains = Object.fromEntries(GAIN_FIELDS.map((f) => [f.key, Number(input(`gain-${f.key}`).value)]));
    const saved = parsePresets(localStorage.getItem(PRESETS_KEY)).filter((p) => p.name !== name);
    localStorage.setItem(PRESETS_KEY, JSON.stringify([...saved, { name, gains }]));
    showPresets();
  };
}

function showRig(rig: Rig): void {
  const el = $("rig");
  const where = rig.device ? ` on ${rig.device}` : "";
  el.textContent = `rig: ${rig.name}${rig.dry_run ? " (dry run)" : ""}`;
  el.title = `${rig.driver}${where}, from ${rig.source}; wires: ${rig.wire_names.join(", ")}`;
  el.dataset.driver = rig.driver;
}

async function main(): Promise<void> {
  mountTune();
  buildGains();
  showPresets();
  wire();
  ($("start") as HTMLButtonElement).disabled = true;
  const socket = new TelemetrySocket(socketUrl("/ws/telemetry"), onMessage, setOnline, socketProtocols);
  socket.start();
  void mountSignIn($("signin"), api.session, () => socket.restart())();
  requestAnimationFrame(redraw);
  await pollHealth();
  try {
    state.rig = await api.rig();
    showRig(state.rig);
    setWireCount(state.rig.n_wires);
    await Promise.all([refreshTrajectories(), refreshRuns(), refreshGains(), refreshCalibration()]);
  } catch (err) {
    if (!(err instanceof ApiError)) throw err;
  }
  setInterval(() => void pollHealth(), 1000);
  setInterval(() => void refreshRuns(), 3000);
  setInterval(() => void refreshGains(), 2000);
  setInterval(() => void refreshCalibration(), 5000); // another client may calibrate
  setInterval(() => {
    if (lease()) void api.takeLease("panel").catch(() => setLease(null));
  }, 10000);
}

void main();
