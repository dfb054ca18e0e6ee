/** The Trajectory section: the file input (or a dropped file), the list of uploaded ones (the
 * selected one is what Start runs), and the polynomial editor with its preview: a refused
 * polynomial is drawn with its problems marked and every problem listed. */
import { api, type Trajectory } from "../api";
import { $, act, input, listItems, message, select } from "../dom";
import { limitCurves } from "../logic/limits";
import { type PolyForm, type PolySpec, polynomialSpec } from "../logic/poly";
import { panelWords, polynomialSamples, trajectoryProblems } from "../logic/problems";
import { PreviewPlot } from "../plots";
import { loadTrajectories, store } from "../store";

let preview: PreviewPlot;

/** Draw t, T between the limits with the samples that break a rule marked; the problems in words. */
function showPreview(t: number[], T: number[], allowFast: boolean): string[] {
  const rig = store.get("rig");
  if (!rig || T.length === 0) return [];
  const { upper, lower } = limitCurves(t, T, rig);
  const problems = trajectoryProblems(t, T, rig, allowFast);
  preview.show(t, T, upper, lower, problems.marks);
  return problems.lines;
}

function choose(traj: Trajectory): void {
  store.set("selected", traj);
  showPreview(traj.preview.t_s, traj.preview.T_C, true);
}

function showSelected(traj: Trajectory | null): void {
  $("selected").textContent = traj ? `${traj.name ?? traj.kind} (#${traj.id}, ${traj.duration_s} s)` : "none";
  if (traj) select("trajectories").value = String(traj.id);
}

function showList(): void {
  const sel = select("trajectories");
  const selected = store.get("selected");
  // Until one is chosen the list shows a placeholder, so what it shows is what is selected
  // (choosing the shown first trajectory would otherwise fire no change).
  const none = new Option("choose a trajectory…", "");
  none.disabled = true;
  sel.replaceChildren(
    ...(selected ? [] : [none]),
    ...store.get("trajectories").map((t) => new Option(`#${t.id} ${t.name ?? t.kind} (${t.duration_s} s)`, String(t.id))),
  );
  sel.value = selected ? String(selected.id) : "";
}

async function upload(file: File): Promise<void> {
  const traj = await act(() => api.uploadTrajectory(file));
  if (traj) {
    await loadTrajectories();
    choose(traj);
  }
}

function polyForm(): PolyForm {
  return {
    coefficients: input("poly-coefs").value,
    duration_s: input("poly-duration").value,
    sample_s: input("poly-sample").value,
    variable: select("poly-variable").value === "strain" ? "strain" : "temperature",
    name: "polynomial (editor)",
    allow_fast: input("poly-fast").checked,
  };
}

/** Check the editor's polynomial: the form, every rule on its samples (temperature), then the
 * server's own check (it knows the strain model). Resolves to the spec when it may be used. */
const MAX_LOCAL_SAMPLES = 200_000;

async function polyPreview(): Promise<PolySpec | null> {
  const spec = polynomialSpec(polyForm());
  const errors = $("poly-errors");
  if (!spec.ok) {
    listItems(errors, spec.errors);
    return null;
  }
  const allowFast = spec.value.allow_fast === true;
  let local: string[] = [];
  // Sampled here only when that is cheap (1e12 s at 2 s hung the page); the server refuses
  // a duration over its limit in words.
  if (spec.value.variable === "temperature" && spec.value.duration_s / spec.value.sample_s <= MAX_LOCAL_SAMPLES) {
    const { t, T } = polynomialSamples(spec.value);
    local = showPreview(t, T, allowFast);
  }
  try {
    const p = await api.preview(spec.value);
    listItems(errors, [...showPreview(p.preview.t_s, p.preview.T_C, allowFast), ...p.warnings.map(panelWords)]);
    return spec.value;
  } catch (err) {
    listItems(errors, local.length ? local : [panelWords(message(err))]);
    return null;
  }
}

export function mountTrajectory(): void {
  preview = new PreviewPlot($("preview"));
  const file = input("trajfile");
  file.addEventListener("change", () => {
    const f = file.files?.[0];
    if (f) void upload(f).finally(() => (file.value = "")); // the same file again is a new upload
  });
  const drop = $("drop");
  drop.addEventListener("dragover", (e) => {
    e.preventDefault();
    drop.classList.add("over");
  });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    const f = e.dataTransfer?.files[0];
    if (f) void upload(f);
  });
  select("trajectories").addEventListener("change", () => {
    const t = store.get("trajectories").find((x) => String(x.id) === select("trajectories").value);
    if (t) void act(() => api.trajectory(t.id)).then((full) => full && choose(full));
  });
  $("poly-preview").onclick = () => void polyPreview();
  $("poly-upload").onclick = async () => {
    const spec = await polyPreview();
    if (!spec) return;
    const traj = await act(() => api.createTrajectory(spec));
    if (traj) {
      await loadTrajectories();
      choose(traj);
    }
  };
  store.on("trajectories", showList);
  store.on("selected", (t) => {
    showSelected(t);
    showList();
  });
}

/** The preview's contents (window.__smalab.plot("preview")). */
export function previewData(): ReturnType<PreviewPlot["data"]> {
  return preview.data();
}
