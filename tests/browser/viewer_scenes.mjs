// Scenes and boards in the viewer: instances placed, hidden by the tree and coloured; the example
// board's parts picked by name and hidden by layer.
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { SOURCE_ROOT, noProblems, openPage } from './harness.mjs';
import { WAIT, daemon, ids, uploadFiles, installRenderAndRead, count, viewerSuite } from './viewer_util.mjs';

const tests = {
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
};

await viewerSuite(tests, ['vase']);
