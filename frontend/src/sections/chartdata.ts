/** The charts' text alternative: a disclosure (a button and the region it shows) under the plots with every series' current value
 * and a table view of one plot's data (thinned to 200 rows), read from what the plots draw. It
 * is refreshed once a second while open, and says nothing aloud (not a live region). */
import { $, buttonEl, select } from "../dom";
import { currentValues, tableRows } from "../logic/chartdata";
import { plotData } from "./plots";

const PLOTS = { temp: "Temperature", width: "Pulse width", strain: "Strain", stress: "Stress" } as const;
type Which = keyof typeof PLOTS;
const isWhich = (v: string): v is Which => v in PLOTS;

function showValues(): void {
  const list = $("chart-values");
  list.replaceChildren(
    ...(Object.keys(PLOTS) as Which[]).flatMap((w) => {
      const li = document.createElement("li");
      li.textContent = `${PLOTS[w]} — ${currentValues(plotData(w)).join("; ")}`;
      return [li];
    }),
  );
}

function showTable(): void {
  const v = select("chart-data-plot").value;
  if (!isWhich(v)) return;
  const t = tableRows(plotData(v));
  const table = $("chart-table");
  const head = document.createElement("tr");
  head.append(
    ...t.header.map((h) => {
      const th = document.createElement("th");
      th.scope = "col";
      th.textContent = h;
      return th;
    }),
  );
  table.querySelector("thead")?.replaceChildren(head);
  table.querySelector("tbody")?.replaceChildren(
    ...t.rows.map((r) => {
      const tr = document.createElement("tr");
      tr.append(
        ...r.map((c) => {
          const td = document.createElement("td");
          td.textContent = c;
          return td;
        }),
      );
      return tr;
    }),
  );
  $("chart-table-note").textContent =
    t.total === 0
      ? `${PLOTS[v]}: nothing plotted yet.`
      : `${PLOTS[v]}: ${t.rows.length} of ${t.total} plotted rows${t.every > 1 ? ` (every ${t.every}th, and the last)` : ""}.`;
}

function refresh(): void {
  if ($("chart-data").hidden) return;
  showValues();
  showTable();
}

export function mountChartData(): void {
  const toggle = buttonEl("chart-data-toggle");
  toggle.onclick = () => {
    const open = toggle.getAttribute("aria-expanded") !== "true";
    toggle.setAttribute("aria-expanded", String(open));
    $("chart-data").hidden = !open;
    refresh();
  };
  select("chart-data-plot").addEventListener("change", refresh);
  setInterval(refresh, 1000);
}
