/** Which run the live plots hold, and the tick its time axis starts at.
 *
 * The loop's events (run_started, run_ended) and its telemetry rows come by separate paths, and
 * the panel's health poll by a third: any may arrive before the others. The plots start afresh
 * only for a run newer than the one they hold (a row of it, or its run_started, whichever comes
 * first) — never at a run's end, never for a late row of an older run, never twice for one run —
 * so an emergency stop leaves the stopped run on the plots, on the same time axis. */
export class LiveClock {
  /** the run the plots hold (null: none seen yet) */
  run: number | null = null;
  /** the tick at t = 0 s of the plots */
  tick0: number | null = null;

  private begins(rid: number): boolean {
    return rid !== 0 && (this.run === null || rid > this.run);
  }

  /** A telemetry row of run `rid` (0: no run) at `tick`. True: it begins a new run (clear the plots). */
  row(rid: number, tick: number): boolean {
    if (this.begins(rid)) {
      this.run = rid;
      this.tick0 = tick;
      return true;
    }
    if (this.tick0 === null) this.tick0 = tick;
    return false;
  }

  /** The loop's run_started for `rid` at `tick`. True: a new run (clear the plots); false when
   * its rows came first (they are kept, on their time axis). */
  started(rid: number, tick: number): boolean {
    if (!this.begins(rid)) return false;
    this.run = rid;
    this.tick0 = tick;
    return true;
  }

  /** The run's own start (its run_started tick, read later when the page opened during the
   * run): t = 0 s moves there. True when it moved (the rows kept so far are on the old axis). */
  rebase(rid: number, startTick: number): boolean {
    if (this.run !== rid || this.tick0 === startTick) return false;
    this.tick0 = startTick;
    return true;
  }

  /** Run time of a tick, s. */
  time(tick: number, tickS: number): number {
    return (tick - (this.tick0 ?? tick)) * tickS;
  }
}
