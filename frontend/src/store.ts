/** What the page's sections share: a small typed store. Each key holds one value; a section
 * sets what it learned and the others that subscribed to that key redraw. The loaders here
 * fetch a key's value from the API (the sections call them after an action or an event). */
import { api, type Gains, type Health, type Queue, type Rig, type Run, type Trajectory, type TrajectorySummary } from "./api";
import type { Columns } from "./logic/series";

/** An old run shown in the plots instead of the live data. */
export interface Viewing {
  run: Run;
  cols: Columns;
  csv: string; // its data.csv as read (the Joints section parses its own columns from it)
}

export interface State {
  rig: Rig | null;
  health: Health | null;
  online: boolean;
  trajectories: TrajectorySummary[];
  selected: Trajectory | null;
  runs: Run[]; // newest first
  queue: Queue | null;
  gains: Gains["paper"] | null; // every wire's paper gains in force
  modelGains: Record<string, number> | null; // and the model controller's
  viewing: Viewing | null;
  /** The run time (s) of the plots' shared cursor, null when none: a plot sets it on hover,
   * the replay timeline while it plays or is scrubbed; every plot draws its cursor there. */
  cursorS: number | null;
}

type Listener<T> = (value: T) => void;

export class Store<S extends object> {
  private readonly listeners: { [K in keyof S]?: Listener<S[K]>[] } = {};

  constructor(private readonly state: S) {}

  get<K extends keyof S>(key: K): S[K] {
    return this.state[key];
  }

  set<K extends keyof S>(key: K, value: S[K]): void {
    this.state[key] = value;
    for (const l of this.listeners[key] ?? []) l(value);
  }

  /** Call `l` at every set of `key` (not now). */
  on<K extends keyof S>(key: K, l: Listener<S[K]>): void {
    (this.listeners[key] ??= []).push(l);
  }
}

export const store = new Store<State>({
  rig: null,
  health: null,
  online: false,
  trajectories: [],
  selected: null,
  runs: [],
  queue: null,
  gains: null,
  modelGains: null,
  viewing: null,
  cursorS: null,
});

export async function loadHealth(): Promise<void> {
  try {
    store.set("health", await api.health());
    store.set("online", true);
  } catch {
    store.set("online", false);
  }
}

/** The runs and the queue, together (the queue is the runs not yet started). */
export async function loadRuns(): Promise<void> {
  try {
    const [runs, queue] = await Promise.all([api.runs(), api.queue()]);
    store.set("queue", queue);
    store.set("runs", runs.data.slice().reverse());
  } catch {
    /* the offline banner says it */
  }
}

export async function loadTrajectories(): Promise<void> {
  try {
    store.set("trajectories", (await api.trajectories()).data);
  } catch {
    /* the offline banner says it */
  }
}

/** The gains_applied events seen. A read of the gains begun before one is older than the
 * event, yet its answer can reach the page after it (another connection; seen on a busy
 * machine): such an answer is dropped, not shown over the event's newer gains. */
let gainsEvents = 0;

export function gainsEventSeen(): void {
  gainsEvents += 1;
}

export async function loadGains(): Promise<void> {
  const asked = gainsEvents;
  try {
    const g = await api.gains();
    if (asked !== gainsEvents) return; // an event came meanwhile: it is newer
    store.set("modelGains", g.model);
    store.set("gains", g.paper);
  } catch {
    /* the offline banner says it */
  }
}
