/** The timeline of a stored run opened from the runs table: Play / Pause, a scrub bar and a
 * speed (1x-50x). It sets the store's `cursorS` (run time, s) while it plays or is scrubbed, so
 * the plots draw their cursor there, and drives the 3D view's replay to the same time
 * (POST /api/runs/{id}/replay {t_s, speed, paused, hold}); "Back to live" ends that replay. */
import { api } from "../api";
import { $, act, buttonEl, input, select } from "../dom";
import { Latest, SPEEDS, Timeline, endOf, scrubMax, scrubStep } from "../logic/timeline";
import { store, type Viewing } from "../store";

const TICK_MS = 100; // how often a playing timeline moves the cursor

interface ReplayAsk {
  run: number;
  t_s: number;
  speed: number;
  paused: boolean;
}

let tl: Timeline | null = null;
let run: number | null = null;
let replayed: number | null = null; // the run this panel last sent to the 3D view
let timer: ReturnType<typeof setInterval> | undefined;
const sender = new Latest<ReplayAsk>(async (a) => {
  replayed = a.run;
  await act(() => api.replayAt(a.run, { t_s: a.t_s, speed: a.speed, paused: a.paused, hold: true }));
});

const fmt = (s: number): string => s.toFixed(1);

/** The readout, the scrub bar and the store's cursor at the timeline's time. */
function show(now: number): void {
  if (tl === null) return;
  const t = tl.now(now);
  const bar = input("tl-scrub");
  bar.value = String(t);
  bar.setAttribute("aria-valuetext", `${fmt(t)} s of ${fmt(tl.endS)} s`);
  $("tl-time").textContent = `t = ${fmt(t)} of ${fmt(tl.endS)} s`;
  buttonEl("tl-play").textContent = tl.playing ? "Pause" : "Play";
  store.set("cursorS", t);
}

/** Tell the 3D view where the timeline is now. */
function sync(now: number): void {
  if (tl === null || run === null) return;
  sender.push({ run, t_s: tl.now(now), speed: tl.speed, paused: !tl.playing });
}

function tick(): void {
  if (tl === null) return;
  const now = performance.now();
  if (tl.playing && tl.ended(now)) {
    tl.pause(now); // the 3D view holds its last frame too (hold)
    stopTimer();
  }
  show(now);
}

function stopTimer(): void {
  clearInterval(timer);
  timer = undefined;
}

function playPause(): void {
  if (tl === null) return;
  const now = performance.now();
  if (tl.playing) {
    tl.pause(now);
    stopTimer();
  } else {
    tl.play(now);
    timer ??= setInterval(tick, TICK_MS);
  }
  show(now);
  sync(now);
}

function scrub(): void {
  if (tl === null) return;
  const now = performance.now();
  const t = Number(input("tl-scrub").value);
  if (!Number.isFinite(t)) return;
  tl.seek(now, t);
  show(now);
  sync(now);
}

function setSpeed(): void {
  if (tl === null) return;
  const now = performance.now();
  tl.setSpeed(now, Number(select("tl-speed").value));
  show(now);
  if (tl.playing || replayed === run) sync(now);
}

function showViewing(v: Viewing | null): void {
  stopTimer();
  const box = $("timeline");
  if (v === null) {
    box.hidden = true;
    tl = null;
    run = null;
    store.set("cursorS", null);
    if (replayed !== null) {
      replayed = null;
      void act(() => api.stopReplay()); // the 3D view back to live
    }
    return;
  }
  tl = new Timeline(endOf(v.cols.t));
  tl.speed = Number(select("tl-speed").value);
  run = v.run.id;
  const bar = input("tl-scrub");
  const step = scrubStep(tl.endS); // one ArrowRight: ~1/200 of the run (not 0.01 s)
  bar.step = String(step);
  bar.max = String(scrubMax(tl.endS, step));
  box.hidden = false;
  $("tl-title").textContent = `Run ${v.run.id} timeline`;
  show(performance.now());
}

/** The timeline's run time (s) now; null when no stored run is open. */
export function timelineTime(): number | null {
  return tl === null ? null : tl.now(performance.now());
}

export function mountTimeline(): void {
  const speed = select("tl-speed");
  speed.replaceChildren(...SPEEDS.map((s) => new Option(`${s}x`, String(s), s === 5, s === 5)));
  buttonEl("tl-play").onclick = playPause;
  const bar = input("tl-scrub");
  bar.addEventListener("input", scrub);
  // PageUp / PageDown: ten steps (a range input's own is a tenth of the run).
  bar.addEventListener("keydown", (e) => {
    if (e.key !== "PageUp" && e.key !== "PageDown") return;
    e.preventDefault();
    const step = Number(bar.step) || 0.1;
    const t = Number(bar.value) + (e.key === "PageUp" ? 10 : -10) * step;
    bar.value = String(Math.min(Math.max(t, 0), Number(bar.max)));
    scrub();
  });
  speed.addEventListener("change", setSpeed);
  store.on("viewing", showViewing);
  store.on("cursorS", (t) => ($("timeline").dataset.cursorS = t === null ? "" : String(t)));
}
