/** The Gains section (every wire): the paper's controller (Kp, KD, KI, KT and the width rules)
 * and the model controller's, showing the gains in force; an edit applies when committed
 * (Enter, or leaving the field); each field's range is the API's.
 * What is in force comes from the loop's gains_applied events (not a poll). Presets: the
 * paper's and the user's own (saved in the browser). */
import { api } from "../api";
import { $, act, input, select, showError } from "../dom";
import {
  GAIN_FIELDS,
  type GainField,
  MODEL_GAIN_FIELDS,
  PAPER_PRESET,
  type PaperGainKey,
  type PaperGains,
  parseGain,
  parsePresets,
} from "../logic/gains";
import { gainsEventSeen, loadGains, store } from "../store";

const PRESETS_KEY = "smalab.presets";

/** The paper's gains out of an event's payload (null if one is missing). */
export function paperGainsOf(g: Record<string, number>): PaperGains | null {
  const out: Partial<Record<PaperGainKey, number>> = {};
  for (const f of GAIN_FIELDS) {
    const v = g[f.key];
    if (typeof v !== "number") return null;
    out[f.key] = v;
  }
  const full = { ...PAPER_PRESET, ...out };
  return full;
}

type Controller = "paper" | "model";
const idOf = (controller: Controller, key: string): string =>
  controller === "paper" ? `gain-${key}` : `gain-model-${key}`;

function showValues(controller: Controller, fieldsOf: GainField<string>[], g: Record<string, number> | null): void {
  if (!g) return;
  for (const f of fieldsOf) {
    const inp = input(idOf(controller, f.key));
    const v = g[f.key];
    if (document.activeElement !== inp && v !== undefined) inp.value = String(v);
  }
}

const showGains = (g: PaperGains | null): void => showValues("paper", GAIN_FIELDS, g);
const showModelGains = (g: Record<string, number> | null): void => showValues("model", MODEL_GAIN_FIELDS, g);

/** The value in force of a field (null: not known yet). */
function inForce(controller: Controller, key: string): number | null {
  const g: Record<string, number> | null = controller === "paper" ? store.get("gains") : store.get("modelGains");
  return g?.[key] ?? null;
}

/** Say next to the field why its value was refused (aria-invalid, the range), or clear that. */
function markField(inp: HTMLInputElement, why: string | null): void {
  const said = document.getElementById(`${inp.id}-why`);
  if (why === null) inp.removeAttribute("aria-invalid");
  else inp.setAttribute("aria-invalid", "true");
  if (said) said.textContent = why ?? "";
}

async function commitGain(controller: Controller, field: GainField<string>, inp: HTMLInputElement): Promise<void> {
  const asked = inp.value.trim();
  const parsed = parseGain(field, asked);
  if (!parsed.ok) {
    const now = inForce(controller, field.key);
    const kept = now === null ? "" : `; ${field.label} stays ${now}`;
    const range = `${field.min} to ${field.max} ${field.unit}`;
    const why = parsed.error.includes(range) || parsed.error.includes("between") ? parsed.error : `${parsed.error} (${range})`;
    markField(inp, `${why}: "${asked}" was not applied${kept}.`);
    showError(parsed.error);
    // The field back to the value in force (it no longer has the focus after Enter).
    if (now !== null) inp.value = String(now);
    return;
  }
  markField(inp, null);
  // The answer is what was asked; the gains_applied event says when it is in force.
  const change = { [field.key]: parsed.value };
  await act(() => api.patchGains(controller === "paper" ? { paper: change } : { model: change }));
}

function buildGains(): void {
  const form = $("gains");
  form.replaceChildren();
  const group = (controller: Controller, fieldsOf: GainField<string>[]): void => {
    if (controller === "model") {
      const h = document.createElement("h3");
      h.textContent = "Model controller";
      form.append(h);
    }
    for (const f of fieldsOf) field(controller, f);
  };
  const field = (controller: Controller, f: GainField<string>): void => {
    const id = idOf(controller, f.key);
    const label = document.createElement("label");
    const name = document.createElement("span");
    name.textContent = f.label;
    const inp = document.createElement("input");
    inp.id = id;
    inp.inputMode = "decimal";
    inp.setAttribute("aria-label", f.label);
    const unit = document.createElement("small");
    unit.textContent = f.unit;
    const why = document.createElement("small");
    why.id = `${id}-why`;
    why.className = "gain-why";
    why.setAttribute("aria-live", "polite");
    inp.setAttribute("aria-describedby", why.id);
    label.htmlFor = id;
    label.append(name, inp, unit, why);
    form.append(label);
    inp.title = `${f.min} to ${f.max} ${f.unit}`;
    // `change` fires when an edit is committed: Enter, or leaving the field.
    inp.addEventListener("change", () => void commitGain(controller, f, inp));
    inp.addEventListener("keydown", (e) => {
      if (e.key === "Enter") {
        e.preventDefault();
        inp.blur();
      }
    });
  };
  group("paper", GAIN_FIELDS);
  group("model", MODEL_GAIN_FIELDS);
  form.addEventListener("submit", (e) => e.preventDefault());
}

function presets(): { name: string; gains: PaperGains }[] {
  return [{ name: "paper", gains: PAPER_PRESET }, ...parsePresets(localStorage.getItem(PRESETS_KEY))];
}

function showPresets(): void {
  select("presets").replaceChildren(...presets().map((p) => new Option(p.name, p.name)));
}

/** The loop's gains_applied: every wire's (wire null) are the form's. */
export function onGainsApplied(data: {
  paper: Record<string, number>;
  model: Record<string, number>;
  wire: number | null;
}): void {
  if (data.wire !== null) return;
  gainsEventSeen();
  const g = paperGainsOf(data.paper);
  store.set("modelGains", data.model);
  if (g) store.set("gains", g);
  else void loadGains();
}

export function mountGains(): void {
  buildGains();
  showPresets();
  store.on("gains", showGains);
  store.on("modelGains", showModelGains);
  $("preset-load").onclick = () => {
    const p = presets().find((x) => x.name === select("presets").value);
    if (p) void act(() => api.patchGains({ paper: p.gains }));
  };
  // The preset's name in a field beside the button (not a prompt(), which blocks the page).
  const save = $("preset-save");
  const nameInput = document.createElement("input");
  nameInput.id = "preset-name";
  nameInput.maxLength = 80;
  nameInput.setAttribute("aria-label", "Gains preset name");
  nameInput.placeholder = "name of the new preset";
  const said = document.createElement("small");
  said.id = "preset-said";
  said.setAttribute("aria-live", "polite");
  save.before(nameInput);
  save.after(said);
  save.onclick = () => {
    const name = nameInput.value.trim();
    if (!name) {
      said.textContent = "Name the preset first.";
      nameInput.focus();
      return;
    }
    said.textContent = `Saved preset "${name}".`;
    nameInput.value = "";
    const gains = Object.fromEntries(GAIN_FIELDS.map((f) => [f.key, Number(input(`gain-${f.key}`).value)]));
    const saved = parsePresets(localStorage.getItem(PRESETS_KEY)).filter((p) => p.name !== name);
    localStorage.setItem(PRESETS_KEY, JSON.stringify([...saved, { name, gains }]));
    showPresets();
  };
}
