// Drive the viewer in headless Chromium (playwright-core + Debian's /usr/bin/chromium) and report, as JSON:
// console errors, pixel statistics before and after moving the scrubber, and the plot cursor's position.
// Usage: node tests/browser_check.mjs URL [SCREENSHOT_PREFIX]
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const [url, shots] = process.argv.slice(2);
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
  await page.waitForFunction(() => window.spacetime && window.spacetime.ready, null, { timeout: 60000 });
  result.duration = await page.evaluate(() => window.spacetime.duration);
  result.motions = await page.evaluate(() => window.spacetime.motions);
  const before = await page.evaluate(() => window.spacetime.pixelStats());
  result.cursorBefore = await page.evaluate(() => [window.spacetime.cursorX(0), window.spacetime.cursorX(1)]);
  if (shots) await page.screenshot({ path: `${shots}-0.png` });
  // a person drags the scrubber to 60% of its length
  const box = await page.locator('#scrub').boundingBox();
  await page.mouse.click(box.x + 0.6 * box.width, box.y + box.height / 2);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const after = await page.evaluate(() => window.spacetime.pixelStats());
  result.time = await page.evaluate(() => window.spacetime.time);
  result.cursorAfter = await page.evaluate(() => [window.spacetime.cursorX(0), window.spacetime.cursorX(1)]);
  result.plotWidth = await page.evaluate(() => document.querySelector('.plot').getBoundingClientRect().width);
  if (shots) await page.screenshot({ path: `${shots}-1.png` });
  // play for a moment: time advances by itself
  await page.click('#play');
  await page.waitForTimeout(600);
  result.timePlaying = await page.evaluate(() => window.spacetime.time);
  await page.click('#play');
  // ghosts on: more ink
  await page.check('#ghosts');
  const ghosts = await page.evaluate(() => window.spacetime.pixelStats());
  if (shots) await page.screenshot({ path: `${shots}-ghosts.png` });
  // the other layout (overlay <-> side by side) draws a different picture
  const layout = await page.inputValue('#layout');
  await page.selectOption('#layout', layout === 'side' ? 'overlay' : 'side');
  const relayout = await page.evaluate(() => window.spacetime.pixelStats());
  let moved = 0;
  for (let i = 0; i < ghosts.sig.length; i++) if (Math.abs(ghosts.sig[i] - relayout.sig[i]) > 24) moved++;
  result.layoutChanged = moved / ghosts.sig.length;
  if (shots) await page.screenshot({ path: `${shots}-layout.png` });
  result.before = { colours: before.colours, ink: before.ink };
  result.after = { colours: after.colours, ink: after.ink };
  result.ghosts = { colours: ghosts.colours, ink: ghosts.ink };
  let changed = 0;
  for (let i = 0; i < before.sig.length; i++) if (Math.abs(before.sig[i] - after.sig[i]) > 24) changed++;
  result.changed = changed / before.sig.length;
} catch (e) {
  result.errors.push(`driver: ${e.stack || e}`);
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
console.log(JSON.stringify(result));
