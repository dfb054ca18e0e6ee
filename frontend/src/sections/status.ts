/** The header: the rig, the connection, safety (armed / TRIPPED and the trip banner), the
 * loop's timing, who holds control, and the Emergency stop (always there, needs no lease). */
import { api, lease, type Health, type Rig } from "../api";
import { $, act } from "../dom";
import { loadHealth, loadRuns, store } from "../store";

function setPill(id: string, text: string, good: boolean | null): void {
  const el = $(id);
  el.textContent = text;
  el.classList.toggle("ok", good === true);
  el.classList.toggle("bad", good === false);
}

function showHealth(h: Health | null): void {
  if (!h) return;
  const s = h.safety;
  setPill("safety", s.tripped ? "safety: TRIPPED" : "safety: armed", !s.tripped);
  const trip = $("trip");
  trip.hidden = !s.tripped;
  trip.textContent = s.tripped ? `Tripped: ${s.reason ?? "unknown"} — outputs are off. Press Reset once it is safe.` : "";
  const l = h.loop;
  setPill(
    "loop",
    `loop: ${l.rate_hz} Hz, p99 ${l.lateness_us.p99.toFixed(0)} µs, late ${l.late_ticks}/${l.ticks}`,
    h.status === "ok",
  );
  const holder = h.lease ? h.lease.holder : null;
  const mine = lease() !== null && holder !== null;
  setPill("control", holder ? `control: ${holder}${mine ? " (you)" : ""}` : "control: free", holder ? mine : null);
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
  $("offline").hidden = online;
  setPill("conn", online ? "connected" : "offline", online);
}

export function mountStatus(): void {
  store.on("health", showHealth);
  store.on("rig", showRig);
  store.on("online", showOnline);
  $("estop").onclick = () =>
    void act(() => api.estop()).then(() => {
      void loadHealth();
      void loadRuns();
    });
}
