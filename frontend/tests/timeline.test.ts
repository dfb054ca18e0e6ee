import { describe, expect, it } from "vitest";
import { Latest, Timeline, endOf, scrubMax, scrubStep } from "../src/logic/timeline";

describe("the replay timeline", () => {
  it("plays at its speed, stops at the end and plays again from the start", () => {
    const tl = new Timeline(100);
    tl.setSpeed(0, 5);
    tl.play(0);
    expect(tl.now(2000)).toBe(10);
    expect(tl.now(60000)).toBe(100);
    expect(tl.ended(60000)).toBe(true);
    tl.play(60000);
    expect(tl.now(60000)).toBe(0);
  });

  it("holds while paused, seeks within the run and keeps its time across a speed change", () => {
    const tl = new Timeline(20);
    tl.seek(0, 12.5);
    expect(tl.now(9999)).toBe(12.5);
    tl.seek(0, 99);
    expect(tl.now(0)).toBe(20);
    tl.seek(0, -3);
    expect(tl.now(0)).toBe(0);
    tl.play(1000);
    expect(tl.now(2000)).toBe(1);
    tl.setSpeed(2000, 50);
    expect(tl.now(2100)).toBeCloseTo(6, 9);
    tl.pause(2100);
    expect(tl.now(5000)).toBeCloseTo(6, 9);
  });

  it("finds a run's end past trailing gaps", () => {
    expect(endOf([0, 1, 2.5, null])).toBe(2.5);
    expect(endOf([])).toBe(0);
  });
});

describe("Latest", () => {
  it("sends the first and the newest value, one at a time", async () => {
    const sent: number[] = [];
    let release: () => void = () => undefined;
    let inFlight = 0;
    let most = 0;
    const l = new Latest<number>(async (v) => {
      inFlight += 1;
      most = Math.max(most, inFlight);
      sent.push(v);
      await new Promise<void>((r) => (release = r));
      inFlight -= 1;
    });
    for (let v = 1; v <= 5; v++) l.push(v);
    expect(sent).toEqual([1]);
    release();
    await new Promise((r) => setTimeout(r, 0));
    expect(sent).toEqual([1, 5]);
    release();
    await new Promise((r) => setTimeout(r, 0));
    expect(l.idle).toBe(true);
    expect(most).toBe(1);
  });
});

describe("the scrub bar's step", () => {
  it("is about 1/200 of the run, at least 0.1 s, a round number", () => {
    expect(scrubStep(20)).toBe(0.1);
    expect(scrubStep(5)).toBe(0.1);
    expect(scrubStep(0)).toBe(0.1);
    expect(scrubStep(120)).toBe(1);
    expect(scrubStep(60)).toBe(0.5);
    expect(scrubStep(3600)).toBe(20);
  });

  it("has a max on a whole step that reaches the run's end", () => {
    expect(scrubMax(19.998, 0.1)).toBe(20);
    expect(scrubMax(20, 0.1)).toBe(20);
    expect(scrubMax(123.4, 1)).toBe(124);
  });
});
