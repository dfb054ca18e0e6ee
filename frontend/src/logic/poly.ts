/** The polynomial editor's form, checked before it is sent. */

export interface PolyForm {
  coefficients: string;
  duration_s: string;
  sample_s: string;
  variable: "temperature" | "strain";
  name?: string;
  allow_fast?: boolean;
}

export type PolySpec = {
  kind: "polynomial";
  name?: string;
  variable: "temperature" | "strain";
  coefficients: number[];
  duration_s: number;
  sample_s: number;
  allow_fast?: boolean;
};

export type Checked<T> = { ok: true; value: T } | { ok: false; errors: string[] };

export function parseNumber(label: string, text: string): Checked<number> {
  const s = text.trim();
  if (s === "") return { ok: false, errors: [`${label} is empty`] };
  const v = Number(s);
  if (!Number.isFinite(v)) return { ok: false, errors: [`${label}: "${s}" is not a number`] };
  return { ok: true, value: v };
}

export function parseCoefficients(text: string): Checked<number[]> {
  // Commas or semicolons separate (a doubled one is an empty coefficient, not skipped), as do
  // spaces; one trailing separator is allowed.
  const parts = text.trim() === "" ? [] : text.trim().split(/\s*[,;]\s*|\s+/);
  if (parts.length > 1 && parts[parts.length - 1] === "") parts.pop();
  if (parts.length === 0) return { ok: false, errors: ["give at least one coefficient (c0)"] };
  const errors: string[] = [];
  const values: number[] = [];
  parts.forEach((p, i) => {
    const r = parseNumber(`coefficient c${i}`, p);
    if (r.ok) values.push(r.value);
    else errors.push(...r.errors);
  });
  if (values.length - 1 > 12) errors.push(`degree ${values.length - 1} is above the limit 12`);
  return errors.length ? { ok: false, errors } : { ok: true, value: values };
}

export function polynomialSpec(form: PolyForm): Checked<PolySpec> {
  const errors: string[] = [];
  const coefs = parseCoefficients(form.coefficients);
  const duration = parseNumber("duration", form.duration_s);
  const sample = parseNumber("sample interval", form.sample_s);
  if (!coefs.ok) errors.push(...coefs.errors);
  if (!duration.ok) errors.push(...duration.errors);
  else if (duration.value <= 0) errors.push("duration must be more than 0 s");
  if (!sample.ok) errors.push(...sample.errors);
  else if (sample.value <= 0) errors.push("sample interval must be more than 0 s");
  else if (duration.ok && duration.value > 0 && sample.value > duration.value) {
    errors.push(`sample interval ${sample.value} s is longer than the duration ${duration.value} s`);
  }
  if (errors.length || !coefs.ok || !duration.ok || !sample.ok) return { ok: false, errors };
  const spec: PolySpec = {
    kind: "polynomial",
    variable: form.variable,
    coefficients: coefs.value,
    duration_s: duration.value,
    sample_s: sample.value,
  };
  if (form.name && form.name.trim()) spec.name = form.name.trim();
  if (form.allow_fast) spec.allow_fast = true;
  return { ok: true, value: spec };
}

/** T(t) = sum c_i t^i (Horner). */
export function evaluate(coefficients: number[], t: number): number {
  let v = 0;
  for (let i = coefficients.length - 1; i >= 0; i--) v = v * t + (coefficients[i] ?? 0);
  return v;
}
