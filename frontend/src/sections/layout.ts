/** "Plot layout": show or hide each plot, move it up or down, set its height; saved in the
 * browser (localStorage) and restored at the next load. */
import {
  DEFAULT_HEIGHT_PX,
  type Layout,
  moved,
  parseLayout,
  withHeight,
  withShown,
} from "../logic/layout";
import { PLOT_NAMES, type PlotName, type Plots } from "../plots";

const KEY = "smalab.plotLayout";
const HEIGHTS = [150, 200, 300, 400]; // px
export const PLOT_TITLES: Record<PlotName, string> = {
  temp: "Temperature",
  error: "Tracking error",
  width: "Pulse width",
  strain: "Strain",
  stress: "Stress",
};

function load(): Layout<PlotName> {
  try {
    return parseLayout(localStorage.getItem(KEY), PLOT_NAMES);
  } catch {
    return parseLayout(null, PLOT_NAMES); // storage refused (a private window): the default
  }
}

function save(layout: Layout<PlotName>): void {
  try {
    localStorage.setItem(KEY, JSON.stringify(layout));
  } catch {
    /* not kept: the layout still applies now */
  }
}

export function mountLayout(plots: Plots, els: Record<PlotName, HTMLElement>, toolbar: HTMLElement): void {
  const anchor = els.stress.nextElementSibling; // the plots go back before what followed them
  const parent = els.stress.parentElement;
  let layout = load();
  const box = document.createElement("details");
  box.id = "plot-layout";
  const summary = document.createElement("summary");
  summary.textContent = "Plot layout";
  const list = document.createElement("ul");
  list.className = "plot-layout";
  box.append(summary, list);
  // Closed: the list not laid out at all (chromium gives a closed details' content boxes).
  list.hidden = true;
  box.addEventListener("toggle", () => (list.hidden = !box.open));
  toolbar.after(box);

  const apply = (): void => {
    for (const name of layout.order) {
      const el = els[name];
      if (parent) parent.insertBefore(el, anchor);
      el.hidden = layout.hidden.includes(name);
      plots.setHeight(name, layout.heights[name] ?? DEFAULT_HEIGHT_PX);
    }
    plots.resize();
    render();
  };
  const change = (next: Layout<PlotName>): void => {
    layout = next;
    save(layout);
    apply();
  };
  const render = (): void => {
    list.replaceChildren(
      ...layout.order.map((name, i) => {
        const title = PLOT_TITLES[name];
        const li = document.createElement("li");
        const show = document.createElement("input");
        show.type = "checkbox";
        show.checked = !layout.hidden.includes(name);
        show.addEventListener("change", () => change(withShown(layout, name, show.checked)));
        const label = document.createElement("label");
        label.className = "inline";
        label.append(show, ` Show ${title}`);
        const up = document.createElement("button");
        up.type = "button";
        up.textContent = "↑";
        up.setAttribute("aria-label", `Move ${title} up`);
        up.disabled = i === 0;
        up.addEventListener("click", () => change(moved(layout, name, -1)));
        const down = document.createElement("button");
        down.type = "button";
        down.textContent = "↓";
        down.setAttribute("aria-label", `Move ${title} down`);
        down.disabled = i === layout.order.length - 1;
        down.addEventListener("click", () => change(moved(layout, name, 1)));
        const height = document.createElement("select");
        height.setAttribute("aria-label", `${title} height`);
        const now = layout.heights[name] ?? DEFAULT_HEIGHT_PX;
        for (const px of [...new Set([...HEIGHTS, now])].sort((a, b) => a - b)) {
          const o = document.createElement("option");
          o.value = String(px);
          o.textContent = `${px} px`;
          o.selected = px === now;
          height.append(o);
        }
        height.addEventListener("change", () => change(withHeight(layout, name, Number(height.value))));
        li.append(label, up, down, height);
        return li;
      }),
    );
  };
  apply();
}
