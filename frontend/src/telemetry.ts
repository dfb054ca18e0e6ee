/** The telemetry socket: typed messages, reconnecting by itself. */
import { reconnectDelay } from "./logic/backoff";
import type { WsMessage } from "./generated/ws";

export type Handler = (msg: WsMessage) => void;
export type StateHandler = (open: boolean) => void;

export class TelemetrySocket {
  private ws: WebSocket | null = null;
  private attempt = 0;

  constructor(
    private readonly url: string,
    private readonly onMessage: Handler,
    private readonly onState: StateHandler,
    private readonly protocols: () => string[] = () => [],
  ) {}

  start(): void {
    this.open();
  }

  /** Reconnect now (e.g. with a new token). */
  restart(): void {
    this.ws?.close();
  }

  private open(): void {
    const ws = new WebSocket(this.url, this.protocols());
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.onState(true);
    };
    ws.onmessage = (ev: MessageEvent<string>) => {
      let msg: WsMessage;
      try {
        msg = JSON.parse(ev.data) as WsMessage;
      } catch {
        return;
      }
      this.onMessage(msg);
    };
    ws.onclose = () => {
      this.onState(false);
      setTimeout(() => this.open(), reconnectDelay(this.attempt++));
    };
    ws.onerror = () => ws.close();
  }
}

export function socketUrl(path: string): string {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  return `${proto}//${location.host}${path}`;
}
