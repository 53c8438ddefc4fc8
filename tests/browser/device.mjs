// A person drives the robot from the console page: a held key moves the
// simulated TCP the way the key says, through the whole group (page ->
// console -> operator's device bridge -> ik-blend -> driver -> scene ->
// page), a released key holds it, and a headset's pose stream (injected
// through the path the page's WebXR frames take) moves it too. Prints one
// JSON line of what it measured; exits non-zero, saying why, on a failure.
//
//   node tests/browser/device.mjs --url http://127.0.0.1:PORT/ [--secret S]

import { fail, openConsole, parseArgs } from "./browser.mjs";

const args = parseArgs();
const { browser, page, errors, until, login } = await openConsole(args.url, args.secret);
const result = { ...login };
const sub = (a, b) => a.map((v, i) => v - b[i]);
try {
  const start = await until("the robot's TCP", (s) => s.connected && s.tcp && s.deviceSent > 5);
  // The robot holds while the keyboard only says it is there.
  await page.waitForTimeout(1000);
  const still = (await until("the TCP", (s) => s.tcp)).tcp;
  result.drift_idle_m = Math.hypot(...sub(still, start.tcp));
  if (result.drift_idle_m > 0.005) fail(`the robot moved ${result.drift_idle_m} m with no key held`);

  // S held for 1.5 s: back toward the robot's base (-x; the start pose is
  // near the arm's reach ahead).
  await page.mouse.click(400, 400);
  await page.keyboard.down("KeyS");
  await page.waitForTimeout(1500);
  await page.keyboard.up("KeyS");
  await page.waitForTimeout(500);
  const ahead = (await until("the TCP", (s) => s.tcp)).tcp;
  const d = sub(ahead, still);
  result.key_s_moved_m = d;
  if (!(d[0] < -0.03)) fail(`S moved the TCP ${-d[0]} m back (want > 0.03): ${d}`);
  if (Math.abs(d[1]) > 0.02 || Math.abs(d[2]) > 0.02) fail(`S moved the TCP off its axis: ${d}`);

  // Released: it holds.
  await page.waitForTimeout(1000);
  const held = (await until("the TCP", (s) => s.tcp)).tcp;
  result.drift_released_m = Math.hypot(...sub(held, ahead));
  if (result.drift_released_m > 0.01) fail(`the robot moved ${result.drift_released_m} m after the key was released`);

  // A headset's controller, clutch held, moved 4 cm to the left (+y).
  await page.evaluate(async () => {
    const pose = (y) => ({ type: "device", device: "xr-controller", clutch: true,
      position: [0.3, y, 1.1], orientation: [0, 0, 0, 1], grip: 0 });
    for (let i = 0; i <= 45; i++) {
      window.teleopConsoleInject(pose(0.04 * Math.min(1, i / 30)));
      await new Promise((ok) => setTimeout(ok, 33));
    }
  });
  await page.waitForTimeout(800);
  const left = (await until("the TCP", (s) => s.tcp)).tcp;
  const l = sub(left, held);
  result.xr_moved_m = l;
  if (!(l[1] > 0.025)) fail(`the headset moved the TCP ${l[1]} m left (want > 0.025): ${l}`);

  if (errors.length > 0) fail(`console errors: ${errors.join(" | ")}`);
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
}
