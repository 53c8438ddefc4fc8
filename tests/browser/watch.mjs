// Keeps a headless Chromium on the console's page for a while, as a
// person watching would, and prints what the page received and drew:
// the pipeline bench's "console with a page" case.
//
//   node tests/browser/watch.mjs --url http://127.0.0.1:PORT/ --seconds S

import { openConsole, parseArgs } from "./browser.mjs";

const args = parseArgs();
const seconds = Number(args.seconds ?? 10);
const { browser, page, stats, until } = await openConsole(args.url);
try {
  const first = await until("a scene and frames", (s) => s.connected && s.version > 0 && s.frames > 0);
  const t0 = Date.now();
  await page.waitForTimeout(seconds * 1000);
  const last = await stats();
  const elapsed = (Date.now() - t0) / 1000;
  console.log(JSON.stringify({
    seconds: elapsed,
    frames_per_s: (last.frames - first.frames) / elapsed,
    drawn_per_s: (last.rendered - first.rendered) / elapsed,
  }));
} finally {
  await browser.close();
}
