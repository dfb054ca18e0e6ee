/** A stored run opened on the plots (store "viewing"): its data, its markers and wall clock
 * from its events, its force sensing from its file, and "Back to live". */
import { api } from "../api";
import { $, button } from "../dom";
import { markersOfEvents } from "../logic/markers";
import { stressColumns } from "../logic/stress";
import { WallClock } from "../logic/wallclock";
import { store, type Viewing } from "../store";
import { segmentMarkers, shared, withSteps } from "./plotstate";

export function showViewing(v: Viewing | null): void {
  shared.viewMarkers = [];
  shared.link.unpin(); // a cursor pinned on other data means nothing here
  if (v === null) {
    $("viewing").textContent = "";
    shared.dirty = true;
    return;
  }
  shared.viewWall = new WallClock(0);
  shared.link.setFollow(true);
  shared.plots.show(v.cols, v.cols.t.length);
  shared.plots.showStress(null); // until its file's stress comes
  shared.link.setMarkers(withSteps([], v.cols));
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
    shared.plots.showStress(stressColumns(s.t_s, s.stress_MPa, s.stress_sd_MPa));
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
    shared.viewWall = clockOf;
    shared.viewMarkers = [...markersOfEvents(events), ...(await segmentMarkers(v.run.id)), ...shared.viewMarkers];
    shared.link.setMarkers(withSteps(shared.viewMarkers, v.cols));
    if (shared.link.following) shared.plots.show(v.cols, v.cols.t.length);
  } catch {
    /* the run has no events to show: the plots still show its data */
  }
}

