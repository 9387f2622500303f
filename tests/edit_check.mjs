// Drive the editing page (spacetime edit) in headless Chromium (playwright-core + Debian's /usr/bin/chromium):
// a real mouse drag of one goal's handle, then report as JSON the handles and the motion before and after,
// the console errors and every URL requested.
// Usage: node tests/edit_check.mjs URL GOAL DX DY [SCREENSHOT_PREFIX]
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const [url, goal, dx, dy, shots] = process.argv.slice(2);
const profile = mkdtempSync(join(tmpdir(), 'spacetime-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1200, height: 800 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
const result = { errors: [], requests: [] };
try {
  const page = context.pages()[0] ?? await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') result.errors.push(m.text()); });
  page.on('pageerror', (e) => result.errors.push(String(e)));
  page.on('request', (r) => result.requests.push(r.url()));
  page.on('requestfailed', (r) => result.errors.push(`request failed: ${r.url()}`));
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.spacetime && window.spacetime.editing, null, { timeout: 60000 });
  await page.evaluate(() => window.spacetime.idle());
  result.handlesBefore = await page.evaluate(() => window.spacetime.handles());
  result.motionBefore = await page.evaluate(() => window.spacetime.motion());
  if (shots) await page.screenshot({ path: `${shots}-0.png` });
  const h = result.handlesBefore.find((x) => x.name === goal);
  const t0 = Date.now();
  await page.mouse.move(h.x, h.y);
  await page.mouse.down();
  const steps = 12;
  for (let k = 1; k <= steps; k++) {
    await page.mouse.move(h.x + (+dx * k) / steps, h.y + (+dy * k) / steps);
    await page.waitForTimeout(30);
  }
  await page.mouse.up();
  await page.evaluate(() => window.spacetime.idle());
  result.dragToIdleMs = Date.now() - t0;
  result.handlesAfter = await page.evaluate(() => window.spacetime.handles());
  result.motionAfter = await page.evaluate(() => window.spacetime.motion());
  result.status = await page.textContent('#status');
  if (shots) await page.screenshot({ path: `${shots}-1.png` });
  await page.click('#save');
  await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), null, { timeout: 20000 });
  result.saved = await page.textContent('#saved');
} catch (e) {
  result.errors.push(`driver: ${e.stack || e}`);
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
console.log(JSON.stringify(result));
