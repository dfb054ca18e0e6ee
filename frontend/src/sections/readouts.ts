/** Big live readouts per wire, like a front panel's indicators: temperature (°C), pulse
 * width (ms), strain (the encoder's, else the model's) and stress (MPa, force sensing). */
import type { SeriesStore } from "../logic/series";
import type { StressStore } from "../logic/stress";
import { store } from "../store";

type V = number | null | undefined;

let box: HTMLElement;

function last(a: V[]): number | null {
  for (let i = a.length - 1; i >= 0 && i >= a.length - 50; i--) {
    const v = a[i];
    if (typeof v === "number" && Number.isFinite(v)) return v;
  }
  return null;
}

function fmt(v: number | null, digits: number, unit: string): string {
  return v === null ? "—" : `${v.toFixed(digits)}${unit ? ` ${unit}` : ""}`;
}

function indicator(label: string, value: string, name: string): HTMLElement {
  const d = document.createElement("div");
  d.className = "readout";
  d.dataset.quantity = name;
  const l = document.createElement("span");
  l.className = "readout-label";
  l.textContent = label;
  const o = document.createElement("output");
  o.className = "readout-value";
  o.textContent = value;
  o.setAttribute("aria-label", label);
  d.append(l, o);
  return d;
}

/** Redraw the readouts from the newest samples. */
export function showReadouts(live: SeriesStore, stress: StressStore): void {
  if (!box) return;
  const names = store.get("rig")?.wire_names;
  const groups = live.cols.wires.map((w, k) => {
    const g = document.createElement("div");
    g.className = "readout-wire";
    g.setAttribute("role", "group");
    const name = names?.[k] && names[k] !== `wire ${k}` ? `wire ${k} (${names[k]})` : `wire ${k}`;
    g.setAttribute("aria-label", `${name} readouts`);
    const strain = last(w.strainMeas) ?? last(w.strainModel);
    g.append(
      indicator(`${name} temperature`, fmt(last(w.meas), 1, "°C"), "temperature"),
      indicator(`${name} width`, fmt(last(w.width), 1, "ms"), "width"),
      indicator(`${name} strain`, fmt(strain, 4, ""), "strain"),
      indicator(`${name} stress`, fmt(last(stress.sigma[k] ?? []), 0, "MPa"), "stress"),
    );
    return g;
  });
  box.replaceChildren(...groups);
}

/** The readouts' box, before the first plot. */
export function mountReadouts(before: HTMLElement): void {
  box = document.createElement("div");
  box.id = "readouts";
  box.className = "readouts";
  box.setAttribute("aria-label", "Live readouts");
  before.before(box);
}
