/** The plots' layout the user arranges: their order, which are hidden, their heights (px);
 * kept in the browser (localStorage) as JSON and read back checked (anything unknown or out
 * of range falls back to the default, a plot missing from a saved order is added at its end). */

export const MIN_HEIGHT_PX = 120;
export const MAX_HEIGHT_PX = 600;
export const DEFAULT_HEIGHT_PX = 200;

export interface Layout<N extends string> {
  order: N[];
  hidden: N[];
  heights: Partial<Record<N, number>>;
}

export function defaultLayout<N extends string>(names: readonly N[]): Layout<N> {
  return { order: [...names], hidden: [], heights: {} };
}

/** A saved layout (JSON text, or null) checked against the plots there are. */
export function parseLayout<N extends string>(text: string | null, names: readonly N[]): Layout<N> {
  const fallback = defaultLayout(names);
  if (text === null) return fallback;
  let raw: unknown;
  try {
    raw = JSON.parse(text);
  } catch {
    return fallback;
  }
  if (raw === null || typeof raw !== "object") return fallback;
  const r = raw as Record<string, unknown>;
  const known = (v: unknown): v is N => typeof v === "string" && (names as readonly string[]).includes(v);
  const list = (v: unknown): N[] => (Array.isArray(v) ? [...new Set(v.filter(known))] : []);
  const order = list(r["order"]);
  for (const n of names) if (!order.includes(n)) order.push(n);
  const heights: Partial<Record<N, number>> = {};
  const h = r["heights"];
  if (h !== null && typeof h === "object") {
    for (const [k, v] of Object.entries(h as Record<string, unknown>)) {
      if (known(k) && typeof v === "number" && Number.isFinite(v)) heights[k] = clampHeight(v);
    }
  }
  return { order, hidden: list(r["hidden"]), heights };
}

export function clampHeight(px: number): number {
  return Math.round(Math.min(MAX_HEIGHT_PX, Math.max(MIN_HEIGHT_PX, px)));
}

/** The layout with `name` moved `by` places (-1: up), kept within the list. */
export function moved<N extends string>(layout: Layout<N>, name: N, by: number): Layout<N> {
  const order = layout.order.filter((n) => n !== name);
  const at = Math.min(order.length, Math.max(0, layout.order.indexOf(name) + by));
  order.splice(at, 0, name);
  return { ...layout, order };
}

export function withShown<N extends string>(layout: Layout<N>, name: N, shown: boolean): Layout<N> {
  const hidden = layout.hidden.filter((n) => n !== name);
  return { ...layout, hidden: shown ? hidden : [...hidden, name] };
}

export function withHeight<N extends string>(layout: Layout<N>, name: N, px: number): Layout<N> {
  return { ...layout, heights: { ...layout.heights, [name]: clampHeight(px) } };
}

export type ThemeChoice = "system" | "light" | "dark";

/** The theme to draw: the choice, or the system's (prefers-color-scheme) for "system". */
export function resolveTheme(choice: string | null, systemDark: boolean): "light" | "dark" {
  if (choice === "light" || choice === "dark") return choice;
  return systemDark ? "dark" : "light";
}
