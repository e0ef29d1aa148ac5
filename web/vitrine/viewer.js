// vitrine/viewer.js: the Viewer, one per canvas: its GL context and programs, the loaded
// files and their placements, the camera (the 2012 API), lights, background and filters, and
// a frame drawn when something changed (one requestAnimationFrame at most). The work is in the
// modules beside it; this class holds the state they are handed. Its API is documented at the
// top of vitrine.js.
import * as M from '../math.js';
import { NO_WEBGL2, VitrineError } from './loader.js';
import { fetchShaders, linkPrograms } from './program.js';
import * as T from './textures.js';
import { Geometry } from './geometry.js';
import { Model } from './model.js';
import * as C from './camera.js';
import { bindInstances, buildDrawList, createInstanceTexture, maxInstances, rewriteSlots } from './drawlist.js';
import { cameraUniforms, drawFrame, drawItem, setMaterial } from './render.js';
import { pick } from './picking.js';
import { attachControls, pinchState } from './controls.js';

export class Viewer extends EventTarget {
  constructor(canvas, options = {}) {
    super();
    this.canvas = canvas;
    // Sized before the context exists, so its multisampled buffers are made once.
    this.resize();
    const gl = canvas.getContext('webgl2', { antialias: options.antialias ?? true, alpha: false,
                                             preserveDrawingBuffer: !!options.preserveDrawingBuffer });
    if (!gl) throw new VitrineError('webgl2', NO_WEBGL2);
    this.gl = gl;
    this.shaderBase = options.shaderBase || '/shaders/';
    this.models = [];
    this.geometries = new Map(); // URL -> Promise<Geometry>, while and after loading
    this.loaded = new Map(); // URL -> Geometry, once loaded
    this.lighting = options.lighting ?? true;
    this.batching = options.batching ?? true;
    this.instancing = options.instancing ?? true;
    this.merging = options.merging ?? true;
    this.ambient = options.ambient || [0.35, 0.35, 0.35];
    this.light = { direction: [0.4, 0.7, 0.6], color: [0.85, 0.85, 0.85] };
    if (options.light) this.setDirectionalLight(options.light);
    this.background = options.background || [0.93, 0.94, 0.95];
    this.initialRotation = options.rotation ? M.quatFromEuler(...options.rotation) : C.defaultRotation();
    this.camera = { rotation: this.initialRotation.slice(), translation: [0, 0, -3],
                    scale: [1, 1, 1], pivot: [0, 0, 0] };
    this.radius = 1;
    this.drawCalls = 0;
    this.filter = null;
    this.anisotropy = gl.getExtension('EXT_texture_filter_anisotropic');
    this.dirty = true;
    this.drawList = null;
    this.ready = this.initGL();
    canvas.addEventListener('webglcontextlost', (e) => {
      e.preventDefault();
      this.lost = true;
    });
    canvas.addEventListener('webglcontextrestored', () => this.restore());
    this.resizeObserver = new ResizeObserver(() => this.redraw());
    this.resizeObserver.observe(canvas);
    if (options.controls !== false) this.attachControls();
  }

  // The programs (the shader sources fetched once), and the instance texture.
  async initGL() {
    if (!this.sources) this.sources = await fetchShaders(this.shaderBase);
    const gl = this.gl;
    const { program, uniforms, pickProgram, pickUniforms } = await linkPrograms(gl, this.sources);
    this.program = program;
    this.uniforms = uniforms;
    this.pickProgram = pickProgram;
    this.pickUniforms = pickUniforms;
    this.pickTarget = null; // made at the first pick (and after a lost context)
    this.maxInstances = maxInstances(gl);
    this.instanceTexture = createInstanceTexture(gl);
    this.redraw();
  }

  // After a lost context: programs, buffers (fetched again), textures and samplers, and the
  // models' texture overrides and filters with them.
  restore() {
    this.lost = false;
    this.restoring = true; // no frame until the buffers are back (they are fetched again)
    this.generation = (this.generation || 0) + 1;
    this.ready = this.initGL().then(async () => {
      await Promise.all([...this.loaded.values()].map((g) => {
        g.glBuffers = null; // the lost context's
        return g.upload();
      }));
      for (const m of this.models) {
        for (const [node, t] of m.textureOverrides) m.textureOverrides.set(node, this.makeTexture(t.image));
        if (m.filter) m.setTextureFilter(m.filter);
      }
      this.restoring = false;
      this.drawList = null;
      this.redraw();
    }).catch((error) => {
      this.restoring = false;
      this.dispatchEvent(new CustomEvent('error', { detail: { url: null, error } }));
    });
  }

  // A texture with mipmaps and a sampler for the glTF sampler s (defaults when absent).
  makeTexture(image, s) {
    return T.makeTexture(this.gl, image, s);
  }

  deleteTexture(t) {
    T.deleteTexture(this.gl, t);
  }

  // ---- Models --------------------------------------------------------------------------

  // Fetches while the shaders compile; uploads once both are done.
  async load(url) {
    const key = new URL(url, document.baseURI).href;
    try {
      if (!this.geometries.has(key)) {
        const g = new Geometry(this, url);
        this.geometries.set(key, g.fetch().then(() => g));
      }
      const geometry = await this.geometries.get(key);
      this.loaded.set(key, geometry);
      const model = new Model(this, geometry);
      if (this.filter) model.setTextureFilter(this.filter);
      geometry.models.push(model);
      this.models.push(model);
      if (this.models.length === 1) this.frame();
      this.sceneChanged();
      this.dispatchEvent(new CustomEvent('load', { detail: { url, model } }));
      return model;
    } catch (error) {
      this.geometries.delete(key);
      this.dispatchEvent(new CustomEvent('error', { detail: { url, error } }));
      throw error;
    }
  }

  remove(model) {
    this.models = this.models.filter((m) => m !== model);
    model.geometry.models = model.geometry.models.filter((m) => m !== model);
    this.sceneChanged();
  }

  sceneChanged() {
    this.drawList = null;
    this.redraw();
  }

  // The scene's bounds in scene space (visible models).
  bounds() {
    return C.sceneBounds(this.models);
  }

  // ---- Camera (the 2012 API) -------------------------------------------------------------

  // Fits the visible scene: pivot at its centre, distance framing its bounding sphere
  // (camera.js framing).
  frame() {
    const f = C.framing(this.bounds(), this.canvas.width / Math.max(this.canvas.height, 1));
    this.radius = f.radius;
    this.camera.pivot = f.pivot;
    this.camera.translation = [0, 0, -f.distance];
    this.changedCamera();
  }

  reset() {
    this.camera.rotation = this.initialRotation.slice();
    this.camera.scale = [1, 1, 1];
    this.frame();
  }

  rotate(x, y, z, { relative = false } = {}) {
    const q = M.quatFromEuler(x, y, z);
    this.camera.rotation = M.quatNormalize(relative ? M.quatMultiply(q, this.camera.rotation) : q);
    this.changedCamera();
  }

  translate(x, y, z, { relative = false } = {}) {
    const t = this.camera.translation;
    this.camera.translation = relative ? [t[0] + x, t[1] + y, t[2] + z] : [x, y, z];
    this.changedCamera();
  }

  // scale(s[, options]) scales all axes; scale(x, y, z[, options]) each.
  scale(...args) {
    const opts = typeof args[args.length - 1] === 'object' ? args.pop() : {};
    const relative = !!(opts && opts.relative);
    const [x, y = x, z = x] = args;
    const s = this.camera.scale;
    this.camera.scale = relative ? [s[0] * x, s[1] * y, s[2] * z] : [x, y, z];
    this.changedCamera();
  }

  setPivot(x, y, z) {
    this.camera.pivot = [x, y, z];
    this.changedCamera();
  }

  getCamera() {
    const c = this.camera;
    return { rotation: c.rotation.slice(), translation: c.translation.slice(),
             scale: c.scale.slice(), pivot: c.pivot.slice() };
  }

  setCamera(state) {
    for (const k of ['rotation', 'translation', 'scale', 'pivot']) {
      if (state[k] && state[k].every(Number.isFinite)) this.camera[k] = state[k].slice();
    }
    this.camera.rotation = M.quatNormalize(this.camera.rotation);
    this.changedCamera();
  }

  changedCamera() {
    this.dispatchEvent(new Event('change'));
    this.redraw();
  }

  viewMatrix() {
    return C.viewMatrix(this.camera);
  }

  // Moves the scene dx, dy CSS pixels on screen, at the pivot's depth.
  pan(dx, dy) {
    this.translate(...C.panOffset(this.camera, dx, dy, this.canvas.clientHeight), { relative: true });
  }

  // Zooms by factor f toward the point under (x, y) CSS pixels: the scene moves along that
  // point's ray, so it stays under the cursor.
  zoomAt(x, y, f) {
    const c = this.canvas;
    this.translate(...C.zoomOffset(this.camera, x, y, f, c.clientWidth, c.clientHeight), { relative: true });
  }

  // ---- Lights, background, filters -------------------------------------------------------

  setLighting(on) {
    this.lighting = !!on;
    this.redraw();
  }

  setAmbientLight(r, g, b) {
    this.ambient = [r, g, b];
    this.redraw();
  }

  setDirectionalLight({ direction, color } = {}) {
    if (direction) this.light.direction = M.normalize(direction);
    if (color) this.light.color = color.slice(0, 3);
    this.redraw();
  }

  setBackground(r, g, b) {
    this.background = [r, g, b];
    this.redraw();
  }

  checkFilter(mode) {
    T.checkFilter(mode);
  }

  setTextureFilter(mode) {
    this.checkFilter(mode);
    this.filter = mode;
    for (const m of this.models) m.setTextureFilter(mode);
    this.redraw();
  }

  makeSampler(s) {
    return T.makeSampler(this.gl, s);
  }

  applyFilter(sampler, mode) {
    T.applyFilter(this.gl, this.anisotropy, sampler, mode);
  }

  // ---- Drawing ---------------------------------------------------------------------------

  redraw() {
    this.dirty = true;
    if (this.pending) return;
    this.pending = requestAnimationFrame(() => {
      this.pending = 0;
      if (this.dirty) this.render();
    });
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(this.canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w;
      this.canvas.height = h;
    }
  }

  // The draw list (drawlist.js), built anew.
  buildDrawList() {
    this.drawList = buildDrawList(this);
  }

  // A model's matrix or tint changed (see Model.placed): its slots in the instance data are
  // rewritten, and the changed range goes to the GPU before the next frame; where it is not
  // drawn yet, or it changes blocks, the list is rebuilt.
  instanceChanged(model) {
    if (rewriteSlots(this.drawList, model)) this.redraw();
    else this.sceneChanged();
  }

  render() {
    const gl = this.gl;
    this.dirty = false;
    if (this.lost || this.restoring || !this.program || gl.isContextLost()) return;
    this.resize();
    if (!this.drawList) this.buildDrawList();
    drawFrame(this);
    this.dispatchEvent(new Event('render'));
  }

  bindInstances() {
    bindInstances(this.gl, this.instanceTexture, this.drawList);
  }

  cameraUniforms(u, pixel = null) {
    return cameraUniforms(this, u, pixel);
  }

  setMaterial(item, u = this.uniforms) {
    setMaterial(this.gl, item, u);
  }

  drawItem(item, u = this.uniforms) {
    drawItem(this, item, u);
  }

  // The model whose triangles are nearest under a point of the canvas (client coordinates), or
  // null (picking.js). Hidden and unpickable models are not found: a click goes through them.
  pick(clientX, clientY) {
    return pick(this, clientX, clientY);
  }

  // A PNG of what the canvas shows now.
  screenshot() {
    this.render();
    return new Promise((resolve) => this.canvas.toBlob(resolve, 'image/png'));
  }

  // ---- Input -----------------------------------------------------------------------------

  attachControls() {
    attachControls(this);
  }

  pinchState(pointers) {
    return pinchState(this.canvas, pointers);
  }
}
