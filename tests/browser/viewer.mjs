// The viewer (/view/ID, web/vitrine.js) in headless Chromium against the real vitrined: it
// draws the model, a texture's colours show, hiding a node removes its pixels, lighting off
// shades flat, the mouse and the API move the camera the same way (and the hash follows),
// texture filters reach the samplers, errors are explained, and three.js's GLTFLoader reads
// our files with the same silhouette.
import { createRequire } from 'node:module';
import http from 'node:http';
import { existsSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { Daemon, SAMPLE_DIR, SOURCE_ROOT, noProblems, openPage, runSuite } from './harness.mjs';

const WAIT = { timeout: 90000 };
const CORPUS = process.env.VITRINE_CORPUS || path.join(SOURCE_ROOT, '..', 'shared', 'corpus');
let daemon;
const ids = {};

async function uploadFiles(files, name) {
  const form = new FormData();
  for (const [fname, bytes] of files) form.append('file', new Blob([bytes]), fname);
  if (name) form.append('name', name);
  const res = await fetch(daemon.url('/api/models'), { method: 'POST', body: form });
  const body = await res.json();
  if (res.status !== 201) throw new Error(`upload ${name}: ${res.status} ${JSON.stringify(body)}`);
  return body.id;
}

// node_modules/three's folder, or null (said: the test is skipped) before npm ci.
function threeRoot(what) {
  try {
    return path.dirname(path.dirname(createRequire(path.join(SOURCE_ROOT, 'package.json')).resolve('three')));
  } catch {
    console.log(`skip ${what}: node_modules/three missing (npm ci)`);
    return null;
  }
}

async function openViewer(ctx, id, { viewport = { width: 640, height: 480 }, hash = '' } = {}) {
  const { page, watched, context } = await openPage(ctx.browser, null, { viewport });
  await page.goto(daemon.url(`/view/${id}${hash}`));
  await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
  await installRenderAndRead(page);
  return { page, watched, context };
}

// In the page: window.renderAndRead() draws a frame now and returns its RGBA pixels.
function installRenderAndRead(page) {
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
function grab(page) {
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
function covered(img, tol = 12) {
  const out = new Uint8Array(img.w * img.h);
  for (let i = 0; i < out.length; i++) {
    const p = i * 4;
    out[i] = Math.abs(img.px[p] - img.bg[0]) > tol || Math.abs(img.px[p + 1] - img.bg[1]) > tol ||
      Math.abs(img.px[p + 2] - img.bg[2]) > tol ? 1 : 0;
  }
  return out;
}

const count = (mask) => mask.reduce((n, v) => n + v, 0);

function differing(a, b, tol = 8) {
  let n = 0;
  for (let i = 0; i < a.px.length; i += 4) {
    if (Math.abs(a.px[i] - b.px[i]) > tol || Math.abs(a.px[i + 1] - b.px[i + 1]) > tol ||
        Math.abs(a.px[i + 2] - b.px[i + 2]) > tol) n++;
  }
  return n;
}

const close = (a, b, eps = 1e-6) => a.length === b.length && a.every((v, i) => Math.abs(v - b[i]) < eps);

const tests = {
  async 'the viewer page preloads its modules, shaders, metadata, manifest and buffer, and uses them'({ browser, checks }) {
    const { page, watched, context } = await openPage(browser, null, {});
    const seen = [], warnings = [];
    page.on('request', (r) => seen.push(new URL(r.url()).pathname));
    page.on('console', (m) => { if (m.type() === 'warning') warnings.push(m.text()); });
    const res = await page.goto(daemon.url(`/view/${ids.vase}`));
    await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
    const link = res.headers().link || '';
    const base = `/api/models/${ids.vase}`;
    checks.check('/view/ID: a Link header preloads the metadata, model.gltf and model.bin',
      [base, `${base}/model.gltf`, `${base}/model.bin`].every((u) =>
        link.includes(`<${u}>; rel=preload; as=fetch; crossorigin`)), link);
    checks.check('/view/ID: and vitrine.js, math.js (modulepreload) and the two shaders',
      ['/vitrine.js', '/math.js'].every((u) => link.includes(`<${u}>; rel=modulepreload`)) &&
      ['/shaders/mesh.vert', '/shaders/mesh.frag'].every((u) =>
        link.includes(`<${u}>; rel=preload; as=fetch; crossorigin`)), link);
    const modules = [...readFileSync(path.join(SOURCE_ROOT, 'web', 'vitrine.js'), 'utf8')
      .matchAll(/^import '\.\/(vitrine\/[a-z]+\.js)';$/gm)].map((m) => `/${m[1]}`);
    checks.check(`/view/ID: and every module vitrine.js imports (${modules.length}, modulepreload)`,
      modules.length > 5 && modules.every((u) => link.includes(`<${u}>; rel=modulepreload`)), link);
    const times = (u) => seen.filter((x) => x === u).length;
    checks.check('each is fetched once: viewer.js reads the preloaded responses',
      [base, `${base}/model.gltf`, `${base}/model.bin`, '/vitrine.js', '/math.js', '/shaders/mesh.vert',
       '/shaders/mesh.frag'].every((u) => times(u) === 1), seen.join(' '));
    checks.check('no "preloaded but not used" warning',
      !warnings.some((w) => /preload/i.test(w)), warnings.join(' | '));
    checks.check('the model is drawn', await page.evaluate(() => document.body.dataset.state) === 'ready');
    noProblems(checks, 'preloaded viewer', watched);
    const gone = await fetch(daemon.url('/view/aaaaaaaaaaaaaaaaaaaaaaaaaa'));
    checks.check('/view/ of a model that is not stored: no Link header',
      gone.status === 200 && !gone.headers.get('link'), gone.headers.get('link'));
    const embed = await fetch(daemon.url(`/embed/${ids.vase}`));
    checks.check('/embed/ID preloads too', (embed.headers.get('link') || '').includes(`${base}/model.bin`));
    await context.close();
  },

  async 'the viewer draws the model, with its objects in the panel'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const state = await page.evaluate(() => document.body.dataset.state);
    checks.check('vase: the page reaches "ready"', state === 'ready', state);
    const img = await grab(page);
    const share = count(covered(img)) / (img.w * img.h);
    checks.check(`vase: the model covers ${(share * 100).toFixed(1)}% of the view (5-90%)`,
      share > 0.05 && share < 0.9, share);
    const tree = await page.$$eval('#tree li', (lis) => lis.map((li) => li.textContent.trim()));
    checks.check('vase: the tree lists vase, lid, plinth', tree.join() === 'vase,lid,plinth', tree);
    const info = await page.evaluate(() => ({ name: document.getElementById('model-name').textContent,
      stats: document.getElementById('model-stats').textContent, calls: window.vitrine.viewer.drawCalls }));
    checks.check('vase: name and triangle count shown', info.name === 'vase' &&
      info.stats.includes('744 triangles'), info);
    checks.check('vase: one draw call per primitive (3)', info.calls === 3, info.calls);
    noProblems(checks, 'vase viewer', watched);
    await context.close();
  },

  async 'hiding a node removes its pixels; showing it brings them back'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const all = await grab(page);
    await page.click('#tree li[data-node="0"] input');
    const hidden = await grab(page);
    const before = count(covered(all)), after = count(covered(hidden));
    checks.check(`hiding "vase" removes pixels (${before} -> ${after})`,
      after < before * 0.75 && after > 0, { before, after });
    await page.click('#tree li[data-node="0"] input');
    const again = await grab(page);
    checks.check('showing it again draws the same image', differing(all, again, 0) === 0,
      differing(all, again, 0));
    noProblems(checks, 'hide/show', watched);
    await context.close();
  },

  async 'lighting off draws the material colour flat'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.flat);
    const colours = (img) => {
      const m = covered(img), seen = new Set();
      for (let i = 0; i < m.length; i++) if (m[i]) seen.add(img.px.slice(i * 4, i * 4 + 3).join());
      return seen;
    };
    const lit = await grab(page);
    await page.click('#lighting');
    const flat = await grab(page);
    const litSet = colours(lit), flatSet = colours(flat);
    // The sphere is red (Kd 0.8 0.1 0.1): unlit, its inside pixels are exactly that colour.
    const centre = ((flat.h >> 1) * flat.w + (flat.w >> 1)) * 4;
    const c = flat.px.slice(centre, centre + 3);
    checks.check(`unlit: the centre is Kd (204, 26, 26), got ${c}`,
      Math.abs(c[0] - 204) <= 2 && Math.abs(c[1] - 26) <= 2 && Math.abs(c[2] - 26) <= 2, c);
    checks.check(`lit: shading varies over the sphere (${litSet.size} colours), unlit hardly ` +
      `(${flatSet.size}, edges only)`, litSet.size > 100 && flatSet.size < litSet.size / 4,
    { lit: litSet.size, flat: flatSet.size });
    const lc = lit.px.slice(centre, centre + 3);
    checks.check(`lighting changes the shade of the centre (${lc} vs ${c})`,
      Math.abs(lc[0] - c[0]) + Math.abs(lc[1] - c[1]) + Math.abs(lc[2] - c[2]) > 10, { lc, c });
    noProblems(checks, 'lighting', watched);
    await context.close();
  },

  async 'a textured model shows its texture colours'({ browser, checks }) {
    if (!ids.textured) {
      console.log('skip texture colours: no ../shared/corpus here');
      return;
    }
    const { page, watched, context } = await openViewer({ browser }, ids.textured);
    await page.click('#lighting');
    await page.selectOption('#filter', 'nearest');
    // The texture's texels times the material's Kd: what an unlit, nearest-filtered draw shows.
    const texels = await page.evaluate(async () => {
      const m = window.vitrine.model.manifest;
      const k = m.materials[0].pbrMetallicRoughness.baseColorFactor;
      const url = new URL(m.images[0].uri, new URL(window.vitrine.meta.urls.gltf, location.href));
      const bmp = await createImageBitmap(await (await fetch(url)).blob());
      const c = new OffscreenCanvas(bmp.width, bmp.height).getContext('2d');
      c.drawImage(bmp, 0, 0);
      const d = c.getImageData(0, 0, bmp.width, bmp.height).data;
      const set = new Set();
      for (let i = 0; i < d.length; i += 4) {
        set.add([0, 1, 2].map((j) => Math.round(d[i + j] * k[j] / 8)).join());
      }
      return [...set];
    });
    const known = new Set(texels);
    const img = await grab(page);
    const mask = covered(img, 20);
    let inside = 0, matching = 0;
    for (let i = 0; i < mask.length; i++) {
      if (!mask[i]) continue;
      inside++;
      const q = [0, 1, 2].map((j) => Math.round(img.px[i * 4 + j] / 8));
      let hit = false;
      for (let dx = -1; dx <= 1 && !hit; dx++)
        for (let dy = -1; dy <= 1 && !hit; dy++)
          for (let dz = -1; dz <= 1 && !hit; dz++)
            hit = known.has(`${q[0] + dx},${q[1] + dy},${q[2] + dz}`);
      matching += hit;
    }
    checks.check(`box-textured: ${matching} of ${inside} model pixels are texel colours x Kd ` +
      '(at least 90%)', inside > 1000 && matching >= inside * 0.9, { matching, inside });
    noProblems(checks, 'textured', watched);
    await context.close();
  },

  async 'the mouse and the API move the camera alike, and the hash follows'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const start = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const img0 = await grab(page);
    const box = await page.locator('#view').boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 80, cy, { steps: 8 });
    await page.mouse.up();
    const dragged = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const viaApi = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 80 * 0.5, 0, { relative: true });
      return v.getCamera();
    }, start);
    checks.check('left drag of 80 px = rotate(0, 40, 0, {relative: true})',
      close(dragged.rotation, viaApi.rotation, 1e-5) && !close(dragged.rotation, start.rotation),
      { start: start.rotation, dragged: dragged.rotation, viaApi: viaApi.rotation });
    const img1 = await grab(page);
    checks.check('the drag changed the image', differing(img0, img1) > 1000, differing(img0, img1));
    await page.waitForFunction((r) => location.hash.includes(`r=${r}`),
      viaApi.rotation.map((v) => +v.toPrecision(6)).join(','), { timeout: 5000 }).catch(() => {});
    const hash = await page.evaluate(() => location.hash);
    checks.check('the hash holds the camera', hash.startsWith('#r=') && hash.includes('&t='), hash);

    // A trackball: after turning 90 degrees about X, a horizontal drag still turns about the
    // screen's vertical axis.
    const turned = await page.evaluate(() => {
      const v = window.vitrine.viewer;
      v.rotate(90, 0, 0);
      return v.getCamera();
    });
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 60, cy, { steps: 6 });
    await page.mouse.up();
    const after = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const expect = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 30, 0, { relative: true }); // about the view's Y axis, whatever came before
      return v.getCamera();
    }, turned);
    checks.check('after 90 degrees about X a horizontal drag still turns about the view Y axis',
      close(after.rotation, expect.rotation, 1e-5), { after: after.rotation, expect: expect.rotation });

    // Right drag pans: the same as translating by the pixels' size at the pivot's depth.
    const before = await page.evaluate(() => window.vitrine.viewer.getCamera());
    await page.mouse.move(cx, cy);
    await page.mouse.down({ button: 'right' });
    await page.mouse.move(cx + 50, cy - 20, { steps: 5 });
    await page.mouse.up({ button: 'right' });
    const panned = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const pannedApi = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.pan(50, -20);
      return v.getCamera();
    }, before);
    checks.check('right drag pans like viewer.pan (translation x up, y up, z kept)',
      close(panned.translation, pannedApi.translation, 1e-5) &&
      panned.translation[0] > before.translation[0] && panned.translation[1] > before.translation[1] &&
      Math.abs(panned.translation[2] - before.translation[2]) < 1e-9,
    { before: before.translation, panned: panned.translation, api: pannedApi.translation });

    // The wheel zooms toward the cursor: nearer, and the point under the cursor stays put.
    const z0 = await page.evaluate(() => window.vitrine.viewer.getCamera().translation);
    await page.mouse.move(cx, cy);
    await page.mouse.wheel(0, -300);
    await page.waitForFunction((t) => window.vitrine.viewer.getCamera().translation[2] !== t[2], z0,
      { timeout: 5000 }).catch(() => {});
    const z1 = await page.evaluate(() => window.vitrine.viewer.getCamera().translation);
    checks.check(`the wheel zooms in toward the cursor (distance ${(-z0[2]).toFixed(3)} -> ` +
      `${(-z1[2]).toFixed(3)}, centred so x and y stay)`, -z1[2] < -z0[2] &&
      Math.abs(z1[0] - z0[0]) < 1e-3 * Math.abs(z0[2]) + 1e-3, { z0, z1 });

    // A shared view: opening the page with this hash gives the same camera.
    const cam = await page.evaluate(() => window.vitrine.viewer.getCamera());
    await page.waitForTimeout(300);
    const shared = await page.evaluate(() => location.hash);
    const second = await openViewer({ browser }, ids.vase, { hash: shared });
    const cam2 = await second.page.evaluate(() => window.vitrine.viewer.getCamera());
    checks.check('a page opened with the hash shows the same camera',
      close(cam.rotation, cam2.rotation, 1e-4) && close(cam.translation, cam2.translation, 1e-3),
      { cam, cam2 });
    await second.context.close();
    noProblems(checks, 'camera', watched);
    await context.close();
  },

  async 'touch: one finger rotates, two pinch and pan'({ browser, checks }) {
    const context = await browser.newContext({ viewport: { width: 640, height: 480 }, hasTouch: true });
    const page = await context.newPage();
    await page.goto(daemon.url(`/view/${ids.vase}`));
    await page.waitForFunction(() => document.body.dataset.state === 'ready', null, WAIT);
    const cdp = await context.newCDPSession(page);
    const box = await page.locator('#view').boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    const touch = (type, points) => cdp.send('Input.dispatchTouchEvent', {
      type, touchPoints: points.map(([x, y], id) => ({ x, y, id })) });
    const cam = () => page.evaluate(() => window.vitrine.viewer.getCamera());
    const start = await cam();
    await touch('touchStart', [[cx, cy]]);
    for (let i = 1; i <= 6; i++) await touch('touchMove', [[cx + i * 10, cy]]);
    await touch('touchEnd', []);
    const rotated = await cam();
    const expect = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 60 * 0.5, 0, { relative: true });
      return v.getCamera();
    }, start);
    checks.check('one finger moved 60 px rotates like a 60 px drag', close(rotated.rotation,
      expect.rotation, 1e-5), { rotated: rotated.rotation, expect: expect.rotation });
    // Two fingers spreading apart zoom in; moving together they pan.
    const before = await cam();
    await touch('touchStart', [[cx - 40, cy], [cx + 40, cy]]);
    for (let i = 1; i <= 5; i++) await touch('touchMove', [[cx - 40 - i * 12, cy], [cx + 40 + i * 12, cy]]);
    await touch('touchEnd', []);
    const pinched = await cam();
    checks.check(`spreading two fingers zooms in (distance ${(-before.translation[2]).toFixed(3)} ` +
      `-> ${(-pinched.translation[2]).toFixed(3)}), without turning`,
    -pinched.translation[2] < -before.translation[2] * 0.9 &&
      close(pinched.rotation, before.rotation, 1e-9), { before, pinched });
    await touch('touchStart', [[cx - 40, cy], [cx + 40, cy]]);
    for (let i = 1; i <= 5; i++) await touch('touchMove', [[cx - 40 + i * 10, cy + i * 6], [cx + 40 + i * 10, cy + i * 6]]);
    await touch('touchEnd', []);
    const panned = await cam();
    checks.check('two fingers moving together pan right and down, without turning',
      panned.translation[0] > pinched.translation[0] && panned.translation[1] < pinched.translation[1] &&
      close(panned.rotation, pinched.rotation, 1e-9), { pinched: pinched.translation, panned: panned.translation });
    await context.close();
  },

  async 'the texture filter reaches the sampler'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const read = () => page.evaluate(() => {
      const v = window.vitrine.viewer, gl = v.gl;
      const s = window.vitrine.model.geometry.textures[0].sampler;
      return { min: gl.getSamplerParameter(s, gl.TEXTURE_MIN_FILTER),
               mag: gl.getSamplerParameter(s, gl.TEXTURE_MAG_FILTER),
               aniso: v.anisotropy ? gl.getSamplerParameter(s, v.anisotropy.TEXTURE_MAX_ANISOTROPY_EXT) : 0,
               max: v.anisotropy ? gl.getParameter(v.anisotropy.MAX_TEXTURE_MAX_ANISOTROPY_EXT) : 0 };
    });
    const GL = { NEAREST: 9728, LINEAR: 9729, LINEAR_MIPMAP_LINEAR: 9987 };
    const initial = await read();
    checks.check('the glTF sampler as written: trilinear', initial.min === GL.LINEAR_MIPMAP_LINEAR &&
      initial.mag === GL.LINEAR, initial);
    for (const [mode, min, mag] of [['nearest', GL.NEAREST, GL.NEAREST],
                                    ['bilinear', GL.LINEAR, GL.LINEAR],
                                    ['trilinear', GL.LINEAR_MIPMAP_LINEAR, GL.LINEAR]]) {
      await page.selectOption('#filter', mode);
      const got = await read();
      checks.check(`${mode}: MIN ${min}, MAG ${mag}`, got.min === min && got.mag === mag, got);
    }
    await page.selectOption('#filter', 'anisotropic');
    const an = await read();
    checks.check(`anisotropic: trilinear with the maximum anisotropy (${an.max})`,
      an.min === GL.LINEAR_MIPMAP_LINEAR && an.max > 1 && an.aniso === an.max, an);
    noProblems(checks, 'filters', watched);
    await context.close();
  },

  async 'errors: an unknown model, and no WebGL2'({ browser, checks }) {
    let { page, watched, context } = await openViewer({ browser }, 'aaaaaaaaaaaaaaaaaaaaaaaaaa');
    let shown = await page.evaluate(() => ({ state: document.body.dataset.state,
      title: document.getElementById('message-title').textContent,
      text: document.getElementById('message-text').textContent,
      visible: !document.getElementById('message').hidden }));
    checks.check('unknown id: "No such model" and what to do', shown.state === 'error' &&
      shown.visible && shown.title === 'No such model' && /gallery/.test(shown.text), shown);
    watched.allow('response', /^404 /);
    watched.allow('console', /status of 404/);
    noProblems(checks, 'unknown id', watched);
    await context.close();

    ({ page, watched, context } = await openPage(browser, null, { viewport: { width: 640, height: 480 } }));
    await page.addInitScript(() => {
      const get = HTMLCanvasElement.prototype.getContext;
      HTMLCanvasElement.prototype.getContext = function (type, ...rest) {
        return type === 'webgl2' ? null : get.call(this, type, ...rest);
      };
    });
    await page.goto(daemon.url(`/view/${ids.vase}`));
    await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
    shown = await page.evaluate(() => ({ state: document.body.dataset.state,
      title: document.getElementById('message-title').textContent,
      text: document.getElementById('message-text').textContent }));
    checks.check('no WebGL2: the message says so and what to do, not a blank canvas',
      shown.state === 'error' && /WebGL2/.test(shown.title) && /hardware acceleration/.test(shown.text),
      shown);
    noProblems(checks, 'no WebGL2', watched);
    await context.close();
  },

  async 'a lost WebGL context is restored and the model drawn again'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    await page.selectOption('#filter', 'nearest');
    const before = await grab(page);
    await page.evaluate(() => {
      window.lose = window.vitrine.viewer.gl.getExtension('WEBGL_lose_context');
      window.lose.loseContext();
    });
    await page.waitForFunction(() => document.body.dataset.state === 'lost', null, WAIT);
    await page.evaluate(() => window.lose.restoreContext());
    await page.waitForFunction(() => document.body.dataset.state === 'ready' &&
      !window.vitrine.viewer.lost && window.vitrine.viewer.program, null, WAIT);
    await page.evaluate(() => window.vitrine.viewer.ready);
    const after = await grab(page);
    checks.check('after loss and restore the same image is drawn (filter kept)',
      differing(before, after, 0) === 0 && count(covered(after)) > 1000, differing(before, after, 0));
    noProblems(checks, 'context loss', watched);
    await context.close();
  },

  async 'moving or tinting one of many models rewrites its instance slots only'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const r = await page.evaluate(async () => {
      const v = window.vitrine.viewer, url = window.vitrine.meta.urls.gltf;
      const models = [window.vitrine.model];
      for (let i = 1; i < 30; i++) models.push(await v.load(url));
      models.forEach((m, i) => m.setPosition((i % 6) * 1.6 - 4, 0, Math.floor(i / 6) * 1.6 - 3.2));
      v.frame();
      const shot = window.renderAndRead;
      const before = shot();
      const list = v.drawList, calls = v.drawCalls;
      models[5].setPosition(0.3, 1.2, 0.4);
      models[7].setColor(0.9, 0.1, 0.1);
      models[9].setRotation(0, 90, 0).setScale(1.5, 0.5, 1);
      const incremental = shot();
      const kept = v.drawList === list;
      v.drawList = null; // the full rebuild, for comparison
      const rebuilt = shot();
      let moved = 0, diff = 0;
      for (let i = 0; i < before.length; i += 4) {
        if (before[i] !== incremental[i] || before[i + 1] !== incremental[i + 1]) moved++;
        if (rebuilt[i] !== incremental[i] || rebuilt[i + 1] !== incremental[i + 1] ||
            rebuilt[i + 2] !== incremental[i + 2]) diff++;
      }
      return { kept, moved, diff, calls, models: v.models.length };
    });
    checks.check('30 placed copies: drawn instanced, a draw call per primitive, not per copy',
      r.models === 30 && r.calls <= 3, JSON.stringify(r));
    checks.check('setPosition/setRotation/setScale/setColor on single models keep the draw list',
      r.kept, JSON.stringify(r));
    checks.check('the picture changes, and equals a full rebuild of the draw list pixel for pixel',
      r.moved > 200 && r.diff === 0, JSON.stringify(r));
    noProblems(checks, 'incremental instances', watched);
    await context.close();
  },

  async 'a part of three objects in one material: one draw for all its copies, split where one object differs'({ browser, checks }) {
    // A body and two leads (three OBJ objects, one material, each a closed box): the viewer
    // merges the three into one primitive, so 20 placed copies take one draw, not three.
    const boxes = [[-1, 0.1, -0.6, 1, 0.8, 0.6], [-1.4, 0, -0.5, -1, 0.6, 0.5], [1, 0, -0.5, 1.4, 0.6, 0.5]];
    const lines = ['mtllib part.mtl', 'usemtl grey'];
    boxes.forEach(([x0, y0, z0, x1, y1, z1], b) => {
      lines.push(`o part${b}`);
      for (const [x, y, z] of [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1],
        [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]) lines.push(`v ${x} ${y} ${z}`);
      for (const f of [[1, 4, 3, 2], [5, 6, 7, 8], [1, 2, 6, 5], [2, 3, 7, 6], [3, 4, 8, 7], [4, 1, 5, 8]])
        lines.push('f ' + f.map((i) => i + b * 8).join(' '));
    });
    const id = await uploadFiles([['part.obj', lines.join('\n') + '\n'],
      ['part.mtl', 'newmtl grey\nKd 0.6 0.6 0.6\nKs 0.2 0.2 0.2\nNs 20\n']], 'three-box part');
    const { page, watched, context } = await openViewer({ browser }, id);
    const r = await page.evaluate(async () => {
      const v = window.vitrine.viewer, url = window.vitrine.meta.urls.gltf;
      const models = [window.vitrine.model];
      for (let i = 1; i < 20; i++) models.push(await v.load(url));
      models.forEach((m, i) => m.setPosition((i % 5) * 3.5 - 7, 0, Math.floor(i / 5) * 2 - 3)
        .setRotation(0, i * 17, 0));
      v.frame();
      const shot = window.renderAndRead;
      const count = (a, f) => { let n = 0; for (let i = 0; i < a.length; i += 4) if (f(a[i], a[i + 1], a[i + 2])) n++; return n; };
      const red = (x, y, z) => x > 150 && y < 80 && z < 80;
      const diff = (a, b) => count(a.map((x, i) => Math.abs(x - b[i])), (x, y, z) => x > 2 || y > 2 || z > 2);
      const out = { nodes: window.vitrine.model.nodes.filter((n) => n.hasMesh).length };
      const merged = shot();
      out.merged = v.drawCalls;
      out.merges = models[0].geometry.merges.length;
      // The same scene without merges: three draws, the same picture.
      const g = models[0].geometry, kept = g.merges;
      g.merges = [];
      v.drawList = null;
      const separate = shot();
      out.separate = v.drawCalls;
      out.vsSeparate = diff(merged, separate);
      g.merges = kept;
      v.drawList = null;
      shot();
      // One copy's body red: that copy's objects are drawn apart (3 draws), the rest merged (1).
      models[7].setColor(0.95, 0.05, 0.05, 'part0');
      const tinted = shot();
      out.tintedCalls = v.drawCalls;
      out.red = count(tinted, red);
      out.redBefore = count(merged, red);
      models[7].clearColor('part0');
      out.cleared = diff(merged, shot());
      out.clearedCalls = v.drawCalls;
      // The body of one copy hidden: its pixels go; its leads 2 draws, the rest merged still.
      models[12].setNodeVisible('part0', false);
      const hidden = shot();
      out.hiddenCalls = v.drawCalls;
      out.hiddenDiff = diff(merged, hidden);
      models[12].setNodeVisible('part0', true);
      // A geometry's own colour equal to its model's (merged: one tint), then the model's changed:
      // the body keeps its red, the leads take the blue.
      models[3].setColor(0.95, 0.05, 0.05, 'part0').setColor(0.95, 0.05, 0.05);
      shot();
      out.sameTintCalls = v.drawCalls;
      models[3].setColor(0.05, 0.05, 0.95);
      const recol = shot();
      out.recolRed = count(recol, red);
      out.recolBlue = count(recol, (x, y, z) => z > 150 && x < 80 && y < 80);
      models[3].clearColor('part0').clearColor();
      out.recolCleared = diff(merged, shot());
      // Picking by triangles: each copy alone is drawn to find its pixels; pick() there names
      // it, and inside its placed bounding box on screen but off its triangles it does not.
      const M = await import('/math.js');
      const gl = v.gl, W = gl.drawingBufferWidth, H = gl.drawingBufferHeight;
      const rect = v.canvas.getBoundingClientRect();
      const client = (i) => { const x = i % W, y = Math.floor(i / W);
        return [rect.left + (x + 0.5) / W * rect.width, rect.top + (H - 1 - y + 0.5) / H * rect.height]; };
      const bg = shot().slice(0, 4); // a corner: the background
      const isBg = (a, i) => Math.abs(a[i * 4] - bg[0]) + Math.abs(a[i * 4 + 1] - bg[1]) + Math.abs(a[i * 4 + 2] - bg[2]) < 6;
      out.pickOn = 0; out.pickOnWrong = 0; out.offBox = 0; out.offBoxWrong = 0;
      const ownPixels = [];
      const all = shot();
      for (const k of [0, 7, 13]) {
        models.forEach((m, i) => m.setVisible(i === k));
        const alone = shot();
        models.forEach((m) => m.setVisible(true));
        shot();
        // Its bounding box's corners through the camera: the screen rectangle bounding-box
        // picking would take.
        const b = models[k].bounds, view = v.viewMatrix(), d = Math.hypot(...v.camera.translation);
        const near = Math.max(d - 2 * v.radius, d * 1e-3, 1e-6), far = d + 2 * v.radius;
        const P = M.multiply(M.perspective(45 * Math.PI / 180, W / H, near, far), view);
        let x0 = W, x1 = 0, y0 = H, y1 = 0;
        for (let c = 0; c < 8; c++) {
          const q = M.transformPoint(P, M.transformPoint(models[k].matrix(),
            [c & 1 ? b.max[0] : b.min[0], c & 2 ? b.max[1] : b.min[1], c & 4 ? b.max[2] : b.min[2]]));
          const sx = (q[0] + 1) / 2 * W, sy = (q[1] + 1) / 2 * H;
          x0 = Math.min(x0, sx); x1 = Math.max(x1, sx); y0 = Math.min(y0, sy); y1 = Math.max(y1, sy);
        }
        let on = 0, off = 0;
        for (let i = 0; i < W * H && (on < 5 || off < 5); i += 7) {
          const x = i % W, y = Math.floor(i / W);
          // Inside its silhouette (not an antialiased edge): it and its 4 neighbours its own.
          const own = (j) => !isBg(alone, j) && diff(alone.slice(j * 4, j * 4 + 4), all.slice(j * 4, j * 4 + 4)) === 0;
          if (on < 5 && x > 0 && x < W - 1 && [i, i - 1, i + 1, i - W, i + W].every(own)) {
            on++; out.pickOn++;
            if (k === 7) ownPixels.push(i);
            if (v.pick(...client(i)) !== models[k]) out.pickOnWrong++;
          } else if (isBg(all, i) && x > x0 + 1 && x < x1 - 1 && y > y0 + 1 && y < y1 - 1 && off < 5) {
            off++; out.offBox++;
            if (v.pick(...client(i)) !== null) out.offBoxWrong++;
          }
        }
      }
      out.corner = v.pick(rect.left + 1, rect.top + 1);
      models[7].setPickable(false);
      out.unpickable = ownPixels.filter((i) => v.pick(...client(i)) === models[7]).length;
      out.unpickablePixels = ownPixels.length;
      return out;
    });
    checks.check('20 copies of a three-object part: one merged draw (three without merging), the same picture',
      r.nodes === 3 && r.merges === 1 && r.merged === 1 && r.separate === 3 && r.vsSeparate <= 10, JSON.stringify(r));
    checks.check(`one copy's body coloured: its red shows (${r.red} pixels), the other copies stay merged`,
      r.redBefore === 0 && r.red > 100 && r.tintedCalls === 4, JSON.stringify(r));
    checks.check('the colour cleared: merged again, the first picture', r.clearedCalls === 1 && r.cleared === 0,
      JSON.stringify(r));
    checks.check('one copy\'s body hidden: its pixels go, the others are still one draw',
      r.hiddenDiff > 100 && r.hiddenCalls === 3, JSON.stringify(r));
    checks.check(`a geometry's colour kept when its model's changes under a merge (red ${r.recolRed}, ` +
      `blue ${r.recolBlue} pixels)`, r.sameTintCalls === 1 && r.recolRed > 100 && r.recolBlue > 10 &&
      r.recolCleared === 0, JSON.stringify(r));
    checks.check(`pick() by triangles: ${r.pickOn} pixels of three copies name them, ${r.offBox} inside their ` +
      'bounding boxes but on the background name none, a corner none',
    r.pickOn === 15 && r.pickOnWrong === 0 && r.offBox >= 10 && r.offBoxWrong === 0 && r.corner === null,
    JSON.stringify(r));
    checks.check('setPickable(false): pick() on its pixels no longer names it',
      r.unpickablePixels === 5 && r.unpickable === 0, JSON.stringify(r));
    noProblems(checks, 'merges', watched);
    await context.close();
  },

  async 'many copies of a small model: one batch, the picture of instanced drawing, mirrored copies right side out'({ browser, checks }) {
    // A closed, outward-wound box (so the converter makes it single-sided and back faces are
    // culled), 24 vertices: 64 copies are drawn as one batch (see shaders/mesh.vert).
    const box = 'mtllib box.mtl\nusemtl grey\nv -1 -0.5 -0.7\nv 1 -0.5 -0.7\nv 1 0.5 -0.7\nv -1 0.5 -0.7\n' +
      'v -1 -0.5 0.7\nv 1 -0.5 0.7\nv 1 0.5 0.7\nv -1 0.5 0.7\n' +
      'f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n';
    const id = await uploadFiles([['box.obj', box], ['box.mtl', 'newmtl grey\nKd 0.6 0.6 0.6\nKs 0.3 0.3 0.3\nNs 20\n']], 'box');
    const { page, watched, context } = await openViewer({ browser }, id);
    const r = await page.evaluate(async () => {
      const v = window.vitrine.viewer, url = window.vitrine.meta.urls.gltf;
      const models = [window.vitrine.model];
      for (let i = 1; i < 64; i++) models.push(await v.load(url));
      models.forEach((m, i) => m.setPosition((i % 8) * 3 - 10.5, 0, Math.floor(i / 8) * 3 - 10.5));
      models[3].setColor(0.9, 0.1, 0.1);
      models[5].setRotation(0, 40, 0);
      v.frame();
      const shot = window.renderAndRead;
      const diff = (a, b) => {
        let n = 0;
        for (let i = 0; i < a.length; i += 4) {
          if (Math.abs(a[i] - b[i]) > 2 || Math.abs(a[i + 1] - b[i + 1]) > 2 || Math.abs(a[i + 2] - b[i + 2]) > 2) n++;
        }
        return n;
      };
      const bg = v.background.map((c) => Math.round(c * 255));
      const covered = (a) => {
        let n = 0;
        for (let i = 0; i < a.length; i += 4) if (Math.abs(a[i] - bg[0]) > 12 || Math.abs(a[i + 2] - bg[2]) > 12) n++;
        return n;
      };
      const out = { doubleSided: window.vitrine.model.manifest.materials[0].doubleSided };
      const batched = shot();
      out.calls = v.drawCalls;
      out.batch = !!v.drawList.opaque[0].batch;
      out.covered = covered(batched);
      v.batching = false;
      v.drawList = null;
      const instanced = shot();
      out.instancedBatch = !!v.drawList.opaque[0].batch;
      out.vsInstanced = diff(batched, instanced);
      v.batching = true;
      v.drawList = null;
      shot();
      const list = v.drawList;
      models[10].setPosition(0, 2, 0);
      models[12].setColor(0.1, 0.8, 0.1);
      const moved = shot();
      out.kept = v.drawList === list;
      out.moved = diff(batched, moved);
      v.drawList = null;
      out.vsRebuilt = diff(moved, shot());
      // The box is symmetric about x = 0: mirrored in x it must look the same, which needs
      // the other front face (else its back faces show, inside out).
      const before = shot();
      models[20].setScale(-1, 1, 1);
      models[30].setScale(1, -1, 1);
      const mirrored = shot();
      out.mirroredDiff = diff(before, mirrored);
      out.mirroredBlocks = v.drawList.opaque.filter((i) => i.mirrored).length;
      // Most copies mirrored: two batches of one primitive, the second bigger than the first
      // (it makes the batch anew); still the instanced picture, and no GL error.
      models.forEach((m, i) => { if (i >= 4 && i !== 30) m.setScale(-1, 1, 1); });
      // Batches made afresh: the 4 plain copies' first, too small for the 59.
      for (const g of v.loaded.values()) for (const ps of g.primitives.values()) for (const p of ps) p.batch = null;
      v.gl.getError();
      const most = shot();
      out.glError = v.gl.getError();
      out.twoBatches = v.drawList.opaque.filter((i) => i.batch).length;
      v.batching = false;
      v.drawList = null;
      out.mostVsInstanced = diff(most, shot());
      v.batching = true;
      v.drawList = null;
      // The whole view mirrored (a negative viewer scale) flips every front face again: with
      // the scene made symmetric about x = 0, the picture must stay the same.
      models[3].clearColor();
      models[12].clearColor();
      models[5].setRotation(0, 0, 0);
      models[10].setPosition((10 % 8) * 3 - 10.5, 0, Math.floor(10 / 8) * 3 - 10.5);
      const symmetric = shot();
      v.scale(-1, 1, 1);
      out.viewMirroredDiff = diff(symmetric, shot());
      return out;
    });
    checks.check('the closed box is single-sided in the manifest', r.doubleSided === false, JSON.stringify(r));
    checks.check('64 copies of a 24-vertex box: one batched draw call', r.calls === 1 && r.batch && !r.instancedBatch,
      JSON.stringify(r));
    checks.check('the batch draws what instanced drawing draws', r.covered > 5000 && r.vsInstanced <= 10, JSON.stringify(r));
    checks.check('moving and tinting batched copies keeps the list and equals a rebuild',
      r.kept && r.moved > 100 && r.vsRebuilt === 0, JSON.stringify(r));
    checks.check('copies mirrored in x or y are drawn right side out', r.mirroredBlocks >= 1 && r.mirroredDiff <= 20,
      JSON.stringify(r));
    checks.check('4 plain and 59 mirrored copies: two batches of one primitive, the instanced picture, no GL error',
      r.twoBatches === 2 && r.mostVsInstanced <= 10 && r.glError === 0, JSON.stringify(r));
    checks.check('a mirrored view of a symmetric scene draws the same picture', r.viewMirroredDiff <= 20,
      JSON.stringify(r));
    noProblems(checks, 'batched copies', watched);
    await context.close();
  },

  async 'setTexture replaces (and frees) a texture; clearColor of an unknown geometry is an error'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const r = await page.evaluate(async () => {
      const v = window.vitrine.viewer, m = window.vitrine.model;
      const node = m.nodes.find((n) => n.hasMesh).index;
      const image = new URL(m.manifest.images[0].uri, new URL(window.vitrine.meta.urls.gltf, location.href)).href;
      await m.setTexture(image, node);
      const first = m.textureOverrides.get(node);
      await m.setTexture(image, node);
      const second = m.textureOverrides.get(node);
      window.renderAndRead();
      m.setColor(1, 0, 0);
      let error = null;
      try {
        m.clearColor('no such geometry');
      } catch (e) {
        error = e.code;
      }
      return { firstFreed: !v.gl.isTexture(first.tex), secondLive: v.gl.isTexture(second.tex),
               error, tintKept: !!m.tintOf(node), glError: v.gl.getError() };
    });
    checks.check('the replaced override texture is deleted, the new one is live',
      r.firstFreed && r.secondLive && r.glError === 0, JSON.stringify(r));
    checks.check('clearColor of an unknown geometry throws and keeps the model colour',
      r.error === 'argument' && r.tintKept, JSON.stringify(r));
    noProblems(checks, 'texture override', watched);
    await context.close();
  },

  async "a model's transparent parts are drawn back to front, from either side"({ browser, checks }) {
    // Two half-transparent quads of one model, red at z = 0 and blue at z = -1 (red first in
    // the file): whichever is nearer must be drawn last, so its colour dominates the centre.
    const obj = 'mtllib two.mtl\nv -2 -2 0\nv 2 -2 0\nv 2 2 0\nv -2 2 0\n' +
      'v -2 -2 -1\nv 2 -2 -1\nv 2 2 -1\nv -2 2 -1\n' +
      'g near\nusemtl red\nf 1 2 3 4\ng far\nusemtl blue\nf 5 6 7 8\n';
    const mtl = 'newmtl red\nKd 1 0 0\nd 0.5\nnewmtl blue\nKd 0 0 1\nd 0.5\n';
    const id = await uploadFiles([['two.obj', obj], ['two.mtl', mtl]], 'two panes');
    const { page, watched, context } = await openViewer({ browser }, id);
    const centre = async (yaw) => page.evaluate((yaw) => {
      const v = window.vitrine.viewer;
      v.setLighting(false);
      v.rotate(0, yaw, 0);
      v.render();
      const gl = v.gl, px = new Uint8Array(4);
      gl.readPixels(gl.drawingBufferWidth >> 1, gl.drawingBufferHeight >> 1, 1, 1, gl.RGBA,
                    gl.UNSIGNED_BYTE, px);
      return Array.from(px);
    }, yaw);
    const front = await centre(0), back = await centre(180);
    checks.check('seen from +z, the red (near) pane is drawn last: red over blue',
      front[0] > front[2] + 30, front);
    checks.check('seen from -z, the blue pane is near and drawn last: blue over red',
      back[2] > back[0] + 30, back);
    noProblems(checks, 'transparent order', watched);
    await context.close();
  },

  async 'the server thumbnail agrees with the viewer'({ browser, checks }) {
    // The same model, camera (the viewer's start = the thumbnail's default view) and size,
    // drawn by the viewer in Chromium (ANGLE on SwiftShader) and by vitrined's renderer (EGL on
    // llvmpipe). Silhouettes (pixels off the background by more than 12) must overlap in at
    // least 95% of their union (the bound). Inside both, the mean colour difference
    // must stay under 4 of 255 per channel: the two run the same shaders on the same data, so
    // what differs is rasteriser rounding, MSAA sample patterns at edges, mipmap selection and
    // blending precision. Measured here: 0.1 (textured box) to 2.0 (the see-through glass). An
    // ambient light 0.05 brighter in the renderer gave 5.5-7.5, and a camera turned by 3 degrees
    // 4-17 (with overlaps of 96-97%, which the silhouette bound alone lets through).
    if (!ids.glass) {
      const dir = path.join(SOURCE_ROOT, 'tests', 'fixtures', 'glass');
      ids.glass = await uploadFiles(['glass.obj', 'glass.mtl'].map(
        (n) => [n, readFileSync(path.join(dir, n))]), 'glass');
    }
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 256, height: 256 } });
    await page.route('**/__agree.html', (route) => route.fulfill({ status: 200, contentType: 'text/html',
      body: `<!doctype html><html><body style="margin:0">
<canvas id="c" width="256" height="256" style="width:256px;height:256px"></canvas>
<script type="module">
import { Viewer } from '/vitrine.js';
window.agree = async (id) => {
  const canvas = document.getElementById('c');
  const v = new Viewer(canvas, { controls: false });
  await v.load('/api/models/' + id + '/model.gltf');
  v.render();
  const gl = v.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const ours = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, ours);
  const res = await fetch('/api/models/' + id + '/thumbnail.png?w=' + w + '&h=' + h);
  const img = await createImageBitmap(await res.blob(), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
  const c2 = new OffscreenCanvas(w, h).getContext('2d', { colorSpace: 'srgb' });
  c2.drawImage(img, 0, 0);
  const thumb = c2.getImageData(0, 0, w, h).data;
  const bgA = [ours[0], ours[1], ours[2]], bgB = [thumb[0], thumb[1], thumb[2]];
  let union = 0, both = 0, diff = 0;
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const a = ((h - 1 - y) * w + x) * 4, b = (y * w + x) * 4; // GL rows bottom up
      const inA = Math.max(...[0, 1, 2].map((k) => Math.abs(ours[a + k] - bgA[k]))) > 12;
      const inB = Math.max(...[0, 1, 2].map((k) => Math.abs(thumb[b + k] - bgB[k]))) > 12;
      if (inA || inB) union++;
      if (inA && inB) {
        both++;
        diff += [0, 1, 2].reduce((n, k) => n + Math.abs(ours[a + k] - thumb[b + k]), 0) / 3;
      }
    }
  }
  return { status: res.status, w, h, overlap: both / Math.max(union, 1), mean: diff / Math.max(both, 1),
           covered: both / (w * h), bgA, bgB };
};
</script></body></html>` }));
    await page.goto(daemon.url('/__agree.html'));
    const models = [['vase (texture, three materials)', ids.vase], ['glass (see-through)', ids.glass]];
    if (ids.textured) models.push(['box-textured (corpus texture)', ids.textured]);
    for (const [label, id] of models) {
      const r = await page.evaluate((i) => window.agree(i), id);
      checks.check(`${label}: thumbnail and viewer silhouettes overlap ${(r.overlap * 100).toFixed(1)}% (>= 95%)`,
        r.status === 200 && r.overlap >= 0.95 && r.covered > 0.05, JSON.stringify(r));
      checks.check(`${label}: mean colour difference inside ${r.mean.toFixed(2)} (< 4 of 255)`,
        r.status === 200 && r.mean < 4, JSON.stringify(r));
      checks.check(`${label}: the same background`,
        r.bgA.every((c, k) => Math.abs(c - r.bgB[k]) <= 1), JSON.stringify(r));
    }
    noProblems(checks, 'thumbnail agreement', watched);
    await context.close();
  },

  async 'a scene: instances placed, hidden by the tree, coloured'({ browser, checks }) {
    const res = await fetch(daemon.url('/api/scenes'), {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ name: 'two vases', background: '000000', instances: [
        { name: 'left', model: ids.vase, translation: [-1.2, 0, 0], overrides: { lid: { color: '00ff00' } } },
        { name: 'right', model: ids.vase, translation: [1.2, 0, 0], color: 'ff0000' },
        { name: 'hidden', model: ids.vase, translation: [0, 0, -3], visible: false },
        { name: 'floor', primitive: { type: 'box', params: { w: 4, h: 0.05, d: 2 } },
          translation: [0, -0.03, 0], color: '2040ff' }] }),
    });
    const made = await res.json();
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 640, height: 480 } });
    await page.goto(daemon.url(made.urls.viewer));
    await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
    const state = await page.evaluate(() => ({
      state: document.body.dataset.state, n: window.vitrine.instances?.length,
      rows: [...document.querySelectorAll('#tree li')].map((li) => [li.textContent,
        li.querySelector('input').checked]),
      title: document.getElementById('model-name').textContent,
    }));
    checks.check('scene page: ready, four instances in the tree (the hidden one unticked)',
      state.state === 'ready' && state.n === 4 && state.title === 'two vases' &&
      JSON.stringify(state.rows) === JSON.stringify([['left', true], ['right', true],
        ['hidden', false], ['floor', true]]), JSON.stringify(state));
    // Red pixels (the coloured vase) and all drawn pixels, before and after hiding 'right'.
    const measure = () => page.evaluate(() => {
      const v = window.vitrine.viewer, gl = v.gl;
      v.render();
      const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight, px = new Uint8Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
      let drawn = 0, red = 0;
      for (let i = 0; i < px.length; i += 4) {
        if (px[i] + px[i + 1] + px[i + 2] > 30) drawn++;
        if (px[i] > 80 && px[i] > 3 * px[i + 1] && px[i] > 3 * px[i + 2]) red++;
      }
      return { drawn, red };
    });
    const before = await measure();
    await page.locator('#tree li[data-instance="1"] input').uncheck();
    const after = await measure();
    checks.check(`the colour override shows: ${before.red} red pixels (the right vase)`,
      before.red > 2000, JSON.stringify(before));
    checks.check(`hiding 'right' in the tree removes its pixels (red ${before.red} -> ${after.red}; ` +
      `drawn ${before.drawn} -> ${after.drawn}, the floor behind it shows)`,
    after.red < before.red / 20 && after.drawn < before.drawn - 1000, JSON.stringify([before, after]));
    // Selecting from the tree: 'left' drawn in the highlight colour, its row marked, its name in
    // the pick box; a second click on it lets go (its own colour back).
    await installRenderAndRead(page);
    const orange = () => page.evaluate(() => {
      const px = window.renderAndRead();
      let n = 0, green = 0;
      for (let i = 0; i < px.length; i += 4) {
        if (px[i] > 120 && px[i + 1] > 0.4 * px[i] && px[i + 1] < 0.8 * px[i] && px[i + 2] < 0.3 * px[i]) n++;
        if (px[i + 1] > 100 && px[i + 1] > 2 * px[i] && px[i + 1] > 2 * px[i + 2]) green++;
      }
      return { n, green, current: [...document.querySelectorAll('#tree li[aria-current]')].map((li) => li.dataset.instance),
               pick: document.getElementById('pick').hidden ? null : document.getElementById('pick').textContent };
    });
    const plain = await orange();
    await page.locator('#tree li[data-instance="0"] button.select').click();
    const chosen = await orange();
    await page.locator('#tree li[data-instance="0"] button.select').click();
    const released = await orange();
    checks.check(`selecting 'left' in the tree highlights it, its green lid too (${plain.n} -> ${chosen.n} ` +
      `highlighted pixels, green ${plain.green} -> ${chosen.green}), marks its row and names it; a second ` +
      'click lets go (the lid green again)',
    chosen.n > plain.n + 1000 && plain.green > 50 && chosen.green < 5 &&
      JSON.stringify(chosen.current) === '["0"]' && chosen.pick === 'left' &&
      released.n <= plain.n + 10 && released.green === plain.green && released.current.length === 0 &&
      released.pick === null,
    JSON.stringify({ plain, chosen, released }));
    noProblems(checks, 'scene page', watched);
    await context.close();
  },

  async 'the example board: picking a part names it, layers hide their parts'({ browser, checks }) {
    const dir = path.join(SOURCE_ROOT, 'tests', 'fixtures', 'board');
    const rid = await uploadFiles(['resistor.obj', 'resistor.mtl'].map(
      (n) => [n, readFileSync(path.join(dir, n))]), 'resistor');
    const res = await fetch(daemon.url('/api/boards'), {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: readFileSync(path.join(dir, 'blinky.json'), 'utf8').replaceAll('@RESISTOR@', rid),
    });
    const made = await res.json();
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 900, height: 600 } });
    await page.goto(daemon.url(made.urls.viewer));
    await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
    // Where a part is on screen: its placed bounding box's centre through the camera.
    const screenOf = (ref) => page.evaluate(async (r) => {
      const M = await import('/math.js');
      const v = window.vitrine.viewer, { model } = window.vitrine.instances.find((x) => x.spec.name === r);
      const b = model.bounds, c = M.transformPoint(model.matrix(), [0, 1, 2].map((i) => (b.min[i] + b.max[i]) / 2));
      const view = v.viewMatrix(), dist = Math.hypot(...v.camera.translation), rad = v.radius;
      const near = Math.max(dist - 2 * rad, dist * 1e-3, 1e-6), far = dist + 2 * rad;
      const rect = v.canvas.getBoundingClientRect();
      const p = M.transformPoint(M.multiply(M.perspective(45 * Math.PI / 180, v.canvas.width / v.canvas.height, near, far), view), c);
      return [rect.left + (p[0] + 1) / 2 * rect.width, rect.top + (1 - p[1]) / 2 * rect.height];
    }, ref);
    const picked = {};
    for (const ref of ['U1', 'R1', 'C2']) {
      const [x, y] = await screenOf(ref);
      await page.mouse.click(x, y);
      picked[ref] = await page.evaluate(() => ({ spec: window.vitrine.picked?.info,
        shown: !document.getElementById('pick').hidden && document.getElementById('pick').textContent }));
    }
    const row = await page.evaluate(() => {
      const li = document.querySelector('#tree li[aria-current]');
      return li && window.vitrine.instances[li.dataset.instance].spec.name;
    });
    checks.check('the last part clicked (C2) is the selected row of the tree', row === 'C2', String(row));
    checks.check('clicking U1, R1 and C2 shows each one\'s reference, value and package',
      picked.U1.spec?.reference === 'U1' && picked.U1.spec?.value === 'NE555' &&
      /package: SOIC-8/.test(picked.U1.shown) && picked.R1.spec?.reference === 'R1' &&
      picked.R1.spec?.package === 'R_0603_1608Metric' && picked.C2.spec?.reference === 'C2',
    JSON.stringify(picked));
    // U1 has no model: a placeholder box with its reference written on top (the labels batch).
    // The label's pixels are where the frame changes when it is hidden; a click on one goes
    // through the (unpickable) label to U1.
    const [ux, uy] = await screenOf('U1');
    const label = await page.evaluate(([cx, cy]) => {
      const v = window.vitrine.viewer, gl = v.gl, W = gl.drawingBufferWidth, H = gl.drawingBufferHeight;
      const labels = window.vitrine.instances.find((x) => x.spec.name === 'labels F.Silkscreen');
      const read = () => { v.render(); const px = new Uint8Array(W * H * 4); gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px); return px; };
      const shown = read();
      labels.model.setVisible(false);
      const hidden = read();
      labels.model.setVisible(true);
      read();
      const rect = v.canvas.getBoundingClientRect();
      const bx = Math.round((cx - rect.left) / rect.width * W), by = Math.round(H - (cy - rect.top) / rect.height * H);
      const differs = (i) => Math.abs(shown[i * 4] - hidden[i * 4]) + Math.abs(shown[i * 4 + 1] - hidden[i * 4 + 1]) > 60;
      let total = 0, at = null;
      for (let y = by - 40; y <= by + 40; y++) {
        for (let x = bx - 40; x <= bx + 40; x++) {
          const i = y * W + x;
          if (!differs(i)) continue;
          total++;
          if (!at && [i - 1, i + 1, i - W, i + W].every(differs))
            at = [rect.left + (x + 0.5) / W * rect.width, rect.top + (H - 1 - y + 0.5) / H * rect.height];
        }
      }
      return { total, at, pickable: labels.model.pickable, strokes: labels.spec.primitive.params.lines.split(';').length };
    }, [ux, uy]);
    let throughLabel = null;
    if (label.at) {
      await page.mouse.click(...label.at);
      throughLabel = await page.evaluate(() => window.vitrine.picked?.info?.reference);
    }
    checks.check(`U1's placeholder is labelled (${label.total} label pixels on it, ${label.strokes} strokes on ` +
      'the top side), and a click on its label picks U1',
    label.total > 20 && label.pickable === false && throughLabel === 'U1', JSON.stringify({ label, throughLabel }));
    const layers = await page.$$eval('#layers li', (lis) => lis.map((li) => li.dataset.layer));
    checks.check('the layers are listed: board, top, bottom, F.Cu, B.Cu, F.Silkscreen, B.Silkscreen',
      ['board', 'top', 'bottom', 'F.Cu', 'B.Cu', 'F.Silkscreen', 'B.Silkscreen'].every((l) => layers.includes(l)),
      JSON.stringify(layers));
    await installRenderAndRead(page);
    const count = () => page.evaluate(() => {
      const px = window.renderAndRead();
      let copper = 0;
      for (let i = 0; i < px.length; i += 4) if (px[i] > 120 && px[i] > px[i + 2] + 60 && px[i + 1] > 70) copper++;
      return { copper, hidden: window.vitrine.instances.filter((x) => !x.model.visible).map((x) => x.spec.name) };
    });
    const before = await count();
    await page.locator('#layers li[data-layer="F.Cu"] input').uncheck();
    await page.locator('#layers li[data-layer="top"] input').uncheck();
    const after = await count();
    checks.check(`unticking F.Cu and top hides the top copper (${before.copper} -> ${after.copper} copper ` +
      `pixels) and every top part`,
    before.copper > 500 && after.copper < before.copper / 10 && after.hidden.includes('traces F.Cu') &&
      ['R1', 'U1', 'C1', 'J1'].every((r) => after.hidden.includes(r)) && !after.hidden.includes('R5'),
    JSON.stringify({ before: before.copper, after }));
    noProblems(checks, 'board page', watched);
    await context.close();
  },

  async 'while the model loads, its thumbnail stands where it will be drawn'({ browser, checks }) {
    // The buffer held back for 3 s: meanwhile the page shows the model's thumbnail (the same
    // first view), under the progress bar; at the first frame the canvas takes over.
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 640, height: 480 } });
    let release;
    const held = new Promise((resolve) => { release = resolve; });
    await page.route('**/model.bin', async (route) => { await held; await route.continue(); });
    await page.goto(daemon.url(`/view/${ids.vase}`));
    await page.waitForFunction(() => !document.getElementById('preview').hidden &&
      document.getElementById('preview').naturalWidth > 0, null, WAIT);
    const during = await page.evaluate(() => {
      const img = document.getElementById('preview'), box = img.getBoundingClientRect();
      const view = document.getElementById('view').getBoundingClientRect();
      return { state: document.body.dataset.state, w: img.naturalWidth, shown: getComputedStyle(img).display !== 'none',
               covers: Math.abs(box.width - view.width) < 2 && Math.abs(box.height - view.height) < 2,
               src: img.getAttribute('src') };
    });
    setTimeout(release, 0);
    await page.waitForFunction(() => document.body.dataset.state === 'ready', null, WAIT);
    const after = await page.evaluate(() => getComputedStyle(document.getElementById('preview')).display);
    checks.check('loading: the thumbnail is shown over the canvas\'s place; ready: it is gone',
      during.state === 'loading' && during.w === 512 && during.shown && during.covers &&
      during.src === `/api/models/${ids.vase}/thumbnail.png` && after === 'none',
      JSON.stringify({ during, after }));
    noProblems(checks, 'preview', watched);
    await context.close();
  },

  async 'embed: the canvas without the panel'({ browser, checks }) {
    const { page, watched, context } = await openPage(browser, null, { viewport: { width: 480, height: 360 } });
    const res = await page.goto(daemon.url(`/embed/${ids.vase}`));
    await page.waitForFunction(() => document.body.dataset.state !== 'loading', null, WAIT);
    const panel = await page.evaluate(() => getComputedStyle(document.getElementById('panel')).display);
    const img = await grab(page);
    checks.check('embed: ready, no panel, model drawn, may be framed anywhere',
      panel === 'none' && count(covered(img)) > img.w * img.h * 0.05 &&
      /frame-ancestors \*/.test(res.headers()['content-security-policy'] || ''),
    { panel, csp: res.headers()['content-security-policy'] });
    noProblems(checks, 'embed', watched);
    await context.close();
  },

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

// A UV sphere, red, for the lighting test: smooth shading spreads over many colours.
function sphereObj() {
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
function stripSheetObj(n) {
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

await runSuite(tests, {
  async setUp() {
    daemon = await new Daemon().start();
    ids.vase = await uploadFiles(['vase.obj', 'vase.mtl', 'checker.png'].map(
      (n) => [n, readFileSync(path.join(SAMPLE_DIR, n))]), 'vase');
    ids.flat = await uploadFiles([['sphere.obj', sphereObj()],
      ['red.mtl', 'newmtl red\nKd 0.8 0.1 0.1\nKs 0 0 0\n']], 'red sphere');
    const box = path.join(CORPUS, 'obj2gltf', 'box-textured');
    if (existsSync(box)) {
      ids.textured = await uploadFiles(['box-textured.obj', 'box-textured.mtl', 'cesium.png'].map(
        (n) => [n, readFileSync(path.join(box, n))]), 'box-textured');
    }
  },
  async tearDown() {
    if (daemon) await daemon.stop();
  },
});
