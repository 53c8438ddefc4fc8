// What the browser checks share: Debian's Chromium started headless the
// way this machine allows (no GPU: WebGL in software), a page with its
// console errors collected, and a wait on the page's own figures.

import { chromium } from "playwright-core";

export function fail(why) {
  console.error(`browser check: ${why}`);
  process.exit(1);
}

export function parseArgs() {
  const args = Object.fromEntries(
    process.argv.slice(2).reduce((pairs, arg, i, all) => {
      if (arg.startsWith("--")) pairs.push([arg.slice(2), all[i + 1]]);
      return pairs;
    }, []),
  );
  if (!args.url) {
    console.error("usage: node SCRIPT --url URL [--out DIR]");
    process.exit(2);
  }
  return args;
}

export async function openConsole(url) {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: [
      "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    ],
  });
  const page = await browser.newPage({ viewport: { width: 960, height: 600 } });
  const errors = [];
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(url);
  const stats = () => page.evaluate(() => ({ ...window.teleopConsole }));
  const until = async (what, test, ms = 20000) => {
    const end = Date.now() + ms;
    for (;;) {
      const s = await stats();
      if (test(s)) return s;
      if (Date.now() > end) fail(`${what} within ${ms} ms; the page shows ${JSON.stringify(s)}`);
      await page.waitForTimeout(100);
    }
  };
  return { browser, page, errors, stats, until };
}
