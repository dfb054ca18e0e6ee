/** The 3D view: viser's page, served by this server at a path of its own (/view/, proxied to
 * viser on loopback: same origin, same token), framed here. On a server with a token it shows
 * only when signed in (its cookie comes with the sign-in), and reloads at every sign-in and
 * sign-out. It renders continuously, so it can be switched off (remembered). */
import { $, input } from "../dom";
import { viewSession } from "../signin";
import { store } from "../store";

const SHOW3D_KEY = "smalab.show3d";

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

export function mountView3d(): void {
  const box = input("show3d");
  box.checked = localStorage.getItem(SHOW3D_KEY) !== "off";
  box.addEventListener("change", () => {
    localStorage.setItem(SHOW3D_KEY, box.checked ? "on" : "off");
    show3d();
  });
  store.on("health", show3d);
}
