// The gallery at / in headless Chromium against the real vitrined: uploads by file input, by
// drop and by folder, the progress bar, errors and warnings as the server words them, paging,
// the thumbnail placeholder, the token, narrow screens, and no console errors or CSP
// violations on the way.
import { mkdtempSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { gzipSync } from 'node:zlib';
import {
  Daemon, SAMPLE_DIR, VITRINED_NOTHUMBS, gridObj, noProblems, openPage, runSuite, sampleFile,
  textFile,
} from './harness.mjs';

// Generous: a conversion under AddressSanitizer is several times slower.
const WAIT = { timeout: 90000 };
const VASE = ['vase.obj', 'vase.mtl', 'checker.png'];
let daemon;

// ---- Helpers -------------------------------------------------------------------------------

// Waits until the upload area is in one of `states` and returns what the page shows.
async function settled(page, states = ['done', 'error']) {
  await page.waitForFunction((s) => s.includes(document.getElementById('upload-area').dataset.state),
    states, WAIT);
  return page.evaluate(() => ({
    state: document.getElementById('upload-area').dataset.state,
    status: document.getElementById('upload-status').textContent,
    warnings: [...document.querySelectorAll('#upload-warnings li')].map((li) => li.textContent),
    warningsShown: !document.getElementById('upload-warnings-box').hidden,
  }));
}

async function cards(page) {
  return page.$$eval('#models > li.card', (lis) => lis.map((li) => ({
    id: li.dataset.id,
    triangles: Number(li.dataset.triangles),
    name: li.querySelector('.card-name').textContent,
    size: li.querySelector('.card-triangles').textContent,
    href: li.querySelector('a.card-link').getAttribute('href'),
    date: li.querySelector('time')?.dateTime ?? '',
  })));
}

const TRIANGLE = 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n';

// `count` one-triangle models named m001, m002, ..., four at a time (the server converts two
// at once and queues the rest); the order they end up in is the server's to say.
async function uploadTriangles(to, count) {
  const made = [];
  for (let i = 1; i <= count; i += 4) {
    const batch = [];
    for (let j = i; j < i + 4 && j <= count; j++) {
      batch.push(to.uploadObj(`m${String(j).padStart(3, '0')}`, TRIANGLE));
    }
    made.push(...await Promise.all(batch));
  }
  return made;
}

// Every model's name as the server lists them (newest first), following its next links.
async function listedNames(from) {
  const names = [];
  for (let next = '/api/models'; next;) {
    const { body } = await from.getJson(next);
    names.push(...body.models.map((m) => m.name));
    next = body.next;
  }
  return names;
}

async function newestModel() {
  const { body } = await daemon.getJson('/api/models?limit=1');
  return body.models[0];
}

// The list has been fetched (an empty one has no size, so "attached", not "visible").
async function galleryReady(page) {
  await page.waitForSelector('#models[data-state="ready"]', { state: 'attached', timeout: 30000 });
}

// Checks that the first card is the newest model on the server, with its name and triangles.
async function checkNewCard(checks, name, page, expect) {
  const [first] = await cards(page);
  const newest = await newestModel();
  checks.check(`${name}: the new card is first and is the newest model`,
    first && first.id === newest.id, JSON.stringify({ first, newest: newest?.id }));
  checks.check(`${name}: the card's name is ${expect.name}`, first?.name === expect.name, first?.name);
  checks.check(`${name}: the card says ${expect.triangles} triangles`,
    first?.triangles === expect.triangles
      && first.size.replace(/\D/g, '') === String(expect.triangles), JSON.stringify(first));
  checks.check(`${name}: the card links to /view/ID`, first?.href === `/view/${newest.id}`,
    first?.href);
  return first;
}

// Records every state, progress value/max and message the upload area goes through.
async function recordUploadArea(page) {
  await page.evaluate(() => {
    const area = document.getElementById('upload-area');
    const bar = document.getElementById('upload-progress');
    window.__seen = [];
    const note = () => window.__seen.push({
      state: area.dataset.state,
      value: bar.value,
      max: bar.max,
      bytes: document.getElementById('upload-bytes').textContent,
      status: document.getElementById('upload-status').textContent,
    });
    new MutationObserver(note).observe(area,
      { attributes: true, subtree: true, childList: true, characterData: true });
  });
}

// A synthetic drag and drop of `files` ({name, mimeType, buffer}) on `selector`: the page
// builds the DataTransfer from File objects, as a drop from the desktop would carry them.
async function dropFiles(page, selector, files) {
  const payload = files.map((f) => ({ name: f.name, type: f.mimeType, b64: f.buffer.toString('base64') }));
  return page.evaluate(({ selector, payload }) => {
    const dt = new DataTransfer();
    for (const f of payload) {
      const bytes = Uint8Array.from(atob(f.b64), (c) => c.charCodeAt(0));
      dt.items.add(new File([bytes], f.name, { type: f.type }));
    }
    const target = document.querySelector(selector);
    const fire = (type) => {
      const e = new DragEvent(type, { bubbles: true, cancelable: true, dataTransfer: dt });
      target.dispatchEvent(e);
      return e.defaultPrevented;
    };
    const highlighted = () => document.body.classList.contains('dragging')
      && getComputedStyle(document.getElementById('drop-overlay')).display !== 'none';
    const seen = {};
    fire('dragenter');
    seen.enterHighlights = highlighted();
    fire('dragleave');
    seen.leaveClears = !highlighted();
    seen.enterAccepted = fire('dragenter');
    seen.overAccepted = fire('dragover');
    seen.highlighted = highlighted();
    seen.dropAccepted = fire('drop');
    seen.clearedAfterDrop = !highlighted();
    return seen;
  }, { selector, payload });
}

// ---- Tests ---------------------------------------------------------------------------------

const tests = {
  async upload_by_file_input_adds_the_card({ browser, checks }) {
    const name = 'file input';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    await page.setInputFiles('#upload-files', VASE.map((f) => sampleFile(f)));
    const shown = await settled(page);
    checks.check(`${name}: the upload is done`, shown.state === 'done', JSON.stringify(shown));
    checks.check(`${name}: the status says converted, 744 triangles`,
      /Converted vase/.test(shown.status) && /744 triangles/.test(shown.status), shown.status);
    checks.check(`${name}: no warnings for a complete model`, !shown.warningsShown, shown.warnings);
    await checkNewCard(checks, name, page, { name: 'vase', triangles: 744 });
    const value = await page.$eval('#upload-progress', (p) => [p.value, p.max]);
    checks.check(`${name}: the progress bar is full`, value[0] === value[1] && value[1] > 0, value);
    noProblems(checks, name, watched);
    await context.close();
  },

  async upload_progress_moves_then_converting({ browser, checks }) {
    const name = 'progress';
    const n = 220;
    const big = textFile('grid.obj', gridObj(n));
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    // Loopback sends 2.7 MB in a few milliseconds, one progress event; at 1.5 MB/s it takes
    // two seconds and Chromium reports progress every 50 ms or so.
    const cdp = await context.newCDPSession(page);
    await cdp.send('Network.enable');
    await cdp.send('Network.emulateNetworkConditions',
      { offline: false, latency: 0, downloadThroughput: -1, uploadThroughput: 1.5e6 });
    await recordUploadArea(page);
    await page.setInputFiles('#upload-files', [big]);
    const shown = await settled(page);
    const seen = await page.evaluate(() => window.__seen);
    const uploading = seen.filter((s) => s.state === 'uploading');
    const values = uploading.map((s) => s.value);
    const max = uploading.at(-1)?.max ?? 0;
    const between = new Set(values.filter((v) => v > 0 && v < max));
    checks.check(`${name}: the upload is done`, shown.state === 'done', JSON.stringify(shown));
    checks.check(`${name}: the bar starts at 0`, values[0] === 0, values.slice(0, 5));
    checks.check(`${name}: the bar's max is the body's size`,
      max >= big.buffer.length && max < big.buffer.length + 4096, `${max} vs ${big.buffer.length}`);
    checks.check(`${name}: the bar passes through intermediate values (${between.size})`,
      between.size >= 3, values.join(' '));
    checks.check(`${name}: the bar never goes back`,
      values.every((v, i) => i === 0 || v >= values[i - 1]), values.join(' '));
    checks.check(`${name}: bytes sent are shown as they go`,
      uploading.some((s) => /^[\d.]+ (B|KiB|MiB) of [\d.]+ MiB$/.test(s.bytes) && s.value > 0 && s.value < max),
      uploading.map((s) => s.bytes).slice(0, 5));
    const states = seen.map((s) => s.state).filter((s, i, a) => s !== a[i - 1]);
    checks.check(`${name}: uploading, then converting, then done`,
      states.join(',') === 'uploading,converting,done', states.join(','));
    const converting = seen.filter((s) => s.state === 'converting');
    checks.check(`${name}: "Converting…" while the server converts, with the bar full`,
      converting.length > 0 && converting.every((s) => s.value === s.max)
        && converting.some((s) => s.status.startsWith('Converting')),
      JSON.stringify(converting.slice(0, 3)));
    await checkNewCard(checks, name, page, { name: 'grid', triangles: 2 * n * n });
    noProblems(checks, name, watched);
    await context.close();
  },

  async upload_by_drop_anywhere_adds_the_card({ browser, checks }) {
    const name = 'drop';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    // Dropped on the page's header, away from the upload area: the whole page takes drops.
    const seen = await dropFiles(page, 'header.site', VASE.map((f) => sampleFile(f)));
    checks.check(`${name}: dragenter highlights the page`, seen.enterHighlights, JSON.stringify(seen));
    checks.check(`${name}: dragleave clears the highlight`, seen.leaveClears, JSON.stringify(seen));
    checks.check(`${name}: dragover and drop are accepted (default prevented)`,
      seen.enterAccepted && seen.overAccepted && seen.dropAccepted, JSON.stringify(seen));
    checks.check(`${name}: the highlight goes with the drop`, seen.clearedAfterDrop, JSON.stringify(seen));
    const shown = await settled(page);
    checks.check(`${name}: the upload is done`, shown.state === 'done', JSON.stringify(shown));
    await checkNewCard(checks, name, page, { name: 'vase', triangles: 744 });
    const model = (await daemon.getJson(`/api/models/${(await newestModel()).id}`)).body;
    checks.check(`${name}: all three files were sent by name`,
      model.upload.files.map((f) => f.name).sort().join() === 'checker.png,vase.mtl,vase.obj',
      JSON.stringify(model.upload));
    noProblems(checks, name, watched);
    await context.close();
  },

  async gzipped_obj_is_uploaded_as_is({ browser, checks }) {
    const name = 'obj.gz';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    const gz = { ...sampleFile('vase.obj'), name: 'vase.obj.gz', mimeType: 'application/gzip' };
    gz.buffer = gzipSync(gz.buffer);
    await page.setInputFiles('#upload-files', [gz, sampleFile('vase.mtl'), sampleFile('checker.png')]);
    const shown = await settled(page);
    checks.check(`${name}: the upload is done with no warnings`,
      shown.state === 'done' && !shown.warningsShown, JSON.stringify(shown));
    await checkNewCard(checks, name, page, { name: 'vase', triangles: 744 });
    noProblems(checks, name, watched);
    await context.close();
  },

  async parse_error_says_file_line_column({ browser, checks }) {
    const name = 'parse error';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    const before = (await cards(page)).length;
    // The XHR's 400 is this test's point; Chromium logs it as a console error.
    watched.allow('response', /^400 .*\/api\/models$/);
    watched.allow('console', /status of 400 .*\/api\/models$/);
    await page.setInputFiles('#upload-files', [textFile('bad.obj', 'v 0 0 0\nf 1 2 x\n')]);
    const shown = await settled(page);
    checks.check(`${name}: the upload area shows an error`, shown.state === 'error', shown.state);
    checks.check(`${name}: "bad.obj:2:7: invalid vertex index 'x'"`,
      shown.status.includes("bad.obj:2:7: invalid vertex index 'x'"), shown.status);
    checks.check(`${name}: the HTTP status and the error code are shown`,
      /HTTP 400/.test(shown.status) && /parse/.test(shown.status), shown.status);
    checks.check(`${name}: no card is added`, (await cards(page)).length === before);
    const live = await page.$eval('#upload-status', (el) => [el.getAttribute('role'), el.getAttribute('aria-live')]);
    checks.check(`${name}: the message is in a live status region`,
      live[0] === 'status' && live[1] === 'polite', live);
    noProblems(checks, name, watched);
    await context.close();
  },

  async obj_without_mtl_lists_missing_file_warning({ browser, checks }) {
    const name = 'missing MTL';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    await page.setInputFiles('#upload-files', [sampleFile('vase.obj')]);
    const shown = await settled(page);
    checks.check(`${name}: the upload is done`, shown.state === 'done', JSON.stringify(shown));
    checks.check(`${name}: the warnings are shown`, shown.warningsShown, JSON.stringify(shown));
    const missing = shown.warnings.find((w) => w.includes('missing_file'));
    checks.check(`${name}: "vase.obj:2: material library 'vase.mtl' not found …" missing_file`,
      missing && missing.startsWith("vase.obj:2: material library 'vase.mtl' not found"),
      shown.warnings.join(' | '));
    checks.check(`${name}: the status counts the warnings`, /4 warnings/.test(shown.status), shown.status);
    const first = await checkNewCard(checks, name, page, { name: 'vase', triangles: 744 });
    const cardText = await page.$eval(`#models li[data-id="${first?.id}"] .card-warnings`,
      (el) => el.textContent).catch(() => '');
    checks.check(`${name}: the card says it has warnings`, cardText === '4 warnings', cardText);
    noProblems(checks, name, watched);
    await context.close();
  },

  async folder_upload_sends_names_relative_to_it({ browser, checks }) {
    const name = 'folder';
    const dir = mkdtempSync(path.join(os.tmpdir(), 'vitrine-folder-'));
    const top = path.join(dir, 'vase-model');
    mkdirSync(path.join(top, 'tex'), { recursive: true });
    writeFileSync(path.join(top, 'vase.obj'), readFileSync(path.join(SAMPLE_DIR, 'vase.obj')));
    const mtl = readFileSync(path.join(SAMPLE_DIR, 'vase.mtl'), 'utf8');
    writeFileSync(path.join(top, 'vase.mtl'), mtl.replace('checker.png', 'tex/checker.png'));
    writeFileSync(path.join(top, 'tex', 'checker.png'), readFileSync(path.join(SAMPLE_DIR, 'checker.png')));
    writeFileSync(path.join(top, '.DS_Store'), 'junk a Mac leaves behind');
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    try {
      await galleryReady(page);
      await page.setInputFiles('#upload-folder', top);
      const shown = await settled(page);
      checks.check(`${name}: the upload is done with no warnings`,
        shown.state === 'done' && !shown.warningsShown, JSON.stringify(shown));
      await checkNewCard(checks, name, page, { name: 'vase', triangles: 744 });
      const model = (await daemon.getJson(`/api/models/${(await newestModel()).id}`)).body;
      checks.check(`${name}: names are relative to the folder, hidden files left out`,
        model.upload.files.map((f) => f.name).sort().join() === 'tex/checker.png,vase.mtl,vase.obj',
        JSON.stringify(model.upload.files));
      checks.check(`${name}: the texture in the subfolder was found`,
        model.textures?.length === 1, JSON.stringify(model.textures));
      noProblems(checks, name, watched);
    } finally {
      await context.close();
      rmSync(dir, { recursive: true, force: true });
    }
  },

  async thumbnail_placeholder_when_server_has_none({ browser, checks }) {
    const name = 'thumbnail placeholder';
    // The daemon as a machine without EGL builds it: thumbnails answer 501.
    const bare = await new Daemon([], { binary: VITRINED_NOTHUMBS }).start();
    const { page, watched, context } = await openPage(browser, null);
    try {
      await bare.uploadObj('thumbnail', TRIANGLE);
      await page.goto(bare.url('/'));
      await galleryReady(page);
      await page.waitForSelector('#models li .thumb[data-thumb="placeholder"]', WAIT);
      const first = await page.$eval('#models li', (li) => {
        const thumb = li.querySelector('.thumb');
        const ph = thumb.querySelector('.thumb-placeholder');
        const box = ph.getBoundingClientRect();
        return {
          state: thumb.dataset.thumb,
          img: !!thumb.querySelector('img'),
          visible: getComputedStyle(ph).visibility === 'visible' && box.width > 50 && box.height > 40,
          initials: ph.querySelector('.thumb-initials')?.textContent,
          cube: !!ph.querySelector('svg polygon'),
          name: li.querySelector('.card-name').textContent,
        };
      });
      checks.check(`${name}: the failed image is replaced by the placeholder`,
        first.state === 'placeholder' && !first.img, JSON.stringify(first));
      checks.check(`${name}: the placeholder is shown, with a cube and the initials`,
        first.visible && first.cube && first.initials === first.name.slice(0, 2).toUpperCase(),
        JSON.stringify(first));
      checks.check(`${name}: the thumbnail URL was asked for and answered 501`,
        watched.events.some((e) => e.kind === 'response' && e.text === '501' && /thumbnail\.png$/.test(e.url)),
        watched.describe(watched.events));
      noProblems(checks, name, watched);
    } finally {
      await context.close();
      await bare.stop();
    }
  },

  async thumbnail_image_from_the_renderer({ browser, checks }) {
    const name = 'thumbnail image';
    await daemon.uploadObj('rendered', TRIANGLE);
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    const card = page.locator('#models li', { hasText: 'rendered' }).first();
    await card.locator('.thumb[data-thumb="image"]').waitFor(WAIT);
    const shown = await card.evaluate((li) => {
      const img = li.querySelector('.thumb img');
      const box = img.getBoundingClientRect();
      // What the image shows: some pixels are not the background (the triangle is drawn).
      const c = document.createElement('canvas');
      c.width = img.naturalWidth;
      c.height = img.naturalHeight;
      const g = c.getContext('2d');
      g.drawImage(img, 0, 0);
      const px = g.getImageData(0, 0, c.width, c.height).data;
      let drawn = 0;
      for (let i = 0; i < px.length; i += 4) {
        if (Math.abs(px[i] - px[0]) + Math.abs(px[i + 1] - px[1]) + Math.abs(px[i + 2] - px[2]) > 30) drawn++;
      }
      return { w: img.naturalWidth, h: img.naturalHeight, drawn: drawn / (px.length / 4),
               visible: box.width > 50 && box.height > 40 };
    });
    checks.check(`${name}: the card shows the server's 512x512 PNG`,
      shown.w === 512 && shown.h === 512 && shown.visible, JSON.stringify(shown));
    checks.check(`${name}: the PNG shows the model (${(shown.drawn * 100).toFixed(0)}% of it drawn)`,
      shown.drawn > 0.02, JSON.stringify(shown));
    noProblems(checks, name, watched);
    await context.close();
  },

  async scenes_are_listed_once_there_is_one({ browser, checks }) {
    const name = 'scenes';
    let { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    await page.waitForFunction(() => document.getElementById('scenes').dataset.state !== 'loading', null, WAIT);
    const before = await page.evaluate(() => document.getElementById('scenes-section').hidden);
    await context.close();
    const model = await daemon.uploadObj('scene part', TRIANGLE);
    const res = await fetch(daemon.url('/api/scenes'), {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ name: 'a shelf', instances: [{ model: model.id }, { model: model.id, translation: [2, 0, 0] },
        { primitive: { type: 'box', params: { w: 3, h: 0.1, d: 1 } } }] }),
    });
    const made = await res.json();
    ({ page, watched, context } = await openPage(browser, daemon.url('/')));
    await galleryReady(page);
    const card = page.locator('#scenes li.card').first();
    await card.locator('.thumb[data-thumb="image"]').waitFor(WAIT);
    const shown = await page.evaluate(() => ({
      hidden: document.getElementById('scenes-section').hidden,
      total: document.getElementById('scenes-total').textContent,
      cards: [...document.querySelectorAll('#scenes li.card')].map((li) => ({
        id: li.dataset.id, name: li.querySelector('.card-name').textContent,
        meta: li.querySelector('.card-meta').textContent,
        href: li.querySelector('a.card-link').getAttribute('href'),
        img: li.querySelector('.thumb img')?.naturalWidth })),
      inModels: [...document.querySelectorAll('#models li.card')].some((li) => li.querySelector('.card-name').textContent === 'a shelf'),
    }));
    checks.check(`${name}: hidden while there are none`, before === true, String(before));
    checks.check(`${name}: then a section with the scene's card (name, 3 instances, its thumbnail, a link ` +
      'to the scene viewer), not among the models',
    res.status === 201 && !shown.hidden && shown.total === '(1)' && shown.cards.length === 1 &&
      shown.cards[0].id === made.id && shown.cards[0].name === 'a shelf' &&
      /^3 instances · \S/.test(shown.cards[0].meta) && shown.cards[0].href === `/view/scene/${made.id}` &&
      shown.cards[0].img === 512 && !shown.inModels, JSON.stringify(shown));
    await page.locator('#scenes li.card a').first().click();
    await page.waitForFunction(() => document.body.dataset.state && document.body.dataset.state !== 'loading', null, WAIT);
    const opened = await page.evaluate(() => ({ path: location.pathname, state: document.body.dataset.state,
      tree: document.querySelectorAll('#tree li').length }));
    checks.check(`${name}: the card opens the scene in the viewer, its 3 instances in the tree`,
      opened.path === `/view/scene/${made.id}` && opened.state === 'ready' && opened.tree === 3, JSON.stringify(opened));
    noProblems(checks, name, watched);
    await context.close();
  },

  async gallery_page_has_no_console_errors_or_csp_violations({ browser, checks }) {
    const name = 'clean page';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    await page.waitForLoadState('networkidle');
    const a11y = await page.evaluate(() => ({
      labelled: ['upload-files', 'upload-folder', 'token']
        .every((id) => document.getElementById(id).labels.length > 0),
      progressLabel: document.getElementById('upload-progress').getAttribute('aria-label'),
      lang: document.documentElement.lang,
      cards: document.querySelectorAll('#models li').length,
    }));
    checks.check(`${name}: the gallery lists the models`, a11y.cards > 0, JSON.stringify(a11y));
    checks.check(`${name}: inputs have labels, the progress bar a name`,
      a11y.labelled && a11y.progressLabel && a11y.lang === 'en', JSON.stringify(a11y));
    const csp = (await page.request.get(daemon.url('/'))).headers()['content-security-policy'] ?? '';
    checks.check(`${name}: the page is served with its strict CSP`,
      csp.includes("script-src 'self'") && csp.includes("style-src 'self'"), csp);
    noProblems(checks, name, watched);
    // The watcher itself: a style attribute set from a script is blocked by that CSP, and
    // must show up as a problem, or this test proves nothing.
    await page.evaluate(() => document.body.setAttribute('style', 'outline: 1px solid red'));
    await page.waitForTimeout(200);
    checks.check(`${name}: a CSP violation would be caught`,
      watched.problems().some((e) => e.kind === 'csp'), watched.describe(watched.events));
    await context.close();
  },

  async keyboard_focus_is_visible({ browser, checks }) {
    const name = 'keyboard';
    const { page, watched, context } = await openPage(browser, daemon.url('/'));
    await galleryReady(page);
    let outline = '';
    for (let i = 0; i < 6 && !outline; i++) {
      await page.keyboard.press('Tab');
      outline = await page.evaluate(() => {
        const el = document.activeElement;
        if (el?.id !== 'upload-files') return '';
        return getComputedStyle(el.labels[0]).outlineStyle;
      });
    }
    checks.check(`${name}: tabbing reaches the file picker and its label shows focus`,
      outline === 'solid', outline || 'never focused');
    noProblems(checks, name, watched);
    await context.close();
  },

  async narrow_screen_has_no_horizontal_scroll({ browser, checks }) {
    const name = 'mobile';
    const { page, watched, context } = await openPage(browser, daemon.url('/'),
      { viewport: { width: 360, height: 740 } });
    await galleryReady(page);
    const m = await page.evaluate(() => {
      const lis = [...document.querySelectorAll('#models li')];
      const tops = new Set(lis.slice(0, 2).map((li) => Math.round(li.getBoundingClientRect().top)));
      return {
        scroll: document.documentElement.scrollWidth,
        width: window.innerWidth,
        perRow: lis.length >= 2 && tops.size === 1 ? 2 : 1,
        cardWidth: lis[0]?.getBoundingClientRect().width ?? 0,
      };
    });
    checks.check(`${name}: nothing wider than the screen`, m.scroll <= m.width, JSON.stringify(m));
    checks.check(`${name}: two cards a row`, m.perRow === 2 && m.cardWidth > 120, JSON.stringify(m));
    noProblems(checks, name, watched);
    await context.close();
  },

  async more_loads_every_page_without_duplicates({ browser, checks }) {
    const name = 'paging';
    // The page follows the server's default page; ask for its size, and fill a page and a
    // bit more. (Not --page-size 3: the list's default limit is 50 whatever it says, and its
    // next link is then refused with a 400.)
    const paged = await new Daemon().start();
    const { page, watched, context } = await openPage(browser);
    try {
      const perPage = (await paged.getJson('/api/models')).body.limit;
      const count = perPage + 2;
      const made = await uploadTriangles(paged, count);
      await page.goto(paged.url('/'));
      await galleryReady(page);
      let shown = await cards(page);
      const newestFirst = (list) => list.map((m) => m.name).join();
      const expected = await listedNames(paged);
      checks.check(`${name}: the first page has ${perPage} cards, newest first`,
        newestFirst(shown) === expected.slice(0, perPage).join(), newestFirst(shown));
      checks.check(`${name}: "More" is offered`, await page.isVisible('#more'));
      checks.check(`${name}: the total is shown`,
        (await page.textContent('#models-total')) === `(${count})`, await page.textContent('#models-total'));
      // An upload from this page goes on top and pushes the last card shown onto the server's
      // next page: the gallery must not show it twice.
      await page.setInputFiles('#upload-files', [textFile('fresh.obj', TRIANGLE)]);
      await settled(page);
      for (let i = 0; i < 5 && await page.isVisible('#more'); i++) {
        const before = (await cards(page)).length;
        await page.click('#more');
        await page.waitForFunction((n) => document.getElementById('models').dataset.state !== 'loading'
          && (document.querySelectorAll('#models li').length > n
            || document.getElementById('more').hidden
            || document.getElementById('models').dataset.state === 'error'), before, WAIT);
      }
      const listed = await page.$eval('#models', (ul) => ul.dataset.state);
      checks.check(`${name}: every page was listed`, listed === 'ready',
        await page.textContent('#models-error'));
      shown = await cards(page);
      checks.check(`${name}: every model once, newest first`,
        newestFirst(shown) === ['fresh', ...expected].join()
          && newestFirst(shown) === (await listedNames(paged)).join(), newestFirst(shown));
      checks.check(`${name}: "More" is gone at the end`, !(await page.isVisible('#more')));
      checks.check(`${name}: the total counts the upload`,
        (await page.textContent('#models-total')) === `(${count + 1})`,
        await page.textContent('#models-total'));
      const created = new Map(made.map((m) => [m.name, m.created]));
      checks.check(`${name}: each card shows its upload date`,
        shown.every((c) => c.date && (!created.has(c.name) || created.get(c.name) === c.date)),
        JSON.stringify(shown.map((c) => c.date).slice(0, 5)));
      noProblems(checks, name, watched);
    } finally {
      await context.close();
      await paged.stop();
    }
  },

  async token_needed_is_explained_then_sent({ browser, checks }) {
    const name = 'token';
    const guarded = await new Daemon(['--token', 's3cret-token']).start();
    const { page, watched, context } = await openPage(browser, guarded.url('/'));
    try {
      await galleryReady(page);
      checks.check(`${name}: an empty store says so`, await page.isVisible('#models-empty'));
      watched.allow('response', /^401 .*\/api\/models$/);
      watched.allow('console', /status of 401 .*\/api\/models$/);
      await page.setInputFiles('#upload-files', VASE.map((f) => sampleFile(f)));
      let shown = await settled(page);
      checks.check(`${name}: 401 says a token is needed`,
        shown.state === 'error' && /HTTP 401/.test(shown.status) && /needs an access token/.test(shown.status),
        shown.status);
      const focus = await page.evaluate(() => [document.getElementById('token-box').open, document.activeElement.id]);
      checks.check(`${name}: the token field is opened and focused`,
        focus[0] === true && focus[1] === 'token', focus);
      await page.fill('#token', 's3cret-token');
      await page.click('#token-form button[type=submit]');
      await page.setInputFiles('#upload-files', VASE.map((f) => sampleFile(f)));
      shown = await settled(page);
      checks.check(`${name}: with the token the upload is done`, shown.state === 'done', shown.status);
      checks.check(`${name}: the empty note is gone`, !(await page.isVisible('#models-empty')));
      await page.reload();
      await galleryReady(page);
      checks.check(`${name}: the token is remembered`,
        (await page.inputValue('#token')) === 's3cret-token');
      noProblems(checks, name, watched);
    } finally {
      await context.close();
      await guarded.stop();
    }
  },
};

await runSuite(tests, {
  async setUp() {
    daemon = await new Daemon().start();
  },
  async tearDown({ checks }) {
    const status = await daemon.stop();
    checks.check('vitrined exits 0 on SIGTERM', status === 0, `${status}\n${daemon.log.slice(-3000)}`);
  },
});
