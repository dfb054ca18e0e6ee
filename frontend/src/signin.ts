/** Token sign-in: entered once, kept for this tab (sessionStorage), sent on every REST
 * call (Authorization: Bearer) and on the telemetry socket (a subprotocol, never the URL).
 * Signing in (POST /api/session) also gets the 3D view's cookie: viser's own client, framed at
 * /view/, opens its socket itself and can carry nothing else. */

const KEY = "smalab.token";

export function token(): string | null {
  try {
    return sessionStorage.getItem(KEY);
  } catch {
    return null;
  }
}

export function keepToken(value: string | null): void {
  if (value) sessionStorage.setItem(KEY, value);
  else sessionStorage.removeItem(KEY);
}

/** The headers that carry the token, if there is one. */
export function authHeaders(): Record<string, string> {
  const t = token();
  return t ? { Authorization: `Bearer ${t}` } : {};
}

/** The telemetry socket's subprotocols: the token as `bearer.<token>` when signed in. */
export function socketProtocols(): string[] {
  const t = token();
  return t ? ["smalab", `bearer.${t}`] : ["smalab"];
}

export interface Session {
  token_required: boolean;
  signed_in: boolean;
}

/** What the sign-in box shows: nothing needed, signed in, or signed out (read-only). */
export function sessionText(s: Session): string {
  if (!s.token_required) return "";
  return s.signed_in ? "signed in" : "signed out: read-only";
}

/** Whether this tab may see the 3D view (a server without a token, or signed in; false until
 * the server has said), and a counter that moves at every sign-in and sign-out (the view's
 * frame reloads on it: its cookie changed). */
const view = { allowed: false, generation: 0 };
export function viewSession(): { allowed: boolean; generation: number } {
  return { ...view };
}

/** POST (sign in: check the token, get the view's cookie) or DELETE (sign out) /api/session.
 * Resolves to null when accepted, or the server's refusal in words. */
async function session(method: "POST" | "DELETE", value: string | null): Promise<string | null> {
  const headers: Record<string, string> = { "X-SMA-Lab": "panel" };
  if (value) headers.Authorization = `Bearer ${value}`;
  let res: Response;
  try {
    res = await fetch("/api/session", { method, headers });
  } catch {
    return "the backend cannot be reached";
  }
  if (res.ok) return null;
  let detail = `sign-in failed (${res.status})`;
  try {
    const data: unknown = await res.json();
    if (data && typeof data === "object" && "detail" in data) detail = String(data.detail);
  } catch {
    /* not JSON: keep the status */
  }
  return detail;
}

/**
 * The sign-in box in `el`: a password field and a button while signed out, "signed in" and
 * a sign-out button after; a refused token is said in words (#signin-message). `check` asks
 * the server whether the kept token is right.
 */
export function mountSignIn(
  el: HTMLElement,
  check: () => Promise<Session>,
  onChange: () => void,
): () => Promise<void> {
  const text = document.createElement("span");
  text.id = "signin-state";
  const field = document.createElement("input");
  field.type = "password";
  field.id = "signin-token";
  field.placeholder = "token";
  field.autocomplete = "current-password";
  field.setAttribute("aria-label", "Token");
  const button = document.createElement("button");
  button.type = "button";
  button.id = "signin-button";
  const message = document.createElement("span");
  message.id = "signin-message";
  message.setAttribute("role", "alert");
  message.className = "signin-message";
  el.replaceChildren(text, field, button, message);

  const say = (words: string | null): void => {
    message.textContent = words ?? "";
    message.hidden = !words;
  };
  say(null);

  const show = async (): Promise<void> => {
    let s: Session;
    try {
      s = await check();
    } catch {
      setTimeout(() => void show(), 2000); // the backend is not there yet: ask again
      return;
    }
    if (s.token_required && !s.signed_in && token()) {
      keepToken(null); // a kept token the server refuses: forget it
      say("the kept token was refused: signed out");
      s = await check();
    } else if (s.token_required && s.signed_in && token()) {
      await session("POST", token()); // the 3D view's cookie, in case this browser lost it
    }
    el.hidden = !s.token_required;
    text.textContent = sessionText(s);
    el.dataset.state = s.signed_in ? "in" : "out";
    field.hidden = s.signed_in;
    button.textContent = s.signed_in ? "Sign out" : "Sign in";
    view.allowed = !s.token_required || s.signed_in;
  };
  button.onclick = async () => {
    if (token()) {
      keepToken(null);
      await session("DELETE", null);
      say(null);
    } else {
      const value = field.value.trim();
      if (!value) {
        say("enter the token first");
        return;
      }
      const refused = await session("POST", value);
      if (refused === null) keepToken(value);
      say(refused);
    }
    field.value = "";
    await show();
    view.generation += 1;
    onChange();
  };
  field.onkeydown = (e) => {
    if (e.key === "Enter") button.click();
  };
  return show;
}
