// The viewer page: /view/ID (with the side panel) and /embed/ID (the canvas alone, for an
// iframe); /view/scene/ID and /embed/scene/ID open a scene (many models and primitives, each
// placed, coloured, shown or hidden). The camera lives in the URL hash, so a view can be shared.
// For the console (and the browser tests): window.vitrine = {viewer, model, meta} (a scene:
// {viewer, scene, instances: [{model, spec}]}).
import * as M from '/math.js';
import { Viewer, VitrineError } from '/vitrine.js';

const $ = (id) => document.getElementById(id);
const embed = location.pathname.startsWith('/embed/');
const parts = location.pathname.split('/');
const isScene = parts[2] === 'scene';
const id = decodeURIComponent((isScene ? parts[3] : parts[2]) || '');
window.vitrine = {};

function setState(state) {
  document.body.dataset.state = state;
}

// While the model loads: its thumbnail, which shows the viewer's first view (the same camera,
// framing and background), so that the page shows the model at once; the canvas takes over at
// its first frame (viewer.css hides it). Not where the URL carries a camera of its own, nor
// where there is no thumbnail (a server without them answers 501).
function showPreview(url, background) {
  const img = $('preview');
  if (!img || decodeCamera(location.hash)) return;
  if (background) img.style.background = background;
  img.addEventListener('load', () => { img.hidden = false; }, { once: true });
  img.src = url;
}

function showMessage(title, text) {
  $('message-title').textContent = title;
  $('message-text').textContent = text;
  $('message').hidden = false;
  setState('error');
}

const hex = (c) => '#' + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255)
  .toString(16).padStart(2, '0')).join('');
// "#rrggbb" or "rrggbb" (a colour input's value, a scene's colours) as [r, g, b] in 0..1.
const rgb = (h) => [0, 2, 4].map((i) => parseInt(h.replace(/^#/, '').slice(i, i + 2), 16) / 255);

// The camera as "r=x,y,z,w&t=x,y,z&s=x,y,z&p=x,y,z" (rotation, translation, scale, pivot).
function encodeCamera(c) {
  const f = (a) => a.map((v) => +v.toPrecision(6)).join(',');
  return `r=${f(c.rotation)}&t=${f(c.translation)}&s=${f(c.scale)}&p=${f(c.pivot)}`;
}

function decodeCamera(hash) {
  const q = new URLSearchParams(hash.replace(/^#/, ''));
  const get = (k, n) => {
    const v = (q.get(k) || '').split(',').map(Number);
    return v.length === n && v.every(Number.isFinite) ? v : undefined;
  };
  const state = { rotation: get('r', 4), translation: get('t', 3), scale: get('s', 3),
                  pivot: get('p', 3) };
  return Object.values(state).some(Boolean) ? state : null;
}

function buildTree(model) {
  const tree = $('tree');
  tree.replaceChildren();
  const boxes = new Map(); // node index -> its checkbox
  for (const node of model.nodes) {
    const li = document.createElement('li');
    li.dataset.node = node.index;
    const label = document.createElement('label');
    label.style.paddingLeft = `${node.depth}rem`;
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = node.visible;
    box.addEventListener('change', () => {
      model.setNodeVisible(node.index, box.checked);
      // Children follow their parent, as in the model.
      for (const n of model.nodes) boxes.get(n.index).checked = n.visible;
    });
    boxes.set(node.index, box);
    label.append(box, node.name);
    li.append(label);
    tree.append(li);
  }
}

function fileLinks(links) {
  const files = $('files');
  for (const [label, url] of links) {
    const a = document.createElement('a');
    a.href = url;
    a.textContent = label;
    files.append(a, ' ');
  }
}

function wirePanel(viewer, model, meta) {
  $('model-name').textContent = meta.name;
  document.title = `${meta.name} · Vitrine`;
  const c = (meta.stats && meta.stats.counts) || {};
  $('model-stats').textContent = `${(c.triangles || 0).toLocaleString()} triangles · ` +
    `${(c.vertices || 0).toLocaleString()} vertices · ${c.materials || 0} materials`;
  fileLinks([['glTF', meta.urls.gltf], ['GLB', meta.urls.glb], ['JSON', meta.urls.self]]);
  buildTree(model);
  wireControls(viewer, meta.name);
}

function wireControls(viewer, name) {
  $('lighting').addEventListener('change', (e) => viewer.setLighting(e.target.checked));
  $('ambient').value = hex(viewer.ambient);
  $('ambient').addEventListener('input', (e) => viewer.setAmbientLight(...rgb(e.target.value)));
  $('light-color').value = hex(viewer.light.color);
  $('light-color').addEventListener('input',
    (e) => viewer.setDirectionalLight({ color: rgb(e.target.value) }));
  const dir = ['light-x', 'light-y', 'light-z'];
  dir.forEach((d, i) => { $(d).value = viewer.light.direction[i]; });
  for (const d of dir) {
    $(d).addEventListener('input', () => viewer.setDirectionalLight(
      { direction: dir.map((x) => +$(x).value || 1e-3) }));
  }
  $('background').value = hex(viewer.background);
  $('background').addEventListener('input', (e) => viewer.setBackground(...rgb(e.target.value)));
  const filter = $('filter');
  if (!viewer.anisotropy) filter.querySelector('[value="anisotropic"]').disabled = true;
  filter.addEventListener('change', () => viewer.setTextureFilter(filter.value));
  $('reset').addEventListener('click', () => viewer.reset());
  $('screenshot').addEventListener('click', async () => {
    const blob = await viewer.screenshot();
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = `${name || 'model'}.png`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  });
}

// The loading indicator: bytes of every buffer on its way, over all models.
function watchProgress(viewer) {
  const seen = new Map(); // url -> [loaded, total]
  viewer.addEventListener('progress', (e) => {
    const { url, loaded, total } = e.detail;
    seen.set(url, [loaded, total]);
    let l = 0, t = 0;
    for (const [a, b] of seen.values()) { l += a; t += b; }
    const bar = $('load-progress');
    bar.max = t || 1;
    bar.value = Math.min(l, t || 1);
    const mb = (n) => (n / 1048576).toFixed(1);
    $('loading-text').textContent = t ? `Loading… ${mb(l)} of ${mb(t)} MB` : 'Loading…';
  });
}

// ---- Scenes ----------------------------------------------------------------------------

// Instance i's URL: a stored model's manifest, or the scene's own for a primitive (a batch of
// traces does not fit in a URL's query), the first instance's where several are the same
// primitive (so they share one geometry and draw together).
function instanceUrl(spec, i, firsts) {
  if (spec.model) return `/api/models/${spec.model}/model.gltf`;
  const key = JSON.stringify(spec.primitive);
  if (!firsts.has(key)) firsts.set(key, i);
  return `/api/scenes/${id}/primitive/${firsts.get(key)}.gltf`;
}

// A texture override is a path on this server ("/api/models/ID/a.png"), as the server checks
// it: never "//elsewhere/..." nor a URL a browser would read so (a backslash, a space or a control
// character, which it drops or takes for a slash). A document stored before the server checked
// may hold one.
function ownPath(url) {
  return typeof url === 'string' && url.length <= 1000 && url[0] === '/' && url[1] !== '/' &&
    !/[\\\s\x00-\x1f\x7f]/.test(url);
}

// Places a loaded instance as its spec says.
function placeInstance(model, spec) {
  const t = spec.translation || [0, 0, 0], r = spec.rotation || [0, 0, 0];
  const s = spec.scale === undefined ? [1, 1, 1] : Array.isArray(spec.scale) ? spec.scale
    : [spec.scale, spec.scale, spec.scale];
  model.setPosition(...t);
  if (spec.quaternion) model.setQuaternion(spec.quaternion);
  else model.setRotation(...r);
  model.setScale(...s);
  if (spec.color) model.setColor(...rgb(spec.color));
  for (const [geometry, o] of Object.entries(spec.overrides || {})) {
    if (o.color) model.setColor(...rgb(o.color), geometry);
    if (o.texture && ownPath(o.texture)) model.setTexture(o.texture, geometry).catch(() => {});
  }
  if (spec.texture_filter) model.setTextureFilter(spec.texture_filter);
  model.setPickable(spec.pickable !== false);
  model.setVisible(spec.visible !== false);
}

const nameOf = (spec, i) => spec.name || (spec.model ? `model ${i + 1}` : spec.primitive.type);
const HIGHLIGHT = [1, 0.62, 0.11]; // the selected instance's colour while it is selected

// The selected instance (by its index, or -1): its row marked, its info in the pick box, and it
// drawn in the highlight colour over its own and its geometries' (which come back when another
// is chosen). Picking on the
// canvas and the tree's names both select.
function selectInstance(instances, i) {
  const sel = window.vitrine.selected ?? -1;
  if (sel >= 0) {
    instances[sel].model.setHighlight(null);
    const row = document.querySelector(`#tree li[data-instance="${sel}"]`);
    if (row) row.removeAttribute('aria-current');
  }
  window.vitrine.selected = i;
  const spec = i >= 0 ? instances[i].spec : null;
  window.vitrine.picked = spec;
  if (spec) {
    instances[i].model.setHighlight(HIGHLIGHT);
    const row = document.querySelector(`#tree li[data-instance="${i}"]`);
    if (row) {
      row.setAttribute('aria-current', 'true');
      row.scrollIntoView({ block: 'nearest' });
    }
  }
  const box = $('pick');
  if (!box) return;
  box.replaceChildren();
  box.hidden = !spec;
  if (!spec) return;
  const title = document.createElement('strong');
  title.textContent = nameOf(spec, i);
  box.append(title);
  for (const [k, v] of Object.entries(spec.info || {})) {
    const line = document.createElement('div');
    line.textContent = `${k}: ${v}`;
    box.append(line);
  }
}

// The panel's tree for a scene: one line per instance, its box shows or hides it, its name
// selects it (again: no selection).
function buildSceneTree(instances) {
  const tree = $('tree');
  tree.replaceChildren();
  instances.forEach(({ model, spec }, i) => {
    const li = document.createElement('li');
    li.dataset.instance = i;
    const label = document.createElement('label');
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = spec.visible !== false;
    box.setAttribute('aria-label', `show ${nameOf(spec, i)}`);
    box.addEventListener('change', () => model.setVisible(box.checked));
    label.append(box);
    const name = document.createElement('button');
    name.type = 'button';
    name.className = 'select';
    name.textContent = nameOf(spec, i);
    name.addEventListener('click', () =>
      selectInstance(instances, window.vitrine.selected === i ? -1 : i));
    li.append(label, name);
    tree.append(li);
  });
}

// Layers (a board's top, bottom, copper...): one box each, showing or hiding every instance
// on it.
function buildLayers(instances) {
  const names = [...new Set(instances.map(({ spec }) => spec.layer).filter(Boolean))];
  const list = $('layers');
  if (!list || !names.length) return;
  list.replaceChildren();
  for (const name of names) {
    const li = document.createElement('li');
    li.dataset.layer = name;
    const label = document.createElement('label');
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = true;
    box.addEventListener('change', () => {
      instances.forEach(({ model, spec }, i) => {
        if (spec.layer !== name) return;
        const shown = box.checked && spec.visible !== false;
        model.setVisible(shown);
        const row = document.querySelector(`#tree li[data-instance="${i}"] input`);
        if (row) row.checked = shown;
      });
    });
    label.append(box, name);
    li.append(label);
    list.append(li);
  }
  $('layers-section').hidden = false;
}

// A click (not a drag) on the canvas selects what is under it (nothing: no selection).
function wirePicking(viewer, instances) {
  const indexOf = new Map(instances.map((x, i) => [x.model, i]));
  const canvas = viewer.canvas;
  let down = null;
  canvas.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
  canvas.addEventListener('pointerup', (e) => {
    if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4) return;
    const model = viewer.pick(e.clientX, e.clientY);
    selectInstance(instances, model && indexOf.has(model) ? indexOf.get(model) : -1);
  });
}

async function mainScene(viewer) {
  let scene;
  try {
    const res = await fetch(`/api/scenes/${id}`);
    scene = await res.json();
    if (!res.ok) throw new VitrineError(res.status === 404 ? 'not_found' : 'http', scene.message);
  } catch (e) {
    if (e.code === 'not_found')
      showMessage('No such scene', `There is no scene ${id} here: it may have been deleted.`);
    else
      showMessage('Cannot load the scene', e.message);
    return;
  }
  window.vitrine.scene = scene;
  const yaw = scene.camera?.yaw ?? 35, pitch = scene.camera?.pitch ?? 25;
  showPreview(`/api/scenes/${id}/thumbnail.png?yaw=${yaw}&pitch=${pitch}`,
              scene.background ? '#' + scene.background.replace('#', '') : null);
  if (scene.background) viewer.setBackground(...rgb(scene.background));
  if (scene.ambient) viewer.setAmbientLight(...rgb(scene.ambient));
  if (scene.light) {
    viewer.setDirectionalLight({ direction: scene.light.direction,
      color: scene.light.color && rgb(scene.light.color) });
  }
  let instances;
  try {
    // Every instance at once; copies of one model share its buffers (one download).
    const firsts = new Map();
    instances = await Promise.all(scene.instances.map(async (spec, i) => {
      const model = await viewer.load(instanceUrl(spec, i, firsts));
      placeInstance(model, spec);
      return { model, spec };
    }));
  } catch (e) {
    showMessage('Cannot show the scene', e.message);
    return;
  }
  window.vitrine.instances = instances;
  if (scene.camera) {
    const yaw = scene.camera.yaw ?? 35, pitch = scene.camera.pitch ?? 25;
    viewer.initialRotation = M.quatMultiply(M.quatAxisAngle([1, 0, 0], pitch * M.DEG),
      M.quatAxisAngle([0, 1, 0], -yaw * M.DEG));
  }
  viewer.reset();
  const saved = decodeCamera(location.hash);
  if (saved) viewer.setCamera(saved);
  if (!embed) {
    const name = scene.name || 'Scene';
    $('model-name').textContent = name;
    document.title = `${name} · Vitrine`;
    $('model-stats').textContent = `${instances.length.toLocaleString()} instances`;
    fileLinks([['glTF', `/api/scenes/${id}/scene.gltf`], ['JSON', `/api/scenes/${id}`]]);
    buildSceneTree(instances);
    buildLayers(instances);
    wireControls(viewer, name);
  }
  wirePicking(viewer, instances);
  viewer.addEventListener('render', () => setState('ready'), { once: true });
  viewer.redraw();
}

async function main() {
  if (embed) document.body.classList.add('embed');
  if (isScene) {
    let viewer;
    try {
      viewer = new Viewer($('view'));
    } catch (e) {
      showMessage('WebGL2 is not available', e.message);
      return;
    }
    window.vitrine.viewer = viewer;
    watchProgress(viewer);
    await mainScene(viewer);
    return;
  }
  const canvas = $('view');
  // The metadata is on its way while the WebGL context is made (which blocks this thread).
  const metaResponse = /^[a-z2-7]{26}$/.test(id) ? fetch(`/api/models/${id}`) : null;
  if (metaResponse) metaResponse.catch(() => {}); // reported below, where it is awaited
  if (metaResponse) showPreview(`/api/models/${id}/thumbnail.png`);
  let viewer;
  try {
    viewer = new Viewer(canvas);
  } catch (e) {
    showMessage('WebGL2 is not available', e.message);
    return;
  }
  window.vitrine.viewer = viewer;
  // The model's own URL (what meta.urls.gltf says), fetched alongside the metadata: every
  // request of the page is then on its way at once (vitrined preloads them all).
  const loading = metaResponse ? viewer.load(`/api/models/${id}/model.gltf`) : null;
  if (loading) loading.catch(() => {}); // reported below, after the metadata's own errors
  watchProgress(viewer);
  if (!metaResponse) {
    showMessage('No such model', `"${id}" is not a model id. Open a model from the gallery.`);
    return;
  }
  let meta;
  try {
    const res = await metaResponse;
    meta = await res.json();
    if (!res.ok) throw new VitrineError(res.status === 404 ? 'not_found' : 'http', meta.message);
  } catch (e) {
    if (e.code === 'not_found')
      showMessage('No such model', `There is no model ${id} here: it may have been deleted. ` +
                  'Open a model from the gallery.');
    else
      showMessage('Cannot load the model', e.message);
    return;
  }
  window.vitrine.meta = meta;
  let model;
  try {
    model = await loading;
  } catch (e) {
    showMessage('Cannot show the model', e.message);
    return;
  }
  window.vitrine.model = model;
  const saved = decodeCamera(location.hash);
  if (saved) viewer.setCamera(saved);
  let timer = 0;
  viewer.addEventListener('change', () => {
    clearTimeout(timer);
    timer = setTimeout(() => history.replaceState(null, '', '#' + encodeCamera(viewer.getCamera())), 100);
  });
  window.addEventListener('hashchange', () => {
    const s = decodeCamera(location.hash);
    if (s) viewer.setCamera(s);
  });
  if (!embed) wirePanel(viewer, model, meta);
  canvas.addEventListener('webglcontextlost', () => setState('lost'));
  canvas.addEventListener('webglcontextrestored', () => setState('ready'));
  viewer.addEventListener('render', () => setState('ready'), { once: true });
  viewer.redraw();
}

main();
