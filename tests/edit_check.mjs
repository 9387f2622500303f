// Drive the editing page (spacetime edit) in headless Chromium (playwright-core + Debian's /usr/bin/chromium):
// a real mouse drag of one goal's handle, then report as JSON the handles and the motion before and after,
// the console errors and every URL requested.
// Usage: node tests/edit_check.mjs URL GOAL DX DY [SCREENSHOT_PREFIX]
import { drive } from './chromium.mjs';

const [url, goal, dx, dy, shots] = process.argv.slice(2);
await drive(url, () => window.spacetime && window.spacetime.editing, async (page, result) => {
  await page.evaluate(() => window.spacetime.idle());
  result.handlesBefore = await page.evaluate(() => window.spacetime.handles());
  result.motionBefore = await page.evaluate(() => window.spacetime.motion());
  if (shots) await page.screenshot({ path: `${shots}-0.png` });
  const h = result.handlesBefore.find((x) => x.name === goal);
  const t0 = Date.now();
  await page.mouse.move(h.x, h.y);
  await page.mouse.down();
  const steps = 12;
  // the first step alone: how long until the page shows a new frame (the mouse event to the frame drawn)
  const frames0 = await page.evaluate(() => window.spacetime.frames ?? 0);
  const tm = Date.now();
  await page.mouse.move(h.x + +dx / steps, h.y + +dy / steps);
  await page.waitForFunction((n) => (window.spacetime.frames ?? 0) > n, frames0, { timeout: 20000, polling: 5 });
  result.firstFrameMs = Date.now() - tm;
  result.firstFramePageMs = await page.evaluate(() => window.spacetime.firstFrameMs);
  for (let k = 2; k <= steps; k++) {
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
  // the end handle's time marker dragged along the time axis to 80% of it: the goal moves in time
  const axisOf = async () => { const b = await page.locator('.plot').first().boundingBox(); return (f) => b.x + 46 + f * (b.width - 46 - 110); };
  const hb = (await page.evaluate(() => window.spacetime.handles())).find((x) => x.name === goal);
  const ax = await axisOf();
  await page.mouse.move(hb.tx, hb.ty);
  await page.mouse.down();
  for (let k = 1; k <= 6; k++) {
    await page.mouse.move(hb.tx + (k / 6) * (ax(0.8) - hb.tx), hb.ty);
    await page.waitForTimeout(30);
  }
  await page.mouse.up();
  await page.evaluate(() => window.spacetime.idle());
  result.handlesTimed = await page.evaluate(() => window.spacetime.handles());
  result.motionTimed = await page.evaluate(() => window.spacetime.motion());
  // Shift+drag on the first plot from 50% to 90% of its time axis: the window is set on the server
  const plot = await page.locator('.plot').first().boundingBox();
  const axis = (f) => plot.x + 46 + f * (plot.width - 46 - 110);
  await page.keyboard.down('Shift');
  await page.mouse.move(axis(0.5), plot.y + plot.height / 2);
  await page.mouse.down();
  await page.mouse.move(axis(0.7), plot.y + plot.height / 2);
  await page.mouse.move(axis(0.9), plot.y + plot.height / 2);
  await page.mouse.up();
  await page.keyboard.up('Shift');
  await page.waitForFunction(() => /window /.test(document.getElementById('status').textContent), null, { timeout: 20000 });
  result.window = await (await page.request.get(new URL('/api/edit/status.json', url).href)).json().then((s) => s.window);
});
