// Drive the viewer in headless Chromium (playwright-core + Debian's /usr/bin/chromium) and report, as JSON:
// console errors, pixel statistics before and after moving the scrubber, and the plot cursor's position.
// Usage: node tests/browser_check.mjs URL [SCREENSHOT_PREFIX]
import { drive } from './chromium.mjs';

const [url, shots] = process.argv.slice(2);
await drive(url, () => window.spacetime && window.spacetime.ready, async (page, result) => {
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
});
