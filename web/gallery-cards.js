// The gallery's cards: one per model of GET /api/models (newest first), and one per scene of
// GET /api/scenes, each list paged by its own `next` link. The page never asks for a `limit`: the server answers 400 to one above its
// page size, which the page cannot know, so the server's default page is the safe one.

const NUMBER = new Intl.NumberFormat();
const DAY = new Intl.DateTimeFormat(undefined, { dateStyle: 'medium' });
const MOMENT = new Intl.DateTimeFormat(undefined, { dateStyle: 'long', timeStyle: 'short' });
const SVG = 'http://www.w3.org/2000/svg';

// List entries carry `counts`; a single model (the 201 answer) has them under `stats`.
function countsOf(model) {
  return model.counts ?? model.stats?.counts ?? {};
}

function plural(n, word) {
  return `${NUMBER.format(n)} ${word}${n === 1 ? '' : 's'}`;
}

// What the card says about the geometry: triangles, or lines/points for models without faces.
function sizeText(counts) {
  if (!counts.triangles && counts.lines) return plural(counts.lines, 'line');
  if (!counts.triangles && counts.points) return plural(counts.points, 'point');
  return plural(counts.triangles ?? 0, 'triangle');
}

// "Office chair" -> "OC", "vase" -> "VA", "model_01" -> "M0": two letters for the placeholder.
export function initials(name) {
  const words = String(name).split(/[\s_.\-]+/).filter(Boolean);
  const letters = words.length > 1 ? words[0][0] + words[1][0] : (words[0] ?? '?').slice(0, 2);
  return letters.toUpperCase();
}

// A stable hue per model, so placeholders differ from each other but not between visits.
function hueOf(id) {
  let h = 0;
  for (const c of String(id)) h = (h * 31 + c.charCodeAt(0)) % 360;
  return h;
}

function svgElement(tag, attrs) {
  const el = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  return el;
}

// An isometric cube, three faces shaded by CSS (fill comes from the classes).
function cubeIcon() {
  const svg = svgElement('svg', { viewBox: '0 0 64 64', class: 'thumb-cube', 'aria-hidden': 'true' });
  svg.append(
    svgElement('polygon', { points: '32,6 56,19 32,32 8,19', class: 'cube-top' }),
    svgElement('polygon', { points: '8,19 32,32 32,58 8,45', class: 'cube-left' }),
    svgElement('polygon', { points: '56,19 56,45 32,58 32,32', class: 'cube-right' }));
  return svg;
}

// The thumbnail, over a placeholder that stays when the image fails (the server answers 501
// until thumbnails are rendered) and shows while it loads. data-thumb records which it is.
function thumbnail(model) {
  const box = document.createElement('div');
  box.className = 'thumb';
  box.dataset.thumb = 'loading';
  box.style.setProperty('--hue', hueOf(model.id));
  const placeholder = document.createElement('div');
  placeholder.className = 'thumb-placeholder';
  placeholder.setAttribute('aria-hidden', 'true');
  const letters = document.createElement('span');
  letters.className = 'thumb-initials';
  letters.textContent = initials(model.name);
  placeholder.append(cubeIcon(), letters);
  box.append(placeholder);
  if (model.urls?.thumbnail) {
    const img = document.createElement('img');
    img.alt = '';
    img.loading = 'lazy';
    img.decoding = 'async';
    img.addEventListener('load', () => { box.dataset.thumb = 'image'; });
    img.addEventListener('error', () => { box.dataset.thumb = 'placeholder'; img.remove(); });
    img.src = model.urls.thumbnail;
    box.append(img);
  } else {
    box.dataset.thumb = 'placeholder';
  }
  return box;
}

// A <time> for an ISO 8601 moment (empty when there is none).
function timeOf(iso) {
  const when = document.createElement('time');
  const t = new Date(iso);
  if (!Number.isNaN(t.getTime())) {
    when.dateTime = iso;
    when.textContent = DAY.format(t);
    when.title = MOMENT.format(t);
  }
  return when;
}

function meta(model, counts) {
  const p = document.createElement('p');
  p.className = 'card-meta';
  const size = document.createElement('span');
  size.className = 'card-triangles';
  size.textContent = sizeText(counts);
  p.append(size, ' · ', timeOf(model.created));
  if (model.warnings_total > 0) {
    const w = document.createElement('span');
    w.className = 'card-warnings';
    w.textContent = plural(model.warnings_total, 'warning');
    p.append(' · ', w);
  }
  return p;
}

// A card: its thumbnail, name and meta line, a link to href.
function cardShell(entry, name, href, metaLine) {
  const li = document.createElement('li');
  li.className = 'card';
  li.dataset.id = entry.id;
  const a = document.createElement('a');
  a.className = 'card-link';
  a.href = href;
  const h = document.createElement('h3');
  h.className = 'card-name';
  h.textContent = name;
  a.append(thumbnail({ ...entry, name }), h, metaLine);
  li.append(a);
  return li;
}

export function card(model) {
  const counts = countsOf(model);
  const li = cardShell(model, model.name, model.urls?.viewer ?? `/view/${encodeURIComponent(model.id)}`,
                       meta(model, counts));
  li.dataset.triangles = counts.triangles ?? 0;
  return li;
}

// A scene's card (GET /api/scenes): its thumbnail, name, how many instances, when changed.
export function sceneCard(scene) {
  const p = document.createElement('p');
  p.className = 'card-meta';
  const size = document.createElement('span');
  size.className = 'card-instances';
  size.textContent = plural(scene.instances ?? 0, 'instance');
  p.append(size, ' · ', timeOf(scene.modified));
  return cardShell(scene, scene.name || 'Untitled scene',
                   scene.urls?.viewer ?? `/view/scene/${encodeURIComponent(scene.id)}`, p);
}

async function errorText(res) {
  try {
    const body = await res.json();
    if (body?.message) return `${res.status}: ${body.message}`;
  } catch { /* not JSON: a proxy's page, say */ }
  return `${res.status} ${res.statusText}`;
}

// The list and its "More" button. `ids` holds every entry shown: the list pages by offset, so
// a model uploaded here (added at the top) pushes one already shown onto the next page. The
// models' by default; for scenes: url '/api/scenes', key 'scenes', card sceneCard, and a
// `section` hidden while there are none.
export class Gallery {
  constructor({ list, more, total, empty, error, section = null, url = '/api/models', key = 'models',
                card: make = card }) {
    Object.assign(this, { list, more, total, empty, error, section, key, make });
    this.ids = new Set();
    this.count = 0;
    this.next = url;
    more.addEventListener('click', () => this.loadNext());
  }

  async loadNext() {
    if (!this.next || this.loading) return;
    this.loading = true;
    this.list.dataset.state = 'loading';
    this.more.disabled = true;
    this.list.setAttribute('aria-busy', 'true');
    try {
      const res = await fetch(this.next, { headers: { Accept: 'application/json' } });
      if (!res.ok) throw new Error(await errorText(res));
      this.showPage(await res.json());
      this.error.hidden = true;
      this.list.dataset.state = 'ready';
      this.more.textContent = 'More';
    } catch (e) {
      this.error.textContent = `The ${this.key} could not be listed (${e.message}).`;
      this.error.hidden = false;
      if (this.section) this.section.hidden = false; // say so, even with nothing listed yet
      this.list.dataset.state = 'error';
      this.more.textContent = 'Try again';
    } finally {
      this.loading = false;
      this.more.disabled = false;
      this.more.hidden = !this.next;
      this.list.removeAttribute('aria-busy');
    }
  }

  showPage(page) {
    for (const entry of page[this.key] ?? []) {
      if (this.ids.has(entry.id)) continue;
      this.ids.add(entry.id);
      this.list.append(this.make(entry));
    }
    this.next = page.next ?? null;
    this.setTotal(page.total ?? this.ids.size);
  }

  // A model just uploaded: at the top, as the list's order (newest first) would put it.
  prepend(model) {
    if (this.ids.has(model.id)) return;
    this.ids.add(model.id);
    this.list.prepend(this.make(model));
    this.setTotal(this.count + 1);
  }

  setTotal(n) {
    this.count = n;
    this.total.textContent = `(${NUMBER.format(n)})`;
    if (this.empty) this.empty.hidden = n > 0;
    if (this.section) this.section.hidden = n === 0;
  }
}
