/** The REST API the panel uses: each call through the typed client (./client), so its
 * parameters, body and answer are the OpenAPI schema's (src/generated/openapi.ts). */
import { client, done, ok } from "./client";
import type { components } from "./generated/openapi";

export { ApiError, lease, setLease } from "./client";

type S = components["schemas"];
export type Health = S["HealthPublic"];
export type Rig = S["RigPublic"];
export type Trajectory = S["TrajectoryPublic"];
export type TrajectorySummary = S["TrajectorySummary"];
export type TrajectoryPreview = S["TrajectoryPreview"];
export type Run = S["RunPublic"];
export type RunCreate = S["RunCreate"];
export type Queue = S["QueuePublic"];
export type Gains = S["GainsPublic"];
export type GainsUpdate = S["GainsUpdate"];
export type LeaseGranted = S["LeaseGranted"];
export type View = S["ViewPublic"];
export type Calibration = S["CalibrationPublic"];
export type Calibrations = S["CalibrationsPublic"];
export type CalibrationJob = S["CalibrationJobPublic"];
export type ThermalCalibrationCreate = S["ThermalCalibrationCreate"];
export type TuneCreate = S["TuneCreate"];
export type TuneJob = S["TuneJobPublic"];

const rid = (id: number) => ({ params: { path: { rid: id } } });

/** POST /api/trajectories and its preview take a JSON spec or a multipart file; the schema
 * types the JSON body as an open object, so the spec goes through the serializer. */
const jsonBody = (spec: unknown) => ({ body: {}, bodySerializer: () => JSON.stringify(spec) });
const fileBody = (file: File) => ({
  body: {},
  bodySerializer: () => {
    const form = new FormData();
    form.append("file", file, file.name);
    return form;
  },
});

export const api = {
  health: () => ok("health", client.GET("/api/health")),
  rig: () => ok("rig", client.GET("/api/rig")),
  trajectories: () => ok("trajectories", client.GET("/api/trajectories")),
  trajectory: (id: number) =>
    ok(`trajectory ${id}`, client.GET("/api/trajectories/{tid}", { params: { path: { tid: id } } })),
  session: () => ok("session", client.GET("/api/session")),
  createTrajectory: (spec: unknown) => ok("upload", client.POST("/api/trajectories", jsonBody(spec))),
  uploadTrajectory: (file: File) => ok(`upload ${file.name}`, client.POST("/api/trajectories", fileBody(file))),
  preview: (spec: unknown) => ok("preview", client.POST("/api/trajectories/preview", jsonBody(spec))),
  runs: () => ok("runs", client.GET("/api/runs")),
  startRun: (body: RunCreate) => ok("start", client.POST("/api/runs", { body })),
  stopRun: (id: number) => ok(`stop run ${id}`, client.POST("/api/runs/{rid}/stop", rid(id))),
  patchRun: (id: number, patch: S["RunMetadata"]) =>
    ok(`run ${id}`, client.PATCH("/api/runs/{rid}", { ...rid(id), body: patch })),
  runCsv: (id: number) =>
    ok(`run ${id}: its data`, client.GET("/api/runs/{rid}/data.csv", { ...rid(id), parseAs: "text" })),
  replayAt: (id: number, body: S["ReplayRequest"]) =>
    ok(`replay run ${id}`, client.POST("/api/runs/{rid}/replay", { ...rid(id), body })),
  view: () => ok("3D view", client.GET("/api/view")),
  stopReplay: () => ok("back to live", client.DELETE("/api/view/replay")),
  runEvents: (id: number) => ok(`run ${id}: its events`, client.GET("/api/runs/{rid}/events", rid(id))),
  runStress: (id: number) => ok(`run ${id}: its stress`, client.GET("/api/runs/{rid}/stress", rid(id))),
  addNote: (id: number, body: S["NoteCreate"]) =>
    ok(`note on run ${id}`, client.POST("/api/runs/{rid}/notes", { ...rid(id), body })),
  queue: () => ok("queue", client.GET("/api/queue")),
  unqueue: (id: number) => ok(`remove run ${id}`, client.DELETE("/api/queue/{rid}", rid(id))),
  gains: () => ok("gains", client.GET("/api/gains")),
  patchGains: (body: GainsUpdate) => ok("gains", client.PATCH("/api/gains", { body })),
  estop: () => ok("emergency stop", client.POST("/api/estop")),
  reset: () => ok("reset", client.POST("/api/reset")),
  takeLease: (holder: string) => ok("take control", client.POST("/api/lease", { body: { holder } })),
  releaseLease: () => done("release control", client.DELETE("/api/lease")),
  tune: (body: TuneCreate) => ok("tune", client.POST("/api/tune", { body })),
  tuneJobs: (limit: number) => ok("tuning jobs", client.GET("/api/tune/jobs", { params: { query: { limit } } })),
  tuneJob: (id: number) => ok(`tuning ${id}`, client.GET("/api/tune/jobs/{jid}", { params: { path: { jid: id } } })),
  stopTune: (id: number) =>
    ok(`tuning ${id}`, client.POST("/api/tune/jobs/{jid}/stop", { params: { path: { jid: id } } })),
  tunePresets: () => ok("gains presets", client.GET("/api/tune/presets")),
  saveTunePreset: (id: number, name: string) =>
    ok(`preset ${name}`, client.POST("/api/tune/jobs/{jid}/preset", { params: { path: { jid: id } }, body: { name } })),
  calibration: () => ok("calibration", client.GET("/api/calibration")),
  calibrations: () => ok("calibration versions", client.GET("/api/calibration/versions")),
  useCalibration: (version: number | null) => ok("calibration", client.PUT("/api/calibration", { body: { version } })),
  calibrateThermal: (body: ThermalCalibrationCreate) =>
    ok("calibration", client.POST("/api/calibration/thermal", { body })),
  calibrationJob: (id: number) => ok(`calibration run ${id}`, client.GET("/api/calibration/jobs/{rid}", rid(id))),
  stopCalibrationJob: (id: number) =>
    ok(`calibration run ${id}`, client.POST("/api/calibration/jobs/{rid}/stop", rid(id))),
  calibrateConstitutive: (runId: number) =>
    ok(`fit run ${runId}`, client.POST("/api/calibration/constitutive", { body: { run_id: runId } })),
};
