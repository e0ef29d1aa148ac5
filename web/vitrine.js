// vitrine.js: the embeddable WebGL2 viewer for the glTF files vitrined serves.
//
//   import { Viewer } from '/vitrine.js';
//   const viewer = new Viewer(canvas, { background: [1, 1, 1] });
//   const chair = await viewer.load('/api/models/ID/model.gltf');
//   chair.setPosition(1, 0, 0);
//   viewer.rotate(0, 30, 0, { relative: true });
//
// It never parses OBJ: it fetches the manifest and its buffers, hands them to the GPU and
// draws. The 2012 library's API, one object per viewer:
//   viewer.load(url) -> Promise<Model>      several models per scene; the same URL loaded twice
//                                            shares its buffers and is drawn in one call
//                                            (instanced, or a batch for small primitives)
//   model.setVisible(bool), model.setPosition(x,y,z), model.setRotation(x,y,z) (degrees),
//   model.setQuaternion([x,y,z,w]),
//   model.setScale(x[,y,z]), model.setColor(r,g,b[, geometry]), model.setTexture(url, geometry),
//   model.setTextureFilter('nearest'|'bilinear'|'trilinear'|'anisotropic'),
//   model.setNodeVisible(geometry, bool); a geometry is a node's name or index
//   viewer.rotate(x,y,z,{relative}) degrees about the view axes, X then Y then Z
//   viewer.translate(x,y,z,{relative}), viewer.scale(x[,y,z],{relative}) per axis
//   viewer.setPivot(x,y,z) the scene point rotations and scales turn about
//   viewer.setLighting(bool), viewer.setAmbientLight(r,g,b),
//   viewer.setDirectionalLight({direction:[x,y,z] towards the light in view space, color}),
//   viewer.setBackground(r,g,b), viewer.setTextureFilter(mode) for every model,
//   viewer.frame() fit the scene in view, viewer.reset(), viewer.getCamera()/setCamera(state),
//   viewer.pick(clientX, clientY) the visible model whose triangles are under a point,
//   model.setPickable(bool) (false: pick goes through it),
//   viewer.screenshot() -> Promise<Blob> (PNG).
// Absolute calls set, relative ones compose (rotations in view space), as in the original.
// Options: background, lighting, ambient, light, rotation, antialias, controls (false: no
// mouse, touch or keys), shaderBase, preserveDrawingBuffer, instancing (false: every copy of a
// model drawn by draw calls of its own, as the 2012 library did), batching (false: many copies of a
// small primitive are drawn instanced rather than as one batch; see mesh.vert), merging (false:
// a file's small primitives of one material and transform are not drawn as one; see buildMerges).
// Events (viewer is an EventTarget): 'progress' {detail: {url, loaded, total}}, 'load'
// {detail: {url, model}}, 'error' {detail: {url, error}}, 'change' (the camera moved),
// 'render' after each frame drawn.
// Mouse: left drag rotates about the view axes (0.5 degree per pixel), right or shift drag
// pans, the wheel zooms toward the cursor, double-click frames. Touch: one finger rotates,
// two pinch and pan. Keys (canvas focused): arrows rotate 5 degrees, + and - zoom, R resets.
import * as M from './math.js';

const GL_TRIANGLES = 4;
const ATTRIBUTES = { POSITION: 0, NORMAL: 1, TEXCOORD_0: 2, COLOR_0: 3 };
const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
const COMPONENT_BYTES = { 5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4 };
// Instance data (see mesh.vert): 5 RGBA32F texels an instance, INSTANCES_PER_ROW a row.
const INSTANCE_FLOATS = 20; // model matrix (16) with the node's transform, and tint (4)
const INSTANCES_PER_ROW = 400;
const ROW_FLOATS = INSTANCES_PER_ROW * INSTANCE_FLOATS;
// Many copies of a small primitive are drawn as one batch (mesh.vert says why): at least
// BATCH_MIN_COPIES of at most BATCH_MAX_VERTICES vertices, BATCH_MAX_TOTAL vertices in all
// (a batch replicates the vertices: 10,000 copies of a 24-vertex cube take 9 MB).
const BATCH_MIN_COPIES = 4;
const BATCH_MAX_VERTICES = 256;
const BATCH_MAX_TOTAL = 1 << 20;
const BATCH_MODES = new Set([0, 1, 4]); // POINTS, LINES, TRIANGLES: copies can follow each other
// Primitives of one file merged into one draw (Geometry.buildMerges): each at most, and all
// of a merge at most, MERGE_MAX_VERTICES vertices (bigger ones cost more in vertices than in
// draw calls).
const MERGE_MAX_VERTICES = 65536;

// One instance's floats: the model's matrix times the node's, then its tint for the node
// (alpha 0: none).
function writeInstance(out, at, model, node) {
  out.set(M.multiply(model.matrix(), node.matrix), at);
  const tint = model.tintOf(node.index);
  out.set(tint ? [...tint, 1] : [0, 0, 0, 0], at + 16);
}

// Two tints ([r, g, b] or null) the same.
function sameTint(a, b) {
  return a === b || (!!a && !!b && a[0] === b[0] && a[1] === b[1] && a[2] === b[2]);
}

// A draw item's centre in scene space (its primitive's, in its first instance), for sorting
// blended items. Without POSITION bounds, the file's centre (already in file space).
function itemCenter(item) {
  const { geo, node, prim } = item, b = geo.bounds;
  const local = prim.center ? M.transformPoint(node.matrix, prim.center)
                            : [0, 1, 2].map((i) => (b.min[i] + b.max[i]) / 2);
  return M.transformPoint(item.models[0].matrix(), local);
}
const DRAG_DEGREES = 0.5;
const FOV = 45 * M.DEG;

export class VitrineError extends Error {
  constructor(code, message) {
    super(message);
    this.code = code;
  }
}

// What the page shows when there is no WebGL2, saying what to do.
export const NO_WEBGL2 =
  'This viewer needs WebGL2, which this browser does not offer. Use a current Firefox, ' +
  'Chrome, Edge or Safari, and check that hardware acceleration (or WebGL) is enabled in its ' +
  'settings.';

async function fetchChecked(url, what) {
  let res;
  try {
    res = await fetch(url);
  } catch (e) {
    throw new VitrineError('network', `cannot fetch ${what} ${url}: ${e.message}`);
  }
  if (!res.ok) {
    let message = `${res.status} ${res.statusText}`;
    try {
      const body = await res.json();
      if (body && body.message) message = body.message;
    } catch (e) { /* not JSON: the status says it */ }
    throw new VitrineError(res.status === 404 ? 'not_found' : 'http',
                           `cannot load ${what} ${url}: ${message}`);
  }
  return res;
}

// Reads a body of `expected` bytes, handing each piece to onChunk(bytes, offset) as it lands
// (for progress, and to upload it to the GPU while the rest is on its way). Returns the
// number of bytes read; more than expected is an error.
async function readBody(res, expected, onChunk) {
  const put = (value, at) => {
    if (at + value.length > expected)
      throw new VitrineError('format', `a buffer is longer than its byteLength (${expected})`);
    onChunk(value, at);
    return at + value.length;
  };
  if (!res.body || !res.body.getReader) return put(new Uint8Array(await res.arrayBuffer()), 0);
  const reader = res.body.getReader();
  let at = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) return at;
    try {
      at = put(value, at);
    } catch (e) {
      reader.cancel();
      throw e;
    }
  }
}

// Compiles without asking how it went: asking blocks until the driver is done. The status is
// read only when linking fails (see initGL).
function compile(gl, type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  return s;
}

function shaderError(gl, shaders, prog) {
  for (const [s, name] of shaders) {
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS))
      return new VitrineError('shader', `${name}: ${gl.getShaderInfoLog(s)}`);
  }
  return new VitrineError('shader', `linking: ${gl.getProgramInfoLog(prog)}`);
}

function uvTransform(ext) {
  if (!ext) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  const [ox, oy] = ext.offset || [0, 0], [sx, sy] = ext.scale || [1, 1];
  const r = ext.rotation || 0, c = Math.cos(r), s = Math.sin(r);
  // T * R * S, column-major mat3, as KHR_texture_transform defines it.
  return [c * sx, -s * sx, 0, s * sy, c * sy, 0, ox, oy, 1];
}

let materialIds = 0;

// A material as the shaders take it: Blinn-Phong from the MTL values in extras, else derived
// from the glTF metallic-roughness values.
function shadingOf(mat) {
  const pbr = mat.pbrMetallicRoughness || {};
  const base = pbr.baseColorFactor || [1, 1, 1, 1];
  const mtl = (mat.extras && mat.extras.mtl) || null;
  const metallic = pbr.metallicFactor ?? 1, rough = pbr.roughnessFactor ?? 1;
  let specular, shininess;
  if (mtl && mtl.Ks) {
    specular = mtl.Ks;
    shininess = mtl.Ns ?? 10;
  } else {
    const f = (1 - rough) * (1 - rough);
    specular = [0, 1, 2].map((i) => (0.04 + (base[i] - 0.04) * metallic) * f);
    shininess = Math.min(1000, 2 / Math.max(rough ** 4, 1e-4) - 2);
  }
  const tex = pbr.baseColorTexture;
  return {
    id: ++materialIds,
    diffuse: base,
    specular,
    shininess,
    emissive: mat.emissiveFactor || [0, 0, 0],
    texture: tex ? tex.index : -1,
    uv: uvTransform(tex && tex.extensions && tex.extensions.KHR_texture_transform),
    blend: mat.alphaMode === 'BLEND',
    cutoff: mat.alphaMode === 'MASK' ? (mat.alphaCutoff ?? 0.5) : -1,
    doubleSided: !!mat.doubleSided,
  };
}

const DEFAULT_MATERIAL = shadingOf({ pbrMetallicRoughness: { metallicFactor: 0, roughnessFactor: 0.8 },
                                     doubleSided: true });

// One glTF file, fetched once and shared by every Model loaded from its URL.
class Geometry {
  constructor(viewer, url) {
    this.viewer = viewer;
    this.url = url;
    this.models = [];
  }

  async fetch() {
    const v = this.viewer;
    const res = await fetchChecked(this.url, 'model');
    let gltf;
    try {
      gltf = await res.json();
    } catch (e) {
      throw new VitrineError('format', `${this.url} is not a glTF manifest: ${e.message}`);
    }
    if (!gltf.asset || !/^2\./.test(gltf.asset.version || ''))
      throw new VitrineError('format', `${this.url} is not glTF 2.0`);
    this.gltf = gltf;
    const base = new URL(this.url, document.baseURI);
    const total = (gltf.buffers || []).reduce((n, b) => n + (b.byteLength || 0), 0);
    let loaded = 0;
    const progress = (n) => {
      loaded += n;
      v.dispatchEvent(new CustomEvent('progress', { detail: { url: this.url, loaded, total } }));
    };
    progress(0);
    this.base = base;
    this.glBuffers = await this.streamBuffers(progress);
    this.images = await Promise.all((gltf.images || []).map(async (img) => {
      try {
        const r = await fetchChecked(new URL(img.uri, base), 'texture');
        return await createImageBitmap(await r.blob(),
                                       { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
      } catch (e) {
        v.dispatchEvent(new CustomEvent('error', { detail: { url: img.uri, error: e } }));
        return null; // drawn without it
      }
    }));
    this.materials = (gltf.materials || []).map(shadingOf);
    this.nodes = [];
    const walk = (index, parent, depth) => {
      const n = gltf.nodes[index];
      const local = n.matrix ? n.matrix.slice()
                             : M.compose(n.translation || [0, 0, 0], n.rotation || [0, 0, 0, 1],
                                         n.scale || [1, 1, 1]);
      const matrix = parent ? M.multiply(parent.matrix, local) : local;
      const node = { index, name: n.name || `node ${index}`, depth, parent, matrix,
                     mirrored: M.determinant3(matrix) < 0, mesh: n.mesh, children: [] };
      if (parent) parent.children.push(node);
      this.nodes.push(node);
      for (const c of n.children || []) walk(c, node, depth + 1);
    };
    const scene = (gltf.scenes || [])[gltf.scene || 0];
    for (const r of scene ? scene.nodes : (gltf.nodes || []).map((_, i) => i)) walk(r, null, 0);
    this.bounds = this.computeBounds();
    await v.ready; // the shaders compiled meanwhile
    await this.upload();
  }

  computeBounds() {
    const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
    for (const node of this.nodes) {
      if (node.mesh === undefined) continue;
      for (const p of this.gltf.meshes[node.mesh].primitives) {
        const a = this.gltf.accessors[p.attributes.POSITION];
        if (!a || !a.min || !a.max) continue;
        for (let c = 0; c < 8; c++) {
          const q = M.transformPoint(node.matrix, [c & 1 ? a.max[0] : a.min[0],
                                                   c & 2 ? a.max[1] : a.min[1],
                                                   c & 4 ? a.max[2] : a.min[2]]);
          for (let i = 0; i < 3; i++) {
            min[i] = Math.min(min[i], q[i]);
            max[i] = Math.max(max[i], q[i]);
          }
        }
      }
    }
    if (!(min[0] <= max[0])) return { min: [0, 0, 0], max: [0, 0, 0] };
    return { min, max };
  }

  // Fetches every buffer into GL buffers made from the manifest (one per bufferView), each
  // chunk uploaded as it lands, so the upload runs alongside the download and no copy is kept
  // in JavaScript (after a lost context they are fetched again, from the HTTP cache: they are
  // immutable). onBytes(n) sees the progress. Returns the GL buffers, or null when the context
  // was lost meanwhile (they are void then).
  async streamBuffers(onBytes) {
    const v = this.viewer, generation = v.generation;
    const views = v.lost ? null : this.allocateBuffers();
    const live = () => views && !v.lost && v.generation === generation;
    try {
      await Promise.all((this.gltf.buffers || []).map(async (b, index) => {
        if (!b.uri) throw new VitrineError('format', 'a buffer without a uri (GLB is not read here)');
        const r = await fetchChecked(new URL(b.uri, this.base), 'buffer');
        const length = await readBody(r, b.byteLength, (chunk, at) => {
          if (live()) this.uploadChunk(views, index, chunk, at);
          onBytes(chunk.length);
        });
        if (length < b.byteLength)
          throw new VitrineError('format', `buffer ${b.uri} is shorter than its byteLength`);
      }));
    } catch (e) {
      if (live()) for (const x of views) v.gl.deleteBuffer(x.buf);
      throw e;
    }
    return live() ? views.map((x) => x.buf) : null;
  }

  // `target` is optional in glTF: a view that a primitive's indices use is an index buffer
  // (WebGL will not bind one buffer both ways).
  targetOf(i) {
    const gl = this.viewer.gl, g = this.gltf;
    if (!this.indexViews) {
      this.indexViews = new Set();
      for (const mesh of g.meshes || []) {
        for (const p of mesh.primitives) {
          if (p.indices !== undefined) this.indexViews.add(g.accessors[p.indices].bufferView);
        }
      }
    }
    return this.indexViews.has(i) ? gl.ELEMENT_ARRAY_BUFFER : gl.ARRAY_BUFFER;
  }

  // One GL buffer per bufferView, sized but empty, for uploadChunk to fill.
  allocateBuffers() {
    const gl = this.viewer.gl, buffers = this.gltf.buffers || [];
    for (const [i, bv] of (this.gltf.bufferViews || []).entries()) {
      const b = buffers[bv.buffer];
      if (!b || !(bv.byteLength >= 0) || !((bv.byteOffset || 0) + bv.byteLength <= b.byteLength))
        throw new VitrineError('format', `bufferView ${i} is outside its buffer`);
    }
    gl.bindVertexArray(null); // binding an index buffer must not touch a model's VAO
    const views = (this.gltf.bufferViews || []).map((bv, i) => {
      const target = this.targetOf(i), buf = gl.createBuffer();
      gl.bindBuffer(target, buf);
      gl.bufferData(target, bv.byteLength, gl.STATIC_DRAW);
      return { buf, target, buffer: bv.buffer, from: bv.byteOffset || 0, to: (bv.byteOffset || 0) + bv.byteLength };
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
    return views;
  }

  // The part of bytes [at, at + chunk.length) of buffer `index` that each view holds.
  uploadChunk(views, index, chunk, at) {
    const gl = this.viewer.gl, end = at + chunk.length;
    let bound = false;
    for (const s of views) {
      if (s.buffer !== index || s.to <= at || s.from >= end) continue;
      if (!bound) gl.bindVertexArray(null);
      bound = true;
      const a = Math.max(at, s.from), b = Math.min(end, s.to);
      gl.bindBuffer(s.target, s.buf);
      gl.bufferSubData(s.target, a - s.from, chunk.subarray(a - at, b - at));
    }
    if (bound) gl.bindBuffer(gl.ARRAY_BUFFER, null);
  }

  // GPU objects: the buffers streamed in while downloading (or, a context was lost, streamed
  // again), textures and vertex arrays.
  async upload() {
    const g = this.gltf;
    if (!this.glBuffers) {
      this.glBuffers = await this.streamBuffers(() => {});
      if (!this.glBuffers) return; // lost again
    }
    this.textures = (g.textures || []).map((t) => {
      const image = this.images[t.source];
      return image ? this.viewer.makeTexture(image, (g.samplers || [])[t.sampler]) : null;
    });
    this.primitives = new Map(); // node index -> [{vao, ...}]
    for (const node of this.nodes) {
      if (node.mesh === undefined) continue;
      this.primitives.set(node.index, g.meshes[node.mesh].primitives.map((p) => this.makePrimitive(p)));
    }
    this.merges = this.viewer.merging ? this.buildMerges() : [];
  }

  makePrimitive(p) {
    const gl = this.viewer.gl, g = this.gltf;
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    let count = 0, center = null;
    const attrs = []; // where each attribute's bytes are (for reading back: batchOf, merges)
    for (const [name, loc] of Object.entries(ATTRIBUTES)) {
      const ai = p.attributes[name];
      if (ai === undefined) {
        gl.disableVertexAttribArray(loc);
        continue;
      }
      const a = g.accessors[ai], bv = g.bufferViews[a.bufferView];
      const size = COMPONENTS[a.type] * COMPONENT_BYTES[a.componentType];
      gl.bindBuffer(gl.ARRAY_BUFFER, this.glBuffers[a.bufferView]);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, COMPONENTS[a.type], a.componentType, !!a.normalized,
                             bv.byteStride || 0, a.byteOffset || 0);
      attrs.push({ loc, buf: this.glBuffers[a.bufferView], offset: a.byteOffset || 0,
                   stride: bv.byteStride || size, size, components: COMPONENTS[a.type],
                   componentType: a.componentType, normalized: !!a.normalized });
      if (name === 'POSITION') {
        count = a.count;
        if (a.min && a.max) center = [0, 1, 2].map((i) => (a.min[i] + a.max[i]) / 2);
      }
    }
    const vertices = count;
    let indexType = 0, indexOffset = 0, index = null;
    if (p.indices !== undefined) {
      const a = g.accessors[p.indices];
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.glBuffers[a.bufferView]);
      indexType = a.componentType;
      indexOffset = a.byteOffset || 0;
      count = a.count;
      index = { buf: this.glBuffers[a.bufferView], offset: indexOffset, type: indexType, count };
    }
    gl.bindVertexArray(null);
    const mode = p.mode ?? GL_TRIANGLES;
    return {
      vao, count, indexType, indexOffset, center, mode, vertices, batch: null, attrs, index,
      batchable: BATCH_MODES.has(mode) && vertices > 0 && vertices <= BATCH_MAX_VERTICES,
      hasNormals: p.attributes.NORMAL !== undefined,
      hasColors: p.attributes.COLOR_0 !== undefined,
      hasUV: p.attributes.TEXCOORD_0 !== undefined,
      material: p.material !== undefined ? this.materials[p.material] : DEFAULT_MATERIAL,
    };
  }

  // A primitive's vertices read back from its GL buffers, each attribute packed tight
  // ({...attr, data}), and its indices; null when an index points past the vertices (such a
  // primitive is never copied or merged).
  readPrimitive(prim) {
    const gl = this.viewer.gl, V = prim.vertices;
    const reads = new Map(); // GL buffer -> [from, to): the bytes this primitive uses
    const want = (buf, from, to) => {
      const r = reads.get(buf);
      reads.set(buf, r ? [Math.min(r[0], from), Math.max(r[1], to)] : [from, to]);
    };
    for (const x of prim.attrs) want(x.buf, x.offset, x.offset + (V - 1) * x.stride + x.size);
    const ix = prim.index;
    if (ix) want(ix.buf, ix.offset, ix.offset + ix.count * COMPONENT_BYTES[ix.type]);
    gl.bindVertexArray(null);
    const bytes = new Map();
    for (const [buf, [from, to]] of reads) {
      const out = new Uint8Array(to - from);
      gl.bindBuffer(gl.COPY_READ_BUFFER, buf);
      gl.getBufferSubData(gl.COPY_READ_BUFFER, from, out);
      bytes.set(buf, { out, from });
    }
    gl.bindBuffer(gl.COPY_READ_BUFFER, null);
    let indices = null;
    if (ix) {
      const { out, from } = bytes.get(ix.buf);
      const Type = { 5121: Uint8Array, 5123: Uint16Array, 5125: Uint32Array }[ix.type];
      const at = ix.offset - from;
      indices = new Type(out.buffer.slice(at, at + ix.count * Type.BYTES_PER_ELEMENT));
      if (indices.some((i) => i >= V)) return null;
    }
    const attrs = prim.attrs.map((x) => {
      const { out, from } = bytes.get(x.buf), data = new Uint8Array(V * x.size);
      for (let i = 0, o = x.offset - from; i < V; i++, o += x.stride)
        data.set(out.subarray(o, o + x.size), i * x.size);
      return { ...x, data };
    });
    return { attrs, indices };
  }

  // GL objects for packed vertices: `copies` copies of V vertices (attrs from readPrimitive)
  // interleaved, and indices (or null). {vao, buffers, indexType, attrs: the new layout}.
  uploadPacked(attrs, V, copies, indices) {
    const gl = this.viewer.gl;
    let vertexSize = 0;
    const at = attrs.map((x) => { const a = vertexSize; vertexSize += (x.size + 3) & ~3; return a; });
    // Copy 0's vertices, then doubled until all copies are there.
    const verts = new Uint8Array(copies * V * vertexSize);
    attrs.forEach((x, k) => {
      for (let i = 0; i < V; i++) verts.set(x.data.subarray(i * x.size, (i + 1) * x.size), i * vertexSize + at[k]);
    });
    for (let n = V * vertexSize; n < verts.length; n *= 2) verts.copyWithin(n, 0, Math.min(n, verts.length - n));
    const vao = gl.createVertexArray(), buffers = [gl.createBuffer()];
    gl.bindVertexArray(vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, buffers[0]);
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.STATIC_DRAW);
    for (const loc of Object.values(ATTRIBUTES)) gl.disableVertexAttribArray(loc);
    const layout = attrs.map((x, k) => {
      gl.enableVertexAttribArray(x.loc);
      gl.vertexAttribPointer(x.loc, x.components, x.componentType, x.normalized, vertexSize, at[k]);
      return { loc: x.loc, buf: buffers[0], offset: at[k], stride: vertexSize, size: x.size,
               components: x.components, componentType: x.componentType, normalized: x.normalized };
    });
    if (indices) {
      buffers.push(gl.createBuffer());
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, buffers[1]);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    }
    gl.bindVertexArray(null);
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
    const indexType = indices ? (indices.BYTES_PER_ELEMENT === 2 ? gl.UNSIGNED_SHORT : gl.UNSIGNED_INT) : 0;
    return { vao, buffers, indexType, layout };
  }

  // The batch that draws `copies` copies of the small primitive prim in one call (mesh.vert):
  // copy k's vertices packed at [k V, (k + 1) V) and its indices offset by k V. Reused while the
  // copies fit; null when the primitive's indices point past its vertices (it is drawn
  // instanced then).
  batchOf(prim, copies) {
    if (prim.batch && prim.batch.copies >= copies) return prim.batch;
    const gl = this.viewer.gl, V = prim.vertices;
    if (prim.batch) {
      gl.deleteVertexArray(prim.batch.vao);
      prim.batch.buffers.forEach((b) => gl.deleteBuffer(b));
      prim.batch = null;
    }
    // Room to grow: a scene gains its copies a few at a time.
    copies = Math.max(copies, Math.min(copies * 2, Math.floor(BATCH_MAX_TOTAL / V)));
    const read = this.readPrimitive(prim);
    if (!read) {
      prim.batchable = false;
      return null;
    }
    let indices = null;
    if (read.indices) {
      const src = read.indices;
      // 16-bit when every index fits below 65,535, which WebGL 2 takes as a primitive restart.
      indices = new (copies * V <= 65535 ? Uint16Array : Uint32Array)(copies * src.length);
      for (let k = 0, o = 0; k < copies; k++) {
        const base = k * V;
        for (let j = 0; j < src.length; j++) indices[o++] = src[j] + base;
      }
    }
    const { vao, buffers, indexType } = this.uploadPacked(read.attrs, V, copies, indices);
    prim.batch = { copies, vao, buffers, indexType };
    return prim.batch;
  }

  // Merges: the small primitives of this file that can be drawn as one (the same material,
  // mode and vertex layout, in nodes with the same transform), each group packed into one
  // primitive of its own. A part made of a body and two leads in one material is one draw
  // then, however many times it is placed; the draw list uses a merge for a placement that
  // shows all of its nodes in one colour (see buildDrawList). [{nodes: Set, prims: Set, prim}]
  buildMerges() {
    const groups = new Map();
    for (const node of this.nodes) {
      for (const p of this.primitives.get(node.index) || []) {
        if (!BATCH_MODES.has(p.mode) || !(p.vertices > 0) || p.vertices > MERGE_MAX_VERTICES) continue;
        const key = [node.matrix.join(), p.material.id, p.mode, !!p.index,
                     ...p.attrs.map((x) => [x.loc, x.components, x.componentType, x.normalized])].join('|');
        if (!groups.has(key)) groups.set(key, []);
        groups.get(key).push({ node, p });
      }
    }
    const merges = [];
    for (const members of groups.values()) {
      // Cut into runs of at most MERGE_MAX_VERTICES vertices.
      for (let i = 0; i < members.length;) {
        let j = i, V = 0;
        while (j < members.length && V + members[j].p.vertices <= MERGE_MAX_VERTICES) V += members[j++].p.vertices;
        if (j - i >= 2) {
          const m = this.merge(members.slice(i, j));
          if (m) merges.push(m);
        }
        i = j;
      }
    }
    return merges;
  }

  merge(members) {
    const reads = members.map(({ p }) => this.readPrimitive(p));
    if (reads.some((r) => !r)) return null;
    const first = members[0].p, V = members.reduce((n, { p }) => n + p.vertices, 0);
    const attrs = first.attrs.map((x, k) => {
      const data = new Uint8Array(V * x.size);
      let at = 0;
      for (const r of reads) {
        data.set(r.attrs[k].data, at);
        at += r.attrs[k].data.length;
      }
      return { ...x, data };
    });
    let indices = null, count = V;
    if (first.index) {
      count = reads.reduce((n, r) => n + r.indices.length, 0);
      indices = new (V <= 65535 ? Uint16Array : Uint32Array)(count);
      let o = 0, base = 0;
      reads.forEach((r, k) => {
        for (let j = 0; j < r.indices.length; j++) indices[o++] = r.indices[j] + base;
        base += members[k].p.vertices;
      });
    }
    const { vao, buffers, indexType, layout } = this.uploadPacked(attrs, V, 1, indices);
    // The mean of the members' centres (for sorting blended draws, as a primitive's centre).
    const centers = members.map(({ p }) => p.center).filter(Boolean);
    const center = centers.length ? [0, 1, 2].map((i) => centers.reduce((s, c) => s + c[i], 0) / centers.length) : null;
    const prim = {
      ...first, vao, buffers, count, vertices: V, indexType, indexOffset: 0, center, batch: null,
      attrs: layout, index: indices ? { buf: buffers[1], offset: 0, type: indexType, count } : null,
      batchable: V <= BATCH_MAX_VERTICES, // (its mode is one buildMerges takes)
    };
    return { nodes: [...new Set(members.map(({ node }) => node))], prims: new Set(members.map(({ p }) => p)),
             node: members[0].node, prim };
  }

  nodeIndex(geometry) {
    if (typeof geometry === 'number') return this.nodes.some((n) => n.index === geometry) ? geometry : -1;
    const n = this.nodes.find((x) => x.name === geometry);
    return n ? n.index : -1;
  }
}

// One placement of a glTF file in the scene.
export class Model {
  constructor(viewer, geometry) {
    this.viewer = viewer;
    this.geometry = geometry;
    this.url = geometry.url;
    this.visible = true;
    this.pickable = true;
    this.position = [0, 0, 0];
    this.rotation = [0, 0, 0, 1];
    this.scale = [1, 1, 1];
    this.hidden = new Set(); // node indices
    this.tints = new Map(); // node index (or -1 for all) -> [r, g, b]
    this.highlight = null; // [r, g, b] over every tint (setHighlight)
    this.textureOverrides = new Map(); // node index -> {tex, sampler}
    this.filter = null;
  }

  // The object/group tree: [{index, name, depth, children, visible}].
  get nodes() {
    return this.geometry.nodes.map((n) => ({ index: n.index, name: n.name, depth: n.depth,
                                             hasMesh: n.mesh !== undefined,
                                             visible: !this.hidden.has(n.index) }));
  }

  get bounds() {
    return this.geometry.bounds;
  }

  get manifest() {
    return this.geometry.gltf;
  }

  changed() {
    this.viewer.sceneChanged();
    return this;
  }

  // Only this model's matrix or tint changed: its instance slots are rewritten in place.
  placed() {
    this.viewer.instanceChanged(this);
    return this;
  }

  setVisible(visible) {
    this.visible = !!visible;
    return this.changed();
  }

  // Whether viewer.pick finds it (false: clicks go through it, as through a board's labels).
  setPickable(pickable) {
    this.pickable = !!pickable;
    return this.changed();
  }

  setNodeVisible(geometry, visible) {
    const i = this.geometry.nodeIndex(geometry);
    if (i < 0) throw new VitrineError('argument', `no geometry ${geometry} in ${this.url}`);
    // A node's visibility covers its children, as in the tree.
    const mark = (node) => {
      if (visible) this.hidden.delete(node.index);
      else this.hidden.add(node.index);
      node.children.forEach(mark);
    };
    mark(this.geometry.nodes.find((n) => n.index === i));
    return this.changed();
  }

  setPosition(x, y, z) {
    this.position = [x, y, z];
    return this.placed();
  }

  setRotation(x, y, z) {
    this.rotation = M.quatFromEuler(x, y, z);
    return this.placed();
  }

  // The rotation as a unit quaternion [x, y, z, w] (what scenes of circuit boards carry).
  setQuaternion(q) {
    this.rotation = M.quatNormalize(q);
    return this.placed();
  }

  setScale(x, y = x, z = x) {
    this.scale = [x, y, z];
    return this.placed();
  }

  setColor(r, g, b, geometry) {
    const i = geometry === undefined ? -1 : this.geometry.nodeIndex(geometry);
    if (geometry !== undefined && i < 0)
      throw new VitrineError('argument', `no geometry ${geometry} in ${this.url}`);
    const had = this.nodeTinted();
    this.tints.set(i, [r, g, b]);
    return this.recoloured(had);
  }

  clearColor(geometry) {
    const i = geometry === undefined ? -1 : this.geometry.nodeIndex(geometry);
    if (geometry !== undefined && i < 0) // -1 would clear the whole model's colour
      throw new VitrineError('argument', `no geometry ${geometry} in ${this.url}`);
    const had = this.nodeTinted();
    this.tints.delete(i);
    return this.recoloured(had);
  }

  async setTexture(url, geometry) {
    const i = this.geometry.nodeIndex(geometry);
    if (i < 0) throw new VitrineError('argument', `no geometry ${geometry} in ${this.url}`);
    const res = await fetchChecked(url, 'texture');
    const image = await createImageBitmap(await res.blob(),
                                          { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
    const t = this.viewer.makeTexture(image);
    if (this.filter) this.viewer.applyFilter(t.sampler, this.filter);
    const replaced = this.textureOverrides.get(i);
    this.textureOverrides.set(i, t);
    if (replaced) this.viewer.deleteTexture(replaced); // drawn no more: the list is rebuilt
    return this.changed();
  }

  setTextureFilter(mode) {
    this.viewer.checkFilter(mode);
    this.filter = mode;
    const apply = (t) => t && this.viewer.applyFilter(t.sampler, mode);
    this.geometry.textures.forEach(apply);
    this.textureOverrides.forEach(apply);
    return this.changed();
  }

  // Whether a geometry has a colour of its own.
  nodeTinted() {
    return [...this.tints.keys()].some((k) => k !== -1);
  }

  // A colour changed. Where a geometry has (or had) a colour of its own, whether a merged draw
  // (buildDrawList) still holds depends on the colours: the list is rebuilt; else only the slots.
  recoloured(hadNodeTints) {
    return hadNodeTints || this.nodeTinted() ? this.changed() : this.placed();
  }

  matrix() {
    return M.compose(this.position, this.rotation, this.scale);
  }

  mirrored() {
    return this.scale[0] * this.scale[1] * this.scale[2] < 0;
  }

  tintOf(node) {
    return this.highlight || this.tints.get(node) || this.tints.get(-1) || null;
  }

  // A colour over all of it, its geometries' own colours included (a selection), or null to
  // show its colours again.
  setHighlight(color) {
    this.highlight = color ? [...color] : null;
    return this.recoloured(this.nodeTinted());
  }
}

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
    this.initialRotation = options.rotation
      ? M.quatFromEuler(...options.rotation)
      : M.quatMultiply(M.quatAxisAngle([1, 0, 0], 25 * M.DEG), M.quatAxisAngle([0, 1, 0], -35 * M.DEG));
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

  async initGL() {
    if (!this.sources) {
      const get = async (name) => (await fetchChecked(this.shaderBase + name, 'shader')).text();
      this.sources = await Promise.all([get('mesh.vert'), get('mesh.frag'), get('pick.frag')]);
    }
    const gl = this.gl;
    const prog = gl.createProgram(), pickProg = gl.createProgram();
    const vert = compile(gl, gl.VERTEX_SHADER, this.sources[0]);
    const shaders = [[vert, 'mesh.vert'], [compile(gl, gl.FRAGMENT_SHADER, this.sources[1]), 'mesh.frag']];
    const pickShaders = [[vert, 'mesh.vert'], [compile(gl, gl.FRAGMENT_SHADER, this.sources[2]), 'pick.frag']];
    for (const [sh] of shaders) gl.attachShader(prog, sh);
    for (const [sh] of pickShaders) gl.attachShader(pickProg, sh);
    gl.linkProgram(prog);
    gl.linkProgram(pickProg);
    // With KHR_parallel_shader_compile the driver links in the background: wait for it without
    // blocking the page (downloads go on meanwhile) instead of stalling in LINK_STATUS.
    const parallel = gl.getExtension('KHR_parallel_shader_compile');
    if (parallel) {
      for (const p of [prog, pickProg]) {
        while (!gl.getProgramParameter(p, parallel.COMPLETION_STATUS_KHR) && !gl.isContextLost())
          await new Promise((resolve) => setTimeout(resolve, 5));
      }
    }
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS) && !gl.isContextLost())
      throw shaderError(gl, shaders, prog);
    if (!gl.getProgramParameter(pickProg, gl.LINK_STATUS) && !gl.isContextLost())
      throw shaderError(gl, pickShaders, pickProg);
    const locations = (p) => {
      const u = {}, n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
      for (let i = 0; i < n; i++) {
        const info = gl.getActiveUniform(p, i);
        u[info.name] = gl.getUniformLocation(p, info.name);
      }
      return u;
    };
    this.program = prog;
    this.uniforms = locations(prog);
    this.pickProgram = pickProg;
    this.pickUniforms = locations(pickProg);
    this.pickTarget = null; // made at the first pick (and after a lost context)
    // Rows of the instance texture: 819,200 placements where only WebGL 2's minimum is offered.
    this.maxInstances = gl.getParameter(gl.MAX_TEXTURE_SIZE) * INSTANCES_PER_ROW;
    this.instanceTexture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.instanceTexture);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.bindTexture(gl.TEXTURE_2D, null);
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
  makeTexture(image, s = {}) {
    const gl = this.gl;
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, image);
    gl.generateMipmap(gl.TEXTURE_2D);
    return { tex, image, sampler: this.makeSampler(s) };
  }

  deleteTexture(t) {
    this.gl.deleteTexture(t.tex);
    this.gl.deleteSampler(t.sampler);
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
    const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
    for (const m of this.models) {
      if (!m.visible) continue;
      const b = m.bounds, mat = m.matrix();
      for (let c = 0; c < 8; c++) {
        const q = M.transformPoint(mat, [c & 1 ? b.max[0] : b.min[0], c & 2 ? b.max[1] : b.min[1],
                                         c & 4 ? b.max[2] : b.min[2]]);
        for (let i = 0; i < 3; i++) {
          min[i] = Math.min(min[i], q[i]);
          max[i] = Math.max(max[i], q[i]);
        }
      }
    }
    return min[0] <= max[0] ? { min, max } : { min: [-1, -1, -1], max: [1, 1, 1] };
  }

  // ---- Camera (the 2012 API) -------------------------------------------------------------

  // Fits the visible scene: pivot at its centre, distance framing its bounding sphere in the
  // narrower of the two fields of view (the horizontal one on a canvas taller than wide), as
  // the server's thumbnails do.
  frame() {
    const b = this.bounds();
    const center = [0, 1, 2].map((i) => (b.min[i] + b.max[i]) / 2);
    this.radius = Math.max(M.length(M.sub(b.max, b.min)) / 2, 1e-6);
    this.camera.pivot = center;
    const aspect = this.canvas.width / Math.max(this.canvas.height, 1);
    const half = aspect < 1 ? Math.atan(Math.tan(FOV / 2) * aspect) : FOV / 2;
    this.camera.translation = [0, 0, -this.radius / Math.sin(half) * 1.05];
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
    const c = this.camera;
    return M.multiply(M.translation(...c.translation),
                      M.multiply(M.fromQuat(c.rotation),
                                 M.multiply(M.scaling(...c.scale),
                                            M.translation(-c.pivot[0], -c.pivot[1], -c.pivot[2]))));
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
    if (!['nearest', 'bilinear', 'trilinear', 'anisotropic'].includes(mode))
      throw new VitrineError('argument', `texture filter '${mode}': use nearest, bilinear, ` +
                             'trilinear or anisotropic');
  }

  setTextureFilter(mode) {
    this.checkFilter(mode);
    this.filter = mode;
    for (const m of this.models) m.setTextureFilter(mode);
    this.redraw();
  }

  makeSampler(s) {
    const gl = this.gl, sm = gl.createSampler();
    gl.samplerParameteri(sm, gl.TEXTURE_MAG_FILTER, s.magFilter || gl.LINEAR);
    gl.samplerParameteri(sm, gl.TEXTURE_MIN_FILTER, s.minFilter || gl.LINEAR_MIPMAP_LINEAR);
    gl.samplerParameteri(sm, gl.TEXTURE_WRAP_S, s.wrapS || gl.REPEAT);
    gl.samplerParameteri(sm, gl.TEXTURE_WRAP_T, s.wrapT || gl.REPEAT);
    return sm;
  }

  applyFilter(sampler, mode) {
    const gl = this.gl;
    const [min, mag] = { nearest: [gl.NEAREST, gl.NEAREST], bilinear: [gl.LINEAR, gl.LINEAR],
                         trilinear: [gl.LINEAR_MIPMAP_LINEAR, gl.LINEAR],
                         anisotropic: [gl.LINEAR_MIPMAP_LINEAR, gl.LINEAR] }[mode];
    gl.samplerParameteri(sampler, gl.TEXTURE_MIN_FILTER, min);
    gl.samplerParameteri(sampler, gl.TEXTURE_MAG_FILTER, mag);
    if (this.anisotropy) {
      const max = mode === 'anisotropic'
        ? gl.getParameter(this.anisotropy.MAX_TEXTURE_MAX_ANISOTROPY_EXT) : 1;
      gl.samplerParameterf(sampler, this.anisotropy.TEXTURE_MAX_ANISOTROPY_EXT, max);
    }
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

  // Draw items: one per (file, texture overrides, node, primitive), each drawing every
  // placement of that file in one call (instanced, or a batch for small primitives); sorted by
  // material so state changes are few.
  buildDrawList() {
    // Blocks: the models that show a node of a file (with the same texture overrides), one
    // instance each, drawn by one item per primitive of the node.
    const blocks = [];
    const addBlocks = (geo, node, prims, models, override, pickable) => {
      // Mirrored placements (a negative determinant) wind their faces the other way, so
      // they are drawn with the other front face, in a block of their own.
      const sides = [[], []]; // plain, mirrored
      for (const m of models) sides[+(m.mirrored() !== node.mirrored)].push(m);
      sides.forEach((shown, mirrored) => {
        if (!shown.length) return;
        // instancing: false draws every copy by itself (for comparisons).
        const groupsOf = this.instancing ? [shown] : shown.map((m) => [m]);
        for (const g of groupsOf)
          blocks.push({ geo, node, prims, models: g, override, pickable, mirrored: !!mirrored, items: [] });
      });
    };
    for (const geo of this.loaded.values()) {
      const groups = new Map();
      for (const m of geo.models) {
        if (!m.visible) continue;
        const key = m.textureOverrides.size ? m : m.pickable ? 'shared' : 'unpickable';
        if (!groups.has(key)) groups.set(key, []);
        groups.get(key).push(m);
      }
      for (const [key, models] of groups) {
        // A merge is drawn for the placements that show all of its nodes in one colour
        // (texture overrides have groups of their own); the others draw its primitives by node.
        const merged = new Map(); // primitive -> the placements that draw it in a merge
        if (typeof key === 'string') {
          for (const mg of geo.merges) {
            const whole = models.filter((m) => {
              const tint = m.tintOf(mg.node.index);
              return mg.nodes.every((n) => !m.hidden.has(n.index) && sameTint(m.tintOf(n.index), tint));
            });
            if (!whole.length) continue;
            addBlocks(geo, mg.node, [mg.prim], whole, null, key !== 'unpickable');
            const set = new Set(whole);
            mg.prims.forEach((p) => merged.set(p, set));
          }
        }
        for (const node of geo.nodes) {
          const shown = models.filter((m) => !m.hidden.has(node.index));
          const override = typeof key === 'string' ? null : key.textureOverrides.get(node.index);
          const pickable = typeof key === 'string' ? key !== 'unpickable' : key.pickable;
          const rest = new Map(); // placements drawn merged (or null) -> primitives
          for (const p of geo.primitives.get(node.index) || []) {
            const k = merged.get(p) || null;
            if (!rest.has(k)) rest.set(k, []);
            rest.get(k).push(p);
          }
          for (const [set, prims] of rest)
            addBlocks(geo, node, prims, set ? shown.filter((m) => !set.has(m)) : shown, override, pickable);
        }
      }
    }
    // More placements than the instance texture holds: the rest are not drawn, and said so.
    let instances = 0;
    const fits = blocks.filter((b) => (instances + b.models.length <= this.maxInstances
      ? (instances += b.models.length, true) : false));
    if (fits.length < blocks.length) {
      this.dispatchEvent(new CustomEvent('error', { detail: { url: null, error: new VitrineError('limit',
        `more placements than this GPU holds (${this.maxInstances}): some are not drawn`) } }));
      blocks.length = fits.length;
      fits.forEach((b, i) => { blocks[i] = b; });
    }
    // Instance data of all blocks in one texture (whole rows); where each model's slots are in
    // it, so that moving or tinting one model rewrites those floats instead of rebuilding the list.
    const rows = Math.max(1, Math.ceil(instances / INSTANCES_PER_ROW));
    const all = new Float32Array(rows * ROW_FLOATS);
    const slots = new Map(); // model -> [{block, at (float index)}]
    const owners = []; // instance -> model (for pick)
    const items = [];
    // A batch is made once for the most copies any block draws of its primitive (the plain and
    // the mirrored copies of a node share it), so no item holds one made anew after it.
    const batchable = (p, copies) => this.batching && p.batchable && copies >= BATCH_MIN_COPIES &&
                                     copies * p.vertices <= BATCH_MAX_TOTAL;
    const copies = new Map(); // primitive -> most copies of it in a batchable block
    for (const block of blocks) {
      for (const p of block.prims) {
        if (batchable(p, block.models.length))
          copies.set(p, Math.max(copies.get(p) || 0, block.models.length));
      }
    }
    let at = 0;
    for (const block of blocks) {
      const { geo, node, models, override } = block;
      models.forEach((m, i) => {
        owners[at / INSTANCE_FLOATS + i] = m;
        writeInstance(all, at + i * INSTANCE_FLOATS, m, node);
        if (!slots.has(m)) slots.set(m, []);
        slots.get(m).push({ block, at: at + i * INSTANCE_FLOATS, first: i === 0 });
      });
      for (const p of block.prims) {
        const item = { geo, node, prim: p, material: p.material, models, count: models.length,
                       mirrored: block.mirrored, base: at / INSTANCE_FLOATS, pickable: block.pickable,
                       batch: batchable(p, models.length) ? geo.batchOf(p, copies.get(p)) : null,
                       texture: override ||
                         (p.material.texture >= 0 ? geo.textures[p.material.texture] : null) };
        item.center = itemCenter(item);
        block.items.push(item);
        items.push(item);
      }
      at += models.length * INSTANCE_FLOATS;
    }
    const gl = this.gl;
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.instanceTexture);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, INSTANCES_PER_ROW * 5, rows, 0, gl.RGBA, gl.FLOAT, all);
    gl.activeTexture(gl.TEXTURE0);
    const opaque = items.filter((i) => !i.material.blend), blend = items.filter((i) => i.material.blend);
    opaque.sort((a, b) => a.material.id - b.material.id);
    this.drawList = { opaque, blend, all, slots, owners, dirtyFrom: Infinity, dirtyTo: -Infinity };
  }

  // A model's matrix or tint changed (see Model.placed): its slots in the instance data are
  // rewritten, and the changed range goes to the GPU before the next frame.
  instanceChanged(model) {
    const list = this.drawList, slots = list && list.slots.get(model);
    if (!slots) { // not drawn (hidden, not built yet): the next build places it
      this.sceneChanged();
      return;
    }
    if (slots.some(({ block }) => (model.mirrored() !== block.node.mirrored) !== block.mirrored)) {
      this.sceneChanged(); // it changes blocks
      return;
    }
    for (const { block, at, first } of slots) {
      writeInstance(list.all, at, model, block.node);
      if (first) for (const item of block.items) item.center = itemCenter(item);
      list.dirtyFrom = Math.min(list.dirtyFrom, at);
      list.dirtyTo = Math.max(list.dirtyTo, at + INSTANCE_FLOATS);
    }
    this.redraw();
  }

  render() {
    const gl = this.gl;
    this.dirty = false;
    if (this.lost || this.restoring || !this.program || gl.isContextLost()) return;
    this.resize();
    if (!this.drawList) this.buildDrawList();
    const list = this.drawList;
    this.bindInstances();
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    const bg = this.background;
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(this.program);
    const u = this.uniforms;
    const view = this.cameraUniforms(u);
    gl.uniform1i(u.u_lighting, this.lighting ? 1 : 0);
    gl.uniform3fv(u.u_ambient_light, this.ambient);
    gl.uniform3fv(u.u_light_color, this.light.color);
    gl.uniform3fv(u.u_light_direction, M.normalize(this.light.direction));
    gl.uniform1f(u.u_point_size, Math.max(2, window.devicePixelRatio || 1) * 2);
    gl.uniform1i(u.u_texture, 0);
    this.drawCalls = 0;
    let lastMaterial = null, lastTexture = null, lastFront = gl.CCW;
    const viewMirrored = M.determinant3(view) < 0;
    gl.frontFace(gl.CCW);
    const draw = (item) => {
      if (item.material !== lastMaterial || item.texture !== lastTexture) this.setMaterial(item);
      lastMaterial = item.material;
      lastTexture = item.texture;
      const front = item.mirrored !== viewMirrored ? gl.CW : gl.CCW;
      if (front !== lastFront) gl.frontFace(front);
      lastFront = front;
      this.drawItem(item);
    };
    gl.disable(gl.BLEND);
    gl.depthMask(true);
    this.drawList.opaque.forEach(draw);
    if (this.drawList.blend.length) {
      // Back to front in view space, after everything opaque, without writing depth.
      const sorted = this.drawList.blend.map((i) => [M.transformPoint(view, i.center)[2], i])
        .sort((a, b) => a[0] - b[0]).map(([, i]) => i);
      gl.enable(gl.BLEND);
      gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
      gl.depthMask(false);
      lastMaterial = null;
      sorted.forEach(draw);
      gl.depthMask(true);
    }
    gl.bindVertexArray(null);
    this.dispatchEvent(new Event('render'));
  }

  // The instance texture bound to unit 1, the slots changed since the last frame sent first.
  bindInstances() {
    const gl = this.gl, list = this.drawList;
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.instanceTexture);
    gl.bindSampler(1, null);
    if (list.dirtyFrom < list.dirtyTo) { // the rows that hold the changed slots
      const r0 = Math.floor(list.dirtyFrom / ROW_FLOATS), r1 = Math.ceil(list.dirtyTo / ROW_FLOATS);
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, r0, INSTANCES_PER_ROW * 5, r1 - r0, gl.RGBA, gl.FLOAT,
                       list.all, r0 * ROW_FLOATS);
      list.dirtyFrom = Infinity;
      list.dirtyTo = -Infinity;
    }
    gl.activeTexture(gl.TEXTURE0);
  }

  // The camera's uniforms of a program (its locations u); returns the view matrix. With a pixel
  // [x, y] (of W x H), the projection is narrowed to that one pixel, drawn into a 1 x 1 target.
  cameraUniforms(u, pixel = null) {
    const gl = this.gl, view = this.viewMatrix();
    const dist = Math.max(M.length(this.camera.translation), 1e-6);
    const r = this.radius * Math.max(...this.camera.scale.map(Math.abs));
    const near = Math.max(dist - 2 * r, dist * 1e-3, 1e-6), far = dist + 2 * r;
    const W = this.canvas.width, H = this.canvas.height;
    let proj = M.perspective(FOV, W / H, near, far);
    if (pixel) { // clip x' = W (x - cx w), y' likewise: the pixel's square fills the target
      const cx = (2 * (pixel[0] + 0.5)) / W - 1, cy = (2 * (pixel[1] + 0.5)) / H - 1;
      const narrow = [W, 0, 0, 0, 0, H, 0, 0, 0, 0, 1, 0, -cx * W, -cy * H, 0, 1];
      proj = M.multiply(narrow, proj);
    }
    gl.uniformMatrix4fv(u.u_projection, false, proj);
    gl.uniformMatrix4fv(u.u_view, false, view);
    gl.uniformMatrix3fv(u.u_view_normal, false, M.normalMatrix(view));
    gl.uniform1i(u.u_instances, 1);
    return view;
  }

  setMaterial(item, u = this.uniforms) {
    const gl = this.gl, m = item.material;
    gl.uniform4fv(u.u_diffuse, m.diffuse);
    gl.uniform3fv(u.u_specular, m.specular);
    gl.uniform1f(u.u_shininess, m.shininess);
    gl.uniform3fv(u.u_emissive, m.emissive);
    gl.uniform1f(u.u_alpha_cutoff, m.cutoff);
    gl.uniformMatrix3fv(u.u_uv_transform, false, m.uv);
    const t = item.prim.hasUV ? item.texture : null;
    gl.uniform1i(u.u_has_texture, t ? 1 : 0);
    gl.bindTexture(gl.TEXTURE_2D, t ? t.tex : null);
    gl.bindSampler(0, t ? t.sampler : null);
    if (m.doubleSided) gl.disable(gl.CULL_FACE);
    else gl.enable(gl.CULL_FACE);
  }

  drawItem(item, u = this.uniforms) {
    const gl = this.gl, p = item.prim, b = item.batch;
    gl.bindVertexArray(b ? b.vao : p.vao);
    if (!p.hasColors) gl.vertexAttrib4f(3, 1, 1, 1, 1);
    gl.uniform1i(u.u_has_normals, p.hasNormals ? 1 : 0);
    gl.uniform1i(u.u_instance_base, item.base);
    gl.uniform1i(u.u_batch_vertices, b ? p.vertices : 0);
    if (b && b.indexType) gl.drawElements(p.mode, p.count * item.count, b.indexType, 0);
    else if (b) gl.drawArrays(p.mode, 0, p.vertices * item.count);
    else if (p.indexType) gl.drawElementsInstanced(p.mode, p.count, p.indexType, p.indexOffset, item.count);
    else gl.drawArraysInstanced(p.mode, 0, p.count, item.count);
    this.drawCalls++;
  }

  // The model whose triangles are nearest under a point of the canvas (client coordinates), or
  // null: the scene drawn again into an offscreen target for that one pixel, each instance in a
  // colour of its own (shaders/pick.frag), and the pixel read back. Hidden models and ones set
  // unpickable (setPickable(false): a board's labels) are left out, so a click goes through
  // them to what is behind.
  pick(clientX, clientY) {
    const gl = this.gl, rect = this.canvas.getBoundingClientRect();
    if (!rect.width || !rect.height || this.lost || this.restoring || !this.pickProgram ||
        gl.isContextLost()) return null;
    this.resize();
    const W = this.canvas.width, H = this.canvas.height;
    const x = Math.floor(((clientX - rect.left) / rect.width) * W);
    const y = H - 1 - Math.floor(((clientY - rect.top) / rect.height) * H);
    if (x < 0 || y < 0 || x >= W || y >= H) return null;
    if (!this.drawList) this.buildDrawList();
    const list = this.drawList;
    // A 1 x 1 target: the projection is narrowed to the pixel (cameraUniforms).
    let t = this.pickTarget;
    if (!t) {
      t = { fb: gl.createFramebuffer(), rb: [gl.createRenderbuffer(), gl.createRenderbuffer()] };
      gl.bindFramebuffer(gl.FRAMEBUFFER, t.fb);
      [[gl.RGBA8, gl.COLOR_ATTACHMENT0], [gl.DEPTH_COMPONENT24, gl.DEPTH_ATTACHMENT]].forEach(([f, at], i) => {
        gl.bindRenderbuffer(gl.RENDERBUFFER, t.rb[i]);
        gl.renderbufferStorage(gl.RENDERBUFFER, f, 1, 1);
        gl.framebufferRenderbuffer(gl.FRAMEBUFFER, at, gl.RENDERBUFFER, t.rb[i]);
      });
      gl.bindRenderbuffer(gl.RENDERBUFFER, null);
      this.pickTarget = t;
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, t.fb);
    gl.viewport(0, 0, 1, 1);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    gl.depthMask(true);
    gl.useProgram(this.pickProgram);
    const u = this.pickUniforms;
    const view = this.cameraUniforms(u, [x, y]);
    gl.uniform1f(u.u_point_size, Math.max(2, window.devicePixelRatio || 1) * 2);
    gl.uniform1i(u.u_texture, 0);
    this.bindInstances(); // moved since the last frame: where they are now
    const viewMirrored = M.determinant3(view) < 0, calls = this.drawCalls;
    for (const item of [...list.opaque, ...list.blend]) {
      if (!item.pickable) continue;
      this.setMaterial(item, u); // (pick.frag reads the diffuse, cutoff and texture of it)
      gl.frontFace(item.mirrored !== viewMirrored ? gl.CW : gl.CCW);
      this.drawItem(item, u);
    }
    this.drawCalls = calls; // a pick is not a frame
    const px = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    gl.bindVertexArray(null);
    gl.bindTexture(gl.TEXTURE_2D, null);
    gl.bindSampler(0, null);
    gl.frontFace(gl.CCW);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, W, H);
    const id = px[0] + px[1] * 256 + px[2] * 65536;
    return id ? list.owners[id - 1] || null : null;
  }

  // A PNG of what the canvas shows now.
  screenshot() {
    this.render();
    return new Promise((resolve) => this.canvas.toBlob(resolve, 'image/png'));
  }

  // ---- Input -----------------------------------------------------------------------------

  attachControls() {
    const c = this.canvas;
    if (!c.hasAttribute('tabindex')) c.tabIndex = 0;
    const pointers = new Map();
    let mode = null, pinch = null;
    c.addEventListener('contextmenu', (e) => e.preventDefault());
    c.addEventListener('pointerdown', (e) => {
      c.setPointerCapture(e.pointerId);
      pointers.set(e.pointerId, [e.clientX, e.clientY]);
      mode = e.button === 2 || e.shiftKey ? 'pan' : 'rotate';
      if (pointers.size === 2) pinch = this.pinchState(pointers);
    });
    c.addEventListener('pointermove', (e) => {
      const prev = pointers.get(e.pointerId);
      if (!prev) return;
      const dx = e.clientX - prev[0], dy = e.clientY - prev[1];
      pointers.set(e.pointerId, [e.clientX, e.clientY]);
      if (pointers.size === 2) {
        const now = this.pinchState(pointers);
        if (pinch) {
          this.zoomAt(now.x, now.y, now.d / pinch.d);
          this.pan(now.x - pinch.x, now.y - pinch.y);
        }
        pinch = now;
      } else if (mode === 'pan') {
        this.pan(dx, dy);
      } else {
        this.rotate(dy * DRAG_DEGREES, dx * DRAG_DEGREES, 0, { relative: true });
      }
    });
    const up = (e) => {
      pointers.delete(e.pointerId);
      if (pointers.size < 2) pinch = null;
    };
    c.addEventListener('pointerup', up);
    c.addEventListener('pointercancel', up);
    c.addEventListener('wheel', (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      this.zoomAt(e.clientX - r.left, e.clientY - r.top, Math.pow(1.0015, -e.deltaY));
    }, { passive: false });
    c.addEventListener('dblclick', () => this.frame());
    c.addEventListener('keydown', (e) => {
      const k = e.key;
      if (k === 'ArrowLeft') this.rotate(0, -5, 0, { relative: true });
      else if (k === 'ArrowRight') this.rotate(0, 5, 0, { relative: true });
      else if (k === 'ArrowUp') this.rotate(-5, 0, 0, { relative: true });
      else if (k === 'ArrowDown') this.rotate(5, 0, 0, { relative: true });
      else if (k === '+' || k === '=') this.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 1.2);
      else if (k === '-') this.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 1 / 1.2);
      else if (k === 'r' || k === 'R') this.reset();
      else return;
      e.preventDefault();
    });
  }

  pinchState(pointers) {
    const [a, b] = [...pointers.values()];
    const r = this.canvas.getBoundingClientRect();
    return { x: (a[0] + b[0]) / 2 - r.left, y: (a[1] + b[1]) / 2 - r.top,
             d: Math.hypot(a[0] - b[0], a[1] - b[1]) || 1 };
  }

  // Moves the scene dx, dy CSS pixels on screen, at the pivot's depth.
  pan(dx, dy) {
    const perPixel = 2 * Math.abs(this.camera.translation[2]) * Math.tan(FOV / 2) /
                     Math.max(this.canvas.clientHeight, 1);
    this.translate(dx * perPixel, -dy * perPixel, 0, { relative: true });
  }

  // Zooms by factor f toward the point under (x, y) CSS pixels: the scene moves along that
  // point's ray, so it stays under the cursor.
  zoomAt(x, y, f) {
    const w = Math.max(this.canvas.clientWidth, 1), h = Math.max(this.canvas.clientHeight, 1);
    const t = Math.tan(FOV / 2);
    const ray = [(2 * x / w - 1) * t * (w / h), (1 - 2 * y / h) * t, -1];
    const depth = -this.camera.translation[2];
    const p = ray.map((c) => c * depth);
    const k = 1 / f - 1;
    this.translate(p[0] * k, p[1] * k, p[2] * k, { relative: true });
  }
}
