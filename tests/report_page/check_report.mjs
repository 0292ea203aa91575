#!/usr/bin/env node
// Opens a dpface report page (WS/report.html) from file:// in headless Chromium and prints what
// a test asserts, as one JSON object on stdout:
//   {console_errors: [...], page_errors: [...], failed_requests: [...], status: window.reportStatus,
//    outcome: {success, failed_stage, message}, views: [{name, image_width, detected, final}],
//    maps: [{name, depth_width, confidence_width}], focal_columns: [...], support_toggle: bool,
//    canvas: null | {width, height, non_background_share, stddev, screenshot}}
// The canvas figures come from a screenshot of the WebGL canvas (decoded back in the page): the
// share of pixels that differ from the background (the pixel at (4, 4), inside the canvas's
// border) by more than 16 in a channel,
// and the standard deviation of the grey level.
//
// Usage: node check_report.mjs --page WS/report.html --node-modules DIR [--chromium PATH]
//                              [--screenshot OUT.png] [--timeout_ms N]
// Exits 0 when the page could be inspected, 1 (with a message on stderr) when not.
import path from 'node:path';
import fs from 'node:fs';
import os from 'node:os';
import { createRequire } from 'node:module';
import { pathToFileURL } from 'node:url';

const args = { chromium: process.env.CHROMIUM_PATH || '/usr/bin/chromium', timeout: 60000 };
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; ++i) {
  const key = argv[i];
  const value = argv[++i];
  if (value === undefined) { console.error(`error: ${key} needs a value`); process.exit(1); }
  if (key === '--page') args.page = value;
  else if (key === '--node-modules') args.nodeModules = value;
  else if (key === '--chromium') args.chromium = value;
  else if (key === '--screenshot') args.screenshot = value;
  else if (key === '--timeout_ms') args.timeout = Number(value);
  else { console.error(`error: unknown argument ${key}`); process.exit(1); }
}
if (!args.page || !args.nodeModules) {
  console.error('usage: node check_report.mjs --page WS/report.html --node-modules DIR [--chromium PATH] [--screenshot OUT.png]');
  process.exit(1);
}
if (!fs.existsSync(args.page)) { console.error(`error: no page at ${args.page}`); process.exit(1); }

const require = createRequire(path.join(path.resolve(args.nodeModules), 'noop.js'));
const { chromium } = require('playwright-core');

// No network at all: the page must be complete in itself (a request to anything but file: or
// data:/blob: fails and is reported).
const CHROME_ARGS = ['--headless', '--no-sandbox', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--ignore-gpu-blocklist'];
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'dpface-report-profile-'));
const result = { console_errors: [], page_errors: [], failed_requests: [] };
let context;
try {
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: args.chromium, headless: true, args: CHROME_ARGS, viewport: { width: 1280, height: 900 },
  });
  const page = context.pages()[0] || await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') result.console_errors.push(m.text()); });
  page.on('pageerror', (e) => result.page_errors.push(e.message));
  await page.route('**/*', (route) => {
    const url = route.request().url();
    if (url.startsWith('file:') || url.startsWith('data:') || url.startsWith('blob:')) return route.continue();
    result.failed_requests.push(url);
    return route.abort();
  });
  await page.goto(pathToFileURL(path.resolve(args.page)).href);
  await page.waitForFunction(() => window.reportStatus && window.reportStatus.ready === true, null, { timeout: args.timeout });
  result.status = await page.evaluate(() => window.reportStatus);
  result.outcome = await page.evaluate(() => {
    const text = (id) => { const node = document.getElementById(id); return node ? node.textContent : null; };
    const status = document.getElementById('status');
    return { success: status ? status.dataset.success === 'true' : null, failed_stage: text('failed-stage'),
             message: text('failure-message') ?? text('message') };
  });
  // Every photo decodes; the landmark layers hold their points.
  result.views = await page.evaluate(async () => {
    const out = [];
    for (const card of document.querySelectorAll('#photos .view')) {
      const image = card.querySelector('image');
      let width = 0;
      if (image) {
        const probe = new Image();
        probe.src = image.getAttribute('href');
        try { await probe.decode(); width = probe.naturalWidth; } catch (e) { width = -1; }
      }
      const count = (kind) => { const p = card.querySelector('path.' + kind); return p ? Number(p.dataset.count) : 0; };
      out.push({ name: card.dataset.name, image_width: width, detected: count('detected'), final: count('final') });
    }
    return out;
  });
  result.maps = await page.evaluate(async () => {
    const out = [];
    const width = async (node) => { if (!node) return 0; await node.decode().catch(() => {}); return node.naturalWidth; };
    for (const card of document.querySelectorAll('#maps .map')) {
      out.push({ name: card.dataset.name, depth_width: await width(card.querySelector('img.depth')),
                 confidence_width: await width(card.querySelector('img.confidence')) });
    }
    return out;
  });
  // The focal section's table: its column headers.
  result.focal_columns = await page.evaluate(() =>
    Array.from(document.querySelectorAll('#focal table tr:first-child th'), (th) => th.textContent));
  // The stereo-support colouring: present when face.ply has support_distance_mm; toggled on and off.
  result.support_toggle = await page.evaluate(() => {
    const input = document.getElementById('colour-support');
    if (!input) return false;
    input.click();
    input.click();
    return true;
  });
  // The error-against-ground-truth layer: present when WS/eval holds an evaluation; off at first.
  result.error_layer = await page.evaluate(() => {
    const input = document.getElementById('layer-error');
    if (!input) return null;
    const initially = input.checked;
    input.click();
    return { initially_checked: initially, checked_after_click: input.checked };
  });
  result.canvas = null;
  const canvas = page.locator('#canvas3d');
  if (await canvas.count()) {
    await canvas.scrollIntoViewIfNeeded();
    const png = await canvas.screenshot({ path: args.screenshot });
    result.canvas = await page.evaluate(async (base64) => {
      const image = new Image();
      image.src = 'data:image/png;base64,' + base64;
      await image.decode();
      const c = document.createElement('canvas');
      c.width = image.naturalWidth;
      c.height = image.naturalHeight;
      const g = c.getContext('2d');
      g.drawImage(image, 0, 0);
      const pixels = g.getImageData(0, 0, c.width, c.height).data;
      const at = 4 * (4 * c.width + 4);
      const background = [pixels[at], pixels[at + 1], pixels[at + 2]];
      let different = 0, sum = 0, sum2 = 0;
      const n = c.width * c.height;
      for (let i = 0; i < pixels.length; i += 4) {
        if (Math.max(Math.abs(pixels[i] - background[0]), Math.abs(pixels[i + 1] - background[1]),
                     Math.abs(pixels[i + 2] - background[2])) > 16) ++different;
        const grey = (pixels[i] + pixels[i + 1] + pixels[i + 2]) / 3;
        sum += grey;
        sum2 += grey * grey;
      }
      const mean = sum / n;
      return { width: c.width, height: c.height, non_background_share: different / n,
               stddev: Math.sqrt(Math.max(0, sum2 / n - mean * mean)) };
    }, png.toString('base64'));
    if (args.screenshot) result.canvas.screenshot = args.screenshot;
  }
} catch (error) {
  console.error(`error: ${error.message}`);
  console.log(JSON.stringify(result));
  process.exitCode = 1;
} finally {
  if (context) await context.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
if (!process.exitCode) console.log(JSON.stringify(result));
