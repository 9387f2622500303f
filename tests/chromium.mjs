// Open a page in headless Chromium (playwright-core + Debian's /usr/bin/chromium, or $CHROMIUM) with a fresh
// profile, wait until `ready` holds in the page, run `check(page, result)`, and print `result` as JSON:
// `errors` (console errors, page errors, failed requests, a driver exception) and `requests` (every URL the
// page asked for) are filled in here, the rest by `check`. The profile is removed afterwards.
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

export async function drive(url, ready, check) {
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
    await page.waitForFunction(ready, null, { timeout: 60000 });
    await check(page, result);
  } catch (e) {
    result.errors.push(`driver: ${e.stack || e}`);
  } finally {
    await context.close();
    rmSync(profile, { recursive: true, force: true });
  }
  console.log(JSON.stringify(result));
}
