// Drives `mca gui` in headless Chromium (Debian's /usr/bin/chromium through playwright-core)
// and prints one JSON object of what it saw; tests/gui.rs starts the system and the GUI, runs
// this script and checks the result against `mca admin`.
//
//   node tests/browser/gui.mjs URL [--wait MS] [--after MS] [--screenshot FILE [--settle MS]]
//                              then, in the order given, any of: --slider MODULE.PARAM=VALUE,
//                              --click TITLE, --await SIGNAL=VALUE (until the page shows it)
import { chromium } from 'playwright-core';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const [url, ...rest] = process.argv.slice(2);
const opt = (name) => { const i = rest.indexOf(name); return i >= 0 ? rest[i + 1] : undefined; };
const out = { url, errors: [] };
const profile = mkdtempSync(join(tmpdir(), 'mca-gui-chromium-'));
// A fresh profile each run (playwright passes it as --user-data-dir).
const browser = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1400, height: 1000 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
try {
  const page = browser.pages()[0] || (await browser.newPage());
  page.on('pageerror', (e) => out.errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') out.errors.push(m.text()); });
  await page.goto(url);
  await page.waitForFunction(() => window.mcaGui && window.mcaGui.frames > 5, null, { timeout: 30000 });
  const snap = () => page.evaluate(() => {
    const g = window.mcaGui;
    return {
      frames: g.frames,
      status: g.status,
      title: document.title,
      widgets: g.widgets.map((w, i) => ({
        kind: w.kind,
        title: g.layout.widgets[i].title,
        error: g.layout.bound[i].error,
        count: w.count ? w.count() : undefined,
        lit: w.lit ? w.lit() : undefined,
        drawn: w.drawn ? w.drawn() : undefined,
      })),
      values: Object.fromEntries(g.layout.signals.map((s, i) => [s.name, g.last.v[i]])),
    };
  });
  out.first = await snap();
  await page.waitForTimeout(Number(opt('--wait') || 1500));
  out.second = await snap();
  // The controls act in the order they are given, so a test can start a task, wait for the
  // page to show it running and only then press Stop.
  out.clicks = [];
  out.awaited = [];
  for (let i = 0; i < rest.length - 1; i++) {
    const [flag, arg] = [rest[i], rest[i + 1]];
    if (flag === '--slider') {
      const [param, value] = arg.split('=');
      const index = await page.evaluate((p) => window.mcaGui.layout.widgets.findIndex((w) => w.kind === 'slider' && w.param === p), param);
      if (index < 0) throw new Error(`no slider for ${param}`);
      const card = page.locator(`section[data-index="${index}"]`);
      await card.locator('input[type=range]').evaluate((el, v) => { el.value = v; el.dispatchEvent(new Event('input')); el.dispatchEvent(new Event('change')); }, value);
      await card.locator('.reply').filter({ hasNotText: '…' }).filter({ hasText: /\S/ }).waitFor({ timeout: 10000 });
      out.slider = { param, value, reply: await card.locator('.reply').textContent() };
    } else if (flag === '--click') {
      const card = page.locator('section[data-kind=button]').filter({ has: page.getByRole('button', { name: arg, exact: true }) });
      await card.getByRole('button', { name: arg, exact: true }).click();
      await card.locator('.reply').filter({ hasNotText: '…' }).filter({ hasText: /\S/ }).waitFor({ timeout: 10000 });
      out.click = { button: arg, reply: await card.locator('.reply').textContent() };
      out.clicks.push(out.click);
    } else if (flag === '--await') {
      const [name, value] = arg.split('=');
      const index = await page.evaluate((n) => window.mcaGui.layout.signals.findIndex((s) => s.name === n), name);
      if (index < 0) throw new Error(`no signal ${name} in the layout`);
      await page.waitForFunction(([k, v]) => window.mcaGui.last && window.mcaGui.last.v[k] === v, [index, Number(value)], { timeout: 30000 });
      out.awaited.push({ name, value: Number(value), frames: await page.evaluate(() => window.mcaGui.frames) });
    }
  }
  // After the controls acted: what the page shows then.
  await page.waitForTimeout(Number(opt('--after') || 0));
  out.third = await snap();
  const shot = opt('--screenshot');
  if (shot) {
    await page.waitForTimeout(Number(opt('--settle') || 0));
    await page.screenshot({ path: shot, fullPage: true });
    out.screenshot = shot;
  }
  // The page's own memory after all of this (Chromium's non-standard performance.memory).
  out.heap = await page.evaluate(() => (performance.memory ? performance.memory.usedJSHeapSize : null));
} catch (e) {
  out.errors.push(String(e && e.stack ? e.stack : e));
} finally {
  await browser.close();
  rmSync(profile, { recursive: true, force: true });
}
console.log(JSON.stringify(out));
process.exit(out.errors.length ? 1 : 0);
