/** Token sign-in: entered once, kept for this tab (sessionStorage), sent on every REST
 * call (Authorization: Bearer) and on the telemetry socket (a subprotocol, never the URL). */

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

/**
 * The sign-in box in `el`: a password field and a button while signed out, "signed in" and
 * a sign-out button after. `check` asks the server whether the kept token is right.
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
  const button = document.createElement("button");
  button.type = "button";
  button.id = "signin-button";
  el.replaceChildren(text, field, button);

  const show = async (): Promise<void> => {
    let s: Session;
    try {
      s = await check();
    } catch {
      return;
    }
    if (s.token_required && !s.signed_in && token()) {
      keepToken(null); // a kept token the server refuses: forget it
      s = await check();
    }
    el.hidden = !s.token_required;
    text.textContent = sessionText(s);
    el.dataset.state = s.signed_in ? "in" : "out";
    field.hidden = s.signed_in;
    button.textContent = s.signed_in ? "Sign out" : "Sign in";
  };
  button.onclick = async () => {
    if (token()) keepToken(null);
    else if (field.value.trim()) keepToken(field.value.trim());
    field.value = "";
    await show();
    onChange();
  };
  field.onkeydown = (e) => {
    if (e.key === "Enter") button.click();
  };
  return show;
}
