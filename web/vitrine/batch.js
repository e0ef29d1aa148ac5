// vitrine/batch.js: small primitives drawn in few calls. A batch draws many copies of one
// small primitive in one plain draw (its vertices replicated, each copy finding its instance
// by gl_VertexID: mesh.vert says why that beats instancing for tiny meshes); a merge packs the
// small primitives of one file that share a material, a mode, a vertex layout and a transform
// into one primitive of its own. Both read the primitive's vertices back from its GL buffers
// and upload them packed. The packing is pure (tests/web/batch.test.mjs); the GL calls are
// the read-back and the upload.
import { ATTRIBUTES, COMPONENT_BYTES } from './gltf.js';

// Many copies of a small primitive are drawn as one batch: at least BATCH_MIN_COPIES of at
// most BATCH_MAX_VERTICES vertices, BATCH_MAX_TOTAL vertices in all (a batch replicates the
// vertices: 10,000 copies of a 24-vertex cube take 9 MB).
export const BATCH_MIN_COPIES = 4;
export const BATCH_MAX_VERTICES = 256;
export const BATCH_MAX_TOTAL = 1 << 20;
export const BATCH_MODES = new Set([0, 1, 4]); // POINTS, LINES, TRIANGLES: copies can follow each other
// Primitives of one file merged into one draw (buildMerges): each at most, and all of a merge
// at most, MERGE_MAX_VERTICES vertices (bigger ones cost more in vertices than in draw calls).
export const MERGE_MAX_VERTICES = 65536;

// ---- Packing (pure) ------------------------------------------------------------------------

// The bytes of each GL buffer that a primitive's vertices and indices use:
// Map(buffer -> [from, to)).
export function primitiveRanges(prim) {
  const V = prim.vertices, reads = new Map();
  const want = (buf, from, to) => {
    const r = reads.get(buf);
    reads.set(buf, r ? [Math.min(r[0], from), Math.max(r[1], to)] : [from, to]);
  };
  for (const x of prim.attrs) want(x.buf, x.offset, x.offset + (V - 1) * x.stride + x.size);
  const ix = prim.index;
  if (ix) want(ix.buf, ix.offset, ix.offset + ix.count * COMPONENT_BYTES[ix.type]);
  return reads;
}

// A primitive's vertices out of the bytes read back (Map(buffer -> {out: Uint8Array of its
// range, from})): each attribute packed tight ({...attr, data}), and its indices (a typed
// array, or null). Null when an index points past the vertices (such a primitive is never
// copied or merged).
export function unpackPrimitive(prim, bytes) {
  const V = prim.vertices, ix = prim.index;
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

// `copies` copies of V vertices (attrs from unpackPrimitive) interleaved, each attribute at a
// 4-byte aligned offset: {verts, vertexSize, at (each attribute's offset)}.
export function packVertices(attrs, V, copies) {
  let vertexSize = 0;
  const at = attrs.map((x) => { const a = vertexSize; vertexSize += (x.size + 3) & ~3; return a; });
  // Copy 0's vertices, then doubled until all copies are there.
  const verts = new Uint8Array(copies * V * vertexSize);
  attrs.forEach((x, k) => {
    for (let i = 0; i < V; i++) verts.set(x.data.subarray(i * x.size, (i + 1) * x.size), i * vertexSize + at[k]);
  });
  for (let n = V * vertexSize; n < verts.length; n *= 2) verts.copyWithin(n, 0, Math.min(n, verts.length - n));
  return { verts, vertexSize, at };
}

// How many copies a batch is made for when `copies` are wanted: room to grow (a scene gains
// its copies a few at a time), within BATCH_MAX_TOTAL vertices.
export function batchRoom(copies, V) {
  return Math.max(copies, Math.min(copies * 2, Math.floor(BATCH_MAX_TOTAL / V)));
}

// A batch's indices: copy k's indices offset by k V. 16-bit when every index fits below
// 65,535, which WebGL 2 takes as a primitive restart.
export function batchIndices(src, V, copies) {
  const indices = new (copies * V <= 65535 ? Uint16Array : Uint32Array)(copies * src.length);
  for (let k = 0, o = 0; k < copies; k++) {
    const base = k * V;
    for (let j = 0; j < src.length; j++) indices[o++] = src[j] + base;
  }
  return indices;
}

// The runs of primitives that can be merged: in nodes (sceneNodes) with the same transform,
// of the same material, mode, indexing and vertex layout, each at most MERGE_MAX_VERTICES
// vertices in all, at least two a run. primitives: Map(node index -> [primitive]).
// Returns [[{node, p}, ...], ...].
export function mergeGroups(nodes, primitives) {
  const groups = new Map();
  for (const node of nodes) {
    for (const p of primitives.get(node.index) || []) {
      if (!BATCH_MODES.has(p.mode) || !(p.vertices > 0) || p.vertices > MERGE_MAX_VERTICES) continue;
      const key = [node.matrix.join(), p.material.id, p.mode, !!p.index,
                   ...p.attrs.map((x) => [x.loc, x.components, x.componentType, x.normalized])].join('|');
      if (!groups.has(key)) groups.set(key, []);
      groups.get(key).push({ node, p });
    }
  }
  const runs = [];
  for (const members of groups.values()) {
    // Cut into runs of at most MERGE_MAX_VERTICES vertices.
    for (let i = 0; i < members.length;) {
      let j = i, V = 0;
      while (j < members.length && V + members[j].p.vertices <= MERGE_MAX_VERTICES) V += members[j++].p.vertices;
      if (j - i >= 2) runs.push(members.slice(i, j));
      i = j;
    }
  }
  return runs;
}

// A run's (mergeGroups) vertices and indices one after the other, given each member's
// unpackPrimitive: {V, attrs, indices (null where they have none), count (to draw), center
// (the mean of the members' centres, for sorting blended draws; null where none has one)}.
export function mergeData(members, reads) {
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
  const centers = members.map(({ p }) => p.center).filter(Boolean);
  const center = centers.length ? [0, 1, 2].map((i) => centers.reduce((s, c) => s + c[i], 0) / centers.length) : null;
  return { V, attrs, indices, count, center };
}

// ---- GL --------------------------------------------------------------------------------------

// A primitive's vertices and indices read back from its GL buffers (unpackPrimitive).
export function readPrimitive(gl, prim) {
  const reads = primitiveRanges(prim);
  gl.bindVertexArray(null);
  const bytes = new Map();
  for (const [buf, [from, to]] of reads) {
    const out = new Uint8Array(to - from);
    gl.bindBuffer(gl.COPY_READ_BUFFER, buf);
    gl.getBufferSubData(gl.COPY_READ_BUFFER, from, out);
    bytes.set(buf, { out, from });
  }
  gl.bindBuffer(gl.COPY_READ_BUFFER, null);
  return unpackPrimitive(prim, bytes);
}

// GL objects for packed vertices: `copies` copies of V vertices (attrs from readPrimitive)
// interleaved, and indices (or null). {vao, buffers, indexType, layout: the new attrs}.
function uploadPacked(gl, attrs, V, copies, indices) {
  const { verts, vertexSize, at } = packVertices(attrs, V, copies);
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

// The batch that draws `copies` copies of the small primitive prim in one call: copy k's
// vertices packed at [k V, (k + 1) V) and its indices offset by k V. Reused while the copies
// fit; null when the primitive's indices point past its vertices (it is drawn instanced then).
export function batchOf(gl, prim, copies) {
  if (prim.batch && prim.batch.copies >= copies) return prim.batch;
  const V = prim.vertices;
  if (prim.batch) {
    gl.deleteVertexArray(prim.batch.vao);
    prim.batch.buffers.forEach((b) => gl.deleteBuffer(b));
    prim.batch = null;
  }
  copies = batchRoom(copies, V);
  const read = readPrimitive(gl, prim);
  if (!read) {
    prim.batchable = false;
    return null;
  }
  const indices = read.indices ? batchIndices(read.indices, V, copies) : null;
  const { vao, buffers, indexType } = uploadPacked(gl, read.attrs, V, copies, indices);
  prim.batch = { copies, vao, buffers, indexType };
  return prim.batch;
}

// Merges: the runs of mergeGroups, each packed into one primitive of its own. A part made of a
// body and two leads in one material is one draw then, however many times it is placed; the
// draw list uses a merge for a placement that shows all of its nodes in one colour (see
// drawlist.js). [{nodes, prims: Set, node (the first), prim}]
export function buildMerges(gl, nodes, primitives) {
  const merges = [];
  for (const members of mergeGroups(nodes, primitives)) {
    const m = merge(gl, members);
    if (m) merges.push(m);
  }
  return merges;
}

function merge(gl, members) {
  const reads = members.map(({ p }) => readPrimitive(gl, p));
  if (reads.some((r) => !r)) return null;
  const first = members[0].p, { V, attrs, indices, count, center } = mergeData(members, reads);
  const { vao, buffers, indexType, layout } = uploadPacked(gl, attrs, V, 1, indices);
  const prim = {
    ...first, vao, buffers, count, vertices: V, indexType, indexOffset: 0, center, batch: null,
    attrs: layout, index: indices ? { buf: buffers[1], offset: 0, type: indexType, count } : null,
    batchable: V <= BATCH_MAX_VERTICES, // (its mode is one mergeGroups takes)
  };
  return { nodes: [...new Set(members.map(({ node }) => node))], prims: new Set(members.map(({ p }) => p)),
           node: members[0].node, prim };
}
