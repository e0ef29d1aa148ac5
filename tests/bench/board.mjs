#!/usr/bin/env node
// Scene benchmark (not a test: it never fails on slow numbers). In headless Chromium
// (SwiftShader), the real vitrined (release build when there is one) and vitrine.js:
//
//   1. A circuit board of 1,000 placed components from 20 distinct models (uploaded OBJ
//      parts) plus 5,000 trace segments on two layers, made by POST /api/boards: draw calls per
//      frame (target: at most 50) and frame time (render + 1x1 readPixels, median), against
//      the same scene drawn one call per geometry per instance (the 2012 library's way: the
//      viewer's instancing off, and every trace a placed copy of one line of its own), in the
//      same run. Prints the ratio.
//   2. The largest number of models at which a frame stays under 16.7 ms (60 fps): for a
//      12-triangle cube and a 960-triangle sphere (the 2012 library held 60 fps to about 370
//      simple models on a 2012 GPU), doubling the count until a frame takes longer, then
//      halving the step.
//
// Usage: node tests/bench/board.mjs [--frames N]
// Environment: VITRINED (default build-rel/server/vitrined, else build/).
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { Daemon, launchBrowser, loadPlaywright } from '../browser/harness.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '..', '..');
const FRAMES = Number(process.argv[process.argv.indexOf('--frames') + 1]) || 20;
const REL = path.join(ROOT, 'build-rel', 'server', 'vitrined');
const BINARY = process.env.VITRINED || (fs.existsSync(REL) ? REL : undefined);
const log = (s) => process.stderr.write(s + '\n');

// A random but repeatable sequence.
let seed = 12345;
const rnd = () => ((seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648);

// Component k: a body and two terminals, each a box, sized by k (Y up, resting on y = 0).
function partObj(k) {
  const w = 1 + (k % 5) * 0.8, d = 0.6 + (k % 4) * 0.5, h = 0.4 + (k % 3) * 0.5;
  const boxes = [[-w / 2, 0.02, -d / 2, w / 2, h, d / 2], [-w / 2 - 0.3, 0, -d / 2, -w / 2, h * 0.8, d / 2],
    [w / 2, 0, -d / 2, w / 2 + 0.3, h * 0.8, d / 2]];
  const lines = [];
  boxes.forEach(([x0, y0, z0, x1, y1, z1], b) => {
    lines.push(`o part${b}`);
    for (const [x, y, z] of [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1],
      [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]) lines.push(`v ${x} ${y} ${z}`);
    const o = b * 8;
    for (const f of [[1, 4, 3, 2], [5, 6, 7, 8], [1, 2, 6, 5], [2, 3, 7, 6], [3, 4, 8, 7], [4, 1, 5, 8]])
      lines.push('f ' + f.map((i) => i + o).join(' '));
  });
  return lines.join('\n') + '\n';
}

const PAGE = `<!doctype html><html><body style="margin:0">
<canvas id="c" width="800" height="600" style="width:800px;height:600px"></canvas>
<script type="module">
import { Viewer } from '/vitrine.js';
const rgb = (h) => [0, 2, 4].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
// As viewer.js does: a stored model's manifest, or the scene's own URL for a primitive (the
// first instance's where several are the same).
function url(id, spec, i, firsts) {
  if (spec.model) return '/api/models/' + spec.model + '/model.gltf';
  const key = JSON.stringify(spec.primitive);
  if (!firsts.has(key)) firsts.set(key, i);
  return '/api/scenes/' + id + '/primitive/' + firsts.get(key) + '.gltf';
}
// Loads a stored scene into a new viewer and times frames.
window.run = async (id, { instancing = true, merging = true, frames = 20 } = {}) => {
  const scene = await (await fetch('/api/scenes/' + id)).json();
  const firsts = new Map();
  const old = document.getElementById('c'), canvas = old.cloneNode();
  old.replaceWith(canvas);
  const v = new Viewer(canvas, { controls: false, instancing, merging });
  await Promise.all(scene.instances.map(async (s, i) => {
    const m = await v.load(url(id, s, i, firsts));
    const t = s.translation || [0, 0, 0];
    m.setPosition(...t);
    if (s.quaternion) m.setQuaternion(s.quaternion); else if (s.rotation) m.setRotation(...s.rotation);
    if (s.scale !== undefined) Array.isArray(s.scale) ? m.setScale(...s.scale) : m.setScale(s.scale);
    if (s.color) m.setColor(...rgb(s.color));
  }));
  v.frame();
  const gl = v.gl, px = new Uint8Array(4);
  const frame = () => { v.render(); gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); };
  frame(); frame();
  const times = [];
  for (let i = 0; i < frames; i++) {
    const t0 = performance.now();
    frame();
    times.push(performance.now() - t0);
  }
  times.sort((a, b) => a - b);
  const out = { drawCalls: v.drawCalls, ms: times[times.length >> 1] };
  v.gl.getExtension('WEBGL_lose_context')?.loseContext();
  return out;
};
window.ready = true;
</script></body></html>`;

async function main() {
  const daemon = await new Daemon(['--quiet', '--max-upload', '64M'], BINARY ? { binary: BINARY } : {}).start();
  const pw = await loadPlaywright();
  const browser = await launchBrowser(pw.chromium);
  try {
    log('uploading 20 part models');
    const ids = [];
    for (let k = 0; k < 20; k++) ids.push((await daemon.uploadObj(`part${k}`, partObj(k))).id);
    // 1,000 parts on a 200 x 150 mm board, a tenth of them underneath; 5,000 trace segments.
    const rows = [];
    for (let i = 0; i < 1000; i++) {
      rows.push(`P${i} v PKG${i % 20} ${(5 + rnd() * 190).toFixed(3)} ${(5 + rnd() * 140).toFixed(3)} ` +
        `${[0, 90, 180, 270][i % 4]} ${i % 10 === 9 ? 'bottom' : 'top'}`);
    }
    const packages = Object.fromEntries(ids.map((id, k) => [`PKG${k}`, { model: id }]));
    const traces = [];
    for (let i = 0; i < 5000; i++) {
      const x = rnd() * 200, y = rnd() * 150, a = rnd() * Math.PI * 2, l = 2 + rnd() * 10;
      traces.push({ x1: +x.toFixed(3), y1: +y.toFixed(3), x2: +(x + l * Math.cos(a)).toFixed(3),
        y2: +(y + l * Math.sin(a)).toFixed(3), width: 0.25, layer: i % 5 === 4 ? 'B.Cu' : 'F.Cu' });
    }
    const board = { name: 'bench', board: { width: 200, height: 150, thickness: 1.6 },
      positions: `# Ref Val Package PosX PosY Rot Side\n${rows.join('\n')}\n`, packages, traces };
    const res = await fetch(daemon.url('/api/boards'), { method: 'POST', body: JSON.stringify(board),
      headers: { 'Content-Type': 'application/json' } });
    const made = await res.json();
    if (res.status !== 201) throw new Error(`board: ${res.status} ${JSON.stringify(made)}`);
    const scene = await (await fetch(daemon.url(made.urls.scene))).json();
    // The baseline: every trace its own placed copy of one unit line (one draw each), and the
    // viewer's instancing off (one draw per geometry per part).
    // (its round caps as finely cut as the board's batches).
    const segments = scene.instances.find((s) => s.name.startsWith('traces ')).primitive.params.segments;
    const line = { type: 'line', params: { a: '0,0', b: '1,0', width: 0.25, segments } };
    const baseline = { instances: scene.instances.filter((s) => !s.name.startsWith('traces ')) };
    for (const t of traces) {
      const dx = t.x2 - t.x1, dy = t.y2 - t.y1, len = Math.hypot(dx, dy);
      const back = t.layer === 'B.Cu';
      baseline.instances.push({ primitive: line, translation: [t.x1, back ? -1.62 : 0.02, -t.y1],
        rotation: [-90, 0, Math.atan2(dy, dx) * 180 / Math.PI], scale: [len, 1, 1] });
    }
    const store = async (doc) => {
      const r = await fetch(daemon.url('/api/scenes'), { method: 'POST', body: JSON.stringify(doc),
        headers: { 'Content-Type': 'application/json' } });
      const j = await r.json();
      if (r.status !== 201) throw new Error(`scene: ${r.status} ${JSON.stringify(j)}`);
      return j.id;
    };
    const baseId = await store(baseline);
    const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
    await page.route('**/__board.html', (r) => r.fulfill({ status: 200, contentType: 'text/html', body: PAGE }));
    await page.goto(daemon.url('/__board.html'));
    await page.waitForFunction(() => window.ready);
    log('board: ours');
    const ours = await page.evaluate(([s, f]) => window.run(s, { frames: f }), [made.id, FRAMES]);
    log('board: one call per geometry per instance');
    const base = await page.evaluate(([s, f]) => window.run(s, { instancing: false, merging: false, frames: f }), [baseId, FRAMES]);
    console.log('\n## Board: 1,000 parts from 20 models, 5,000 trace segments (800x600)\n');
    console.log('| drawing | draw calls per frame | frame (median of ' + FRAMES + ') |');
    console.log('|---|---|---|');
    console.log(`| vitrine (instanced parts, batched traces) | ${ours.drawCalls} | ${ours.ms.toFixed(1)} ms |`);
    console.log(`| one call per geometry per instance | ${base.drawCalls} | ${base.ms.toFixed(1)} ms |`);
    console.log(`\nratio: ${(base.ms / ours.ms).toFixed(1)}x faster, ${(base.drawCalls / ours.drawCalls).toFixed(0)}x fewer draw calls ` +
      `(target: at most 50 calls: ${ours.drawCalls <= 50 ? 'met' : 'not met'})`);

    // 2. Models at 60 fps.
    console.log('\n## Models drawn under 16.7 ms a frame (800x600)\n');
    console.log('| model | largest count under 16.7 ms | its frame | draw calls |');
    console.log('|---|---|---|---|');
    for (const [label, prim] of [['cube (12 triangles)', { type: 'box', params: {} }],
      ['sphere (960 triangles)', { type: 'sphere', params: { segments: 32 } }]]) {
      const at = async (n) => {
        const side = Math.ceil(Math.sqrt(n)), inst = [];
        for (let i = 0; i < n; i++) inst.push({ primitive: prim, translation: [(i % side) * 1.5, 0, Math.floor(i / side) * 1.5] });
        const sid = await store({ instances: inst });
        return page.evaluate(([s, f]) => window.run(s, { frames: f }), [sid, Math.min(FRAMES, 10)]);
      };
      let lo = 0, loR = null, hi = 0, n = 1;
      for (;;) { // double until over
        const r = await at(n);
        log(`${label}: ${n} -> ${r.ms.toFixed(1)} ms`);
        if (r.ms < 16.7) { lo = n; loR = r; n *= 2; if (n > 1 << 20) break; } else { hi = n; break; }
      }
      for (let step = 0; hi && step < 4; step++) { // then bisect
        const mid = Math.round((lo + hi) / 2), r = await at(mid);
        log(`${label}: ${mid} -> ${r.ms.toFixed(1)} ms`);
        if (r.ms < 16.7) { lo = mid; loR = r; } else hi = mid;
      }
      console.log(`| ${label} | ${lo.toLocaleString()} | ${loR ? loR.ms.toFixed(1) : '-'} ms | ${loR ? loR.drawCalls : '-'} |`);
    }
  } finally {
    await browser.close();
    await daemon.stop();
  }
}

main().catch((e) => { console.error(e); process.exit(1); });
