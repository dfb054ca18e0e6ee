/** The SMA Lab panel: assembles the page's sections (src/sections/), which share what they know
 * through the store (src/store.ts), and feeds them the telemetry socket's messages. */
import "./style.css";
import { ApiError, api } from "./api";
import { $ } from "./dom";
import type { WsMessage } from "./generated/ws";
import { mountCalibration } from "./sections/calibration";
import { mountChartData } from "./sections/chartdata";
import { mountGains, onGainsApplied } from "./sections/gains";
import { mountJointFigures } from "./sections/jointfigures";
import { jointPlotData, mountJoints, onJointTelemetry } from "./sections/joints";
import { mountNotes } from "./sections/notes";
import { liveRun, onPlotEvent, onRunStarted, onTelemetry } from "./sections/plotlive";
import { mountPlots, plotCursor, plotData } from "./sections/plots";
import { mountRun, onRunGainsApplied } from "./sections/run";
import { mountRuns } from "./sections/runs";
import { mountStatus } from "./sections/status";
import { mountTrajectory, previewData } from "./sections/trajectory";
import { mountTimeline } from "./sections/timeline";
import { mountTune } from "./sections/tune";
import { mountView3d } from "./sections/view3d";
import type { PlotData, PlotName } from "./plots";
import { mountSignIn, socketProtocols } from "./signin";
import { loadGains, loadHealth, loadRuns, loadTrajectories, store } from "./store";
import { TelemetrySocket, socketUrl } from "./telemetry";

/** A handle for tests (and the curious): what each plot draws, per wire. */
declare global {
  interface Window {
    __smalab?: {
      plot: (which: PlotName | "preview") => PlotData;
      cursor: typeof plotCursor;
      liveRun: typeof liveRun;
      cursorS: (t?: number | null) => number | null; // read (no argument) or set the shared cursor
      joint: (k: number) => PlotData | null; // a joint plot (sections/joints.ts)
    };
  }
}
window.__smalab = {
  plot: (which) => (which === "preview" ? previewData() : plotData(which)),
  cursor: plotCursor,
  liveRun,
  cursorS: (...t) => {
    if (t.length) store.set("cursorS", t[0] ?? null);
    return store.get("cursorS");
  },
  joint: jointPlotData,
};

function onMessage(m: WsMessage): void {
  switch (m.type) {
    case "telemetry":
      onTelemetry(m);
      onJointTelemetry(m);
      break;
    case "status":
      break;
    case "safety_event":
      onPlotEvent(m);
      void loadHealth();
      void loadRuns();
      break;
    case "run_event":
      if (m.kind === "run_started") onRunStarted(m.run_id, m.tick);
      onPlotEvent(m);
      if (m.kind === "gains_applied") {
        onGainsApplied(m.data);
        onRunGainsApplied(m.run_id);
      }
      if (m.kind === "run_started" || m.kind === "run_ended" || m.kind === "refused" || m.kind === "planning")
        void loadRuns();
      void loadHealth();
      break;
    default: {
      const never: never = m;
      void never;
    }
  }
}

async function main(): Promise<void> {
  mountStatus();
  mountRun();
  mountTrajectory();
  mountGains();
  mountPlots();
  mountNotes($("follow-live").parentElement ?? $("chart-temp"));
  mountRuns();
  mountCalibration();
  mountView3d();
  mountTimeline();
  mountChartData();
  mountTune();
  mountJoints();
  mountJointFigures();
  const socket = new TelemetrySocket(
    socketUrl("/ws/telemetry"),
    onMessage,
    (open) => {
      store.set("online", open);
      if (open) void loadGains(); // what changed while the socket was away
    },
    socketProtocols,
  );
  socket.start();
  void mountSignIn($("signin"), api.session, () => socket.restart())();
  await loadHealth();
  try {
    store.set("rig", await api.rig());
    await Promise.all([loadTrajectories(), loadRuns(), loadGains()]);
  } catch (err) {
    if (!(err instanceof ApiError)) throw err;
  }
  setInterval(() => void loadHealth(), 1000);
  setInterval(() => void loadRuns(), 3000);
}

void main();
