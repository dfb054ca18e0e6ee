/** The Joints section, shown only on a rig with joints (GET /api/rig's `joints`): a joint-angle
 * trajectory (or a tip path) typed or read from a file; Preview asks POST /api/plans for the plan
 * and draws which wire heats when, the cooling waits, the execution time and the warnings; a
 * refused plan is said in words with its time and the nearest version, which Accept resends
 * with `stretch: true`; Start runs it (POST /api/runs {"joints": ...}). Per joint a plot of the
 * angle reference vs measured and the moment estimate ± its uncertainty, on the live plots' time
 * axis, cursor and markers (the plan's switches and waits are markers on every plot); live, and
 * for an opened stored joint run from its CSV. */
import type uPlot from "uplot";
import { type Run, api } from "../api";
import { client, detailOf } from "../client";
import { $, act, button, input, listItems, select, warningItem } from "../dom";
import type { TelemetryMessage } from "../generated/ws";
import { decimateColumns } from "../logic/decimate";
import {
  type JointColumns,
  type JointInput,
  type PlanLike,
  jointCsvColumns,
  jointPlotColumns,
  jointRequest,
  planMarkers,
  planTimelines,
  refusalOf,
  refusalWords,
  runMessage,
  timeTicks,
} from "../logic/joints";
import { type PlotData, axis, chart, colour, plotData } from "../plots";
import { loadRuns, store, type Viewing } from "../store";
import { sharedPlots } from "./plots";
import { addLiveMarker, addViewMarker } from "./plotstate";

const ROW_S = 0.05; // s between the rows kept (the joints are balanced once a 200 ms period)
const EXAMPLE_ANGLES = `{"joints": [
  {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 20, 40], "values": [0, 10, 10], "sample_s": 1}
]}`;
const EXAMPLE_TIP = `{"waypoints_mm": [[92, 0], [91.8, 5.7], [91.2, 11.3]], "t_s": [0, 10, 20], "sample_s": 1}`;

let charts: uPlot[] = [];
let live: JointColumns = { t: [], joints: [] };
let liveRun: number | null = null;
let markedRun: number | null = null;
let viewCols: JointColumns | null = null;
let stretch = false;
let dirty = false;
let startedRun: number | null = null; // the run Start made: its message follows its state

function empty(n: number): JointColumns {
  return { t: [], joints: Array.from({ length: n }, () => ({ angle: [], ref: [], moment: [], momentU: [] })) };
}

function xRange(_u: uPlot, min: number | null, max: number | null): uPlot.Range.MinMax {
  if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [0, 60];
  return min === max ? [min - 1, max + 1] : [min, max];
}

function yRange(_u: uPlot, min: number | null, max: number | null): uPlot.Range.MinMax {
  if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [-1, 1];
  const pad = Math.max(0.5, 0.1 * (max - min));
  return [min - pad, max + pad];
}

function buildCharts(names: string[]): void {
  for (const c of charts) c.destroy();
  const box = $("joint-charts");
  box.replaceChildren();
  const { link } = sharedPlots();
  charts = names.map((name, k) => {
    const el = document.createElement("div");
    el.className = "chart";
    el.id = `chart-joint-${k}`;
    el.setAttribute("aria-label", `Joint ${name} plot`);
    box.append(el);
    const c = colour(k);
    return chart(
      el,
      `Joint ${k} (${name}): angle, and the moment estimate`,
      "angle (deg)",
      [
        { label: "reference (deg)", stroke: `${c}99`, dash: [6, 4] },
        { label: "measured (deg)", stroke: c, width: 1.5 },
        { label: "moment (N mm)", stroke: "#6b7280", width: 1, scale: "m" },
        { label: "moment − u (N mm)", stroke: "#6b728055", width: 0.5, scale: "m" },
        { label: "moment + u (N mm)", stroke: "#6b728055", width: 0.5, scale: "m" },
      ],
      {
        scales: { x: { time: false, range: xRange }, y: { range: yRange }, m: { range: yRange } },
        bands: [{ series: [5, 4], fill: "#6b728022" }],
        axes: [
          axis("time (s)"),
          axis("angle (deg)"),
          axis("moment (N mm)", { scale: "m", side: 1, grid: { show: false } }),
        ],
      },
      link,
    );
  });
  live = empty(names.length);
}

function draw(): void {
  const cols = viewCols ?? live;
  const { link, windowS } = sharedPlots();
  let from = 0;
  if (viewCols === null && windowS !== null && cols.t.length) {
    const last = cols.t[cols.t.length - 1] ?? 0;
    from = cols.t.findIndex((t) => t !== null && t >= last - windowS);
    if (from < 0) from = 0;
  }
  charts.forEach((u, k) => {
    const j = cols.joints[k];
    if (!j) return u.setData([[]] as unknown as uPlot.AlignedData);
    const slice = (a: (number | null)[]): (number | null)[] => a.slice(from);
    const data = jointPlotColumns(slice(cols.t), {
      angle: slice(j.angle), ref: slice(j.ref), moment: slice(j.moment), momentU: slice(j.momentU),
    }); // fmt: skip
    const d = decimateColumns(data, Math.max(100, Math.round(u.over.clientWidth || u.width)));
    u.setData(d as uPlot.AlignedData);
    link.applyRange(u);
    u.root.parentElement?.setAttribute("data-points", String(d[0]?.length ?? 0));
  });
}

/** The joints' rows of a telemetry batch (after the live plots took theirs: the same clock). */
export function onJointTelemetry(m: TelemetryMessage): void {
  if (!m.joint_angle_deg || charts.length === 0) return;
  const { clock } = sharedPlots();
  if (clock.run !== liveRun) {
    liveRun = clock.run;
    live = empty(charts.length);
  }
  const every = Math.max(1, Math.round(ROW_S / m.tick_s));
  for (let i = 0; i < m.tick.length; i++) {
    const tick = m.tick[i] ?? 0;
    const rid = m.run_id[i] ?? 0;
    // the run's own rows only: the plots keep a joint run (and its markers) once it ends
    if (tick % every !== 0 || rid === 0 || rid !== clock.run) continue;
    live.t.push(clock.time(tick, m.tick_s));
    live.joints.forEach((j, k) => {
      j.angle.push(m.joint_angle_deg?.[k]?.[i] ?? null);
      j.ref.push(m.joint_angle_ref_deg?.[k]?.[i] ?? null);
      j.moment.push(m.moment_Nmm?.[k]?.[i] ?? null);
      j.momentU.push(m.moment_u_Nmm?.[k]?.[i] ?? null);
    });
  }
  dirty = true;
}

function planOf(run: Run | undefined): PlanLike | null {
  const plan = (run?.joint_run as Record<string, unknown> | null | undefined)?.["plan"];
  return plan && typeof plan === "object" ? (plan as PlanLike) : null;
}

/** The live run, once listed: its plan's switches and waits marked (once per run). */
function markLive(): void {
  const { clock } = sharedPlots();
  if (clock.run === null || clock.run === markedRun) return;
  const run = store.get("runs").find((r) => r.id === clock.run);
  if (run === undefined) return;
  markedRun = clock.run;
  const plan = planOf(run);
  if (plan) for (const mk of planMarkers(plan)) addLiveMarker(mk);
}

function followMessage(): void {
  if (startedRun === null) return;
  const run = store.get("runs").find((r) => r.id === startedRun);
  if (run === undefined) return; // not listed yet: Start's own message stays until it is
  const text = runMessage(run);
  if ($("joint-message").textContent !== text) $("joint-message").textContent = text;
}

function tick(): void {
  markLive();
  followMessage();
  if (dirty && viewCols === null) {
    draw();
    dirty = false;
  }
  setTimeout(tick, 200);
}

function showViewing(v: Viewing | null): void {
  const run = v?.run ?? null;
  const plan = planOf(run ?? undefined);
  if (run === null || plan === null) {
    viewCols = null;
    dirty = true;
    return;
  }
  try {
    viewCols = jointCsvColumns(v?.csv ?? ""); // the data the plots opened: not read twice
  } catch {
    viewCols = empty(charts.length);
  }
  for (const mk of planMarkers(plan)) addViewMarker(mk);
  draw();
}

// -- the editor and the plan ------------------------------------------------------------------

function request(): ReturnType<typeof jointRequest> {
  const kind = select("joint-input").value as JointInput;
  const rule = select("joint-rule").value === "early" ? "early" : "paper";
  const early = input("joint-early").value.trim();
  return jointRequest(kind, ($("joint-spec") as HTMLTextAreaElement).value, rule, early ? Number(early) : null, stretch);
}

function pct(v: number, total: number): string {
  return `${Math.max(0, Math.min(100, (100 * v) / total)).toFixed(3)}%`;
}

function showPlan(plan: PlanLike): void {
  const total = Math.max(plan.execution_s, 1e-6);
  $("joint-summary").textContent =
    `Execution ${plan.execution_s.toFixed(1)} s (PWM period ${plan.period_ms} ms)` + (stretch ? "; the stretched version, accepted." : ".");
  const rows = planTimelines(plan).map((w) => {
    const row = document.createElement("div");
    row.className = "joint-tl-row";
    const label = document.createElement("span");
    label.className = "joint-tl-label";
    label.textContent = `wire ${w.wire} (${w.joint})`;
    const bar = document.createElement("div");
    bar.className = "joint-tl-bar";
    bar.dataset.wire = String(w.wire);
    for (const s of w.heats) {
      const el = document.createElement("span");
      el.className = "joint-heat";
      el.style.left = pct(s.start, total);
      el.style.width = pct(s.end - s.start, total);
      el.title = `wire ${w.wire} heats ${s.start.toFixed(1)}–${s.end.toFixed(1)} s`;
      bar.append(el);
    }
    for (const s of w.waits) { // on top of the heating bar: a preheat is both
      const el = document.createElement("span");
      el.className = "joint-wait";
      el.style.left = pct(s.start, total);
      el.style.width = pct(s.end - s.start, total);
      el.title = `wait ${s.start.toFixed(1)}–${s.end.toFixed(1)} s: ${s.reason}`;
      bar.append(el);
    }
    row.append(label, bar);
    return row;
  });
  const ticks = document.createElement("div");
  ticks.className = "joint-tl-row";
  const unit = document.createElement("span");
  unit.className = "joint-tl-label";
  unit.textContent = "time (s)";
  const axisEl = document.createElement("div");
  axisEl.className = "joint-tl-axis";
  for (const t of timeTicks(total)) {
    const el = document.createElement("span");
    el.className = "joint-tl-tick";
    el.style.left = pct(t, total);
    el.textContent = String(t);
    axisEl.append(el);
  }
  ticks.append(unit, axisEl);
  $("joint-timeline").replaceChildren(...rows, ticks);
  const lines = plan.joints.flatMap((j) => [
    `joint ${j.joint} (${j.name}): ${j.switches.length} switch(es), the fewest ${j.min_switches}; execution ${j.execution_s.toFixed(1)} s` +
      (j.stretched_s > 0 ? `, stretched ${j.stretched_s.toFixed(1)} s` : ""),
    ...j.switches.map((s) => `joint ${j.name}: switch to wire ${s.to_wire} at ${s.t_s.toFixed(1)} s`),
    ...j.waits.map((w) => `joint ${j.name}: wait ${w.start_s.toFixed(1)}–${w.end_s.toFixed(1)} s: ${w.reason}`),
  ]);
  listItems($("joint-details"), lines);
  $("joint-details").append(...plan.joints.flatMap((j) => j.warnings.map((w) => warningItem(`joint ${j.name}: ${w}`))));
  $("joint-plan").hidden = false;
}

function showRefusal(body: unknown): void {
  const r = refusalOf(body);
  const box = $("joint-refusal");
  const words = refusalWords(r).map((l) => {
    const p = document.createElement("p");
    p.textContent = l;
    return p;
  });
  box.replaceChildren(...words);
  if (r.nearest && !stretch) {
    const accept = button("Accept the nearest version", () => {
      stretch = true;
      void preview();
    });
    accept.id = "joint-accept";
    box.append(accept);
  }
  box.hidden = false;
  $("joint-plan").hidden = true;
  startedRun = null; // the refusal, not an earlier run's state, is what the section says now
  $("joint-message").textContent = "";
}

function clearRefusal(): void {
  $("joint-refusal").hidden = true;
  $("joint-refusal").replaceChildren();
}

/** POST a joint request; a refusal shown in words (the 422's time and nearest plan). */
async function post<T>(path: "/api/plans" | "/api/runs", body: object): Promise<T | undefined> {
  const { data, error, response } = await client.POST(path, { body: body as never });
  if (response.ok && data !== undefined) return data as T;
  if (response.status === 422 && error && typeof error === "object" && ("nearest" in error || "waypoint" in error)) {
    showRefusal(error);
    return undefined;
  }
  throw new Error(detailOf(error, `${path} failed (${response.status})`));
}

async function preview(): Promise<void> {
  await act(async () => {
    const plan = await post<PlanLike>("/api/plans", request());
    if (plan) {
      clearRefusal();
      showPlan(plan);
    }
  });
}

async function start(): Promise<void> {
  await act(async () => {
    const controller = select("joint-controller").value === "paper" ? "paper" : "model";
    const run = await post<Run>("/api/runs", { joints: request(), controller });
    if (run) {
      clearRefusal();
      const plan = planOf(run);
      if (plan) showPlan(plan);
      startedRun = run.id;
      $("joint-message").textContent = runMessage(run);
      void loadRuns();
    }
  });
}

function setExample(): void {
  const spec = $("joint-spec") as HTMLTextAreaElement;
  spec.value = select("joint-input").value === "tip" ? EXAMPLE_TIP : EXAMPLE_ANGLES;
  stretch = false;
}

/** A joint plot's series and data, as drawn (the test handle). */
export function jointPlotData(k: number): PlotData | null {
  const u = charts[k];
  return u ? plotData(u) : null;
}

export function mountJoints(): void {
  const section = $("joints");
  setExample();
  select("joint-input").addEventListener("change", setExample);
  $("joint-spec").addEventListener("input", () => (stretch = false));
  input("joint-file").addEventListener("change", () => {
    const file = input("joint-file").files?.[0];
    if (!file) return;
    void file.text().then((text) => {
      ($("joint-spec") as HTMLTextAreaElement).value = text;
      const parsed = (() => {
        try {
          return JSON.parse(text) as Record<string, unknown>;
        } catch {
          return null;
        }
      })();
      select("joint-input").value = parsed && "waypoints_mm" in parsed ? "tip" : "angles";
      stretch = false;
    });
  });
  $("joint-preview").addEventListener("click", () => void preview());
  $("joint-start").addEventListener("click", () => void start());
  store.on("rig", (rig) => {
    const joints = rig?.joints ?? [];
    section.hidden = joints.length === 0;
    if (joints.length) buildCharts(joints.map((j) => j.name));
  });
  store.on("viewing", (v) => showViewing(v));
  addEventListener("resize", () => {
    for (const u of charts) u.setSize({ width: Math.max((u.root.parentElement?.clientWidth ?? 304) - 4, 300), height: u.height });
  });
  setTimeout(tick, 200);
}
