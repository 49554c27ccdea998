// End-to-end test of the dashboard in headless Chromium (Debian's, software rendering),
// driven by playwright-core, against a running `skyhose serve` whose team is flying:
//   node tests/web/dashboard.mjs URL TOKEN OUT_DIR
// Checks: the 3-D canvas renders (non-background pixels), live values change, a mission
// started from the page with the token shows progress, the emergency stop puts the team in
// the failsafe state shown on the page. Prints one JSON line of figures; screenshots go to
// OUT_DIR. Exits non-zero on the first failed check. playwright-core is resolved from
// $SKYHOSE_WEB_MODULES (scripts/test.sh installs it under target/).
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { canvasPixels, checker, launch } from './lib.mjs';

const [url, token, out] = process.argv.slice(2);
mkdirSync(out, { recursive: true });
const figures = {};
const check = checker(figures);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  // A refused request (401, 422: checked below) is logged by the browser; anything else is
  // an error of the page.
  page.on('console', (m) => m.type() === 'error' && !/status of (401|422)/.test(m.text()) && errors.push(m.text()));
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.skyhose && window.skyhose.received > 10, null, { timeout: 15000 });

  // The 3-D canvas renders: pixels that are not the background, counted in the canvas itself.
  await page.waitForFunction(() => window.skyhose.frames > 5, null, { timeout: 15000 });
  const pixels = await canvasPixels(page);
  figures.canvas = pixels;
  check(pixels.lit > 0.01 * pixels.total, `the 3-D canvas shows something (${pixels.lit} of ${pixels.total} pixels lit)`);
  check(pixels.hose > 30, `the hose is drawn (${pixels.hose} orange pixels)`);
  await page.screenshot({ path: join(out, 'dashboard-live.png') });

  // The stream the page follows, in steady state.
  const a = await page.evaluate(() => [window.skyhose.received, performance.now()]);
  await page.waitForTimeout(3000);
  const b = await page.evaluate(() => [window.skyhose.received, performance.now()]);
  figures.stream_hz = (b[0] - a[0]) / ((b[1] - a[1]) / 1000);
  check(figures.stream_hz > 10, `the page follows the stream (${figures.stream_hz.toFixed(1)} documents/s)`);

  // Live values change over time: the clock and the streamed document.
  const t1 = await page.evaluate(() => window.skyhose.last.t);
  const clock1 = await page.textContent('#clock');
  await page.waitForTimeout(1500);
  const t2 = await page.evaluate(() => window.skyhose.last.t);
  const clock2 = await page.textContent('#clock');
  figures.live = { t1, t2, clock1, clock2, rate: await page.evaluate(() => window.skyhose.received) };
  check(t2 > t1 + 1 && clock1 !== clock2, `live values change (${clock1} → ${clock2})`);
  const rows = await page.$$eval('#fleet-rows tr', (r) => r.length);
  check(rows >= 2, `the fleet panel lists the vehicles (${rows} rows)`);
  // Each vehicle's safety settings, read over the parameter protocol, with their values.
  await page.waitForFunction(() => [...document.querySelectorAll('#fleet-rows tr td:last-child')].every((td) => td.textContent === 'safe'), null, { timeout: 10000 });
  figures.settings = await page.$$eval('#fleet-rows tr td:last-child', (tds) => tds.map((td) => [td.textContent, td.title]));
  check(figures.settings.every(([, title]) => /COM_OF_LOSS_T = /.test(title)), `the parameters read are shown (${JSON.stringify(figures.settings)})`);
  const plotted = await page.$$eval('.uplot', (p) => p.length);
  check(plotted === 5, `five live plots (${plotted})`);
  // The control loop's health, as the streamed status gives it.
  const [loop, misses] = await page.evaluate(() => [document.getElementById('control-loop').textContent, window.skyhose.last.deadline_misses]);
  figures.control_loop = loop;
  check(/work p99 \d+\.\d\d ms/.test(loop) && loop.includes(`${misses} deadline misses`),
    `the control loop's health is shown (${loop}; status: ${misses} misses)`);

  // A mission from the page: without the token it is refused, with it it starts and shows
  // progress.
  await page.selectOption('#mission-choice', { index: 1 });
  await page.click('#start');
  await page.waitForFunction(() => /401/.test(document.getElementById('mission-message').textContent), null, { timeout: 5000 });
  figures.without_token = await page.textContent('#mission-message');
  // An invalid mission is refused at its step.
  await page.fill('#mission-text', JSON.stringify({ name: 'too far', steps: [{ kind: 'hold', duration: 1 }, { kind: 'move', formation: { offset: [500, 0, 0] }, duration: 5 }] }));
  await page.fill('#token', token);
  await page.dispatchEvent('#token', 'change');
  await page.click('#validate');
  await page.waitForSelector('#mission-steps li.invalid', { timeout: 5000 });
  figures.invalid_step = await page.textContent('#mission-steps li.invalid');
  check(/move/.test(figures.invalid_step), `the invalid step is marked (${figures.invalid_step})`);
  await page.selectOption('#mission-choice', { index: 1 });
  await page.click('#start');
  await page.waitForFunction(() => /started/.test(document.getElementById('mission-message').textContent), null, { timeout: 5000 });
  const p0 = await page.evaluate(() => document.getElementById('mission-progress').value);
  await page.waitForFunction((p) => document.getElementById('mission-progress').value > p + 0.1, p0, { timeout: 15000 });
  figures.progress = { p0, p1: await page.evaluate(() => document.getElementById('mission-progress').value), text: await page.textContent('#mission-state') };
  check(/running/.test(figures.progress.text), `the mission runs (${figures.progress.text})`);
  check(await page.evaluate(() => sessionStorage.getItem('skyhose-token')) === token, 'the token is kept for the session');
  await page.screenshot({ path: join(out, 'dashboard-mission.png'), fullPage: true });

  // The emergency stop: the team's failsafe state on the page.
  await page.click('#estop');
  await page.waitForFunction(() => document.getElementById('team-mode').dataset.mode === 'estopped', null, { timeout: 5000 });
  await page.waitForSelector('#alerts .alert', { timeout: 5000 });
  figures.estop = { badge: await page.textContent('#team-mode'), alert: await page.textContent('#alerts .alert') };
  await page.screenshot({ path: join(out, 'dashboard-estop.png') });
  figures.page_errors = errors;
  check(errors.length === 0, `no page errors (${errors.join('; ')})`);
  console.log(JSON.stringify({ ok: true, ...figures }));
} finally {
  await browser.close();
}
