// The runnable example of vitrine.js (see example.html): the 2012 library's API in use.
import { Viewer } from '/vitrine.js';

const status = document.getElementById('status');
const canvas = document.getElementById('example');

async function main() {
  let viewer;
  try {
    viewer = new Viewer(canvas, { background: [1, 1, 1] });
  } catch (e) {
    status.textContent = e.message;
    return;
  }
  const list = await (await fetch('/api/models?limit=1')).json();
  if (!list.models.length) {
    status.textContent = 'This server has no model yet: upload one from the gallery.';
    return;
  }
  const url = list.models[0].urls.gltf;
  viewer.addEventListener('progress', (e) => {
    status.textContent = `Loading ${e.detail.loaded} of ${e.detail.total} bytes…`;
  });
  const copies = [];
  for (let i = 0; i < 25; i++) copies.push(await viewer.load(url));
  const b = copies[0].bounds;
  const step = Math.max(b.max[0] - b.min[0], b.max[2] - b.min[2]) * 1.4;
  copies.forEach((m, i) => {
    m.setPosition((i % 5 - 2) * step, 0, (Math.floor(i / 5) - 2) * step);
    m.setRotation(0, i * 15, 0);
    if (i % 3 === 0) m.setColor(0.9, 0.45 + (i % 2) * 0.3, 0.1);
  });
  viewer.frame();
  viewer.rotate(30, 20, 0);
  status.textContent = `${copies.length} copies of ${list.models[0].name}: ` +
    `${viewer.drawCalls || 'a few'} draw calls per frame.`;
  viewer.addEventListener('render', () => {
    status.textContent = `${copies.length} copies of ${list.models[0].name}: ` +
      `${viewer.drawCalls} draw calls per frame.`;
  });
  document.getElementById('spin').addEventListener('click',
    () => viewer.rotate(0, 15, 0, { relative: true }));
  let hidden = false;
  document.getElementById('hide').addEventListener('click', () => {
    hidden = !hidden;
    copies.forEach((m, i) => i % 2 && m.setVisible(!hidden));
  });
  let lit = true;
  document.getElementById('light').addEventListener('click', () => viewer.setLighting(lit = !lit));
  let nearest = false;
  document.getElementById('filter').addEventListener('click', () => {
    nearest = !nearest;
    viewer.setTextureFilter(nearest ? 'nearest' : 'trilinear');
  });
}

main();
