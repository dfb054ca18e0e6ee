import { describe, expect, it, vi } from "vitest";

// The API answers GET /api/gains when the test says, so an event can come first.
const answers: ((g: unknown) => void)[] = [];
vi.mock("../src/api", () => ({
  api: { gains: () => new Promise((resolve) => answers.push(resolve)) },
}));

const { gainsEventSeen, loadGains, store } = await import("../src/store");

const gains = (kp: number) => ({ paper: { kp, kd: 0, ki: 0, kt: 0 }, model: { lead_s: 0.3 } });

describe("loadGains", () => {
  it("shows its answer when no event came meanwhile", async () => {
    const read = loadGains();
    answers.shift()?.(gains(55));
    await read;
    expect(store.get("gains")?.kp).toBe(55);
  });

  it("drops an answer older than a gains_applied event that came first", async () => {
    const read = loadGains(); // asked before the change
    store.set("gains", gains(58).paper as never); // the event's newer gains
    gainsEventSeen();
    answers.shift()?.(gains(55)); // the old answer arrives after the event
    await read;
    expect(store.get("gains")?.kp).toBe(58);
  });
});
