/** The theme: light or dark, following the system's setting (prefers-color-scheme) unless
 * the user chose one ("Theme" switch, kept in localStorage). The page's colours are CSS
 * variables under html[data-theme]; the plots' canvases are redrawn with them. */
import { type ThemeChoice, resolveTheme } from "../logic/layout";

const KEY = "smalab.theme";

function saved(): string | null {
  try {
    return localStorage.getItem(KEY);
  } catch {
    return null;
  }
}

export function mountTheme(toolbar: HTMLElement, redraw: () => void): void {
  const media = matchMedia("(prefers-color-scheme: dark)");
  const select = document.createElement("select");
  select.id = "theme";
  select.setAttribute("aria-label", "Theme");
  for (const [value, text] of [
    ["system", "theme: system"],
    ["light", "theme: light"],
    ["dark", "theme: dark"],
  ] as [ThemeChoice, string][]) {
    const o = document.createElement("option");
    o.value = value;
    o.textContent = text;
    select.append(o);
  }
  select.value = resolveChoice(saved());
  const apply = (): void => {
    document.documentElement.dataset.theme = resolveTheme(select.value, media.matches);
    redraw();
  };
  select.addEventListener("change", () => {
    try {
      localStorage.setItem(KEY, select.value);
    } catch {
      /* not kept */
    }
    apply();
  });
  media.addEventListener("change", apply);
  toolbar.append(select);
  apply();
}

function resolveChoice(v: string | null): ThemeChoice {
  return v === "light" || v === "dark" ? v : "system";
}
