// The dashboard on `skyhose replay`: the replay bar spans the recording, its slider seeks
// (the page then shows the recorded state of that time), pause stops the clock, the 3-D
// view renders. `node tests/web/replay.mjs URL OUT_DIR`; one JSON line of figures.
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { canvasPixels, checker, launch } from './lib.mjs';

const [url, out] = process.argv.slice(2);
mkdirSync(out, { recursive: true });
const figures = {};
const check = checker(figures);
const browser = await launch();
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
  const px = await canvasPixels(page);
  const lit = px.lit / px.total;
  figures.lit_fraction = lit;
  check(lit > 0.01, `the 3-D view renders (${lit})`);
  await page.screenshot({ path: join(out, 'dashboard-replay.png') });
  console.log(JSON.stringify({ ok: true, ...figures }));
} finally {
  await browser.close();
}
