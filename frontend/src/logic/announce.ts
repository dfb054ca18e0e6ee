/** What the status region (aria-live) says: only changes of state (armed / tripped, a run started
 * or ended, who holds control, the connection), never the loop's figures that change every
 * second. Pure: the previous and the new state are passed in. */

export interface Watched {
  tripped: boolean;
  reason: string | null;
  holder: string | null; // who holds control (null: free)
  mine: boolean; // this panel holds it
}

export function healthChanges(prev: Watched | null, next: Watched): string[] {
  if (prev === null) return []; // the page just loaded: nothing changed
  const out: string[] = [];
  if (!prev.tripped && next.tripped) out.push(`Safety tripped: ${next.reason ?? "unknown reason"}. Outputs are off.`);
  if (prev.tripped && !next.tripped) out.push("Safety armed again.");
  if (prev.holder !== next.holder) {
    if (next.holder === null) out.push("Control is free.");
    else out.push(next.mine ? "You hold control." : `Control taken by ${next.holder}.`);
  }
  return out;
}

export interface RunSeen {
  id: number;
  state: string;
  reason: string | null;
}

/** A run that started or ended since the last list (the first list: nothing; a finished run
 * first seen is news only when it is newer than every run seen before). */
export function runChanges(prev: ReadonlyMap<number, string> | null, runs: readonly RunSeen[]): string[] {
  if (prev === null) return [];
  const newest = Math.max(0, ...prev.keys());
  const out: string[] = [];
  for (const r of runs.slice().sort((a, b) => a.id - b.id)) {
    const was = prev.get(r.id);
    if (was === r.state) continue;
    if (r.state === "running") out.push(`Run ${r.id} started.`);
    else if (r.state === "queued") out.push(`Run ${r.id} queued.`);
    else if (was === "running" || was === "queued" || (was === undefined && r.id > newest)) {
      const why = r.state === "tripped" && r.reason ? ` (${r.reason})` : "";
      out.push(`Run ${r.id} ended: ${r.state}${why}.`);
    }
  }
  return out;
}

export function onlineChange(prev: boolean | null, next: boolean): string[] {
  if (prev === null || prev === next) return [];
  return [next ? "Connected to the instrument again." : "The instrument cannot be reached; reconnecting."];
}
