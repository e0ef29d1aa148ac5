// What the viewer's browser tests (viewer_*.mjs) share: the daemon they start with its models
// uploaded (viewerSuite), opening /view/ID and reading its pixels back, pixel masks and counts,
// and the generated OBJs some of them draw.
import { createRequire } from 'node:module';
import { existsSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { Daemon, SAMPLE_DIR, SOURCE_ROOT, openPage, runSuite } from './harness.mjs';

export const WAIT = { timeout: 90000 };
export const CORPUS = process.env.VITRINE_CORPUS || path.join(SOURCE_ROOT, '..', 'shared', 'corpus');
export let daemon; // set by viewerSuite's setUp
export const ids = {}; // the uploaded models' ids by name: vase, flat, textured (when the corpus has it)

export async function uploadFiles(files, name) {
  const form = new FormData();
  for (const [fname, bytes] of files) form.append('file', new Blob([bytes]), fname);
  if (name) form.append('name', name);
  const res = await fetch(daemon.url('/api/models'), { method: 'POST', body: form });
  const body = await res.json();
  if (res.status !== 201) throw new Error(`upload ${name}: ${res.status} ${JSON.stringify(body)}`);
  return body.id;
}

// node_modules/three's folder, or null (said: the test is skipped) before npm ci.
export function threeRoot(what) {
  try {
    return path.dirname(path.dirname(createRequire(path.join(SOURCE_ROOT, 'package.json')).resolve('three')));
  } catch {
    console.log(`skip ${what}: node_modules/three missing (npm ci)`);
    return null;
  }
}

export async function openViewer(ctx, id, { viewport = { width: 640, height: 480 }, hash = '' } = {}) {
  const { page, watched, context } = await openPage(ctx.browser, null, { viewport });
  await page.goto(daemon.url(`/view/${id}${hash}`));
  await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
  await installRenderAndRead(page);
  return { page, watched, context };
}

// In the page: window.renderAndRead() draws a frame now and returns its RGBA pixels.
export function installRenderAndRead(page) {
  return page.evaluate(() => {
    window.renderAndRead = () => {
      const v = window.vitrine.viewer;
      v.render();
      const gl = v.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
      const px = new Uint8Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
      return px;
    };
  });
}

// Renders now and reads the canvas back: {w, h, px (RGBA bytes, bottom row first)}.
export function grab(page) {
  return page.evaluate(() => {
    const v = window.vitrine.viewer, gl = v.gl;
    v.render();
    const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    return { w, h, px: Array.from(px), bg: v.background.map((c) => Math.round(c * 255)) };
  });
}

// Pixels that differ from the background by more than `tol` in some channel.
export function covered(img, tol = 12) {
  const out = new Uint8Array(img.w * img.h);
  for (let i = 0; i < out.length; i++) {
    const p = i * 4;
    out[i] = Math.abs(img.px[p] - img.bg[0]) > tol || Math.abs(img.px[p + 1] - img.bg[1]) > tol ||
      Math.abs(img.px[p + 2] - img.bg[2]) > tol ? 1 : 0;
  }
  return out;
}

export const count = (mask) => mask.reduce((n, v) => n + v, 0);

export function differing(a, b, tol = 8) {
  let n = 0;
  for (let i = 0; i < a.px.length; i += 4) {
    if (Math.abs(a.px[i] - b.px[i]) > tol || Math.abs(a.px[i + 1] - b.px[i + 1]) > tol ||
        Math.abs(a.px[i + 2] - b.px[i + 2]) > tol) n++;
  }
  return n;
}

export const close = (a, b, eps = 1e-6) => a.length === b.length && a.every((v, i) => Math.abs(v - b[i]) < eps);

// A UV sphere, red, for the lighting test: smooth shading spreads over many colours.
export function sphereObj() {
  const lines = ['mtllib red.mtl', 'usemtl red', 's 1'];
  const n = 32, m = 16;
  for (let j = 0; j <= m; j++) {
    for (let i = 0; i <= n; i++) {
      const th = (i / n) * 2 * Math.PI, ph = (j / m) * Math.PI;
      lines.push(`v ${Math.sin(ph) * Math.cos(th)} ${Math.cos(ph)} ${Math.sin(ph) * Math.sin(th)}`);
    }
  }
  const at = (i, j) => j * (n + 1) + i + 1;
  for (let j = 0; j < m; j++) {
    for (let i = 0; i < n; i++) lines.push(`f ${at(i, j)} ${at(i, j + 1)} ${at(i + 1, j + 1)} ${at(i + 1, j)}`);
  }
  return `${lines.join('\n')}\n`;
}

// n x n quads of a wavy sheet, each quad's second triangle sharing an edge with the next
// quad's first (as exporters that write rows of quads in order do): over 65,535 vertices.
export function stripSheetObj(n) {
  const lines = [];
  for (let y = 0; y <= n; y++) {
    for (let x = 0; x <= n; x++)
      lines.push(`v ${x / n - 0.5} ${y / n - 0.5} ${(0.08 * Math.sin(x / 15) * Math.cos(y / 25)).toFixed(5)}`);
  }
  for (let y = 0; y < n; y++) {
    for (let x = 0; x < n; x++) {
      const a = y * (n + 1) + x + 1, c = a + n + 1;
      lines.push(`f ${a} ${c} ${c + 1} ${a + 1}`);
    }
  }
  return `${lines.join('\n')}\n`;
}

// Runs the tests against a fresh daemon with these of the models uploaded: 'vase' (the sample,
// textured), 'flat' (a red UV sphere), 'textured' (the corpus's box-textured, where present).
export async function viewerSuite(tests, models) {
  await runSuite(tests, {
    async setUp() {
      daemon = await new Daemon().start();
      if (models.includes('vase')) {
        ids.vase = await uploadFiles(['vase.obj', 'vase.mtl', 'checker.png'].map(
          (n) => [n, readFileSync(path.join(SAMPLE_DIR, n))]), 'vase');
      }
      if (models.includes('flat')) {
        ids.flat = await uploadFiles([['sphere.obj', sphereObj()],
          ['red.mtl', 'newmtl red\nKd 0.8 0.1 0.1\nKs 0 0 0\n']], 'red sphere');
      }
      const box = path.join(CORPUS, 'obj2gltf', 'box-textured');
      if (models.includes('textured') && existsSync(box)) {
        ids.textured = await uploadFiles(['box-textured.obj', 'box-textured.mtl', 'cesium.png'].map(
          (n) => [n, readFileSync(path.join(box, n))]), 'box-textured');
      }
    },
    async tearDown() {
      if (daemon) await daemon.stop();
    },
  });
}
