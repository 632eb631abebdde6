// Keeps one `mca gui` page open and samples its memory: the page's buffers are bounded, so the
// retained JS heap (after a forced GC) and the DOM size stay flat however long it stays open.
//
//   node tests/browser/soak.mjs URL [--seconds S] [--every S]
// prints one JSON line per sample: {t, frames, heap_bytes, dom_nodes}.
import { chromium } from 'playwright-core';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const [url, ...rest] = process.argv.slice(2);
const opt = (name, d) => { const i = rest.indexOf(name); return i >= 0 ? Number(rest[i + 1]) : d; };
const seconds = opt('--seconds', 600), every = opt('--every', 30);
const profile = mkdtempSync(join(tmpdir(), 'mca-gui-soak-'));
const browser = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1400, height: 1000 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--js-flags=--expose-gc'],
});
try {
  const page = browser.pages()[0] || (await browser.newPage());
  await page.goto(url);
  await page.waitForFunction(() => window.mcaGui && window.mcaGui.frames > 5, null, { timeout: 30000 });
  const started = Date.now();
  for (;;) {
    const s = await page.evaluate(() => {
      window.gc();
      return { frames: window.mcaGui.frames, heap_bytes: performance.memory.usedJSHeapSize, dom_nodes: document.getElementsByTagName('*').length };
    });
    const t = Math.round((Date.now() - started) / 1000);
    console.log(JSON.stringify({ t, ...s }));
    if (t >= seconds) break;
    await page.waitForTimeout(every * 1000);
  }
} finally {
  await browser.close();
  rmSync(profile, { recursive: true, force: true });
}
