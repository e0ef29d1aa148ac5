// The viewer page: /view/ID (with the side panel) and /embed/ID (the canvas alone, for an
// iframe). The camera lives in the URL hash, so a view can be shared.
// For the console (and the browser tests): window.vitrine = {viewer, model, meta}.
import { Viewer, VitrineError } from '/vitrine.js';

const $ = (id) => document.getElementById(id);
const embed = location.pathname.startsWith('/embed/');
const id = decodeURIComponent(location.pathname.split('/')[2] || '');
window.vitrine = {};

function setState(state) {
  document.body.dataset.state = state;
}

function showMessage(title, text) {
  $('message-title').textContent = title;
  $('message-text').textContent = text;
  $('message').hidden = false;
  setState('error');
}

const hex = (c) => '#' + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255)
  .toString(16).padStart(2, '0')).join('');
const rgb = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);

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

function wirePanel(viewer, model, meta) {
  $('model-name').textContent = meta.name;
  document.title = `${meta.name} · Vitrine`;
  const c = (meta.stats && meta.stats.counts) || {};
  $('model-stats').textContent = `${(c.triangles || 0).toLocaleString()} triangles · ` +
    `${(c.vertices || 0).toLocaleString()} vertices · ${c.materials || 0} materials`;
  const files = $('files');
  for (const [label, url] of [['glTF', meta.urls.gltf], ['GLB', meta.urls.glb],
                              ['JSON', meta.urls.self]]) {
    const a = document.createElement('a');
    a.href = url;
    a.textContent = label;
    files.append(a, ' ');
  }
  buildTree(model);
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
    a.download = `${meta.name || 'model'}.png`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  });
}

async function main() {
  if (embed) document.body.classList.add('embed');
  const canvas = $('view');
  // The metadata is on its way while the WebGL context is made (which blocks this thread).
  const metaResponse = /^[a-z2-7]{26}$/.test(id) ? fetch(`/api/models/${id}`) : null;
  if (metaResponse) metaResponse.catch(() => {}); // reported below, where it is awaited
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
  viewer.addEventListener('progress', (e) => {
    const { loaded, total } = e.detail;
    const bar = $('load-progress');
    bar.max = total || 1;
    bar.value = Math.min(loaded, total || 1);
    const mb = (n) => (n / 1048576).toFixed(1);
    $('loading-text').textContent = total ? `Loading… ${mb(loaded)} of ${mb(total)} MB` : 'Loading…';
  });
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
