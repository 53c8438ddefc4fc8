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

// With `secret`, the console asks for the run's secret first: before it,
// the page and a socket are refused; the login form opens the console.
// Over https the console's self-signed certificate is accepted, as a person
// accepts it once. Returns, in `login`, what was seen on the way.
export async function openConsole(url, secret) {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: [
      "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    ],
  });
  const context = await browser.newContext({ viewport: { width: 960, height: 600 }, ignoreHTTPSErrors: true });
  const page = await context.newPage();
  const errors = [];
  const login = {};
  if (secret) {
    const first = await page.goto(url);
    login.status_without_session = first.status();
    login.socket_without_session = await page.evaluate(() => new Promise((done) => {
      const s = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
      s.onopen = () => { s.close(); done("opened"); };
      s.onerror = () => done("refused");
    }));
    await page.fill("#secret", "not the secret");
    await Promise.all([page.waitForNavigation(), page.click("button[type=submit]")]);
    login.wrong_secret_shows = await page.textContent(".why");
    await page.fill("#secret", secret);
    await Promise.all([page.waitForNavigation(), page.click("button[type=submit]")]);
  }
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  if (!secret) await page.goto(url);
  login.secure_context = await page.evaluate(() => window.isSecureContext);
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
  return { browser, page, errors, stats, until, login };
}
