/** A schema property's range as the API enforces it (src/generated/ranges.ts, generated from
 * the OpenAPI schema): forms check against it before they send, and never copy it by hand. */

export type Ranges = Record<string, Record<string, { min: number; max: number }>>;

export function schemaRange(ranges: Ranges, model: string, key: string): { min: number; max: number } {
  const r = ranges[model]?.[key];
  if (!r) throw new Error(`the API schema gives no range for ${model}.${key}`);
  return r;
}
