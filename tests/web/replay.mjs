// The dashboard on `skyhose replay`: the replay bar spans the recording, its slider seeks
// (the page then shows the recorded state of that time), pause stops the clock, the 3-D
// view renders. `node tests/web/replay.mjs URL OUT_DIR`; one JSON line of figures.
import { createRequire } from 'node:module';
import { mkdirSync } from 'node:fs';
import { join, resolve } from 'node:path';

const [url, out] = process.argv.slice(2);
const require = createRequire(resolve(process.env.SKYHOSE_WEB_MODULES || '.', 'index.js'));
const { chromium } = require('playwright-core');
mkdirSync(out, { recursive: true });
const figures = {};
function check(ok, what) {
  if (!ok) {
    console.log(JSON.stringify({ ok: false, failed: what, ...figures }));
    process.exit(1);
  }
}
const browser = await chromium.launch({
  executablePath: process.env.SKYHOSE_CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-quic',
    '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForSelector('#replay:not([hidden])', { timeout: 10000 });
  await page.waitForFunction(() => window.skyhose && window.skyhose.received > 5, null, { timeout: 10000 });
  const range = await page.evaluate(() => {
    const s = document.getElementById('replay-slider');
    return [Number(s.min), Number(s.max)];
  });
  figures.range = range;
  check(range[1] - range[0] > 5, `the slider spans the recording (${range})`);
  // Seek to 3/4 of the recording with the slider.
  const target = range[0] + 0.75 * (range[1] - range[0]);
  await page.evaluate((t) => {
    const s = document.getElementById('replay-slider');
    s.value = String(t);
    s.dispatchEvent(new Event('change'));
  }, target);
  await page.waitForFunction((t) => Math.abs(window.skyhose.last.t - t) < 1.0, target, { timeout: 5000 });
  figures.seek = { target, shown: await page.evaluate(() => window.skyhose.last.t) };
  // Pause: the recorded time stops.
  await page.click('#replay-play');
  await page.waitForTimeout(600);
  const t1 = await page.evaluate(() => window.skyhose.last.t);
  await page.waitForTimeout(1000);
  const t2 = await page.evaluate(() => window.skyhose.last.t);
  figures.paused = { t1, t2 };
  check(t1 === t2, `paused (${t1} → ${t2})`);
  const mode = await page.textContent('#team-mode');
  figures.mode = mode;
  const lit = await page.evaluate(() => {
    const c = document.getElementById('scene');
    const copy = document.createElement('canvas');
    copy.width = c.width; copy.height = c.height;
    const g = copy.getContext('2d');
    g.drawImage(c, 0, 0);
    const d = g.getImageData(0, 0, copy.width, copy.height).data;
    let n = 0;
    for (let k = 0; k < d.length; k += 4) if (Math.abs(d[k] - 0x0b) + Math.abs(d[k + 1] - 0x0e) + Math.abs(d[k + 2] - 0x13) > 30) n++;
    return n / (d.length / 4);
  });
  figures.lit_fraction = lit;
  check(lit > 0.01, `the 3-D view renders (${lit})`);
  await page.screenshot({ path: join(out, 'dashboard-replay.png') });
  console.log(JSON.stringify({ ok: true, ...figures }));
} finally {
  await browser.close();
}
