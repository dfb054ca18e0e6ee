/** The REST client, typed from the OpenAPI schema (openapi-fetch over src/generated/openapi.ts):
 * every path, parameter, body and response is the server's own. A refusal becomes an ApiError
 * carrying the server's message in words. */
import createClient, { type Middleware } from "openapi-fetch";
import type { paths } from "./generated/openapi";
import { authHeaders } from "./signin";

/** A refusal from the backend, with its message in words. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
}

/** The operator lease's token, kept for this tab (sessionStorage): a reload gets it back, so the
 * operator is not locked out of their own run; another tab or browser never has it. */
const LEASE_KEY = "smalab.lease";

function keptLease(): string | null {
  try {
    return sessionStorage.getItem(LEASE_KEY);
  } catch {
    return null;
  }
}

let leaseToken: string | null = keptLease();
export function setLease(token: string | null): void {
  leaseToken = token;
  try {
    if (token) sessionStorage.setItem(LEASE_KEY, token);
    else sessionStorage.removeItem(LEASE_KEY);
  } catch {
    /* no storage: held for this page only */
  }
}
export function lease(): string | null {
  return leaseToken;
}

/** X-SMA-Lab: the same-origin proof every change needs (docs/security.md); the token when
 * signed in; the operator lease when held. */
const headers: Middleware = {
  onRequest({ request }) {
    request.headers.set("X-SMA-Lab", "panel");
    for (const [k, v] of Object.entries(authHeaders())) request.headers.set(k, v);
    if (leaseToken) request.headers.set("X-Lease", leaseToken);
    return request;
  },
};

export const client = createClient<paths>({ baseUrl: location.origin });
client.use(headers);

/** The words of an error body: FastAPI's `detail` (a string, or a validation error's list). */
export function detailOf(error: unknown, fallback: string): string {
  if (error && typeof error === "object" && "detail" in error) {
    const d = error.detail;
    if (typeof d === "string") return d;
    if (Array.isArray(d)) {
      const msgs = d.map((e: unknown) => (e && typeof e === "object" && "msg" in e ? String(e.msg) : String(e)));
      return msgs.join("; ");
    }
    return String(d);
  }
  return typeof error === "string" && error ? error : fallback;
}

/** An openapi-fetch result, unwrapped: its data, or an ApiError (0: the backend unreachable). */
export async function ok<D, E>(
  what: string,
  call: Promise<{ data?: D; error?: E; response: Response }>,
): Promise<D> {
  let out: { data?: D; error?: E; response: Response };
  try {
    out = await call;
  } catch {
    throw new ApiError(0, "the backend cannot be reached");
  }
  if (out.error !== undefined || !out.response.ok) {
    throw new ApiError(out.response.status, detailOf(out.error, `${what} failed (${out.response.status})`));
  }
  if (out.data === undefined) throw new ApiError(out.response.status, `${what}: the server sent no data`);
  return out.data;
}

/** As ok(), for answers without a body (204). */
export async function done<E>(what: string, call: Promise<{ error?: E; response: Response }>): Promise<void> {
  let out: { error?: E; response: Response };
  try {
    out = await call;
  } catch {
    throw new ApiError(0, "the backend cannot be reached");
  }
  if (!out.response.ok) {
    throw new ApiError(out.response.status, detailOf(out.error, `${what} failed (${out.response.status})`));
  }
}
