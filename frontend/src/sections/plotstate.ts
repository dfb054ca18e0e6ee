/** What the live plots' modules share: the plots and their link (one time axis, cursor and
 * markers), the live clock, the rows kept (per wire, and the stress), the window, the markers,
 * and whether a redraw is due. sections/plotlive.ts fills it from telemetry and the loop's
 * events, sections/plotview.ts from a stored run opened, sections/plots.ts mounts and draws it. */
import { api } from "../api";
import { type Marker, calibrationSegments, setpointSteps } from "../logic/markers";
import { type Columns, SeriesStore } from "../logic/series";
import { LiveClock } from "../logic/live";
import { StressStore } from "../logic/stress";
import { WallClock } from "../logic/wallclock";
import type { PlotLink } from "../plotlink";
import type { Plots } from "../plots";
import { store } from "../store";

/** The panel keeps one row per PLOT_S of rig time: telemetry carries every tick, the plots
 * need far fewer (the PWM period is 200 ms), and a long run must fit. */
export const PLOT_S = 0.01;

export const clock = new LiveClock();
export const wall = new WallClock();

interface Shared {
  plots: Plots; // made by mountPlots
  link: PlotLink; // made by mountPlots
  viewWall: WallClock;
  tickS: number; // s, the loop's tick (from telemetry)
  live: SeriesStore; // per wire, as is stress: rebuilt when the rig's wires are known
  stress: StressStore;
  windowS: number | null; // s of the newest rows shown; null: the whole run
  dirty: boolean;
  liveMarkers: Marker[]; // the loop's events of the run on the plots (and notes)
  viewMarkers: Marker[]; // an opened stored run's
}

export const shared = {
  viewWall: new WallClock(),
  tickS: 0.002,
  live: new SeriesStore(1),
  stress: new StressStore(1),
  windowS: 60,
  dirty: false,
  liveMarkers: [],
  viewMarkers: [],
} as Omit<Shared, "plots" | "link"> as Shared; // plots and link: mountPlots makes them before any reading

/** A marker on the live plots (a loop event, or a note just added). */
export function addLiveMarker(marker: Marker): void {
  if (shared.liveMarkers.some((k) => same(k, marker))) return; // the note's own event after its POST
  shared.liveMarkers = [...shared.liveMarkers, marker];
  shared.dirty = true;
}

/** A marker on the opened stored run (a note just added to it). */
export function addViewMarker(marker: Marker): void {
  if (shared.viewMarkers.some((k) => same(k, marker))) return;
  shared.viewMarkers = [...shared.viewMarkers, marker].sort((a, b) => a.t - b.t);
  const v = store.get("viewing");
  if (v !== null) shared.link.setMarkers(withSteps(shared.viewMarkers, v.cols));
}

function same(a: Marker, b: Marker): boolean {
  return a.kind === b.kind && a.text === b.text && Math.abs(a.t - b.t) < 1e-6;
}

/** A calibration run's segments (its job's plan), as markers; none for another run. */
export async function segmentMarkers(rid: number): Promise<Marker[]> {
  const run = store.get("runs").find((r) => r.id === rid) ?? store.get("viewing")?.run;
  if (run?.id !== rid || run.purpose !== "calibration_thermal") return [];
  try {
    return calibrationSegments((await api.calibrationJob(rid)).segments);
  } catch {
    return [];
  }
}

/** The markers with the set-point steps of every wire's reference in `cols`. */
export function withSteps(markers: Marker[], cols: Columns): Marker[] {
  const steps = cols.wires.flatMap((w, k) => setpointSteps(cols.t, w.ref, k));
  return [...markers, ...steps].sort((a, b) => a.t - b.t);
}
