#!/usr/bin/env node
// Viewer benchmark (not a test: it never fails on slow numbers). In headless Chromium
// (SwiftShader), vitrine.js against three.js r0.187 from node_modules:
//
//   1. Load time, from navigation to "ready":
//      a. the ~2M-triangle torus (tests/bench/gen_obj.py --size full, 168 MB OBJ): ours =
//         viewer.load() of the converted glTF resolved and a 1x1 readPixels done (buffers on
//         the GPU, no frame drawn); three.js = OBJLoader's FileLoader fetch of the OBJ, parse(),
//         then one render with every mesh's drawRange cut to one triangle (which uploads every
//         attribute whole) and a 1x1 readPixels.
//      b. a 100k-triangle grid: both up to the first finished frame (render + 1x1 readPixels).
//   2. Frame time for 100, 1,000 and 10,000 copies of a 12-triangle cube: ours = viewer.load()
//      of one URL N times (instanced), viewer.render() + 1x1 readPixels per frame; three.js =
//      GLTFLoader on the same glTF, one Mesh per copy, renderer.render() + 1x1 readPixels.
//      Also shown: three.js with MeshPhongMaterial (shading closer to vitrine's Blinn-Phong than
//      GLTFLoader's MeshStandardMaterial) and with one InstancedMesh (for reference).
// Other processes' share of the CPUs during each part is printed: this VM is shared.
//
// Usage: node tests/bench/viewer.mjs [--quick] [--runs N] [--only load|frames] [--shaders DIR]
//                                    [--keep] [--shots DIR]
//   --quick     no 2M case, fewer frames, one round of frame pages (about a minute)
//   --only X    only the load-time part, or only the frame-time part
//   --runs N    load runs per side and model (default 3; the median is printed)
//   --shaders DIR  also time ours with DIR's mesh.vert and mesh.frag (a line under the frame
//               table), to try a shader change against the checkout's shaders in the same run
//   --keep      keep the temp directory (web root, data) and print its path
//   --shots DIR save a screenshot of every frame-time page and of the 100k load pages
// Environment: VITRINED (default build-rel/server/vitrined if it serves /shaders/, else
// build/), CHROMIUM (/usr/bin/chromium), VITRINE_BENCH_CACHE (/tmp/vitrine-bench, where
// gen_obj.py writes).
// Tables go to stdout, progress to stderr. See tests/bench/README.md, "The viewer".
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { launchBrowser, loadPlaywright } from '../browser/harness.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '..', '..');
const VIEWPORT = { width: 800, height: 600 };
const COPIES = [100, 1000, 10000];

// ---- Options -------------------------------------------------------------------------------

const opts = { quick: false, runs: 3, keep: false, shots: null, only: null, shaders: null };
{
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--quick') opts.quick = true;
    else if (a === '--keep') opts.keep = true;
    else if (a === '--runs') opts.runs = Math.max(1, Number(argv[++i]) || 1);
    else if (a === '--shots') opts.shots = path.resolve(argv[++i]);
    else if (a === '--shaders') opts.shaders = path.resolve(argv[++i]);
    else if (a === '--only' && ['load', 'frames'].includes(argv[i + 1])) opts.only = argv[++i];
    else if (a === '-h' || a === '--help') {
      const lines = fs.readFileSync(fileURLToPath(import.meta.url), 'utf8').split('\n').slice(1);
      console.log(lines.slice(0, lines.findIndex((l) => !l.startsWith('//'))).map((l) => l.slice(3)).join('\n'));
      process.exit(0);
    } else {
      console.error(`unknown option ${a} (try --help)`);
      process.exit(2);
    }
  }
}
// Timed frames per page and copy count (after 2 untimed ones), and pages per side and count.
const FRAMES = opts.quick ? { 100: 10, 1000: 6, 10000: 3 } : { 100: 30, 1000: 15, 10000: 8 };
const ROUNDS = opts.quick ? 1 : 3;

const log = (...a) => console.error('#', ...a);
// Something the bench cannot run without: main() cleans up, prints the message, exits 2.
class Fatal extends Error {}
const die = (msg) => {
  throw new Fatal(msg);
};

// ---- Inputs --------------------------------------------------------------------------------

const CUBE_OBJ = `# 12-triangle cube (tests/bench/viewer.mjs)
o cube
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 0 1 0
vn -1 0 0
vn 1 0 0
f 1//1 4//1 3//1 2//1
f 5//2 6//2 7//2 8//2
f 1//3 2//3 6//3 5//3
f 4//4 8//4 7//4 3//4
f 1//5 5//5 8//5 4//5
f 2//6 3//6 7//6 6//6
`;

// An n x n grid of quads (2 n^2 triangles) on a gentle wave, with texcoords and analytic
// normals (f p/p/p), deterministic. n = 224: 100,352 triangles, 50,625 vertices, ~4 MB.
function gridObj(n) {
  const k = 2 * Math.PI * 4, a = 0.03;
  const out = [`# ${2 * n * n}-triangle grid (tests/bench/viewer.mjs)`, 'o grid'];
  const v = [], vt = [], vn = [];
  for (let j = 0; j <= n; j++) {
    for (let i = 0; i <= n; i++) {
      const x = i / n - 0.5, z = j / n - 0.5;
      const y = a * Math.sin(k * x) * Math.cos(k * z);
      const dx = a * k * Math.cos(k * x) * Math.cos(k * z), dz = -a * k * Math.sin(k * x) * Math.sin(k * z);
      const l = Math.hypot(dx, 1, dz);
      v.push(`v ${x.toFixed(6)} ${y.toFixed(6)} ${z.toFixed(6)}`);
      vt.push(`vt ${(i / n).toFixed(6)} ${(j / n).toFixed(6)}`);
      vn.push(`vn ${(-dx / l).toFixed(6)} ${(1 / l).toFixed(6)} ${(-dz / l).toFixed(6)}`);
    }
  }
  const lines = out.concat(v, vt, vn);
  const at = (i, j) => { const p = j * (n + 1) + i + 1; return `${p}/${p}/${p}`; };
  for (let j = 0; j < n; j++) {
    for (let i = 0; i < n; i++) lines.push(`f ${at(i, j)} ${at(i, j + 1)} ${at(i + 1, j + 1)} ${at(i + 1, j)}`);
  }
  return `${lines.join('\n')}\n`.replace(/ -0\.000000/g, ' 0.000000');
}

function torusFull() {
  const cache = process.env.VITRINE_BENCH_CACHE || '/tmp/vitrine-bench';
  const r = spawnSync('python3', [path.join(HERE, 'gen_obj.py'), '--size', 'full', '--cache', cache],
    { encoding: 'utf8', stdio: ['ignore', 'pipe', 'inherit'] });
  if (r.status !== 0) die('tests/bench/gen_obj.py --size full failed');
  return r.stdout.trim().split('\n')[0];
}

// ---- The web root --------------------------------------------------------------------------

// hard link where possible (vitrined refuses symlinks), else a copy
function place(src, dst) {
  try {
    fs.linkSync(src, dst);
  } catch {
    fs.copyFileSync(src, dst);
  }
}

// three's module build and the loaders, flat in web/three/, bare 'three' imports rewritten
// (no import maps under script-src 'self').
function copyThree(dst) {
  const three = path.join(ROOT, 'node_modules', 'three');
  fs.mkdirSync(dst, { recursive: true });
  const files = [['build/three.module.js', 'three.module.js'], ['build/three.core.js', 'three.core.js'],
    ['examples/jsm/loaders/OBJLoader.js', 'OBJLoader.js'], ['examples/jsm/loaders/MTLLoader.js', 'MTLLoader.js'],
    ['examples/jsm/loaders/GLTFLoader.js', 'GLTFLoader.js'],
    ['examples/jsm/utils/BufferGeometryUtils.js', 'BufferGeometryUtils.js'],
    ['examples/jsm/utils/SkeletonUtils.js', 'SkeletonUtils.js']];
  for (const [from, to] of files) {
    let text = fs.readFileSync(path.join(three, from), 'utf8');
    text = text.replace(/from\s+['"]three['"]/g, "from './three.module.js'")
      .replace(/from\s+['"]\.\.\/utils\/([\w.]+)['"]/g, "from './$1'");
    const bare = /^\s*(?:import|export)[^'"]*from\s+['"]([^./'"][^'"]*)['"]/m.exec(text);
    if (bare) die(`${from} imports '${bare[1]}', which the bench does not provide`);
    for (const m of text.matchAll(/from\s+['"]\.\/([\w.]+)['"]/g)) {
      if (!files.some(([, name]) => name === m[1])) die(`${from} imports ./${m[1]}, not copied`);
    }
    fs.writeFileSync(path.join(dst, to), text);
  }
}

const page = (entry) => `<!doctype html>
<html><head><meta charset="utf-8"><title>vitrine viewer bench</title>
<link rel="stylesheet" href="/bench.css">
<script type="module" src="${entry}"></script>
</head><body><canvas id="c"></canvas></body></html>
`;

function makeWebRoot(tmp) {
  const web = path.join(tmp, 'web');
  fs.mkdirSync(path.join(tmp, 'shaders'), { recursive: true });
  fs.mkdirSync(web, { recursive: true });
  for (const f of ['vitrine.js', 'math.js']) fs.copyFileSync(path.join(ROOT, 'web', f), path.join(web, f));
  fs.cpSync(path.join(ROOT, 'web', 'vitrine'), path.join(web, 'vitrine'), { recursive: true });
  for (const f of fs.readdirSync(path.join(ROOT, 'shaders'))) {
    fs.copyFileSync(path.join(ROOT, 'shaders', f), path.join(tmp, 'shaders', f));
  }
  copyThree(path.join(web, 'three'));
  if (opts.shaders) {
    fs.mkdirSync(path.join(web, 'alt-shaders'));
    for (const f of ['mesh.vert', 'mesh.frag']) {
      fs.copyFileSync(path.join(opts.shaders, f), path.join(web, 'alt-shaders', f));
    }
  }
  fs.copyFileSync(path.join(HERE, 'viewer-page.js'), path.join(web, 'bench-page.js'));
  const files = {
    'bench.css': `html, body { margin: 0; background: #fff; }\ncanvas { display: block; width: ${VIEWPORT.width}px; height: ${VIEWPORT.height}px; }\n`,
    'ours.html': page('ours.js'),
    'viewer.html': page('/ours.js'), // served for /embed/ID
    'ours.js': "import { Viewer } from './vitrine.js';\nimport { runOurs } from './bench-page.js';\n\n" +
      'window.__done = runOurs(Viewer);\n',
    'three-obj.html': page('three-obj.js'),
    'three-obj.js': "import * as THREE from './three/three.module.js';\n" +
      "import { OBJLoader } from './three/OBJLoader.js';\nimport { MTLLoader } from './three/MTLLoader.js';\n" +
      "import { runThreeObj } from './bench-page.js';\n\nwindow.__done = runThreeObj(THREE, { OBJLoader, MTLLoader });\n",
    'three-gltf.html': page('three-gltf.js'),
    'three-gltf.js': "import * as THREE from './three/three.module.js';\n" +
      "import { GLTFLoader } from './three/GLTFLoader.js';\nimport { runThreeGltf } from './bench-page.js';\n\n" +
      'window.__done = runThreeGltf(THREE, { GLTFLoader });\n',
  };
  for (const [name, text] of Object.entries(files)) fs.writeFileSync(path.join(web, name), text);
  return web;
}

// ---- vitrined ------------------------------------------------------------------------------

function startDaemon(bin, tmp, web) {
  const proc = spawn(bin, ['--listen', '127.0.0.1:0', '--data', path.join(tmp, 'data'), '--web', web,
    '--quiet'], { stdio: ['ignore', 'pipe', 'pipe'] });
  let err = '';
  proc.stderr.on('data', (d) => { err += d; });
  return new Promise((resolve, reject) => {
    let out = '';
    const timer = setTimeout(() => reject(new Error(`vitrined did not start: ${err}`)), 60000);
    proc.stdout.on('data', (d) => {
      out += d;
      const m = /http:\/\/127\.0\.0\.1:(\d+)\//.exec(out);
      if (m) {
        clearTimeout(timer);
        resolve({ proc, base: `http://127.0.0.1:${m[1]}` });
      }
    });
    proc.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`vitrined exited (${code}): ${err}`));
    });
  });
}

async function upload(base, name, body) {
  const t0 = performance.now();
  const res = await fetch(`${base}/api/models?filename=${encodeURIComponent(name)}&name=${encodeURIComponent(name)}`,
    { method: 'POST', headers: { 'Content-Type': 'model/obj' }, body });
  const json = await res.json().catch(() => ({}));
  if (res.status !== 201) die(`upload of ${name}: ${res.status} ${JSON.stringify(json).slice(0, 300)}`);
  log(`uploaded ${name} (${(body.length / 1e6).toFixed(1)} MB, ${json.stats.counts.triangles.toLocaleString('en')} ` +
      `triangles) in ${((performance.now() - t0) / 1000).toFixed(2)} s`);
  return json;
}

// ---- Browser -------------------------------------------------------------------------------

async function loadChromium() {
  const pw = await loadPlaywright(); // the suites' Chromium and PLATFORM.md's flags
  if (!pw.chromium) die(pw.why);
  return pw.chromium;
}

// How busy the machine was with other work between two snapshots: the CPU time /proc/stat
// counts as busy (steal included: the host's other guests) less what this process and its
// descendants used (waited-for children included), as a share of all CPUs' time.
function snapshot() {
  const f = fs.readFileSync('/proc/stat', 'utf8').split('\n')[0].trim().split(/\s+/).slice(1).map(Number);
  const busy = (f[0] + f[1] + f[2] + f[5] + f[6] + f[7]) * 10;
  const tree = (pid) => {
    const stat = fs.readFileSync(`/proc/${pid}/stat`, 'utf8');
    const x = stat.slice(stat.lastIndexOf(')') + 2).split(' ').map(Number);
    return (x[11] + x[12] + x[13] + x[14]) * 10;
  };
  let ours = tree(process.pid);
  for (const d of fs.readdirSync('/proc')) {
    if (!/^\d+$/.test(d) || Number(d) === process.pid) continue;
    try {
      let pid = Number(d);
      for (let hops = 0; hops < 20 && pid > 1; hops++) {
        const st = fs.readFileSync(`/proc/${pid}/stat`, 'utf8');
        pid = Number(st.slice(st.lastIndexOf(')') + 2).split(' ')[1]);
        if (pid === process.pid) {
          ours += tree(Number(d));
          break;
        }
      }
    } catch { /* gone */ }
  }
  return { t: performance.now(), busy, ours };
}
const otherLoad = (a, b) => Math.max(0, ((b.busy - a.busy) - (b.ours - a.ours)) / ((b.t - a.t) * os.cpus().length));

// Opens url in a fresh context (empty HTTP cache, its own renderer process), waits for the
// page's window.__done and returns it; page errors and failed requests are attached.
async function measure(browser, url, { timeoutMs = 300000, shot = null } = {}) {
  const context = await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 });
  const p = await context.newPage();
  const problems = [];
  p.on('pageerror', (e) => problems.push(String(e)));
  p.on('console', (m) => { if (m.type() === 'error') problems.push(m.text()); });
  p.on('response', (r) => { if (r.status() >= 400) problems.push(`${r.status()} ${r.url()}`); });
  let timer;
  try {
    const run = (async () => {
      await p.goto(url, { timeout: timeoutMs });
      await p.waitForFunction(() => window.__done !== undefined, null, { timeout: timeoutMs });
      return p.evaluate(() => window.__done);
    })();
    const result = await Promise.race([run, new Promise((_, reject) => {
      timer = setTimeout(() => reject(new Error(`no result in ${timeoutMs / 1000} s`)), timeoutMs);
    })]);
    if (shot) {
      await p.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      await p.screenshot({ path: shot });
    }
    if (problems.length && result && !result.error) result.problems = problems;
    if (result && result.error && problems.length) result.error += `\n${problems.join('\n')}`;
    return result;
  } catch (e) {
    return { error: `${e.message}${problems.length ? `\n${problems.join('\n')}` : ''}` };
  } finally {
    clearTimeout(timer);
    await context.close();
  }
}

// ---- Formatting ----------------------------------------------------------------------------

const median = (xs) => {
  const s = xs.filter(Number.isFinite).sort((a, b) => a - b);
  if (!s.length) return NaN;
  return s.length % 2 ? s[s.length >> 1] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};
const ms = (x) => (Number.isFinite(x) ? (x >= 100 ? x.toFixed(0) : x >= 10 ? x.toFixed(1) : x.toFixed(2)) : 'failed');
const ratio = (a, b) => (Number.isFinite(a) && Number.isFinite(b) && b > 0 ? `${(a / b).toFixed(2)}×` : '–');
const s = (x) => (Number.isFinite(x) ? (x / 1000).toFixed(2) : 'failed');

// ---- Main ----------------------------------------------------------------------------------

async function main() {
  const candidates = process.env.VITRINED ? [process.env.VITRINED]
    : ['build-rel', 'build'].map((b) => path.join(ROOT, b, 'server', 'vitrined')).filter((p) => fs.existsSync(p));
  if (!candidates.length) die('no build with server/vitrined (meson setup build-rel -Dbuildtype=release)');
  const chromium = await loadChromium();
  const started = performance.now();

  const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'vitrine-viewer-bench-'));
  fs.chmodSync(tmp, 0o755);
  let daemon = null, browser = null;
  const cleanup = () => {
    if (daemon && daemon.proc.exitCode === null) daemon.proc.kill('SIGTERM');
    if (!opts.keep) fs.rmSync(tmp, { recursive: true, force: true });
  };
  process.on('SIGINT', () => { cleanup(); process.exit(130); });
  try {
    const web = makeWebRoot(tmp);
    const grid = gridObj(224);
    fs.writeFileSync(path.join(web, 'grid-100k.obj'), grid);
    let torusPath = null;
    if (!opts.quick && opts.only !== 'frames') {
      torusPath = torusFull();
      place(torusPath, path.join(web, 'torus-full.obj'));
    }
    if (opts.shots) fs.mkdirSync(opts.shots, { recursive: true });

    // The release build if it serves the viewer (a stale one may predate /shaders/), else build/.
    let vitrined = null;
    for (const bin of candidates) {
      daemon = await startDaemon(bin, tmp, web);
      const res = await fetch(`${daemon.base}/shaders/mesh.vert`).catch(() => null);
      if (res && res.ok) {
        vitrined = bin;
        break;
      }
      log(`${path.relative(ROOT, bin)} does not serve /shaders/ (${res ? res.status : 'no answer'}): a stale build?`);
      daemon.proc.kill('SIGTERM');
      await new Promise((r) => daemon.proc.once('exit', r));
      daemon = null;
    }
    if (!vitrined) die(`no vitrined among ${candidates.join(', ')} serves /shaders/ (rebuild it)`);
    const { base } = daemon;
    log(`vitrined ${vitrined} at ${base}, web root ${web}`);
    const cube = await upload(base, 'cube.obj', Buffer.from(CUBE_OBJ));
    const gridModel = await upload(base, 'grid-100k.obj', Buffer.from(grid));
    const loads = [{ label: '100k-triangle grid', obj: 'grid-100k.obj', model: gridModel, draw: 'frame',
      objBytes: grid.length }];
    if (torusPath) {
      const body = fs.readFileSync(torusPath); // also warms the page cache for three's fetch
      const torus = await upload(base, 'torus-full.obj', body);
      loads.unshift({ label: '2M-triangle torus', obj: 'torus-full.obj', model: torus, draw: 'upload',
        objBytes: body.length });
    }

    browser = await launchBrowser(chromium);
    const browserVersion = await browser.version();
    log(`Chromium ${browserVersion}, ${os.cpus().length} CPUs`);
    // Ours loads through the product's own route: /embed/ID is answered with the bench page
    // (viewer.html in the bench's web directory) and vitrined's real Link header, which
    // preloads the metadata, manifest and buffer; the page then does what web/viewer.js does.
    const oursLoad = (l) => `${base}/embed/${l.model.id}?test=load&draw=${l.draw}`;
    const threeLoad = (l) => `${base}/three-obj.html?test=load&draw=${l.draw}&url=${encodeURIComponent(`/${l.obj}`)}`;

    // Warm-up (untimed): the first WebGL page of a browser pays for starting the GPU process.
    const grid100k = loads[loads.length - 1];
    for (const u of [oursLoad(grid100k), threeLoad(grid100k)]) {
      const r = await measure(browser, u);
      if (r.error) die(`warm-up ${u}: ${r.error}`);
    }

    const snaps = [snapshot()];
    // 1. Load time: runs interleaved ours, three, ours, three, ...
    const loadRows = [];
    for (const l of opts.only === 'frames' ? [] : loads) {
      const ours = [], three = [];
      for (let r = 0; r < opts.runs; r++) {
        const shot = (side) => (opts.shots && l.draw === 'frame' && r === 0
          ? path.join(opts.shots, `load-${l.obj.replace('.obj', '')}-${side}.png`) : null);
        const a = await measure(browser, oursLoad(l), { shot: shot('ours') });
        log(`load ${l.label} ours run ${r + 1}: ${a.error ? `ERROR ${a.error}` : `${ms(a.ready)} ms`}`);
        ours.push(a);
        const b = await measure(browser, threeLoad(l), { shot: shot('three') });
        log(`load ${l.label} three run ${r + 1}: ${b.error ? `ERROR ${b.error}` : `${ms(b.ready)} ms`}`);
        three.push(b);
      }
      loadRows.push({ ...l, ours, three });
    }

    snaps.push(snapshot());
    // 2. Frame time: ROUNDS rounds, each every side once per copy count, in a fresh page; the
    // frame times of all rounds are pooled.
    const frameRows = [];
    const modes = [['ours', 'ours'], ['three', 'mesh'], ['three', 'phong'], ['three', 'instanced']];
    if (opts.shaders) modes.splice(1, 0, ['ours', 'alt']);
    for (const n of opts.only === 'load' ? [] : COPIES) {
      const row = { n, frames: FRAMES[n] * ROUNDS };
      for (const [, key] of modes) row[key] = { times: [], submit: [], drawCalls: undefined, errors: [] };
      for (let round = 0; round < ROUNDS; round++) {
        for (const [side, key] of modes) {
          const q = `test=frames&n=${n}&frames=${FRAMES[n]}&url=${encodeURIComponent(cube.urls.gltf)}`;
          const u = side === 'three' ? `${base}/three-gltf.html?${q}&mode=${key}`
            : `${base}/ours.html?${q}${key === 'alt' ? '&shaders=/alt-shaders/' : ''}`;
          const shot = opts.shots && round === 0 ? path.join(opts.shots, `frames-${n}-${key}.png`) : null;
          const r = await measure(browser, u, { shot });
          log(`frames ${n} ${key} round ${round + 1}: ${r.error ? `ERROR ${r.error}` : `${ms(r.median)} ms/frame, ` +
              `submit ${ms(r.submitMedian)} ms, ${r.drawCalls} draw calls, setup ${ms(r.setup)} ms`}`);
          const acc = row[key];
          if (r.error) {
            acc.errors.push(r.error);
            continue;
          }
          acc.times.push(...r.times);
          acc.submit.push(...r.submit);
          acc.drawCalls = r.drawCalls;
          acc.rounds = (acc.rounds || []).concat(r.median);
          if (r.problems) acc.errors.push(...r.problems);
        }
      }
      for (const [, key] of modes) {
        row[key].median = median(row[key].times);
        row[key].submitMedian = median(row[key].submit);
      }
      frameRows.push(row);
    }
    snaps.push(snapshot());
    await browser.close();
    browser = null;
    const pct = (a, b) => `${Math.round(100 * otherLoad(a, b))} %`;
    const other = [opts.only !== 'frames' ? `${pct(snaps[0], snaps[1])} of the CPUs during the load part` : null,
      opts.only !== 'load' ? `${pct(snaps[1], snaps[2])} ${opts.only ? 'of the CPUs ' : ''}during the frame part` : null].filter(Boolean).join(', ');

    // ---- Report ----
    const today = new Date().toISOString().slice(0, 10);
    console.log(`\n# Viewer benchmark, ${today}\n`);
    console.log(`${os.cpus().length} CPUs (${os.cpus()[0].model.trim()}); other processes used ${other}; ` +
      `headless Chromium ${browserVersion}, ANGLE/SwiftShader; canvas ` +
      `${VIEWPORT.width}×${VIEWPORT.height}, 4× MSAA; ${path.relative(ROOT, vitrined)}; three.js ${threeVersion()}` +
      `${opts.quick ? '; --quick' : ''}\n`);

    if (loadRows.length) {
      console.log(`## Load time, navigation → ready (median of ${opts.runs} runs, ms)\n`);
      console.log('| model | OBJ | ready means | ours | three.js | three.js / ours | target |');
      console.log('|---|---|---|---|---|---|---|');
      for (const l of loadRows) {
        const a = median(l.ours.map((r) => r.ready)), b = median(l.three.map((r) => r.ready));
        const what = l.draw === 'frame' ? 'first frame finished' : 'buffers on the GPU, no frame drawn';
        const target = l.draw === 'frame' ? '–' : `≥ 10×: ${a * 10 <= b ? 'MET' : 'NOT MET'}`;
        console.log(`| ${l.label} | ${(l.objBytes / 1e6).toFixed(1)} MB | ${what} | ${ms(a)} | ${ms(b)} | ` +
          `${ratio(b, a)} | ${target} |`);
      }
      console.log('\nWhere the time goes (medians, ms since navigation start):\n');
      console.log('| model | side | module evaluated | context made | GL ready | manifest parsed | last byte | ' +
        'OBJ text | parsed | load() resolved | ready |');
      console.log('|---|---|---|---|---|---|---|---|---|---|---|');
      for (const l of loadRows) {
        const m = (rs, k) => ms(median(rs.map((r) => r[k])));
        console.log(`| ${l.label} | ours | ${m(l.ours, 'module')} | ${m(l.ours, 'context')} | ${m(l.ours, 'program')} | ${m(l.ours, 'manifest')} | ` +
          `${m(l.ours, 'lastByte')} | – | – | ${m(l.ours, 'loaded')} | ${m(l.ours, 'ready')} |`);
        console.log(`| ${l.label} | three.js | ${m(l.three, 'module')} | ${m(l.three, 'program')} | ${m(l.three, 'program')} | – | – | ` +
          `${m(l.three, 'fetched')} | ${m(l.three, 'parsed')} | – | ${m(l.three, 'ready')} |`);
      }
      const runs = (rs) => rs.map((r) => (r.error ? 'failed' : ms(r.ready))).join(', ');
      console.log(`\nSingle runs (ms): ${loadRows.map((l) => `${l.label}: ours ${runs(l.ours)}; three.js ${runs(l.three)}`)
        .join('; ')}`);
    }

    if (frameRows.length) {
      console.log(`${loadRows.length ? '\n' : ''}## Frame time, N copies of a 12-triangle cube (median ms per frame over ` +
        `all timed frames of ${ROUNDS} page${ROUNDS > 1 ? 's' : ''} per cell)\n`);
      console.log('| copies | frames | ours | three.js Mesh×N | three / ours | target | three Mesh×N, Phong | ' +
        'three / ours | three InstancedMesh | three / ours |');
      console.log('|---|---|---|---|---|---|---|---|---|---|');
      for (const r of frameRows) {
        const o = r.ours.median, t = r.mesh.median;
        const need = r.n >= 10000 ? 2 : 1;
        const met = Number.isFinite(o) && Number.isFinite(t) && t >= need * o;
        console.log(`| ${r.n.toLocaleString('en')} | ${r.frames} | ${ms(o)} | ${ms(t)} | ${ratio(t, o)} | ` +
          `≥ ${need}×: ${met ? 'MET' : 'NOT MET'} | ${ms(r.phong.median)} | ${ratio(r.phong.median, o)} | ` +
          `${ms(r.instanced.median)} | ${ratio(r.instanced.median, o)} |`);
      }
      if (opts.shaders) {
        console.log(`\nours with ${opts.shaders}/mesh.{vert,frag} (ms per frame, same pages otherwise): ` +
          frameRows.map((r) => `${r.n.toLocaleString('en')}: ${ms(r.alt.median)} (checkout's shaders ` +
            `${ms(r.ours.median)}, ${ratio(r.ours.median, r.alt.median)} faster; three Mesh×N / this ` +
            `${ratio(r.mesh.median, r.alt.median)})`).join('; '));
      }
      console.log('\nDraw calls per frame and submit time (median ms of the render call alone, before the readPixels):\n');
      console.log('| copies | ours | three.js Mesh×N | three Mesh×N, Phong | three InstancedMesh |');
      console.log('|---|---|---|---|---|');
      for (const r of frameRows) {
        const c = (k) => `${r[k].drawCalls ?? '–'} ${r[k].drawCalls === 1 ? 'call' : 'calls'}, ${ms(r[k].submitMedian)}`;
        console.log(`| ${r.n.toLocaleString('en')} | ${c('ours')} | ${c('mesh')} | ${c('phong')} | ${c('instanced')} |`);
      }
      console.log(`\nPer-round medians (ms/frame): ${frameRows.map((r) => `${r.n}: ` + modes.map(([, k]) =>
        `${k} ${(r[k].rounds || []).map(ms).join('/')}`).join(', ')).join('; ')}`);
    }
    const problems = [...loadRows.flatMap((l) => [...l.ours, ...l.three]).flatMap((r) => [r.error, ...(r.problems || [])]),
      ...frameRows.flatMap((r) => modes.flatMap(([, k]) => r[k].errors))].filter(Boolean);
    for (const p of problems) console.log(`\nproblem: ${p}`);
    log(`total ${s(performance.now() - started)} s`);
  } finally {
    if (browser) await browser.close().catch(() => {});
    cleanup();
    if (opts.keep) log(`kept ${tmp}`);
  }
}

function threeVersion() {
  try {
    return JSON.parse(fs.readFileSync(path.join(ROOT, 'node_modules', 'three', 'package.json'), 'utf8')).version;
  } catch {
    return '?';
  }
}

main().catch((e) => {
  console.error(e instanceof Fatal ? `viewer bench: ${e.message}` : e.stack || e);
  process.exit(e instanceof Fatal ? 2 : 1);
});
