/** The replay timeline of a stored run, as numbers: where it is in run time (s), moving at a
 * speed (1x-50x) while it plays, stopping at the run's end. Pure: the wall clock (ms) is passed
 * in. The backend's replay clock (backend/replayclock.py) keeps the same time for the 3D view. */

export const SPEEDS = [1, 2, 5, 10, 20, 50] as const;

export class Timeline {
  private t = 0; // run time at wall time `at`, s
  private at = 0; // ms
  playing = false;
  speed = 1;

  constructor(readonly endS: number) {}

  /** The run time (s) at wall time `wallMs`. */
  now(wallMs: number): number {
    if (!this.playing) return this.t;
    return Math.min(this.t + (Math.max(wallMs - this.at, 0) / 1000) * this.speed, this.endS);
  }

  ended(wallMs: number): boolean {
    return this.now(wallMs) >= this.endS;
  }

  /** Play from where it is (from the start again once it reached the end). */
  play(wallMs: number): void {
    const t = this.ended(wallMs) ? 0 : this.now(wallMs);
    this.t = t;
    this.at = wallMs;
    this.playing = true;
  }

  pause(wallMs: number): void {
    this.t = this.now(wallMs);
    this.at = wallMs;
    this.playing = false;
  }

  seek(wallMs: number, tS: number): void {
    this.t = Math.min(Math.max(tS, 0), this.endS);
    this.at = wallMs;
  }

  setSpeed(wallMs: number, speed: number): void {
    this.t = this.now(wallMs);
    this.at = wallMs;
    this.speed = speed;
  }
}

/** The last finite time of a run's time column (s), 0 when it has none. */
export function endOf(t: readonly (number | null)[]): number {
  for (let i = t.length - 1; i >= 0; i--) {
    const v = t[i];
    if (v != null && Number.isFinite(v)) return v;
  }
  return 0;
}

/** Sends the newest of what it is given, one request at a time: a scrub bar dragged fast sends
 * its first and its last position, not every one between (and never two at once). */
export class Latest<T> {
  private pending: T | undefined;
  private busy = false;

  constructor(private readonly send: (value: T) => Promise<unknown>) {}

  push(value: T): void {
    this.pending = value;
    if (!this.busy) void this.drain();
  }

  get idle(): boolean {
    return !this.busy && this.pending === undefined;
  }

  private async drain(): Promise<void> {
    this.busy = true;
    try {
      while (this.pending !== undefined) {
        const v = this.pending;
        this.pending = undefined;
        await this.send(v).catch(() => undefined); // the sender reports its own refusals
      }
    } finally {
      this.busy = false;
    }
  }
}

const NICE_STEPS = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000];

/** The scrub bar's keyboard step (s) for a run of `endS` s: about 1/200 of the run, at least
 * 0.1 s, rounded up to 1, 2 or 5 times a power of ten (one ArrowRight moves that much;
 * PageUp / PageDown ten of them). */
export function scrubStep(endS: number): number {
  const raw = Number.isFinite(endS) && endS > 0 ? endS / 200 : 0;
  return NICE_STEPS.find((s) => s >= raw - 1e-12) ?? Math.ceil(raw / 1000) * 1000;
}

/** The bar's max: the run's end rounded up to a whole step (a range input only takes values
 * on its steps, so the end itself is reachable). */
export function scrubMax(endS: number, step: number): number {
  return Number((Math.ceil(endS / step - 1e-9) * step).toFixed(6));
}
