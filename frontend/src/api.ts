/** The REST API, typed by the generated OpenAPI types (src/generated/openapi.ts). */
import type { components } from "./generated/openapi";
import { authHeaders } from "./signin";

type S = components["schemas"];
export type Health = S["HealthPublic"];
export type Rig = S["RigPublic"];
export type Trajectory = S["TrajectoryPublic"];
export type TrajectorySummary = S["TrajectorySummary"];
export type TrajectoryPreview = S["TrajectoryPreview"];
export type Run = S["RunPublic"];
export type RunCreate = S["RunCreate"];
export type Gains = S["GainsPublic"];
export type GainsUpdate = S["GainsUpdate"];
export type LeaseGranted = S["LeaseGranted"];
export type View = S["ViewPublic"];
export type Calibration = S["CalibrationPublic"];
export type Calibrations = S["CalibrationsPublic"];
export type CalibrationJob = S["CalibrationJobPublic"];
export type ThermalCalibrationCreate = Partial<S["ThermalCalibrationCreate"]>;
export type TuneCreate = Partial<S["TuneCreate"]>;
export type TuneJob = S["TuneJobPublic"];

/** A refusal from the backend, with its message in words. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
}

let leaseToken: string | null = null;
export function setLease(token: string | null): void {
  leaseToken = token;
}
export function lease(): string | null {
  return leaseToken;
}

async function call<T>(method: string, path: string, body?: unknown, form?: FormData): Promise<T> {
  // X-SMA-Lab: the same-origin proof every change needs (docs/security.md); the token when signed in.
  const headers: Record<string, string> = { "X-SMA-Lab": "panel", ...authHeaders() };
  if (leaseToken) headers["X-Lease"] = leaseToken;
  let payload: BodyInit | undefined;
  if (form) payload = form;
  else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  let res: Response;
  try {
    res = await fetch(path, { method, headers, body: payload });
  } catch {
    throw new ApiError(0, "the backend cannot be reached");
  }
  if (res.status === 204) return undefined as T;
  const text = await res.text();
  let data: unknown = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!res.ok) {
    const detail =
      data && typeof data === "object" && "detail" in data ? String((data as { detail: unknown }).detail) : text;
    throw new ApiError(res.status, detail || `${method} ${path} failed (${res.status})`);
  }
  return data as T;
}

export const api = {
  health: () => call<Health>("GET", "/api/health"),
  rig: () => call<Rig>("GET", "/api/rig"),
  trajectories: () => call<S["TrajectoriesPublic"]>("GET", "/api/trajectories"),
  trajectory: (id: number) => call<Trajectory>("GET", `/api/trajectories/${id}`),
  session: () => call<S["SessionPublic"]>("GET", "/api/session"),
  createTrajectory: (spec: unknown) => call<Trajectory>("POST", "/api/trajectories", spec),
  uploadTrajectory: (file: File) => {
    const form = new FormData();
    form.append("file", file, file.name);
    return call<Trajectory>("POST", "/api/trajectories", undefined, form);
  },
  preview: (spec: unknown) => call<TrajectoryPreview>("POST", "/api/trajectories/preview", spec),
  runs: () => call<S["RunsPublic"]>("GET", "/api/runs"),
  startRun: (body: RunCreate) => call<Run>("POST", "/api/runs", body),
  stopRun: (id: number) => call<Run>("POST", `/api/runs/${id}/stop`),
  patchRun: (id: number, patch: S["RunMetadata"]) => call<Run>("PATCH", `/api/runs/${id}`, patch),
  runCsv: async (id: number): Promise<string> => {
    const res = await fetch(`/api/runs/${id}/data.csv`);
    if (!res.ok) throw new ApiError(res.status, `run ${id}: no data (${res.status})`);
    return res.text();
  },
  replay: (id: number, speed: number) => call<View>("POST", `/api/runs/${id}/replay`, { speed }),
  gains: () => call<Gains>("GET", "/api/gains"),
  patchGains: (body: GainsUpdate) => call<Gains>("PATCH", "/api/gains", body),
  estop: () => call<S["SafetyAction"]>("POST", "/api/estop"),
  reset: () => call<S["SafetyAction"]>("POST", "/api/reset"),
  takeLease: (holder: string) => call<LeaseGranted>("POST", "/api/lease", { holder }),
  releaseLease: () => call<void>("DELETE", "/api/lease"),
  tune: (body: TuneCreate) => call<TuneJob>("POST", "/api/tune", body),
  tuneJob: (id: number) => call<TuneJob>("GET", `/api/tune/jobs/${id}`),
  stopTune: (id: number) => call<TuneJob>("POST", `/api/tune/jobs/${id}/stop`),
  calibration: () => call<Calibration>("GET", "/api/calibration"),
  calibrations: () => call<Calibrations>("GET", "/api/calibration/versions"),
  useCalibration: (version: number | null) => call<Calibration>("PUT", "/api/calibration", { version }),
  calibrateThermal: (body: ThermalCalibrationCreate) => call<CalibrationJob>("POST", "/api/calibration/thermal", body),
  calibrationJob: (runId: number) => call<CalibrationJob>("GET", `/api/calibration/jobs/${runId}`),
  stopCalibrationJob: (runId: number) => call<CalibrationJob>("POST", `/api/calibration/jobs/${runId}/stop`),
  calibrateConstitutive: (runId: number) =>
    call<Calibration>("POST", "/api/calibration/constitutive", { run_id: runId }),
};
