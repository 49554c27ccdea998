// The dashboard before take-off: the team stands on the ground, and the page shows what the
// service knows, the hose lying on the ground between the vehicles, flagged as not estimated
// (not the filter's hanging shape below the ground).
//   node tests/web/ground.mjs URL OUT_DIR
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
  await page.waitForFunction(() => window.skyhose && window.skyhose.received > 10 && window.skyhose.frames > 5, null, { timeout: 15000 });
  const seen = await page.evaluate(() => {
    const st = window.skyhose.last;
    const z = st.estimate.points.map((p) => p[2]);
    const stand = st.vehicles.map((v) => v.position[2]);
    return {
      on_ground: st.estimate.on_ground,
      lowest: Math.min(...z),
      ground: Math.min(...stand),
      text: document.getElementById('estimator').textContent,
    };
  });
  Object.assign(figures, seen);
  check(seen.on_ground === true, 'the status says the hose is on the ground');
  check(seen.lowest >= seen.ground - 1e-6, `no hose point below the ground (${seen.lowest} vs ${seen.ground})`);
  check(/on the ground/.test(seen.text), `the page says so: "${seen.text}"`);
  const pixels = await canvasPixels(page);
  figures.pixels = pixels;
  check(pixels.hose > 10, `the lying hose is drawn (${pixels.hose} orange pixels)`);
  await page.screenshot({ path: join(out, 'ground.png') });
} finally {
  await browser.close();
}
console.log(JSON.stringify({ ok: figures.failed === undefined, ...figures }));
