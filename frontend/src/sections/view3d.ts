/** The 3D view: viser's page, served by this server at a path of its own (/view/, proxied to
 * viser on loopback: same origin, same token), framed here. On a server with a token it shows
 * only when signed in (its cookie comes with the sign-in), and reloads at every sign-in and
 * sign-out. It renders continuously, so it can be switched off (remembered); where WebGL is
 * drawn in software (or missing) it starts off, with a button to show it anyway. Beside it, the
 * colour legend for temperature (its scale from GET /api/view). */
import { api } from "../api";
import { $, buttonEl, input } from "../dom";
import { midC, show3dDefault, webglVerdict, type WebGLVerdict } from "../logic/webgl";
import { viewSession } from "../signin";
import { store } from "../store";

const SHOW3D_KEY = "smalab.show3d";

/** The renderer WebGL reports here (null: no WebGL). */
function probeRenderer(): string | null {
  const canvas = document.createElement("canvas");
  const gl = canvas.getContext("webgl2") ?? canvas.getContext("webgl");
  if (!gl) return null;
  const ext = gl.getExtension("WEBGL_debug_renderer_info");
  const r: unknown = ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  gl.getExtension("WEBGL_lose_context")?.loseContext();
  return typeof r === "string" ? r : "";
}

function show3d(): void {
  const url = store.get("health")?.viser_url ?? null;
  const frame = $("view3d");
  if (!(frame instanceof HTMLIFrameElement)) return;
  const session = viewSession();
  const on = input("show3d").checked && session.allowed;
  frame.hidden = !on;
  const want = on && url ? new URL(url, location.href).toString() : "about:blank";
  const key = `${want} ${session.generation}`;
  if (frame.dataset.src !== key) {
    frame.dataset.src = key;
    frame.src = want;
  }
}

function showNote(verdict: WebGLVerdict): void {
  const on = input("show3d").checked;
  $("view3d-note").hidden = !verdict.software || on;
  $("view3d-why").textContent = `The 3D view is off: ${verdict.why}, which would load this machine's processor.`;
}

async function showLegend(): Promise<void> {
  try {
    const scale = (await api.view()).colour_scale;
    const c = (t: number) => `${t.toFixed(1)} °C`;
    $("legend-cold").textContent = `${c(scale.cold_C)} (the rig's ambient)`;
    $("legend-mid").textContent = c(midC(scale));
    $("legend-hot").textContent = `${c(scale.hot_C)} and above`;
    $("legend-bar").setAttribute(
      "aria-label",
      `wire colour by temperature: blue at ${c(scale.cold_C)}, white at ${c(midC(scale))}, red at ${c(scale.hot_C)} and above`,
    );
  } catch {
    /* the offline banner says it */
  }
}

export function mountView3d(): void {
  const box = input("show3d");
  const verdict = webglVerdict(probeRenderer());
  $("view3d").dataset.webgl = verdict.software ? "software" : "hardware";
  box.checked = show3dDefault(localStorage.getItem(SHOW3D_KEY), verdict);
  box.addEventListener("change", () => {
    localStorage.setItem(SHOW3D_KEY, box.checked ? "on" : "off");
    showNote(verdict);
    show3d();
  });
  buttonEl("show3d-anyway").onclick = () => {
    box.checked = true;
    box.dispatchEvent(new Event("change"));
  };
  showNote(verdict);
  store.on("health", show3d);
  void showLegend();
}
