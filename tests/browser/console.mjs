// Drives a real headless Chromium against the console of a running group
// and checks what a person at the controls relies on. Started by
// tests/tests/console.rs with the page's address; prints one JSON line of
// what it measured and exits non-zero, saying why, when a check fails.
//
//   node tests/browser/console.mjs --url http://127.0.0.1:PORT/ --out DIR

import { writeFileSync } from "node:fs";
import { join } from "node:path";
import { fail, openConsole, parseArgs } from "./browser.mjs";

const args = parseArgs();
const out = args.out ?? ".";
const { browser, page, errors, stats, until } = await openConsole(args.url);
const result = {};
try {
  // The page connects, gets a scene and frames.
  const first = await until("a scene and frames", (s) => s.connected && s.version > 0 && s.frames > 5);
  result.task = first.task;
  result.bodies = first.bodies;

  // The 3D view renders, and moves: a grid of the canvas's brightness.
  const grid = () => page.evaluate(() => {
    const source = document.querySelector("#view canvas");
    const w = 64, h = 40;
    const c = document.createElement("canvas");
    c.width = w; c.height = h;
    const g = c.getContext("2d");
    g.drawImage(source, 0, 0, w, h);
    const px = g.getImageData(0, 0, w, h).data;
    const out = [];
    for (let i = 0; i < px.length; i += 4) out.push((px[i] + px[i + 1] + px[i + 2]) / 3);
    return out;
  });
  const a = await grid();
  writeFileSync(join(out, "console-1.png"), await page.screenshot());
  const mean = a.reduce((x, y) => x + y, 0) / a.length;
  const spread = Math.sqrt(a.reduce((x, y) => x + (y - mean) ** 2, 0) / a.length);
  result.brightness_spread = spread;
  if (spread < 10) fail(`the view is blank (brightness spread ${spread.toFixed(1)})`);
  const t0 = (await stats()).tick;
  await until("the robot moving on", (s) => s.tick > t0 + 10);
  // The feedback arrows at the TCP show the operator's and the command's motion.
  await until("the motion arrows", (s) => s.arrows && s.arrows[0] && s.arrows[1]);
  await page.waitForTimeout(1500);
  const b = await grid();
  writeFileSync(join(out, "console-2.png"), await page.screenshot());
  const changed = a.filter((v, i) => Math.abs(v - b[i]) > 4).length;
  result.cells_changed = changed;
  if (changed === 0) fail("the view did not change while the robot moved");

  // The figures update.
  const s1 = await stats();
  const rate1 = await page.textContent("#rate");
  await page.waitForTimeout(2500);
  const s2 = await stats();
  result.status_ticks = [s1.ticks, s2.ticks];
  if (!(s2.ticks > s1.ticks)) fail(`the status figures did not update (${s1.ticks} then ${s2.ticks})`);
  if (!rate1 || rate1 === "-") fail("no tick rate shown");
  result.fps = s2.fps;

  // The gamma slider sets the gamma of the commands.
  await page.locator("#gamma").fill("0.5");
  const g = await until("commands made with gamma 0.5", (s) => s.commandGamma === 0.5 && s.gamma === 0.5);
  result.command_gamma = g.commandGamma;

  // Pause: the ticks stop and the page says so; resume: they go on.
  await page.click("#pause");
  await until("the group paused", (s) => s.paused);
  await page.waitForTimeout(300);
  const held1 = (await stats()).tick;
  await page.waitForTimeout(1500);
  const held2 = (await stats()).tick;
  result.paused_ticks = [held1, held2];
  if (held2 !== held1) fail(`the robot moved while paused (tick ${held1} then ${held2})`);
  if ((await page.textContent("#pause")) !== "Resume") fail("the pause button does not offer to resume");
  await page.click("#pause");
  await until("ticking again", (s) => !s.paused && s.tick > held2);

  // Skip: the next episode, with its own seed; reset: that episode again,
  // from the same seed, under the next number. A request that lands on the
  // tick an episode ends by itself is dropped (that episode ended as it
  // would have): then the button is pressed again, as a person would. One
  // that lands just after ends the episode that had just begun: that is
  // the one it ended. Returns the episode ended and the one after it.
  const onRequest = async (button, what) => {
    for (let attempt = 1; ; attempt += 1) {
      const before = await until("an episode with a seed", (s) => s.seed !== null);
      await page.click(button);
      const next = await until(what, (s) => s.episode > before.episode);
      if (next.lastOutcome === "aborted on request") return [before, next];
      await page.waitForTimeout(1000);
      const late = await stats();
      if (late.episode > next.episode && late.lastOutcome === "aborted on request") return [next, late];
      if (attempt === 3) fail(`${what}: ${button} pressed ${attempt} times, each episode ended as ${next.lastOutcome}`);
    }
  };
  const [before_skip, skipped] = await onRequest("#skip", "the next episode");
  if (skipped.seed === before_skip.seed) fail(`the skipped-to episode has the skipped one's seed ${skipped.seed}`);
  await page.waitForTimeout(500);
  const [before_reset, reset] = await onRequest("#reset", "the episode again");
  if (reset.seed !== before_reset.seed) fail(`the reset episode has seed ${reset.seed}, not ${before_reset.seed}`);
  result.episodes_seen = [before_skip.episode, skipped.episode, reset.episode];

  // Hostile messages on a socket of the page's own: dropped and counted,
  // and gamma stays.
  const before = (await stats()).dropped;
  await page.evaluate(async () => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    await new Promise((ok) => { ws.onopen = ok; });
    ws.send("not json");
    ws.send(JSON.stringify({ type: "set-gamma", gamma: 7 }));
    ws.send(JSON.stringify({ type: "set-gamma", gamma: 0.1, extra: "x" }));
    ws.send(JSON.stringify({ type: "launch", gamma: 0.1 }));
    ws.send(new Uint8Array([1, 2, 3]));
    await new Promise((ok) => setTimeout(ok, 300));
    ws.close();
  });
  const hostile = await until("the hostile messages counted", (s) => s.dropped >= before + 5);
  await page.waitForTimeout(500);
  const after = await stats();
  result.dropped = hostile.dropped - before;
  if (after.commandGamma !== 0.5) fail(`a hostile message changed gamma to ${after.commandGamma}`);

  if (errors.length > 0) fail(`console errors: ${errors.join(" | ")}`);
  result.console_errors = errors.length;
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
}
