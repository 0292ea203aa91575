#!/usr/bin/env node
// Checks a .glb two ways and prints what a test asserts, as one JSON object on stdout:
//   validator: Khronos' glTF validator's report (numErrors, numWarnings, the first messages);
//   three: what three.js's GLTFLoader made of it in headless Chromium (vertex count, bounding
//          box size in metres, camera names, console and page errors).
// The page and its modules are served from disk through request interception at
// http://glb.test/ (an address that never reaches the network): three.module.min.js as "three",
// three's GLTFLoader and BufferGeometryUtils, and the file itself.
//
// Usage: node check_glb.mjs --glb FILE.glb --models DIR [--chromium PATH]
//   DIR: the models folder scripts/fetch_web.sh fills (three.module.min.js, three_examples/,
//        node_modules/{playwright-core,gltf-validator}).
// Exits 0 when the file could be inspected, 1 (with a message on stderr) when not.
import path from 'node:path';
import fs from 'node:fs';
import os from 'node:os';
import { createRequire } from 'node:module';

const args = { chromium: process.env.CHROMIUM_PATH || '/usr/bin/chromium' };
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; i += 2) {
  if (argv[i] === '--glb') args.glb = argv[i + 1];
  else if (argv[i] === '--models') args.models = argv[i + 1];
  else if (argv[i] === '--chromium') args.chromium = argv[i + 1];
  else { console.error(`error: unknown argument ${argv[i]}`); process.exit(1); }
}
if (!args.glb || !args.models || !fs.existsSync(args.glb)) {
  console.error('usage: node check_glb.mjs --glb FILE.glb --models DIR [--chromium PATH]');
  process.exit(1);
}
const require = createRequire(path.join(path.resolve(args.models), 'node_modules', 'noop.js'));
const bytes = fs.readFileSync(args.glb);

const validator = require('gltf-validator');
const report = await validator.validateBytes(new Uint8Array(bytes));
const result = {
  validator: {
    numErrors: report.issues.numErrors,
    numWarnings: report.issues.numWarnings,
    messages: report.issues.messages.slice(0, 10).map((m) => `${m.code}: ${m.message} (${m.pointer})`),
  },
};

const page_html = `<!DOCTYPE html><html><head><meta charset="utf-8">
<script type="importmap">{"imports": {"three": "/three.module.min.js"}}</script></head><body>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from '/three_examples/loaders/GLTFLoader.js';
new GLTFLoader().load('/face.glb', (gltf) => {
  let vertices = 0;
  const attributes = [];
  gltf.scene.traverse((object) => {
    if (object.isMesh) {
      vertices += object.geometry.attributes.position.count;
      attributes.push(...Object.keys(object.geometry.attributes));
    }
  });
  const size = new THREE.Box3().setFromObject(gltf.scene.children[0]).getSize(new THREE.Vector3());
  window.result = { vertices, attributes, size: [size.x, size.y, size.z],
                    cameras: gltf.cameras.map((c) => c.name),
                    fov_deg: gltf.cameras.map((c) => c.fov) };
}, undefined, (error) => { window.result = { error: String(error) }; });
</script></body></html>`;
const files = {
  '/index.html': ['text/html', Buffer.from(page_html)],
  '/three.module.min.js': ['text/javascript', path.join(args.models, 'three.module.min.js')],
  '/three_examples/loaders/GLTFLoader.js':
      ['text/javascript', path.join(args.models, 'three_examples/loaders/GLTFLoader.js')],
  '/three_examples/utils/BufferGeometryUtils.js':
      ['text/javascript', path.join(args.models, 'three_examples/utils/BufferGeometryUtils.js')],
  '/face.glb': ['model/gltf-binary', bytes],
};

const { chromium } = require('playwright-core');
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'dpface-glb-profile-'));
const three = { console_errors: [], page_errors: [], failed_requests: [] };
let context;
try {
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: args.chromium, headless: true,
    args: ['--headless', '--no-sandbox', '--no-first-run', '--disable-background-networking',
           '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  const page = context.pages()[0] || await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') three.console_errors.push(m.text()); });
  page.on('pageerror', (e) => three.page_errors.push(e.message));
  await page.route('**/*', (route) => {
    const url = new URL(route.request().url());
    const file = url.host === 'glb.test' ? files[url.pathname] : undefined;
    if (!file) { three.failed_requests.push(url.href); return route.abort(); }
    const [contentType, body] = file;
    return route.fulfill({ status: 200, contentType,
                           body: Buffer.isBuffer(body) ? body : fs.readFileSync(body) });
  });
  await page.goto('http://glb.test/index.html');
  await page.waitForFunction(() => window.result !== undefined, null, { timeout: 60000 });
  Object.assign(three, await page.evaluate(() => window.result));
} catch (error) {
  three.error = String(error);
} finally {
  if (context) await context.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
result.three = three;
console.log(JSON.stringify(result));
