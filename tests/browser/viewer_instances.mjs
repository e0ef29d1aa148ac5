// Many models in one viewer: instance slots rewritten one at a time, one draw per material for a
// part's copies (split where one differs), many copies as one instanced batch with mirrored copies
// right side out.
import { noProblems } from './harness.mjs';
import { ids, uploadFiles, openViewer, covered, count, viewerSuite } from './viewer_util.mjs';

const tests = {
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
};

await viewerSuite(tests, ['vase']);
