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

/** The readouts' groups for these wires (made again only when the wires change). */
function groups(n: number): void {
  const names = store.get("rig")?.wire_names;
  const key = `${n}:${names?.join("\n") ?? ""}`;
  if (box.dataset.wires === key) return;
  box.dataset.wires = key;
  box.replaceChildren(
    ...Array.from({ length: n }, (_, k) => {
      const g = document.createElement("div");
      g.className = "readout-wire";
      g.setAttribute("role", "group");
      const name = names?.[k] && names[k] !== `wire ${k}` ? `wire ${k} (${names[k]})` : `wire ${k}`;
      g.setAttribute("aria-label", `${name} readouts`);
      g.append(
        indicator(`${name} temperature`, "—", "temperature"),
        indicator(`${name} width`, "—", "width"),
        indicator(`${name} strain`, "—", "strain"),
        indicator(`${name} stress`, "—", "stress"),
      );
      return g;
    }),
  );
}

/** The readouts from the newest samples (their text changed in place). */
export function showReadouts(live: SeriesStore, stress: StressStore): void {
  if (!box) return;
  groups(live.cols.wires.length);
  live.cols.wires.forEach((w, k) => {
    const g = box.children[k];
    if (!g) return;
    const values: Record<string, string> = {
      temperature: fmt(last(w.meas), 1, "°C"),
      width: fmt(last(w.width), 1, "ms"),
      strain: fmt(last(w.strainMeas) ?? last(w.strainModel), 4, ""),
      stress: fmt(last(stress.sigma[k] ?? []), 0, "MPa"),
    };
    for (const o of g.querySelectorAll<HTMLElement>(".readout")) {
      const out = o.querySelector("output");
      const v = values[o.dataset.quantity ?? ""];
      if (out && v !== undefined && out.textContent !== v) out.textContent = v;
    }
  });
}

/** The readouts' box, before the first plot. */
export function mountReadouts(before: HTMLElement): void {
  box = document.createElement("div");
  box.id = "readouts";
  box.className = "readouts";
  box.setAttribute("aria-label", "Live readouts");
  before.before(box);
}
