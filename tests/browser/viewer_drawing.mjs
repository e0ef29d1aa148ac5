// What the viewer draws, read back as pixels: hiding a node, lighting off, a texture's colours,
// the texture filter on the sampler, setTexture and clearColor, transparent parts back to front,
// and the server thumbnail agreeing with the viewer.
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { SOURCE_ROOT, noProblems, openPage } from './harness.mjs';
import { daemon, ids, uploadFiles, openViewer, grab, covered, count, differing, viewerSuite } from './viewer_util.mjs';

const tests = {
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
};

await viewerSuite(tests, ['vase', 'flat', 'textured']);
