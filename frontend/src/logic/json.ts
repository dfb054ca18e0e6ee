/** Reading a JSON value the schema leaves open (an object of any keys) without casts. */

/** Its keys and values (empty when it is not an object). */
export function fields(x: unknown): Map<string, unknown> {
  if (typeof x !== "object" || x === null || Array.isArray(x)) return new Map();
  const entries: [string, unknown][] = Object.entries(x);
  return new Map(entries);
}

/** x[path[0]][path[1]]...: a number, else null. */
export function numberAt(x: unknown, ...path: string[]): number | null {
  let v: unknown = x;
  for (const k of path) v = fields(v).get(k);
  return typeof v === "number" ? v : null;
}

export function stringAt(x: unknown, ...path: string[]): string | null {
  let v: unknown = x;
  for (const k of path) v = fields(v).get(k);
  return typeof v === "string" ? v : null;
}
