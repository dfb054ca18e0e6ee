/** The live plots mounted and drawn (their shared state: sections/plotstate.ts; fed from
 * telemetry and the loop's events: plotlive.ts; a stored run opened: plotview.ts), redrawn at
 * most every REDRAW_MS; the window (last 60 s or the whole run); one linked time axis and
 * cursor ("Follow live", wheel zoom, drag pan; the store's cursorS); event markers (the loop's
 * events live, a stored run's from its file, set-point steps from the reference, notes); big
 * live readouts per wire; an old run shown instead of the live data (store "viewing") with
 * "Back to live". */
import { $, button } from "../dom";
import type { LiveClock } from "../logic/live";
import { PlotLink } from "../plotlink";
import { type PlotData, type PlotName, Plots } from "../plots";
import { store } from "../store";
import { mountLayout } from "./layout";
import { markLiveSegments, setWireCount } from "./plotlive";
import { clock, shared, wall, withSteps } from "./plotstate";
import { showViewing } from "./plotview";
import { mountReadouts, showReadouts } from "./readouts";
import { mountTheme } from "./theme";

const REDRAW_MS = 100;
const ALL_ROWS = Number.MAX_SAFE_INTEGER; // the plots decimate per pixel themselves

/** The time (s, the plots' axis) of the cursor a click pinned; null when none is. */
export function pinnedTime(): number | null {
  return shared.link.pinnedAt;
}

/** The run the plots show: the opened stored run's id, else the live run's (null: none). */
export function shownRun(): number | null {
  return store.get("viewing")?.run.id ?? store.get("health")?.run_id ?? null;
}

let lastDraw = 0;
let drawCost = 0; // ms the last redraw took: a long whole run waits longer between redraws
function redraw(now: number): void {
  if (shared.dirty && store.get("viewing") === null && now - lastDraw >= Math.max(REDRAW_MS, 3 * drawCost)) {
    lastDraw = now;
    const cols = shared.live.view(shared.windowS, ALL_ROWS);
    shared.plots.show(cols, shared.live.length);
    shared.plots.showStress(shared.stress.view(shared.windowS, ALL_ROWS));
    shared.link.setMarkers(withSteps(shared.liveMarkers, cols));
    showReadouts(shared.live, shared.stress);
    shared.dirty = false;
    drawCost = performance.now() - now;
  }
  requestAnimationFrame(redraw);
}

/** The plots' contents, for tests and the curious (window.__smalab.plot). */
export function plotData(which: PlotName): PlotData {
  return shared.plots.plot(which);
}

/** A plot's cursor and x range, for tests and the curious (window.__smalab.cursor). */
export function plotCursor(which: PlotName): ReturnType<Plots["cursor"]> {
  return shared.plots.cursor(which);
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
  const b = button("Follow live", () => shared.link.setFollow(!shared.link.following));
  b.id = "follow-live";
  b.setAttribute("aria-pressed", "true");
  b.title = "On: the time axis follows the newest data. A wheel zoom or a drag pan turns it off.";
  $("viewing").before(b);
  return b;
}

export function mountPlots(): void {
  let follow: HTMLButtonElement | null = null;
  shared.link = new PlotLink(
    (t) => store.set("cursorS", t),
    (on) => {
      follow?.setAttribute("aria-pressed", String(on));
      shared.dirty = true;
      const v = store.get("viewing");
      if (on && v !== null) shared.plots.show(v.cols, v.cols.t.length); // its whole time range again
    },
  );
  follow = followButton();
  const wallAt = (t: number): number | null => (store.get("viewing") === null ? wall : shared.viewWall).at(t);
  const els = {
    temp: $("chart-temp"),
    error: errorChartElement(),
    width: $("chart-width"),
    strain: $("chart-strain"),
    stress: $("chart-stress"),
  };
  shared.plots = new Plots(els, shared.link, wallAt);
  const toolbar = follow.parentElement ?? $("plots");
  mountTheme(toolbar, () => shared.plots.redraw());
  mountLayout(shared.plots, els, toolbar);
  mountReadouts($("chart-temp"));
  for (const r of document.querySelectorAll<HTMLInputElement>('input[name="window"]')) {
    r.addEventListener("change", () => {
      shared.windowS = r.value === "all" ? null : Number(r.value);
      shared.dirty = true;
    });
  }
  store.on("rig", (rig) => rig && setWireCount(rig.n_wires));
  store.on("viewing", showViewing);
  store.on("runs", () => void markLiveSegments());
  store.on("cursorS", (t) => shared.link.showCursor(t));
  requestAnimationFrame(redraw);
}

/** What the joint plots (sections/joints.ts) share with these: the link (one time axis, cursor
 * and markers), the live clock (the same t = 0 s), and the window (s; null: the whole run). */
export function sharedPlots(): { link: PlotLink; clock: LiveClock; windowS: number | null } {
  return { link: shared.link, clock, windowS: shared.windowS };
}