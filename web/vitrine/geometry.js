// vitrine/geometry.js: one glTF file on the GPU, fetched once and shared by every Model loaded
// from its URL. Its buffers go to GL as they download (one GL buffer per bufferView, each
// chunk uploaded as it lands); then textures, a vertex array per primitive (the layout read
// from the accessors), and the file's merges (batch.js).
import { fetchChecked, fetchImage, fetchManifest, readBody, VitrineError } from './loader.js';
import { ATTRIBUTES, COMPONENT_BYTES, COMPONENTS, DEFAULT_MATERIAL, GL_TRIANGLES, chunkSpans,
         indexViews, nodeIndex, sceneBounds, sceneNodes, shadingOf, viewRanges } from './gltf.js';
import { BATCH_MAX_VERTICES, BATCH_MODES, batchOf, buildMerges } from './batch.js';

export class Geometry {
  constructor(viewer, url) {
    this.viewer = viewer;
    this.url = url;
    this.models = [];
  }

  async fetch() {
    const v = this.viewer;
    const gltf = await fetchManifest(this.url);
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
        return await fetchImage(new URL(img.uri, base));
      } catch (e) {
        v.dispatchEvent(new CustomEvent('error', { detail: { url: img.uri, error: e } }));
        return null; // drawn without it
      }
    }));
    this.materials = (gltf.materials || []).map(shadingOf);
    this.nodes = sceneNodes(gltf);
    this.bounds = sceneBounds(gltf, this.nodes);
    await v.ready; // the shaders compiled meanwhile
    await this.upload();
  }

  computeBounds() {
    return sceneBounds(this.gltf, this.nodes);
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

  // The GL target of bufferView i: an index buffer where a primitive's indices use it.
  targetOf(i) {
    const gl = this.viewer.gl;
    if (!this.indexViews) this.indexViews = indexViews(this.gltf);
    return this.indexViews.has(i) ? gl.ELEMENT_ARRAY_BUFFER : gl.ARRAY_BUFFER;
  }

  // One GL buffer per bufferView, sized but empty, for uploadChunk to fill:
  // [{buf, target, buffer, from, to}].
  allocateBuffers() {
    const gl = this.viewer.gl, ranges = viewRanges(this.gltf);
    gl.bindVertexArray(null); // binding an index buffer must not touch a model's VAO
    const views = ranges.map((range, i) => {
      const target = this.targetOf(i), buf = gl.createBuffer();
      gl.bindBuffer(target, buf);
      gl.bufferData(target, this.gltf.bufferViews[i].byteLength, gl.STATIC_DRAW);
      return { buf, target, ...range };
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
    return views;
  }

  // The part of bytes [at, at + chunk.length) of buffer `index` that each view holds.
  uploadChunk(views, index, chunk, at) {
    const gl = this.viewer.gl, spans = chunkSpans(views, index, at, chunk.length);
    if (!spans.length) return;
    gl.bindVertexArray(null);
    for (const { view, offset, begin, end } of spans) {
      gl.bindBuffer(view.target, view.buf);
      gl.bufferSubData(view.target, offset, chunk.subarray(begin, end));
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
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
    this.merges = this.viewer.merging ? buildMerges(this.viewer.gl, this.nodes, this.primitives) : [];
  }

  // A primitive's vertex array, and what drawing it (and reading it back: batch.js) needs.
  makePrimitive(p) {
    const gl = this.viewer.gl, g = this.gltf;
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    let count = 0, center = null;
    const attrs = []; // where each attribute's bytes are (for reading back: batches, merges)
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

  // The batch for `copies` copies of one of its small primitives (batch.js).
  batchOf(prim, copies) {
    return batchOf(this.viewer.gl, prim, copies);
  }

  buildMerges() {
    return buildMerges(this.viewer.gl, this.nodes, this.primitives);
  }

  nodeIndex(geometry) {
    return nodeIndex(this.nodes, geometry);
  }
}
