/** The Run section: what Start runs (the selected trajectory, the controller, the other wires'
 * programs, preheat, the run's metadata), Start / Stop / Reset / Take control, the run in
 * words, the queue (what runs next, each removable), and the record of the live (else the
 * latest) run: each wire's program, its figures, and every gain change with its run time. */
import { api, lease, setLease, type Health, type Run } from "../api";
import { $, act, button, buttonEl, input, listItems, select, showError } from "../dom";
import { type MetaFields, metadataOf } from "../logic/metadata";
import { clockSpeed, planningText, runProgressText } from "../logic/progress";
import { gainChanges } from "../logic/record";
import { figuresMeaningful, runStateText } from "../logic/runs";
import { type Controller, type WireChoice, runBody, runRecordLines, wireProgramText } from "../logic/wires";
import { loadHealth, loadRuns, store } from "../store";

export function metaFields(prefix: "meta" | "edit"): MetaFields {
  const value = (k: string): string => input(`${prefix}-${k}`).value;
  const notes = $(`${prefix}-notes`);
  return {
    sample: value("sample"),
    operator: value("operator"),
    notes: notes instanceof HTMLTextAreaElement ? notes.value : "",
    tags: value("tags"),
  };
}

const HOLDER_KEY = "smalab.holder";

/** The name this panel's user chose for holding control (null: none typed yet). */
function holderName(): string | null {
  const v = input("holder").value.trim();
  return v === "" ? null : v.slice(0, 80);
}

const controllerOf = (v: string): Controller => (v === "model" || v === "planned" ? v : "paper");

function wireChoices(): WireChoice[] {
  const out: WireChoice[] = [];
  for (let w = 1; ; w++) {
    const traj = document.getElementById(`wire-traj-${w}`);
    const ctl = document.getElementById(`wire-ctl-${w}`);
    if (!(traj instanceof HTMLSelectElement) || !(ctl instanceof HTMLSelectElement)) return out;
    const v = traj.value;
    out.push({ trajectory: v === "same" || v === "off" ? v : Number(v), controller: controllerOf(ctl.value) });
  }
}

/** The Run form's program for each wire after the first (a one-wire rig has none). */
function showWirePrograms(): void {
  const rig = store.get("rig");
  const n = rig?.n_wires ?? 1;
  const kept = wireChoices();
  $("wire-programs").replaceChildren(
    ...Array.from({ length: n - 1 }, (_, k) => {
      const w = k + 1;
      const traj = document.createElement("select");
      traj.id = `wire-traj-${w}`;
      traj.setAttribute("aria-label", `wire ${w} trajectory`);
      traj.append(new Option("as wire 0", "same"), new Option("held off", "off"));
      traj.append(...store.get("trajectories").map((t) => new Option(`#${t.id} ${t.name ?? t.kind}`, String(t.id))));
      const ctl = document.createElement("select");
      ctl.id = `wire-ctl-${w}`;
      ctl.setAttribute("aria-label", `wire ${w} controller`);
      ctl.append(new Option("paper", "paper"), new Option("model", "model"), new Option("planned", "planned"));
      const was = kept[k];
      traj.value = was === undefined ? "same" : String(was.trajectory);
      ctl.value = was?.controller ?? select("controller").value;
      const p = document.createElement("p");
      p.append(document.createTextNode(`${rig?.wire_names[w] ?? `wire ${w}`}: `), traj, ctl);
      return p;
    }),
  );
}

/** What the run message is about: it is cleared once that is no longer so. */
const said = { run: null as number | null, queued: false, seen: false }; // seen: seen queued (or running) yet

function say(text: string, run: number | null = null, queued = false): void {
  $("run-message").textContent = text;
  said.run = run;
  said.queued = queued;
  said.seen = false;
}

/** "Run K is queued behind run N" once K left the queue, "Run K started" once K ended: cleared. */
function clearStaleMessage(): void {
  if (said.run === null) return;
  const now = said.queued
    ? (store.get("queue")?.data ?? []).some((r) => r.id === said.run)
    : store.get("health")?.run_id === said.run;
  said.seen ||= now;
  if (said.seen && !now) say(""); // a report from before it was so must not clear it
}

/** Where a run just queued waits: behind the last one queued before it, else the running one. */
function queuedBehind(run: Run): string {
  const q = store.get("queue");
  const ids = q?.data.map((r) => r.id) ?? [];
  const at = ids.indexOf(run.id);
  const ahead = at > 0 ? ids[at - 1] : (q?.running ?? store.get("health")?.run_id ?? null);
  return ahead != null ? `Run ${run.id} is queued behind run ${ahead}.` : `Run ${run.id} is queued.`;
}

async function start(): Promise<void> {
  const selected = store.get("selected");
  if (!selected) return showError("choose or upload a trajectory first");
  const body = runBody(selected.id, controllerOf(select("controller").value), wireChoices(), input("preheat").checked);
  const metadata = metadataOf(metaFields("meta"));
  const run = await act(() => api.startRun(metadata ? { ...body, metadata } : body));
  if (!run) return;
  store.set("viewing", null);
  await loadRuns();
  // the live planning text (with its clock) is the progress line's; this message is said once
  const started = run.state === "planning" ? `Run ${run.id}: its heating plan is being made; it starts when the plan is made.` : `Run ${run.id} started.`;
  say(run.state === "queued" ? queuedBehind(run) : started, run.id, run.state === "queued");
  void loadHealth();
}

/** Stop the running run; with a run queued behind it, first ask: it would start at once. */
function stop(): void {
  const id = store.get("health")?.run_id;
  if (!id) return;
  const next = store.get("queue")?.data[0];
  if (!next) {
    void act(() => api.stopRun(id)).then(() => loadRuns());
    return;
  }
  const dialog = $("stop-dialog");
  if (!(dialog instanceof HTMLDialogElement)) return;
  const queued = store.get("queue")?.data ?? [];
  $("stop-text").textContent =
    `Run ${next.id} is queued next and starts heating as soon as run ${id} stops` +
    (queued.length > 1 ? ` (${queued.length} runs are queued).` : ".");
  buttonEl("stop-go").textContent = `Stop and start run ${next.id}`;
  dialog.onclose = () => {
    const answer = dialog.returnValue;
    if (answer === "go") void act(() => api.stopRun(id)).then(() => loadRuns());
    if (answer === "clear") {
      void act(async () => {
        for (const r of queued) await api.unqueue(r.id); // the queue first: nothing starts after the stop
        return api.stopRun(id);
      }).then(() => loadRuns());
    }
  };
  dialog.returnValue = "";
  dialog.showModal();
}

function showQueue(): void {
  clearStaleMessage();
  const q = store.get("queue");
  const list = $("queue");
  const runs = q?.data ?? [];
  $("queue-empty").hidden = runs.length > 0;
  list.replaceChildren(
    ...runs.map((r, k) => {
      const li = document.createElement("li");
      const what = r.wires.find((w) => w.controller !== "off");
      li.append(
        document.createTextNode(`run ${r.id}: ${what ? wireProgramText(what) : r.controller}${k === 0 ? " — next" : ""} `),
        button(
          "Remove",
          () => void act(() => api.unqueue(r.id)).then(() => loadRuns()),
          `Remove run ${r.id} from the queue`,
        ),
      );
      return li;
    }),
  );
}

/** The record's run and what it was drawn for. */
const record = { run: null as number | null, key: "" };

/** The live run's (else the latest run's) record: each wire's program, its figures once ended,
 * and the gain changes during it (from the run's events). */
function showRecord(): void {
  const runs = store.get("runs");
  const live = store.get("health")?.run_id ?? null;
  // A run opened from the table, else the live run, else the newest that ran (not one taken out
  // of the queue before it started).
  const opened = store.get("viewing")?.run.id;
  const run =
    runs.find((r) => r.id === opened) ??
    runs.find((r) => r.id === live) ??
    runs.find((r) => r.state !== "queued" && r.started_s != null);
  const el = $("run-wires");
  el.dataset.run = run ? String(run.id) : "";
  el.dataset.state = run?.state ?? "";
  const state = $("run-state");
  const h = store.get("health");
  // The runs list can lag the health: a run it still lists as running while the rig is tripped
  // with no run going ended at the trip (no run starts while tripped); said so until the next list.
  const ended = run?.state === "running" && h?.safety.tripped === true && h.run_id == null;
  state.textContent = run
    ? ended
      ? runStateText({ ...run, state: "tripped", reason: h?.safety.reason ?? run.reason })
      : runStateText(run)
    : "";
  state.dataset.state = ended ? "tripped" : (run?.state ?? "");
  listItems(el, run ? runRecordLines(figuresMeaningful(run) ? run : { ...run, metrics: null }) : []);
  const key = run ? `${run.id} ${run.state}` : "";
  if (key !== record.key) {
    record.key = key;
    record.run = run?.id ?? null;
    void loadGainChanges();
  }
}

/** The loop applied gains during run `runId` (its gains_applied event). */
export function onRunGainsApplied(runId: number | null): void {
  if (runId === null || runId !== record.run) return;
  void loadGainChanges();
}

/** The record's gain changes, read from the run's events (at a change, at its end): GET
 * /api/runs/{id}/events includes the events the writer has not flushed yet, so one read has
 * every change announced before it. */
export async function loadGainChanges(): Promise<void> {
  const id = record.run;
  const el = $("run-gains");
  if (id === null) return listItems(el, []);
  const run = store.get("runs").find((r) => r.id === id);
  try {
    const events = await api.runEvents(id);
    if (record.run !== id) return;
    listItems(el, gainChanges(run?.gains, events.data));
  } catch {
    /* the offline banner says it */
  }
}

/** The lease's life when this panel took it (s): its lapse is said with it. */
let leaseS: number | null = null;
let checkingLapse = false;

/** This tab keeps a lease token the server no longer holds as its lease (it lapsed: no change
 * for the lease's time; another client may have taken it since): asked once more (a reading
 * begun before the token was kept can answer late), then forgotten and said in words. */
async function checkLapse(h: Health): Promise<void> {
  const kept = lease();
  if (kept === null || h.lease?.yours === true || checkingLapse) return;
  checkingLapse = true;
  try {
    const now = await api.health();
    if (lease() !== kept || now.lease?.yours === true) return;
    setLease(null);
    const after = leaseS === null ? "" : ` after ${Math.round(leaseS)} s without a change`;
    const other = now.lease ? ` ${now.lease.holder} holds it now.` : " Take control again to operate.";
    say(`Your control lapsed${after}.${other}`);
    store.set("health", now);
  } catch {
    /* the offline banner says it; asked again at the next health */
  } finally {
    checkingLapse = false;
  }
}

function showHealth(): void {
  const h = store.get("health");
  if (!h) return;
  void checkLapse(h);
  const mine = lease() !== null && h.lease?.yours === true;
  buttonEl("take").textContent = mine ? "Release control" : "Take control";
  const run = h.run_id ? store.get("runs").find((r) => r.id === h.run_id) : undefined;
  $("progress").textContent = h.run_id
    ? run
      ? run.state === "planning"
        ? planningText(run.id, run.plan, Date.now() / 1000)
        : runProgressText(run, h.latest, clockSpeed(h))
      : `Run ${h.run_id} is running.`
    : "No run.";
}

export function mountRun(): void {
  buttonEl("start").disabled = true;
  $("start").onclick = () => void start();
  $("stop").onclick = stop;
  $("reset").onclick = () => void act(() => api.reset()).then(() => loadHealth());
  const name = input("holder");
  name.value = localStorage.getItem(HOLDER_KEY) ?? "";
  name.addEventListener("change", () => localStorage.setItem(HOLDER_KEY, name.value.trim()));
  $("take").onclick = () => {
    if (lease()) {
      void act(() => api.releaseLease()).then(() => setLease(null)).then(() => loadHealth());
      return;
    }
    const who = holderName();
    if (who === null) {
      showError("type your name first: the others watching see who holds control");
      name.focus();
      return;
    }
    void act(() => api.takeLease(who)).then((l) => {
      if (l) {
        setLease(l.token);
        leaseS = l.expires_in_s;
      }
      void loadHealth();
    });
  };
  store.on("selected", (t) => (buttonEl("start").disabled = t === null));
  store.on("trajectories", showWirePrograms);
  store.on("rig", showWirePrograms);
  store.on("queue", showQueue);
  store.on("runs", showRecord);
  store.on("viewing", showRecord);
  store.on("health", () => {
    showHealth();
    showRecord();
    clearStaleMessage();
  });
  // No timer renews the lease: only the operator's own changes do (the server renews it at each),
  // so it lapses lease_s after their last change, as the other clients' banner says.
}
