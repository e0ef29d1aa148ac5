// three.js against our files: another site's three.js page loads our glTF and texture when
// cors-origins lets it, and GLTFLoader draws the same silhouette as the viewer.
import http from 'node:http';
import { existsSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { Daemon, SAMPLE_DIR, noProblems, openPage } from './harness.mjs';
import { WAIT, daemon, ids, uploadFiles, threeRoot, stripSheetObj, viewerSuite } from './viewer_util.mjs';

const tests = {
  async 'another site\'s three.js page loads our glTF and its texture when cors-origins lets it'({ browser, checks }) {
    // A page of another origin (a small HTTP server of the test's own on 127.0.0.1, another
    // port: a real loopback server, so that Chromium's private-network rules stay out of it)
    // loads the vase from vitrined with three.js's GLTFLoader: refused by the browser against a
    // daemon without cors-origins, loaded (manifest, buffer, texture) against one that lists the
    // page's origin (cors.py checks the list itself).
    const threeDir = threeRoot('cross-origin three.js');
    if (!threeDir) return;
    const PAGE = `<!doctype html><html><body>
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
window.tryLoad = async (url) => {
  try {
    const gltf = await new GLTFLoader().loadAsync(url);
    let meshes = 0, textured = 0;
    gltf.scene.traverse((o) => { if (o.isMesh) { meshes++; if (o.material.map && o.material.map.image) textured++; } });
    return { ok: true, meshes, textured };
  } catch (e) { return { ok: false, error: String(e.message || e) }; }
};
window.ready = true;
</script></body></html>`;
    const site = http.createServer((req, res) => {
      const u = new URL(req.url, 'http://x');
      if (u.pathname === '/page.html') {
        res.writeHead(200, { 'Content-Type': 'text/html' });
        return res.end(PAGE);
      }
      const file = path.join(threeDir, u.pathname.replace('/three/', ''));
      if (!u.pathname.startsWith('/three/') || !file.startsWith(threeDir) || !existsSync(file)) {
        res.writeHead(404);
        return res.end();
      }
      res.writeHead(200, { 'Content-Type': 'text/javascript' });
      return res.end(readFileSync(file));
    });
    await new Promise((resolve) => site.listen(0, '127.0.0.1', resolve));
    const origin = `http://127.0.0.1:${site.address().port}`;
    const open = new Daemon(['--quiet', '--cors-origins', origin]);
    await open.start();
    try {
      const form = new FormData();
      for (const n of ['vase.obj', 'vase.mtl', 'checker.png'])
        form.append('file', new Blob([readFileSync(path.join(SAMPLE_DIR, n))]), n);
      const up = await (await fetch(open.url('/api/models'), { method: 'POST', body: form })).json();
      const { page, context } = await openPage(browser, `${origin}/page.html`, { viewport: { width: 320, height: 240 } });
      await page.waitForFunction(() => window.ready, null, WAIT);
      const allowed = await page.evaluate((u) => window.tryLoad(u), open.url(`/api/models/${up.id}/model.gltf`));
      const refused = await page.evaluate((u) => window.tryLoad(u), daemon.url(`/api/models/${ids.vase}/model.gltf`));
      checks.check('cross-origin: loaded with its texture where cors-origins lists the page\'s origin, ' +
        'refused by the browser where it does not',
      allowed.ok && allowed.meshes === 3 && allowed.textured >= 1 && !refused.ok, JSON.stringify({ allowed, refused }));
      await context.close(); // (the refused fetch's console error is the point: not watched)
    } finally {
      await open.stop();
      site.close();
    }
  },

  async 'three.js reads our glTF and draws the same silhouette'({ browser, checks }) {
    // A page outside our CSP (served by the test through playwright) that draws the model
    // with our viewer and with three.js's GLTFLoader, from the same camera, both unlit white on
    // black; the silhouettes are compared.
    const threeDir = threeRoot('three.js');
    if (!threeDir) return;
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 400, height: 300 } });
    await page.route('**/__three/**', (route) => {
      const rel = new URL(route.request().url()).pathname.replace('/__three/', '');
      const file = path.join(threeDir, rel);
      if (!file.startsWith(threeDir) || !existsSync(file)) return route.fulfill({ status: 404 });
      return route.fulfill({ status: 200, contentType: 'text/javascript', body: readFileSync(file) });
    });
    await page.route('**/__compare.html', (route) => route.fulfill({ status: 200, contentType: 'text/html',
      body: `<!doctype html><html><body style="margin:0">
<canvas id="ours" width="400" height="300" style="width:400px;height:300px"></canvas>
<canvas id="theirs" width="400" height="300" style="width:400px;height:300px"></canvas>
<script type="importmap">{"imports": {"three": "/__three/build/three.module.js",
  "three/addons/": "/__three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { Viewer } from '/vitrine.js';
window.compare = async (url) => {
  const v = new Viewer(document.getElementById('ours'), { background: [0, 0, 0], antialias: false, controls: false });
  const m = await v.load(url);
  v.setLighting(false);
  m.setColor(1, 1, 1);
  v.render();
  const gl = v.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const a = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, a);
  const view = v.viewMatrix(), dist = Math.hypot(...v.camera.translation), r = v.radius;
  const near = Math.max(dist - 2 * r, dist * 1e-3, 1e-6), far = dist + 2 * r;
  const renderer = new THREE.WebGLRenderer({ canvas: document.getElementById('theirs'), antialias: false });
  renderer.setPixelRatio(1);
  renderer.setSize(w, h, false);
  const gltf = await new GLTFLoader().loadAsync(url);
  const white = new THREE.MeshBasicMaterial({ color: 0xffffff, side: THREE.DoubleSide });
  gltf.scene.traverse((o) => { if (o.isMesh) o.material = white; });
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0, 0, 0);
  scene.add(gltf.scene);
  const cam = new THREE.PerspectiveCamera(45, w / h, near, far);
  cam.matrixAutoUpdate = false;
  cam.matrixWorldInverse.fromArray(view);
  cam.matrixWorld.copy(cam.matrixWorldInverse).invert();
  cam.updateProjectionMatrix();
  renderer.render(scene, cam);
  const tgl = renderer.getContext(), b = new Uint8Array(w * h * 4);
  tgl.readPixels(0, 0, w, h, tgl.RGBA, tgl.UNSIGNED_BYTE, b);
  let both = 0, either = 0, agree = 0;
  for (let i = 0; i < w * h; i++) {
    const x = a[i * 4] > 127, y = b[i * 4] > 127;
    both += x && y; either += x || y; agree += x === y;
  }
  return { both, either, agree, total: w * h };
};
// A scene.gltf in three.js: what it built (instanced meshes and their counts), and a frame of
// it, framed on its bounds, with some pixels drawn.
window.loadScene = async (url) => {
  const gltf = await new GLTFLoader().loadAsync(url);
  const found = { instanced: [], meshes: 0 };
  gltf.scene.traverse((o) => {
    if (o.isInstancedMesh) found.instanced.push(o.count);
    else if (o.isMesh) found.meshes++;
  });
  const renderer = new THREE.WebGLRenderer({ canvas: document.getElementById('theirs'), antialias: false });
  renderer.setPixelRatio(1);
  renderer.setSize(400, 300, false);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0, 0, 0);
  scene.add(new THREE.AmbientLight(0xffffff, 2));
  scene.add(gltf.scene);
  const box = new THREE.Box3().setFromObject(gltf.scene), c = box.getCenter(new THREE.Vector3());
  const r = box.getSize(new THREE.Vector3()).length() / 2;
  const cam = new THREE.PerspectiveCamera(45, 4 / 3, r * 0.05, r * 10);
  cam.position.set(c.x, c.y + r, c.z + 2.5 * r);
  cam.lookAt(c);
  renderer.render(scene, cam);
  const tgl = renderer.getContext(), b = new Uint8Array(400 * 300 * 4);
  tgl.readPixels(0, 0, 400, 300, tgl.RGBA, tgl.UNSIGNED_BYTE, b);
  let drawn = 0;
  for (let i = 0; i < 400 * 300; i++) drawn += b[i * 4] + b[i * 4 + 1] + b[i * 4 + 2] > 30;
  found.drawn = drawn / (400 * 300);
  return found;
};
window.compareReady = true;
</script></body></html>` }));
    await page.goto(daemon.url('/__compare.html'));
    await page.waitForFunction(() => window.compareReady, null, WAIT);
    // A big wavy sheet whose faces strip well: written as 16-bit windows of triangle strips.
    const sheet = await uploadFiles([['sheet.obj', stripSheetObj(300)]], 'sheet');
    const modes = (await (await fetch(daemon.url(`/api/models/${sheet}/model.gltf`))).json())
      .meshes[0].primitives.map((p) => p.mode);
    checks.check('the sheet is written as several primitives, triangle strips among them',
      modes.length >= 2 && modes.includes(5), JSON.stringify(modes));
    for (const [label, id] of [['vase', ids.vase], ['box-textured', ids.textured], ['sheet (strips)', sheet]]) {
      if (!id) continue;
      const r = await page.evaluate((u) => window.compare(u), `/api/models/${id}/model.gltf`);
      const iou = r.both / Math.max(r.either, 1);
      checks.check(`${label}: three.js GLTFLoader's silhouette matches ours (IoU ${iou.toFixed(4)}, ` +
        `${(100 * r.agree / r.total).toFixed(2)}% of pixels agree; need 95%)`,
      r.either > 1000 && iou >= 0.95 && r.agree / r.total >= 0.95, r);
    }
    // A scene of three vases (instanced) and a box, composed by the server.
    const res = await fetch(daemon.url('/api/scenes'), {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ instances: [
        { model: ids.vase, translation: [0, 0, 0] }, { model: ids.vase, translation: [2, 0, 0] },
        { model: ids.vase, translation: [4, 0, 0], rotation: [0, 90, 0] },
        { primitive: { type: 'box', params: { w: 6, h: 0.1, d: 2 } }, translation: [2, -0.05, 0] }] }),
    });
    const made = await res.json();
    const found = await page.evaluate((u) => window.loadScene(u), made.urls.gltf);
    checks.check('three.js loads scene.gltf: EXT_mesh_gpu_instancing as InstancedMeshes of 3 ' +
      `(${JSON.stringify(found.instanced)}), the box as a mesh, and draws it ` +
      `(${(found.drawn * 100).toFixed(0)}% of the frame)`,
    res.status === 201 && found.instanced.length === 3 && found.instanced.every((n) => n === 3) &&
      found.meshes === 1 && found.drawn > 0.05, JSON.stringify(found));
    watched.allow('response', /^404 .*favicon/);
    watched.allow('console', /status of 404/);
    noProblems(checks, 'three.js comparison', watched);
    await context.close();
  },
};

await viewerSuite(tests, ['vase', 'textured']);
