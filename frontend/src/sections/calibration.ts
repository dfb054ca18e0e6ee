/** The Calibration section: the calibration in use with its fits and ± sd, Figs 7, 9, 11 and
 * 12, the versions (Use one, or the rig file's values), Calibrate thermal (an open-loop plan run
 * as one job, watched until fitted) and Fit constitutive from a finished run. */
import { ApiError, api, type Calibration, type CalibrationJob, type Calibrations, type Run } from "../api";
import { $, act, button, buttonEl, cell, input, listItems, message, row, select } from "../dom";
import { LAW_NAMES, constitutiveTable, formatValue, jobFinished, jobText, thermalPlan, thermalRows } from "../logic/calibration";
import { calibrationProgressText, clockSpeed } from "../logic/progress";
import { loadHealth, loadRuns, store } from "../store";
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
  list: null as Calibrations | null, // the versions, as last read
  lastJob: null as CalibrationJob | null, // the job last shown (redrawn with the versions)
};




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
  const table = $("cal-constitutive");
  const summary = $("cal-const-summary");
  if (table instanceof HTMLTableElement) table.hidden = !c.constitutive;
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
  buttonEl("cal-rig").disabled = c.version === null;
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
    cal.list = list;
    showCalibration(current);
    showVersions(list);
    if (cal.lastJob?.state === "done") showJob(cal.lastJob);
  } catch {
    /* the offline banner says it */
  }
}

async function useCalibration(version: number | null): Promise<void> {
  if ((await act(() => api.useCalibration(version))) !== undefined) await refreshCalibration();
}

/** A finished calibration is put in use at once (the API's choice): say so, with what was in use
 * before it and one click back to that. */
function showJobDone(el: HTMLElement, job: CalibrationJob): void {
  const made = cal.list?.data.find((v) => v.version === job.version);
  if (job.version === null || made === undefined) return;
  const before = made.parent_version;
  const beforeText = before === null ? "the rig file values" : `version ${before}`;
  el.append(` It was ${beforeText} until now; the next run uses version ${job.version}. `);
  if (cal.list?.active !== job.version) return;
  el.append(
    button(`Go back to ${beforeText}`, () => void useCalibration(before), `Go back to ${beforeText} (undo calibration version ${job.version})`),
  );
}

function showJob(job: CalibrationJob): void {
  const el = $("cal-job");
  const h = store.get("health");
  el.replaceChildren(job.state === "running" && h ? calibrationProgressText(job, clockSpeed(h)) : jobText(job));
  if (job.state === "done") showJobDone(el, job);
  cal.lastJob = job;
  el.dataset.state = job.state;
  buttonEl("cal-stop").disabled = jobFinished(job.state) || job.state === "fitting";
  buttonEl("cal-start").disabled = !jobFinished(job.state);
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
      void loadRuns();
    }
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) {
      clearInterval(cal.timer);
      cal.job = null;
    }
    $("cal-job").textContent = `Calibration run ${id}: ${message(err)}`;
  }
}

async function startCalibration(): Promise<void> {
  const plan = thermalPlan(
    { widths_ms: input("cal-widths").value, hold_s: input("cal-hold").value, cool_s: input("cal-cool").value },
    store.get("rig")?.period_ms ?? 200,
  );
  if (!plan.ok) return listItems($("cal-errors"), plan.errors);
  try {
    const job = await api.calibrateThermal(plan.value);
    listItems($("cal-errors"), []);
    store.set("viewing", null); // the run shows in the live plots
    showJob(job);
    watchJob(job.run_id);
    void loadHealth();
    void loadRuns();
  } catch (err) {
    listItems($("cal-errors"), [message(err)]);
  }
}

async function stopCalibration(): Promise<void> {
  const id = cal.job;
  if (id === null) return;
  try {
    showJob(await api.stopCalibrationJob(id));
  } catch (err) {
    listItems($("cal-errors"), [message(err)]);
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
  buttonEl("cal-fit").disabled = done.length === 0;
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
    out.textContent = `Run ${id}: ${message(err)}`;
    out.className = "errors";
  }
}

/** A thermal job started elsewhere, or before a reload, is watched too. */
function onRuns(runs: Run[]): void {
  showFitRuns(runs);
  const job = runs.find((r) => r.purpose === "calibration_thermal" && (r.state === "queued" || r.state === "running"));
  if (job && cal.job === null) watchJob(job.id);
}

export function mountCalibration(): void {
  $("cal-form").addEventListener("submit", (e) => {
    e.preventDefault();
    void startCalibration();
  });
  $("cal-stop").onclick = () => void stopCalibration();
  $("cal-rig").onclick = () => void useCalibration(null);
  $("cal-fit").onclick = () => void fitConstitutive();
  store.on("runs", onRuns);
  void refreshCalibration();
  setInterval(() => void refreshCalibration(), 5000); // another client may calibrate
}
