// How fast the dashboard draws a team: status events received and 3-D frames drawn per
// second over a window, and the hose's points in the last status. A measurement for
// docs/performance.md (issue 20: 100 links under 8 vehicles), not a pass/fail check.
//   node tests/web/frame_rate.mjs URL SECONDS
import { launch } from './lib.mjs';

const [url, seconds = '5'] = process.argv.slice(2);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.skyhose && window.skyhose.received > 10 && window.skyhose.frames > 5, null, { timeout: 30000 });
  const at = () => page.evaluate(() => ({ received: window.skyhose.received, frames: window.skyhose.frames, t: performance.now() }));
  const a = await at();
  await page.waitForTimeout(Number(seconds) * 1000);
  const b = await at();
  const last = await page.evaluate(() => ({ points: window.skyhose.last.estimate.points.length, vehicles: window.skyhose.last.vehicles.length }));
  const dt = (b.t - a.t) / 1000;
  console.log(JSON.stringify({ ok: true, ...last, status_per_s: (b.received - a.received) / dt, frames_per_s: (b.frames - a.frames) / dt, window_s: dt }));
} finally {
  await browser.close();
}
