// What the browser tests share: playwright-core from $SKYHOSE_WEB_MODULES, Debian's
// Chromium launched headless with software rendering, and the 3-D canvas's pixel count.
import { createRequire } from 'node:module';
import { resolve } from 'node:path';

const require = createRequire(resolve(process.env.SKYHOSE_WEB_MODULES || '.', 'index.js'));
const { chromium } = require('playwright-core');

// No GPU, no network beyond loopback (the machine's closed network refuses the rest).
export function launch() {
  return chromium.launch({
    executablePath: process.env.SKYHOSE_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-quic',
      '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
}

// Pixels of the WebGL canvas #scene that are not its background, and those of the hose's
// orange: {total, lit, hose}, counted in the page.
export function canvasPixels(page) {
  return page.evaluate(() => {
    const c = document.getElementById('scene');
    const copy = document.createElement('canvas');
    copy.width = c.width; copy.height = c.height;
    const g = copy.getContext('2d');
    g.drawImage(c, 0, 0);
    const d = g.getImageData(0, 0, copy.width, copy.height).data;
    let lit = 0, hose = 0;
    for (let k = 0; k < d.length; k += 4) {
      const [r, gr, b] = [d[k], d[k + 1], d[k + 2]];
      if (Math.abs(r - 0x0b) + Math.abs(gr - 0x0e) + Math.abs(b - 0x13) > 30) lit++;
      if (r > 180 && gr > 90 && gr < 170 && b < 110) hose++;
    }
    return { total: d.length / 4, lit, hose };
  });
}

// A check that ends the script with its figures when it fails.
export function checker(figures) {
  return (ok, what) => {
    if (!ok) {
      console.error(`FAILED: ${what}`);
      console.log(JSON.stringify({ ok: false, failed: what, ...figures }));
      process.exit(1);
    }
  };
}
