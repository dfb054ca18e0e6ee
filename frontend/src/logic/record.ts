/** The run record's gain changes: each gains_applied event of the run (GET /api/runs/{id}/events)
 * against the gains in force before it, as "t = 12.3 s: Kp 60 (was 55)". */
import { GAIN_FIELDS } from "./gains";
import { fields as record } from "./json";

type Gains = Map<string, number>;

function gains(x: unknown): Gains {
  const out: Gains = new Map();
  for (const [k, v] of record(x)) if (typeof v === "number") out.set(k, v);
  return out;
}

const LABELS = new Map<string, string>(GAIN_FIELDS.map((f) => [f.key, f.label]));
const num = (v: number): string => String(Number(v.toPrecision(6)));

/** `start`: the run's start gains ({paper, model}); `events`: its events in order. */
export function gainChanges(start: unknown, events: unknown[]): string[] {
  const s = record(start);
  const now = { paper: gains(s.get("paper")), model: gains(s.get("model")) };
  const perWire = new Map<number, { paper: Gains; model: Gains }>();
  const lines: string[] = [];
  for (const raw of events) {
    const e = record(raw);
    if (e.get("kind") !== "gains_applied") continue;
    const wire = e.get("wire");
    const t = e.get("run_t_s");
    let before = now;
    if (typeof wire === "number") {
      before = perWire.get(wire) ?? { paper: new Map(now.paper), model: new Map(now.model) };
      perWire.set(wire, before);
    }
    const changes: string[] = [];
    for (const kind of ["paper", "model"] as const) {
      for (const [k, v] of gains(e.get(kind))) {
        const was = before[kind].get(k);
        if (was !== undefined && was !== v) {
          const name = kind === "paper" ? (LABELS.get(k) ?? k) : `model ${k}`;
          changes.push(`${name} ${num(v)} (was ${num(was)})`);
        }
        before[kind].set(k, v);
      }
    }
    if (changes.length === 0) continue;
    const when = typeof t === "number" ? `t = ${t.toFixed(1)} s` : "t = ?";
    lines.push(`${when}: ${typeof wire === "number" ? `wire ${wire}: ` : ""}${changes.join(", ")}`);
  }
  return lines;
}
