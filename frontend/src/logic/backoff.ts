/** Reconnection delays: 0.25 s doubling to 5 s, reset once a connection holds. */
export function reconnectDelay(attempt: number): number {
  return Math.min(5000, 250 * 2 ** Math.max(0, attempt));
}
