// The mission panel's Rehearse button on a service that requires a go (tests/data/
// rehearse-site.toml): Start before a rehearsal is refused; Rehearse flies the mission in
// virtual time on the service, the panel follows it to its report (completion, worst
// error, GO); then Start flies that very mission.
//   node tests/web/rehearse.mjs URL TOKEN OUT_DIR
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { checker, launch } from './lib.mjs';

const [url, token, out] = process.argv.slice(2);
mkdirSync(out, { recursive: true });
const figures = {};
const check = checker(figures);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.skyhose && window.skyhose.received > 5, null, { timeout: 15000 });
  await page.fill('#token', token);
  await page.dispatchEvent('#token', 'change');
  const mission = { name: 'gentle', steps: [{ kind: 'hold', duration: 2 }, { kind: 'move', formation: { offset: [0.3, 0, 0] }, duration: 4 }] };
  await page.fill('#mission-text', JSON.stringify(mission));
  await page.click('#start');
  await page.waitForFunction(() => /409/.test(document.getElementById('mission-message').textContent), null, { timeout: 5000 });
  figures.unrehearsed = await page.textContent('#mission-message');
  check(/rehearsal/.test(figures.unrehearsed), `Start before a rehearsal is refused, saying why (${figures.unrehearsed})`);
  await page.click('#rehearse');
  await page.waitForFunction(() => document.getElementById('rehearsal').dataset.verdict, null, { timeout: 240000 });
  figures.rehearsal = await page.textContent('#rehearsal');
  figures.verdict = await page.evaluate(() => document.getElementById('rehearsal').dataset.verdict);
  check(figures.verdict === 'go' && /completion 100 %/.test(figures.rehearsal) && /worst \|x0 − x0d\| 0\.\d{3} m/.test(figures.rehearsal),
    `the report is shown (${figures.rehearsal})`);
  await page.screenshot({ path: join(out, 'rehearsal.png') });
  await page.click('#start');
  await page.waitForFunction(() => /started/.test(document.getElementById('mission-message').textContent), null, { timeout: 5000 });
  figures.started = await page.textContent('#mission-message');
} finally {
  await browser.close();
}
console.log(JSON.stringify({ ok: figures.failed === undefined, ...figures }));
