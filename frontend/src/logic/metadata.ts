/** A run's metadata as the panel's small forms hold it (the Start form, the runs table's edit). */
import type { components } from "../generated/openapi";

export type RunMetadata = components["schemas"]["RunMetadata"];

/** The four fields the panel edits; the API takes more (wire_id, load, extra). */
export interface MetaFields {
  sample: string;
  operator: string;
  notes: string;
  tags: string; // comma-separated
}

const TEXT = ["sample", "operator", "notes"] as const;

/** Tags from "a, b,,c": trimmed, empty ones dropped, each once. */
export function parseTags(text: string): string[] {
  return [
    ...new Set(
      text
        .split(",")
        .map((t) => t.trim())
        .filter((t) => t.length > 0),
    ),
  ];
}

/** A new run's metadata: the fields that are filled in (null when none is). */
export function metadataOf(f: MetaFields): RunMetadata | null {
  const out: RunMetadata = {};
  for (const k of TEXT) if (f[k].trim()) out[k] = f[k].trim();
  const tags = parseTags(f.tags);
  if (tags.length) out.tags = tags;
  return Object.keys(out).length ? out : null;
}

/** An edit as a merge patch: a field emptied that had a value is removed (null), the
 * others set; keys the panel does not show are left alone. */
export function patchOf(
  f: MetaFields,
  old: Record<string, unknown>,
): RunMetadata {
  const out: RunMetadata = {};
  for (const k of TEXT) {
    const v = f[k].trim();
    if (v) out[k] = v;
    else if (old[k] !== undefined) out[k] = null;
  }
  const tags = parseTags(f.tags);
  if (tags.length) out.tags = tags;
  else if (old.tags !== undefined) out.tags = null;
  return out;
}

/** The fields as a form shows a stored run's metadata. */
export function fieldsOf(m: Record<string, unknown>): MetaFields {
  const s = (k: string): string =>
    typeof m[k] === "string" ? (m[k] as string) : "";
  const tags = Array.isArray(m.tags)
    ? m.tags.filter((t): t is string => typeof t === "string")
    : [];
  return {
    sample: s("sample"),
    operator: s("operator"),
    notes: s("notes"),
    tags: tags.join(", "),
  };
}

/** One short line for the runs table: sample · operator · #tags. */
export function metadataText(m: Record<string, unknown>): string {
  const f = fieldsOf(m);
  const tags = parseTags(f.tags).map((t) => `#${t}`);
  return [f.sample, f.operator, ...tags].filter((x) => x).join(" · ");
}
