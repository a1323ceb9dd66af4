// Open a skinlod report page in Debian's headless Chromium (driven by playwright-core, which never
// downloads a browser) and print what happened as JSON: console errors, network requests the page tried,
// the milliseconds until its first animated frame, and screenshots of the views:
//   <out>/playing_a.png, playing_b.png  two moments of real playback, <wait> ms apart
//   <out>/paused.png, errors.png        the same paused frame with textures, then with error colours,
//   <out>/clay.png, wireframe.png       then with textures off, then also in wireframe
//   node tools/report_browser.mjs REPORT.html OUT_DIR [WAIT_MS]
// Chromium: $SKINLOD_CHROMIUM or /usr/bin/chromium. Exit 0 with the JSON, 2 on bad usage, 3 when the
// browser cannot start (the message says why).
import { existsSync, mkdirSync } from 'node:fs';
import { resolve, join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { chromium } from 'playwright-core';

const [report, outDir, waitText] = process.argv.slice(2);
if (!report || !outDir) {
  console.error('usage: node tools/report_browser.mjs REPORT.html OUT_DIR [WAIT_MS]');
  process.exit(2);
}
const waitMs = Number(waitText ?? 800);
const executablePath = process.env.SKINLOD_CHROMIUM || '/usr/bin/chromium';
if (!existsSync(executablePath)) {
  console.error(`chromium not found at ${executablePath}: apt-get install chromium (scripts/dev setup does), or set SKINLOD_CHROMIUM`);
  process.exit(3);
}
mkdirSync(outDir, { recursive: true });
const userDataDir = join(resolve(outDir), 'chromium-profile');

let context;
try {
  // A fresh profile each run; the flags are the ones that work as root in a container without a GPU
  // (WebGL then runs on SwiftShader, which Chromium only allows when asked).
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath, headless: true, viewport: { width: 1280, height: 900 },
    args: ['--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
} catch (error) {
  console.error(`chromium (${executablePath}) did not start: ${String(error.message || error).split('\n')[0]}`);
  process.exit(3);
}

const consoleErrors = [], requests = [];
const page = context.pages()[0] || await context.newPage();
page.setDefaultTimeout(180000);  // a software-rendered frame of a big page can take seconds
page.on('console', (message) => { if (message.type() === 'error') consoleErrors.push(message.text()); });
let failed;
const pageFailed = new Promise((_, reject) => { failed = reject; });
pageFailed.catch(() => {});
page.on('pageerror', (error) => { consoleErrors.push(`uncaught: ${error.message}`); failed(new Error(`the page threw: ${error.message}`)); });
await page.route('**/*', (route) => {
  const url = route.request().url();
  if (/^(file|blob|data):/.test(url)) return route.continue();
  requests.push(url);  // the page must need no network: record and refuse
  return route.abort();
});

const result = { report: resolve(report), consoleErrors, requests, screenshots: {} };
const started = Date.now();
try {
  await page.goto(pathToFileURL(resolve(report)).href, { waitUntil: 'load', timeout: 180000 });
  await Promise.race([pageFailed, page.waitForFunction(() => window.skinlodView && (window.skinlodView.state.firstFrameMs !== null
    || window.skinlodView.state.loadError), null, { timeout: 180000, polling: 50 })]);
  result.wallToFirstFrameMs = Date.now() - started;
  const views = page.locator('#viewports');
  const shot = async (name) => {
    const path = join(resolve(outDir), name + '.png');
    await views.screenshot({ path });
    result.screenshots[name] = path;
    return page.evaluate(() => window.skinlodView.state.time);
  };
  const info = await page.evaluate(() => ({
    firstFrameMs: window.skinlodView.state.firstFrameMs, loadError: window.skinlodView.state.loadError,
    models: window.skinlodView.models.length, clips: JSON.parse(document.getElementById('skinlod-data').textContent).clips.length,
  }));
  Object.assign(result, info);
  if (!info.loadError) {
    result.timeA = await shot('playing_a');
    await page.waitForTimeout(waitMs);
    result.timeB = await shot('playing_b');
    result.pausedTime = await page.evaluate(() => {
      const view = window.skinlodView;
      view.setPlaying(false);
      const clip = JSON.parse(document.getElementById('skinlod-data').textContent).clips[0];
      view.setTime(clip ? clip.start + 0.4 * (clip.end - clip.start) : 0);
      return view.state.time;
    });
    await page.waitForTimeout(300);
    await shot('paused');
    await page.evaluate(() => window.skinlodView.setErrors(true));
    await page.waitForTimeout(300);
    await shot('errors');
    result.errorsOn = await page.evaluate(() => window.skinlodView.state.errors);
    result.legendVisible = await page.locator('#legend').isVisible();
    await page.evaluate(() => { window.skinlodView.setErrors(false); window.skinlodView.setTextures(false); });
    await page.waitForTimeout(200);
    await shot('clay');
    await page.evaluate(() => window.skinlodView.setWireframe(true));
    await page.waitForTimeout(200);
    await shot('wireframe');
    result.worstMarkers = await page.locator('#plot-time circle.worst').count();
    if (result.worstMarkers > 0) {  // the worst frame marker jumps the viewer to its time
      const marker = page.locator('#plot-time circle.worst').first();
      const target = Number(await marker.getAttribute('data-time'));
      await marker.dispatchEvent('click');
      result.worstTarget = target;
      result.timeAfterWorstClick = await page.evaluate(() => window.skinlodView.state.time);
    }
  }
} catch (error) {
  result.driverError = String(error.message || error).split('\n')[0];
}
await context.close();
console.log(JSON.stringify(result, null, 1));
