/** The note box: the operator's note on the run the plots show, at the cursor a click pinned,
 * else at the timeline's time (a stored run), else now (the newest row); the result says which.
 * Not at a hover: that is gone once the mouse reaches the button. Stored with the run's events
 * and in its file (POST /api/runs/{id}/notes); shown as a marker at once. */
import { api } from "../api";
import { clearError, showError } from "../dom";
import { store } from "../store";
import { liveTime, liveToRunTime } from "./plotlive";
import { pinnedTime, shownRun } from "./plots";
import { addLiveMarker, addViewMarker } from "./plotstate";
import { timelineTime } from "./timeline";

const MAX_CHARS = 2000; // the API's limit (NoteCreate.text)

/** The time a note goes at (s, the plots' axis) and which time that is, in words. */
function noteTime(): { t: number; which: string } | null {
  const pinned = pinnedTime();
  if (pinned !== null) return { t: Math.max(0, pinned), which: "the pinned cursor" };
  if (store.get("viewing") !== null) return { t: Math.max(0, timelineTime() ?? 0), which: "the timeline's time" };
  const now = liveTime();
  return now === null ? null : { t: now, which: "now" };
}

async function addNote(input: HTMLInputElement, said: HTMLElement): Promise<void> {
  const text = input.value.trim();
  const rid = shownRun();
  const at = noteTime();
  if (!text) {
    said.textContent = "Write the note first.";
    return;
  }
  if (rid === null || at === null) {
    said.textContent = "No run on the plots to note: start one, or open a stored run.";
    return;
  }
  const t = at.t;
  try {
    const viewing = store.get("viewing")?.run.id === rid;
    const runT = viewing ? t : await liveToRunTime(t);
    const note = await api.addNote(rid, { t_s: Math.max(0, Math.round(runT * 1000) / 1000), text });
    clearError();
    // The marker at the plot's time of the note (the live axis may start after the run did).
    const marker = { t: viewing ? note.run_t_s : t + (note.run_t_s - runT), kind: "note" as const, text: `note: ${note.text}` };
    if (viewing) addViewMarker(marker);
    else addLiveMarker(marker);
    input.value = "";
    said.textContent = `Note added to run ${rid} at ${note.run_t_s.toFixed(2)} s (${at.which}).`;
  } catch (err) {
    said.textContent = "";
    showError(err);
  }
}

export function mountNotes(after: HTMLElement): void {
  const box = document.createElement("form");
  box.id = "note-box";
  box.className = "buttons note-box";
  box.autocomplete = "off";
  const label = document.createElement("label");
  label.className = "inline";
  label.textContent = "Note on the plots ";
  const input = document.createElement("input");
  input.id = "note-text";
  input.maxLength = MAX_CHARS;
  input.placeholder = "at the pinned cursor (click a plot), else the timeline's time, else now";
  label.append(input);
  const add = document.createElement("button");
  add.type = "submit";
  add.textContent = "Add note";
  const said = document.createElement("span");
  said.id = "note-said";
  said.setAttribute("aria-live", "polite");
  box.append(label, add, said);
  box.addEventListener("submit", (e) => {
    e.preventDefault();
    void addNote(input, said);
  });
  after.after(box);
}
