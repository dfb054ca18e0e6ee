/** The Joints section's figures of a finished joint run: the one opened from the runs table,
 * else the newest joint run that has figures. Per joint its RMS angle error, switches, energy
 * and peak temperature, and above them its warnings (a joint that never moved, an RMS angle
 * error over 2°: backend/instrument/joint_tables.py), in words and styled as warnings. */
import type { Run } from "../api";
import { $, listItems, warningItem } from "../dom";
import { jointFigures } from "../logic/jointfigures";
import { store } from "../store";

function figuresRun(): Run | undefined {
  const opened = store.get("viewing")?.run;
  const has = (r: Run | undefined): boolean => r?.joint_run != null && jointFigures(r.metrics).length > 0;
  if (opened?.joint_run != null) {
    const listed = store.get("runs").find((r) => r.id === opened.id);
    return has(listed) ? listed : has(opened) ? opened : undefined;
  }
  return store.get("runs").find(has);
}

function show(): void {
  const box = $("joint-figures");
  const run = figuresRun();
  box.dataset.run = run ? String(run.id) : "";
  if (run === undefined) {
    box.hidden = true;
    return;
  }
  const figs = jointFigures(run.metrics);
  $("joint-figures-title").textContent = `Joint run ${run.id}'s figures (${run.state})`;
  $("joint-warnings").replaceChildren(...figs.flatMap((f) => f.warnings).map(warningItem));
  listItems($("joint-figures-list"), figs.map((f) => f.text));
  box.hidden = false;
}

export function mountJointFigures(): void {
  store.on("runs", show);
  store.on("viewing", show);
}
