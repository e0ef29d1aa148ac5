// The viewer page loading and its states: preloads (modules, shaders, metadata, manifest, buffer)
// that are used, the model drawn with its objects in the panel, errors (an unknown model, no
// WebGL2), a lost context restored, the thumbnail standing in while loading, embed without the
// panel.
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { SOURCE_ROOT, noProblems, openPage } from './harness.mjs';
import { WAIT, daemon, ids, openViewer, grab, covered, count, differing, viewerSuite } from './viewer_util.mjs';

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
};

await viewerSuite(tests, ['vase']);
