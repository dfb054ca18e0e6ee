/** The Runs section: every run with its date, programs (trajectory and controller), duration,
 * state, calibration, figures (none where they mean nothing), reason and metadata, searched and
 * filtered by text, state and controller; CSV and HDF5 downloads, "Open run N" (its plots,
 * scrolled to), Replay 3D, and Edit metadata (a dialog whose Save sends a merge patch). */
import { api, type Run } from "../api";
import { $, act, button, input, link, select } from "../dom";
import { runCsvToColumns } from "../logic/csv";
import { fieldsOf, metadataText, patchOf } from "../logic/metadata";
import {
  type RunFilter,
  RUN_CONTROLLERS,
  RUN_STATES,
  controllersOf,
  durationText,
  figuresMeaningful,
  matches,
  runDate,
} from "../logic/runs";
import { wireMetric, wireTrajectoryText } from "../logic/wires";
import { wireLabel } from "../plots";
import { loadRuns, store } from "../store";
import { metaFields } from "./run";

async function openRun(run: Run): Promise<void> {
  const text = await act(() => api.runCsv(run.id));
  if (text === undefined) return;
  store.set("viewing", { run, cols: runCsvToColumns(text), csv: text });
  $("plots").scrollIntoView({ block: "start" }); // where the run now shows
}

/** The runs table's edit: a dialog with the run's fields; Save sends them as a merge patch. */
function editMetadata(run: Run): void {
  const f = fieldsOf(run.metadata);
  for (const k of ["sample", "operator", "tags"] as const) input(`edit-${k}`).value = f[k];
  const notes = $("edit-notes");
  if (notes instanceof HTMLTextAreaElement) notes.value = f.notes;
  $("meta-title").textContent = `Run ${run.id} metadata`;
  const dialog = $("meta-dialog");
  if (!(dialog instanceof HTMLDialogElement)) return;
  dialog.onclose = () => {
    if (dialog.returnValue !== "save") return;
    void act(() => api.patchRun(run.id, patchOf(metaFields("edit"), run.metadata))).then(() => loadRuns());
  };
  dialog.returnValue = "";
  dialog.showModal();
}

/** A runs-table cell with one line per wire ("wire 1: …"), or the one text of a one-wire run. */
function perWireCell(r: Run, text: (wire: number) => string, key?: string): HTMLTableCellElement {
  const td = document.createElement("td");
  if (key) td.dataset.metric = key;
  if (r.wires.length <= 1) {
    td.textContent = text(0);
    return td;
  }
  td.append(
    ...r.wires.map((w) => {
      const line = document.createElement("div");
      line.dataset.wire = String(w.wire);
      line.textContent = `${wireLabel(w.wire, store.get("rig")?.wire_names[w.wire])}: ${text(w.wire)}`;
      return line;
    }),
  );
  return td;
}

const NO_FIGURES = "an open-loop calibration run tracks no reference: no tracking figures";

function readFilter(): RunFilter {
  const state = select("runs-state").value;
  const controller = select("runs-controller").value;
  return {
    text: input("runs-search").value,
    state: RUN_STATES.find((s) => s === state) ?? "",
    controller: RUN_CONTROLLERS.find((c) => c === controller) ?? "",
  };
}

function showRuns(): void {
  const all = store.get("runs");
  const filter = readFilter();
  const runs = all.filter((r) => matches(r, filter));
  $("runs-count").textContent =
    runs.length === all.length ? `${all.length} runs` : `Showing ${runs.length} of ${all.length} runs`;
  $("runs").replaceChildren(
    ...runs.map((r) => {
      const tr = document.createElement("tr");
      tr.dataset.run = String(r.id);
      const text = (c: string, title?: string) => {
        const td = document.createElement("td");
        td.textContent = c;
        if (title) td.title = title;
        return td;
      };
      const trajectory = (w: number) => {
        const p = r.wires[w];
        return p ? wireTrajectoryText(p) : "";
      };
      const controller = (w: number) => r.wires[w]?.controller ?? r.controller;
      const figure = (key: string) =>
        figuresMeaningful(r) ? perWireCell(r, (w) => wireMetric(r, w, key, 3), key) : text("", NO_FIGURES);
      const state = text(r.state);
      state.dataset.state = r.state;
      tr.append(
        text(String(r.id)),
        text(runDate(r), r.start_time ?? undefined),
        r.purpose === "calibration_thermal" ? text("thermal calibration") : perWireCell(r, trajectory),
        text(durationText(r)),
        r.purpose === "calibration_thermal" ? text(controllersOf(r).join(", ")) : perWireCell(r, controller),
        state,
        text(r.calibration_version === null ? "rig file" : `version ${r.calibration_version}`),
        figure("rms_temperature_error_C"),
        figure("rms_strain_error"),
        text(r.reason ?? ""),
        text(metadataText(r.metadata)),
      );
      const actions = document.createElement("td");
      if (r.state !== "queued") {
        actions.append(
          link("CSV", r.links.csv),
          document.createTextNode(" "),
          link("HDF5", r.links.h5),
          document.createTextNode(" "),
          button("Open", () => void openRun(r), `Open run ${r.id}`),
          button(
            "Replay 3D",
            () => void act(() => api.replayAt(r.id, { speed: 5, t_s: 0, paused: false, hold: false })),
            `Replay 3D: run ${r.id}`,
          ),
        );
      }
      actions.append(button("Edit metadata", () => editMetadata(r), `Edit run ${r.id} metadata`));
      tr.append(actions);
      return tr;
    }),
  );
}

export function mountRuns(): void {
  const state = select("runs-state");
  state.append(...RUN_STATES.map((s) => new Option(s, s)));
  const controller = select("runs-controller");
  const named: Record<string, string> = { planned: "planned (a heating plan made first)", "open loop": "open loop (calibration)" };
  controller.append(...RUN_CONTROLLERS.map((c) => new Option(named[c] ?? c, c)));
  for (const id of ["runs-search", "runs-state", "runs-controller"]) $(id).addEventListener("input", showRuns);
  store.on("runs", showRuns);
}
