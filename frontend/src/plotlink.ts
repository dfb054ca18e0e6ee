/** What links the live plots: one time axis and one cursor (uPlot's cursor.sync under one key;
 * the store's `cursorS` is that cursor's run time, set on hover and drawn wherever someone else
 * sets it, e.g. the replay timeline), wheel zoom and drag pan on the time axis, "Follow live"
 * (on: the x range follows the newest data; any zoom or pan turns it off), and the event
 * markers every plot draws (DOM flags over the plot, each with its words as its title). Every
 * linked plot has the same y-axis width (the widest any of them needs), so their plot areas
 * start at the same x and one time is at one x on all of them. */
import uPlot from "uplot";
import type { Marker } from "./logic/markers";
import { axisSize } from "./logic/ticks";

export const SYNC_KEY = "smalab-plots";
const ZOOM_STEP = 1.25; // one wheel notch: the time range x or / 1.25

type Range = { min: number; max: number };

export class PlotLink {
  private readonly charts = new Set<uPlot>();
  private follow = true;
  private range: Range | null = null;
  private applying = false; // the store's cursor being drawn: not echoed back to it
  private published: number | null = null;
  private external: number | null = null; // the cursor time someone else set (kept across redraws)
  private pinned = false; // a click locked the cursor
  private pinnedT: number | null = null; // the run time (s) it was pinned at
  private readonly seen = new WeakMap<uPlot, MouseEvent>(); // each plot's last mouse event handled
  private markers: Marker[] = [];
  private readonly yNeeds = new Map<uPlot, number>(); // px each plot's y tick labels need
  private yShared = 0; // px: the y-axis width every linked plot has
  private resizing = false;

  constructor(
    private readonly setCursorS: (t: number | null) => void,
    private readonly onFollow: (on: boolean) => void,
  ) {}

  /** The time (s, the plots' axis) of the cursor a click pinned; null when none is pinned. */
  get pinnedAt(): number | null {
    return this.pinned ? this.pinnedT : null;
  }

  get following(): boolean {
    return this.follow;
  }

  /** Follow live on (the range follows the data again) or off. */
  setFollow(on: boolean): void {
    this.follow = on;
    if (on) this.range = null;
    this.onFollow(on);
  }

  /** After new data: the held x range (when not following). */
  applyRange(u: uPlot): void {
    if (!this.follow && this.range) u.setScale("x", this.range);
  }

  setMarkers(markers: Marker[]): void {
    this.markers = markers;
    for (const u of this.charts) drawMarkers(u, markers);
  }

  /** The store's cursor time: drawn on every plot (none when null or outside its range). */
  showCursor(t: number | null): void {
    if (t !== null && t === this.published) return; // our own hover
    this.external = t;
    this.published = null;
    for (const u of this.charts) this.place(u, t);
  }

  private place(u: uPlot, t: number | null): void {
    this.applying = true;
    try {
      const left = t === null ? -10 : u.valToPos(t, "x");
      const inside = t !== null && Number.isFinite(left) && left >= 0 && left <= u.over.clientWidth;
      // Not published to the other plots: each is placed here.
      u.setCursor({ left: inside ? left : -10, top: inside ? u.over.clientHeight / 2 : -10 }, true);
    } finally {
      this.applying = false;
    }
  }

  /** The y-axis size (uPlot's axes[1].size) of a linked plot: the widest that any linked plot's
   * labels need; when that changes, the other plots are laid out again to the same width. */
  yAxisSize(u: uPlot, labels: string[]): number {
    this.yNeeds.set(u, axisSize(labels, true));
    const shared = Math.max(...this.yNeeds.values());
    if (shared !== this.yShared) {
      this.yShared = shared;
      if (!this.resizing) queueMicrotask(() => this.relayout(u));
    }
    return shared;
  }

  private relayout(except: uPlot): void {
    this.resizing = true;
    try {
      // the same size again: uPlot lays its axes out anew (convergeSize), calling yAxisSize
      for (const c of this.charts) if (c !== except) c.setSize({ width: c.width, height: c.height });
    } finally {
      this.resizing = false;
    }
  }

  /** The cursor options of a linked plot. */
  cursor(): uPlot.Cursor {
    // lock: a click pins the cursor (uPlot's), so a note can be added at its time
    return { sync: { key: SYNC_KEY, scales: ["x", null] }, drag: { x: false, y: false }, lock: true };
  }

  plugin(): uPlot.Plugin {
    return {
      hooks: {
        init: [(u) => this.attach(u)],
        destroy: [
          (u) => {
            this.charts.delete(u);
            this.yNeeds.delete(u);
          },
        ],
        setCursor: [(u) => this.cursorMoved(u)],
        // uPlot commits new scales after setData returns: here the cursor someone else set
        // is put back at its time (uPlot keeps it at its pixel).
        setScale: [(u, key) => key === "x" && this.external !== null && this.place(u, this.external)],
        draw: [(u) => drawMarkers(u, this.markers)],
      },
    };
  }

  private cursorMoved(u: uPlot): void {
    // Only a new mouse event on the plot under the mouse says where the cursor is: the others
    // follow it by sync with no event of their own, and uPlot's own refresh of the cursor after
    // new data keeps the last (stale) event: neither is a move of the user's.
    const ev = u.cursor.event;
    if (this.applying || ev == null || this.seen.get(u) === ev) return;
    this.seen.set(u, ev);
    const left = u.cursor.left ?? -10;
    const t = left < 0 ? null : u.posToVal(left, "x");
    if (locked(u)) {
      // A click pinned the cursor (uPlot's lock, on every linked plot): it stays at this time.
      if (!this.pinned) {
        this.pinned = true;
        this.pinnedT = t;
        this.external = t;
        this.published = t;
        this.setCursorS(t);
      }
      return;
    }
    this.pinned = false;
    this.pinnedT = null;
    if (t === this.published) return;
    this.published = t;
    this.external = null; // a hover takes the cursor over
    this.setCursorS(t);
  }

  /** Set every plot's time range (a zoom or pan): Follow live goes off. */
  private setRange(r: Range): void {
    if (!(r.max > r.min)) return;
    this.range = r;
    if (this.follow) this.setFollow(false);
    for (const c of this.charts) c.setScale("x", r);
  }

  /** No cursor pinned any more (a pan, another run shown). */
  unpin(): void {
    for (const c of this.charts) (c.cursor as Lockable)._lock = false;
    this.pinned = false;
    this.pinnedT = null;
    this.external = null;
  }

  private attach(u: uPlot): void {
    this.charts.add(u);
    const over = u.over;
    over.addEventListener(
      "wheel",
      (e: WheelEvent) => {
        e.preventDefault();
        const { min, max } = u.scales.x ?? {};
        if (min == null || max == null) return;
        const at = u.posToVal(e.offsetX, "x");
        const k = e.deltaY < 0 ? 1 / ZOOM_STEP : ZOOM_STEP;
        this.setRange({ min: at - (at - min) * k, max: at + (max - at) * k });
      },
      { passive: false },
    );
    over.addEventListener("mousedown", (e: MouseEvent) => {
      if (e.button !== 0) return;
      const { min, max } = u.scales.x ?? {};
      if (min == null || max == null) return;
      const x0 = e.clientX;
      const perPx = (max - min) / Math.max(1, over.clientWidth);
      let moved = false;
      const move = (ev: MouseEvent): void => {
        const dx = ev.clientX - x0;
        if (!moved && Math.abs(dx) < 3) return;
        moved = true;
        this.setRange({ min: min - dx * perPx, max: max - dx * perPx });
      };
      const up = (): void => {
        removeEventListener("mousemove", move);
        removeEventListener("mouseup", up);
        if (moved) this.unpin(); // uPlot took the pan's mouseup for a click: no pin
      };
      addEventListener("mousemove", move);
      addEventListener("mouseup", up);
    });
    over.addEventListener("dblclick", () => this.setFollow(true));
  }
}

type Lockable = uPlot.Cursor & { _lock?: boolean }; // uPlot's own flag of cursor.lock

function locked(u: uPlot): boolean {
  return (u.cursor as Lockable)._lock === true;
}

const MARKER_CLASS = "plot-marker";
const MARKER_SLACK_PX = 3; // px: how far past an edge a marker is still drawn (at the edge)

/** The markers as flags over the plot's area, each where its time is (hidden outside). */
function drawMarkers(u: uPlot, markers: Marker[]): void {
  const over = u.over;
  let layer = over.querySelector<HTMLElement>(".plot-markers");
  if (layer === null) {
    layer = document.createElement("div");
    layer.className = "plot-markers";
    over.appendChild(layer);
  }
  const nodes = Array.from(layer.querySelectorAll<HTMLElement>(`.${MARKER_CLASS}`));
  markers.forEach((m, i) => {
    let el = nodes[i];
    if (el === undefined) {
      el = document.createElement("span");
      el.setAttribute("role", "img");
      layer.appendChild(el);
    }
    // A run's trip, e-stop and end come a tick after its last row (2 ms past the axis's end):
    // a marker within MARKER_SLACK_PX of an edge is drawn at the edge, not hidden.
    const at = u.valToPos(m.t, "x");
    const width = over.clientWidth;
    const inside = Number.isFinite(at) && at >= -MARKER_SLACK_PX && at <= width + MARKER_SLACK_PX;
    const left = Math.min(Math.max(at, 0), width);
    el.className = `${MARKER_CLASS} marker-${m.kind}`;
    el.title = `${m.t.toFixed(2)} s: ${m.text}`;
    el.setAttribute("aria-label", el.title);
    el.dataset.t = String(m.t);
    el.dataset.kind = m.kind;
    el.style.left = `${left}px`;
    el.hidden = !inside;
  });
  for (const el of nodes.slice(markers.length)) el.remove();
}
