/** The panel's Tune section: a search of the gains on the simulated model of the rig
 * (POST /api/tune), its progress, time left and best-so-far curve, the predicted figure
 * before and after, and Apply (live gains) / Dry run (a run with the found gains). The
 * result is saved as a gains preset by the backend; the section says its name, and
 * Save as preset keeps it again under a name the user types. The server's presets are
 * listed with their provenance, each with its own Apply. Before the first generation
 * of a search ends the bar is indeterminate and the status counts the seconds. A reloaded
 * panel shows the server's latest job again (GET /api/tune/jobs). */
import { api, ApiError, type GainsUpdate, type TuneJob } from "../api";
import { $, button, buttonEl, cell, input, row, select } from "../dom";
import { fields, numberAt, stringAt } from "../logic/json";

const SEARCHED: Record<string, string[]> = {
  paper: ["kp", "kd", "ki_coeff", "kt"],
  model: ["lead_s", "ki_per_s", "observer_gain", "integral_enable_C"],
};

let timer: ReturnType<typeof setInterval> | undefined;
let current: TuneJob | null = null;
let startedMs = 0; // when this panel started the search it shows (0: another's)

function selected(id: string): number[] {
  return Array.from(select(id).selectedOptions, (o) => Number(o.value));
}

async function refreshTrajectories(): Promise<void> {
  try {
    const list = await api.trajectories();
    for (const id of ["tune-traj", "tune-hold"]) {
      const sel = select(id);
      const keep = new Set(selected(id));
      sel.replaceChildren(
        ...list.data.map((t) => {
          const o = document.createElement("option");
          o.value = String(t.id);
          o.textContent = `${t.id}: ${t.name ?? t.kind} (${t.duration_s.toFixed(0)} s)`;
          o.selected = keep.has(t.id);
          return o;
        }),
      );
    }
  } catch {
    /* the offline banner says it */
  }
}

function fmt(v: number | null | undefined, digits = 4): string {
  return v === null || v === undefined ? "—" : v.toFixed(digits);
}

function drawCurve(points: number[][]): void {
  const svg = $("tune-curve");
  const line = svg.querySelector("polyline");
  if (!line || points.length === 0) return;
  const xs = points.map((p) => p[0] ?? 0);
  const ys = points.map((p) => p[1] ?? 0);
  const [x0, x1] = [Math.min(...xs), Math.max(...xs)];
  const [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  const sx = (x: number) => (x1 > x0 ? ((x - x0) / (x1 - x0)) * 290 + 5 : 150);
  const sy = (y: number) => (y1 > y0 ? 75 - ((y - y0) / (y1 - y0)) * 70 : 40);
  line.setAttribute("points", points.map((p) => `${sx(p[0] ?? 0)},${sy(p[1] ?? 0)}`).join(" "));
}

function showResult(job: TuneJob): void {
  const res = job.result;
  const body = $("tune-result").querySelector("tbody")!;
  if (!res) {
    body.replaceChildren();
    return;
  }
  const row = (label: string, before: string, after: string): HTMLTableRowElement => {
    const tr = document.createElement("tr");
    for (const text of [label, before, after]) {
      const td = document.createElement("td");
      td.textContent = String(text);
      tr.append(td);
    }
    return tr;
  };
  const at = (...path: string[]) => fmt(numberAt(res, ...path));
  const rows = [
    row("searched: median over draws (°C)", at("current", "median_C"), at("found", "median_C")),
    row("searched: worst draw (°C)", at("current", "worst_C"), at("found", "worst_C")),
  ];
  if (fields(res).get("holdout_found") && fields(res).get("holdout_current")) {
    rows.push(row("held out: median (°C)", at("holdout_current", "median_C"), at("holdout_found", "median_C")));
    rows.push(row("held out: worst (°C)", at("holdout_current", "worst_C"), at("holdout_found", "worst_C")));
  }
  const p5 = (v: number | null) => (v === null ? "—" : v.toPrecision(5));
  for (const name of SEARCHED[stringAt(res, "controller") ?? ""] ?? []) {
    rows.push(row(name, p5(numberAt(res, "current_gains", name)), p5(numberAt(res, "gains", name))));
  }
  body.replaceChildren(...rows);
}

function show(job: TuneJob): void {
  current = job;
  const running = job.state === "queued" || job.state === "running";
  const progress = $("tune-progress");
  const first = running && job.evaluations === 0; // the first generation is still running
  if (progress instanceof HTMLProgressElement) {
    if (first) progress.removeAttribute("value"); // indeterminate: working, no fraction yet
    else progress.value = job.progress;
  }
  const left = job.eta_s === null ? "" : `, about ${Math.ceil(job.eta_s)} s left`;
  const best = job.best === null ? "" : `, best ${fmt(job.best)}`;
  let text = `Tuning ${job.id}: ${job.state}, ${job.evaluations} of ${job.budget} candidates${best}${running ? left : ""}.`;
  if (first) {
    const since = startedMs ? `, ${Math.floor((Date.now() - startedMs) / 1000)} s so far` : "";
    text += ` Evaluating the first generation${since}.`;
  }
  if (job.error) text += ` ${job.error}`;
  if (job.preset) text += ` Saved as preset ${job.preset}.`;
  $("tune-status").textContent = text;
  $("tune-status").dataset.state = job.state;
  drawCurve(job.best_so_far);
  showResult(job);
  buttonEl("tune-start").disabled = running;
  buttonEl("tune-stop").disabled = !running;
  const done = job.result !== null;
  buttonEl("tune-apply").disabled = !done;
  buttonEl("tune-dry").disabled = !done;
  buttonEl("tune-save").disabled = job.preset === null;
  if (!running) void refreshPresets();
}

async function poll(id: number): Promise<void> {
  try {
    const job = await api.tuneJob(id);
    show(job);
    if (job.state !== "queued" && job.state !== "running") clearInterval(timer);
  } catch (err) {
    clearInterval(timer);
    $("tune-status").textContent = err instanceof Error ? err.message : String(err);
  }
}

function objectiveOf(v: string): "rms" | "rms+energy" | "max" {
  return v === "rms+energy" || v === "max" ? v : "rms";
}

async function start(): Promise<void> {
  const budget = Number(input("tune-budget").value);
  const robust = Number(input("tune-robust").value);
  const problems: string[] = [];
  if (selected("tune-traj").length === 0) problems.push("pick at least one trajectory to tune on");
  if (!Number.isInteger(budget) || budget < 1 || budget > 20000) problems.push("budget must be a whole number 1..20000");
  if (!Number.isInteger(robust) || robust < 1 || robust > 32) problems.push("plant draws must be a whole number 1..32");
  $("tune-note").textContent = problems.join("; ");
  if (problems.length) return;
  try {
    const job = await api.tune({
      trajectory_ids: selected("tune-traj"),
      holdout_ids: selected("tune-hold"),
      controller: select("tune-controller").value === "model" ? "model" : "paper",
      objective: objectiveOf(select("tune-objective").value),
      budget,
      robust,
    });
    startedMs = Date.now();
    show(job);
    clearInterval(timer);
    timer = setInterval(() => void poll(job.id), 1000);
  } catch (err) {
    $("tune-note").textContent = err instanceof ApiError || err instanceof Error ? err.message : String(err);
  }
}

function foundGains(): { controller: "paper" | "model"; gains: Record<string, number> } | null {
  const res = current?.result;
  const ctl = stringAt(res, "controller");
  if (!res || (ctl !== "paper" && ctl !== "model")) return null;
  const names = SEARCHED[ctl] ?? [];
  return { controller: ctl, gains: Object.fromEntries(names.map((n) => [n, numberAt(res, "gains", n) ?? NaN])) };
}

/** The found gains as a gains body: the controller's own key. */
function gainsBody(found: { controller: "paper" | "model"; gains: Record<string, number> }): GainsUpdate {
  return found.controller === "paper" ? { paper: found.gains } : { model: found.gains };
}

/** A preset's searched gains (what a search changes; the rule constants stay). */
function presetGains(p: unknown): { controller: "paper" | "model"; gains: Record<string, number> } | null {
  const ctl = stringAt(p, "controller");
  if (ctl !== "paper" && ctl !== "model") return null;
  const names = SEARCHED[ctl] ?? [];
  const gains = Object.fromEntries(names.map((n) => [n, numberAt(p, "gains", n) ?? NaN]));
  return Object.values(gains).every(Number.isFinite) ? { controller: ctl, gains } : null;
}

function provenanceText(p: unknown): string {
  const names = (key: string): string => {
    const list = fields(fields(p).get("provenance")).get(key);
    return Array.isArray(list) ? list.map(String).join(", ") : "";
  };
  const prov = (key: string): string => {
    const v = fields(fields(p).get("provenance")).get(key);
    return v === null || v === undefined ? "none" : String(v);
  };
  const held = names("holdout");
  return [
    `on ${names("trajectories") || "?"}`,
    held ? `held out ${held}` : "",
    `objective ${prov("objective")}`,
    `budget ${prov("budget")}`,
    `draws ${prov("robust")}`,
    `seed ${prov("seed")}`,
    `calibration ${prov("calibration_version")}`,
  ]
    .filter(Boolean)
    .join("; ");
}

async function applyPreset(p: unknown): Promise<void> {
  const found = presetGains(p);
  const name = stringAt(p, "name") ?? "?";
  if (!found) {
    $("tune-note").textContent = `Preset ${name} has no gains this panel can apply.`;
    return;
  }
  try {
    await api.patchGains(gainsBody(found));
    $("tune-note").textContent = `Applied preset ${name} (${found.controller} gains, from the next period on).`;
  } catch (err) {
    $("tune-note").textContent = err instanceof Error ? err.message : String(err);
  }
}

async function refreshPresets(): Promise<void> {
  let list: unknown[];
  try {
    list = await api.tunePresets();
  } catch {
    return; /* the offline banner says it */
  }
  const rows = list.map((p) => {
    const name = stringAt(p, "name") ?? "?";
    const median = numberAt(p, "predicted", "found", "median_C");
    const apply = button("Apply", () => void applyPreset(p), `Apply preset ${name}`);
    const tr = row(
      cell("td", name),
      cell("td", stringAt(p, "controller") ?? "?"),
      cell("td", fmt(median)),
      cell("td", provenanceText(p)),
    );
    const td = document.createElement("td");
    td.append(apply);
    tr.append(td);
    tr.dataset.preset = name;
    return tr;
  });
  $("tune-presets").querySelector("tbody")!.replaceChildren(...rows);
}

async function saveAs(): Promise<void> {
  const name = input("tune-preset-name").value.trim();
  if (!current || current.preset === null) return;
  if (!/^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$/.test(name)) {
    $("tune-note").textContent =
      "a preset name is 1-64 letters, digits, '_', '.' or '-', starting with a letter or digit";
    return;
  }
  try {
    await api.saveTunePreset(current.id, name);
    $("tune-note").textContent = `Saved as preset ${name}.`;
    input("tune-preset-name").value = "";
    await refreshPresets();
  } catch (err) {
    $("tune-note").textContent = err instanceof Error ? err.message : String(err);
  }
}

async function apply(): Promise<void> {
  const found = foundGains();
  if (!found) return;
  try {
    await api.patchGains(gainsBody(found));
    $("tune-note").textContent = `Applied the found ${found.controller} gains (from the next period on).`;
  } catch (err) {
    $("tune-note").textContent = err instanceof Error ? err.message : String(err);
  }
}

async function dryRun(): Promise<void> {
  const found = foundGains();
  const traj = selected("tune-traj")[0];
  if (!found || traj === undefined) return;
  try {
    const run = await api.startRun({
      trajectory_id: traj,
      controller: found.controller,
      gains: gainsBody(found),
      preheat: true,
    });
    $("tune-note").textContent = `Dry run ${run.id} started with the found gains (this run only).`;
  } catch (err) {
    $("tune-note").textContent = err instanceof Error ? err.message : String(err);
  }
}

/** After a reload: the server's latest job again, its result (Apply, Dry run) or, while it
 * runs, its progress, followed. */
async function showLatest(): Promise<void> {
  let jobs: TuneJob[];
  try {
    jobs = await api.tuneJobs(1);
  } catch {
    return; /* the offline banner says it */
  }
  const latest = jobs[0];
  if (!latest || current) return; // none yet, or this panel started one meanwhile
  show(latest);
  if (latest.state === "queued" || latest.state === "running") {
    clearInterval(timer);
    timer = setInterval(() => void poll(latest.id), 1000);
  }
}

export function mountTune(): void {
  void refreshTrajectories();
  for (const id of ["tune-traj", "tune-hold"]) $(id).addEventListener("focus", () => void refreshTrajectories());
  setInterval(() => {
    if (!document.activeElement || !["tune-traj", "tune-hold"].includes(document.activeElement.id)) {
      void refreshTrajectories();
    }
  }, 5000);
  $("tune-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    void start();
  });
  $("tune-stop").addEventListener("click", () => {
    if (current) void api.stopTune(current.id).then(show, () => undefined);
  });
  $("tune-apply").addEventListener("click", () => void apply());
  $("tune-save-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    void saveAs();
  });
  void refreshPresets();
  void showLatest();
  $("tune-dry").addEventListener("click", () => void dryRun());
}
