/** The page's elements by id, small builders for table rows, lists and buttons, and the
 * errors banner (every refusal said in words). */

export function $(id: string): HTMLElement {
  const el = document.getElementById(id);
  if (!el) throw new Error(`the page has no #${id}`);
  return el;
}

function typed<T extends HTMLElement>(id: string, kind: { new (): T; name: string }): T {
  const el = $(id);
  if (!(el instanceof kind)) throw new Error(`#${id} is not a ${kind.name}`);
  return el;
}
export const input = (id: string): HTMLInputElement => typed(id, HTMLInputElement);
export const select = (id: string): HTMLSelectElement => typed(id, HTMLSelectElement);
export const buttonEl = (id: string): HTMLButtonElement => typed(id, HTMLButtonElement);

export function button(text: string, onClick: () => void, label?: string): HTMLButtonElement {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = text;
  if (label) b.setAttribute("aria-label", label);
  b.onclick = onClick;
  return b;
}

export function link(text: string, href: string): HTMLAnchorElement {
  const a = document.createElement("a");
  a.textContent = text;
  a.href = href;
  a.download = "";
  return a;
}

export function cell(tag: "td" | "th", text: string, note?: string, cls?: string): HTMLElement {
  const el = document.createElement(tag);
  el.textContent = text;
  if (note) {
    el.append(document.createElement("br"));
    const small = document.createElement("small");
    small.textContent = note;
    el.append(small);
  }
  if (cls) el.className = cls;
  return el;
}

export function row(...cells: HTMLElement[]): HTMLTableRowElement {
  const tr = document.createElement("tr");
  tr.append(...cells);
  return tr;
}

export function listItems(el: HTMLElement, lines: string[]): void {
  el.replaceChildren(
    ...lines.map((e) => {
      const li = document.createElement("li");
      li.textContent = e;
      return li;
    }),
  );
}

/** A list item that reads as a warning: "Warning:" in bold, then the sentence (class "warning"). */
export function warningItem(text: string): HTMLLIElement {
  const li = document.createElement("li");
  li.className = "warning";
  const label = document.createElement("strong");
  label.textContent = "Warning: ";
  li.append(label, text);
  return li;
}

export function message(err: unknown): string {
  return err instanceof Error ? err.message : String(err);
}

export function showError(err: unknown): void {
  const el = $("errors");
  el.textContent = message(err);
  el.hidden = false;
}

export function clearError(): void {
  const el = $("errors");
  el.hidden = true;
  el.textContent = ""; // hidden is not enough: a screen reader or a test reads it
}

/** Run an action; its refusal shows in the errors banner (and resolves to undefined). */
export async function act<T>(what: () => Promise<T>): Promise<T | undefined> {
  try {
    const out = await what();
    clearError();
    return out;
  } catch (err) {
    showError(err);
    return undefined;
  }
}
