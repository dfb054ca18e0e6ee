/** The header: the rig, the connection, safety (armed / TRIPPED and the trip banner), the
 * loop's timing (coloured by its recent ticks and the simulated clock's note), who holds
 * control, and the Emergency stop (always there, needs no lease).
 * The status region (#announce, aria-live) says only changes of state; while another client
 * holds control the controls that need it are disabled (their fieldsets) with the reason. */
import { api, type Health, type Rig, type Run } from "../api";
import { $, act } from "../dom";
import { type Watched, healthChanges, onlineChange, runChanges } from "../logic/announce";
import { type LoopSample, type PillLevel, keepRecent, loopPill, recentLate } from "../logic/loophealth";
import { loadHealth, loadRuns, store } from "../store";

const seen = {
  health: null as Watched | null,
  runs: null as Map<number, string> | null,
  online: null as boolean | null,
};

const KEEP_SAID = 5;

/** Say `lines` in the status region: a log whose additions a screen reader reads once each (the
 * last few are kept). */
function announce(lines: string[]): void {
  if (!lines.length) return;
  const el = $("announce");
  const p = document.createElement("p");
  p.textContent = lines.join(" ");
  el.append(p);
  while (el.childElementCount > KEEP_SAID) el.firstElementChild?.remove();
  el.dataset.count = String(Number(el.dataset.count ?? 0) + 1);
}

/** Another client holds control: every control that needs it is disabled, and the banner says why. */
function showLock(h: Health): void {
  const holder = h.lease?.holder ?? null;
  const other = holder !== null && h.lease?.yours !== true;
  const left = h.lease ? Math.max(0, Math.round(h.lease.expires_in_s)) : 0;
  const banner = $("lease-reason");
  banner.hidden = !other;
  const text = other
    ? `${holder} holds control: you can watch, and use the Emergency stop; the other controls are disabled until they release it (or ${left} s after their last change).`
    : "";
  if (banner.textContent !== text) banner.textContent = text;
  for (const f of document.querySelectorAll<HTMLFieldSetElement>("fieldset.needs-control")) f.disabled = other;
}

/** A header pill's words and colour (null: neutral grey). */
function setPill(id: string, text: string, level: PillLevel | null): void {
  const el = $(id);
  el.textContent = text;
  el.classList.toggle("ok", level === "ok");
  el.classList.toggle("warn", level === "warn");
  el.classList.toggle("bad", level === "bad");
}

const good = (yes: boolean): PillLevel => (yes ? "ok" : "bad");

let loopSamples: LoopSample[] = [];

/** The loop pill: coloured by the recent ticks and the simulated clock's note (logic/loophealth). */
function showLoop(h: Health): void {
  const l = h.loop;
  loopSamples = keepRecent(loopSamples, { at_ms: Date.now(), ticks: l.ticks, late: l.late_ticks });
  const pill = loopPill(l, h.status, recentLate(loopSamples));
  setPill("loop", pill.text, pill.level);
  $("loop").title = pill.title;
}

function showHealth(h: Health | null): void {
  if (!h) return;
  const s = h.safety;
  setPill("safety", s.tripped ? "safety: TRIPPED" : "safety: armed", good(!s.tripped));
  const trip = $("trip");
  trip.hidden = !s.tripped;
  trip.textContent = s.tripped ? `Tripped: ${s.reason ?? "unknown"} — outputs are off. Press Reset once it is safe.` : "";
  showLoop(h);
  const holder = h.lease ? h.lease.holder : null;
  const mine = h.lease?.yours === true; // the server's answer to this tab's X-Lease
  setPill("control", holder ? `control: ${holder}${mine ? " (you)" : ""}` : "control: free", holder ? good(mine) : null);
  showLock(h);
  const now: Watched = { tripped: s.tripped, reason: s.reason ?? null, holder, mine };
  announce(healthChanges(seen.health, now));
  seen.health = now;
}

function showRunChanges(runs: Run[]): void {
  announce(runChanges(seen.runs, runs));
  seen.runs = new Map(runs.map((r) => [r.id, r.state]));
}

function showRig(rig: Rig | null): void {
  if (!rig) return;
  const el = $("rig");
  const where = rig.device ? ` on ${rig.device}` : "";
  el.textContent = `rig: ${rig.name}${rig.dry_run ? " (dry run)" : ""}`;
  el.title = `${rig.driver}${where}, from ${rig.source}; wires: ${rig.wire_names.join(", ")}`;
  el.dataset.driver = rig.driver;
}

function showOnline(online: boolean): void {
  announce(onlineChange(seen.online, online));
  seen.online = online;
  $("offline").hidden = online;
  setPill("conn", online ? "connected" : "offline", good(online));
}

export function mountStatus(): void {
  store.on("health", showHealth);
  store.on("rig", showRig);
  store.on("online", showOnline);
  store.on("runs", showRunChanges);
  $("estop").onclick = () =>
    void act(() => api.estop()).then(() => {
      void loadHealth();
      void loadRuns();
    });
}
