// The in-browser half of tests/bench/viewer.mjs (a browser module, not run by node). The
// driver copies it into the bench's temp web directory as bench-page.js, beside vitrine.js,
// math.js and three/ (three.module.js and its loaders), and opens pages whose one-line entry
// modules call runOurs or runThreeObj / runThreeGltf with the library they imported. No
// inline script anywhere: vitrined serves HTML with script-src 'self'.
//
// Query parameters:
//   test=load   url= (glTF manifest for ours, OBJ for three.js), draw=frame|upload, mtl= (three);
//               ours without url= is /embed/ID and reads the id from the path
//   test=frames url= (glTF manifest), n= copies, frames= timed frames, mode= (three: mesh |
//               phong | instanced)
//   shaders=/DIR/ (ours) the viewer's shaderBase instead of /shaders/
// Each entry sets window.__done to the promise of the result: timings in ms since navigation
// start (performance.now()), or {error}.
import * as M from './math.js';

const T_MODULE = performance.now(); // this module evaluated (its imports fetched and parsed)
const q = new URLSearchParams(location.search);
const now = () => performance.now();
const FOV = 45 * M.DEG;
const WARM_FRAMES = 2;
// The viewer's default background and lights, so both pages draw the same picture.
const BACKGROUND = [0.93, 0.94, 0.95];
const AMBIENT = 0.35, LIGHT = 0.85, LIGHT_DIRECTION = [0.4, 0.7, 0.6];

const canvas = () => document.getElementById('c');

// 1x1 readPixels: returns once the GPU has finished everything issued before it
// (gl.finish does not block in Chromium).
function sync(gl) {
  const px = new Uint8Array(4);
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  return px;
}

// The camera vitrine.js's frame() picks for these scene bounds, with its default rotation.
function framing(min, max) {
  const pivot = [0, 1, 2].map((i) => (min[i] + max[i]) / 2);
  const radius = Math.max(M.length(M.sub(max, min)) / 2, 1e-6);
  const rotation = M.quatMultiply(M.quatAxisAngle([1, 0, 0], 25 * M.DEG),
                                  M.quatAxisAngle([0, 1, 0], -35 * M.DEG));
  const dist = radius / Math.sin(FOV / 2) * 1.05;
  const view = M.multiply(M.translation(0, 0, -dist),
                          M.multiply(M.fromQuat(rotation), M.translation(-pivot[0], -pivot[1], -pivot[2])));
  return { view, near: Math.max(dist - 2 * radius, dist * 1e-3, 1e-6), far: dist + 2 * radius };
}

// Copy i of n on a square grid in the XZ plane, 2 units apart, centred on the origin.
function gridPosition(i, n) {
  const side = Math.ceil(Math.sqrt(n));
  return [(i % side) * 2 - (side - 1), 0, Math.floor(i / side) * 2 - (side - 1)];
}

// WARM_FRAMES untimed, then `frames` timed frames, each draw() and a 1x1 readPixels. Returns
// each frame's time (draw + readPixels) and its submit time (draw() alone: the JavaScript and
// the WebGL calls, which Chromium queues for the GPU process), sorted, and their medians.
function timeFrames(gl, frames, draw) {
  for (let i = 0; i < WARM_FRAMES; i++) {
    draw();
    sync(gl);
  }
  const times = [], submit = [];
  for (let i = 0; i < frames; i++) {
    const a = now();
    draw();
    const b = now();
    sync(gl);
    times.push(now() - a);
    submit.push(b - a);
  }
  const sorted = (xs) => xs.sort((x, y) => x - y);
  return { times: sorted(times), submit: sorted(submit), median: times[times.length >> 1],
           submitMedian: submit[submit.length >> 1], frames };
}

function fail(e) {
  return { error: String((e && e.stack) || e) };
}

// ---- Ours ------------------------------------------------------------------------------

export async function runOurs(Viewer) {
  const t = { module: T_MODULE };
  try {
    const url = q.get('url');
    // As web/viewer.js: the metadata requested before the context is made (/embed/ID only).
    const meta = q.get('test') === 'load' && !url
      ? fetch(`/api/models/${location.pathname.split('/').pop()}`) : null;
    // shaders=/DIR/: the viewer's shaderBase (the driver's --shaders serves a variant there)
    const viewer = new Viewer(canvas(), { controls: false, shaderBase: q.get('shaders') || undefined });
    t.context = now(); // the WebGL context made (synchronous)
    window.viewer = viewer;
    const gl = viewer.gl;
    viewer.ready.then(() => { t.program = now(); });
    if (q.get('test') === 'load') {
      viewer.addEventListener('progress', () => {
        t.lastByte = now();
        if (!t.manifest) t.manifest = t.lastByte;
      });
      // /embed/ID: as web/viewer.js, the model's manifest alongside the metadata (vitrined
      // preloads both)
      const loading = viewer.load(url || `/api/models/${location.pathname.split('/').pop()}/model.gltf`);
      if (meta) await (await meta).json();
      const model = await loading;
      t.loaded = now();
      if (q.get('draw') === 'frame') viewer.render();
      sync(gl);
      t.ready = now();
      t.drawCalls = q.get('draw') === 'frame' ? viewer.drawCalls : 0;
      // The viewer has a frame queued (requestAnimationFrame); with draw=upload the model is
      // hidden so that the frame after the measurement does not draw it.
      if (q.get('draw') !== 'frame') model.setVisible(false);
      return t;
    }
    const n = Number(q.get('n')), frames = Number(q.get('frames'));
    const t0 = now();
    for (let i = 0; i < n; i++) {
      const m = await viewer.load(url);
      m.setPosition(...gridPosition(i, n));
    }
    viewer.frame();
    t.setup = now() - t0;
    Object.assign(t, timeFrames(gl, frames, () => viewer.render()));
    t.drawCalls = viewer.drawCalls;
    return t;
  } catch (e) {
    return fail(e);
  }
}

// ---- three.js --------------------------------------------------------------------------

function threeSetup(THREE) {
  const c = canvas();
  const renderer = new THREE.WebGLRenderer({ canvas: c, antialias: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(c.clientWidth, c.clientHeight, false);
  renderer.setClearColor(new THREE.Color().setRGB(...BACKGROUND, THREE.SRGBColorSpace));
  const scene = new THREE.Scene();
  return { renderer, scene, gl: renderer.getContext() };
}

// A camera and lights as the viewer would have them for what is in the scene now.
function threeCamera(THREE, renderer, scene) {
  const box = new THREE.Box3().setFromObject(scene);
  const f = framing(box.min.toArray(), box.max.toArray());
  const size = renderer.getSize(new THREE.Vector2());
  const camera = new THREE.PerspectiveCamera(45, size.x / size.y, f.near, f.far);
  new THREE.Matrix4().fromArray(f.view).invert()
    .decompose(camera.position, camera.quaternion, camera.scale);
  camera.updateMatrixWorld();
  // three.js's lights are physical: its diffuse term divides by pi, the viewer's does not.
  scene.add(new THREE.AmbientLight(0xffffff, AMBIENT * Math.PI));
  const light = new THREE.DirectionalLight(0xffffff, LIGHT * Math.PI);
  // The viewer's light direction is in view space.
  light.position.fromArray(LIGHT_DIRECTION).applyQuaternion(camera.quaternion);
  scene.add(light);
  return camera;
}

export async function runThreeObj(THREE, { OBJLoader, MTLLoader }) {
  const t = { module: T_MODULE };
  try {
    const { renderer, scene, gl } = threeSetup(THREE);
    t.program = now(); // the renderer (context) exists; three compiles at the first render
    const loader = new OBJLoader();
    if (q.get('mtl')) {
      const materials = await new MTLLoader().loadAsync(q.get('mtl'));
      materials.preload();
      loader.setMaterials(materials);
    }
    // What OBJLoader.load does: FileLoader fetches the text, then parse().
    const text = await new THREE.FileLoader().loadAsync(q.get('url'));
    t.fetched = now();
    const group = loader.parse(text);
    t.parsed = now();
    scene.add(group);
    const camera = threeCamera(THREE, renderer, scene);
    // draw=upload: one frame that draws a single triangle of each mesh. three.js uploads a
    // geometry's attributes whole when it first renders the mesh (renderer.compile() only
    // builds programs), so this puts every buffer on the GPU without shading 2M triangles.
    if (q.get('draw') !== 'frame') {
      group.traverse((o) => { if (o.isMesh) o.geometry.setDrawRange(0, 3); });
    }
    renderer.render(scene, camera);
    sync(gl);
    t.ready = now();
    t.drawCalls = renderer.info.render.calls;
    return t;
  } catch (e) {
    return fail(e);
  }
}

export async function runThreeGltf(THREE, { GLTFLoader }) {
  const t = { module: T_MODULE };
  try {
    const { renderer, scene, gl } = threeSetup(THREE);
    const n = Number(q.get('n')), frames = Number(q.get('frames')), mode = q.get('mode');
    const t0 = now();
    const gltf = await new GLTFLoader().loadAsync(q.get('url'));
    let mesh = null;
    gltf.scene.traverse((o) => { if (o.isMesh && !mesh) mesh = o; });
    if (mode === 'phong') {
      // Blinn-Phong like vitrine's shader, instead of GLTFLoader's MeshStandardMaterial.
      const m = mesh.material;
      mesh.material = new THREE.MeshPhongMaterial({ color: m.color, side: m.side, shininess: 10,
                                                    specular: 0x000000 });
    }
    if (mode === 'instanced') {
      const inst = new THREE.InstancedMesh(mesh.geometry, mesh.material, n);
      const mat = new THREE.Matrix4();
      for (let i = 0; i < n; i++) inst.setMatrixAt(i, mat.makeTranslation(...gridPosition(i, n)));
      inst.computeBoundingBox();
      inst.computeBoundingSphere();
      scene.add(inst);
    } else {
      for (let i = 0; i < n; i++) {
        const c = mesh.clone(); // shares geometry and material
        c.position.fromArray(gridPosition(i, n));
        scene.add(c);
      }
    }
    scene.updateMatrixWorld();
    const camera = threeCamera(THREE, renderer, scene);
    t.setup = now() - t0;
    Object.assign(t, timeFrames(gl, frames, () => renderer.render(scene, camera)));
    t.drawCalls = renderer.info.render.calls;
    return t;
  } catch (e) {
    return fail(e);
  }
}
