// web/vitrine/batch.js: the packing behind batches and merges, without GL. A primitive's
// vertices live in stand-in GL buffers (any object as the key) with the bytes the read-back
// would give.
import test from 'node:test';
import assert from 'node:assert/strict';
import { BATCH_MAX_TOTAL, MERGE_MAX_VERTICES, batchIndices, batchRoom, mergeData, mergeGroups,
         packVertices, primitiveRanges, unpackPrimitive } from '../../web/vitrine/batch.js';

const FLOAT = 5126, USHORT = 5123, UBYTE = 5121;

// A primitive of V vertices, positions and normals interleaved (stride 28: 12 + 12 + 4 bytes
// of padding) after 8 bytes of something else, and indices at byte 6 of another buffer.
function interleaved(V, indices) {
  const vbuf = { name: 'vertices' }, ibuf = { name: 'indices' };
  const vbytes = new Float32Array(2 + V * 7);
  for (let i = 0; i < V; i++) {
    vbytes.set([i, i + 0.5, -i], 2 + i * 7); // position
    vbytes.set([0, 1, i], 2 + i * 7 + 3); // normal
  }
  const ibytes = new Uint8Array(6 + indices.length * 2);
  new DataView(ibytes.buffer).setUint16(0, 0xbeef, true);
  indices.forEach((x, i) => new DataView(ibytes.buffer).setUint16(6 + i * 2, x, true));
  const attr = (loc, offset) => ({ loc, buf: vbuf, offset, stride: 28, size: 12, components: 3,
                                   componentType: FLOAT, normalized: false });
  const prim = { vertices: V, attrs: [attr(0, 8), attr(1, 20)],
                 index: { buf: ibuf, offset: 6, type: USHORT, count: indices.length } };
  return { prim, store: new Map([[vbuf, new Uint8Array(vbytes.buffer)], [ibuf, ibytes]]) };
}

// What readPrimitive reads: each buffer's range, as getBufferSubData copies it.
function readBack(prim, store) {
  const bytes = new Map();
  for (const [buf, [from, to]] of primitiveRanges(prim)) bytes.set(buf, { out: store.get(buf).slice(from, to), from });
  return unpackPrimitive(prim, bytes);
}

test('primitiveRanges: the bytes of each buffer that the vertices and indices use', () => {
  const { prim } = interleaved(3, [0, 1, 2, 2, 1, 0]);
  const r = primitiveRanges(prim);
  // From the first position (8) to the end of the last normal (20 + 2 * 28 + 12).
  assert.deepEqual(r.get(prim.attrs[0].buf), [8, 88]);
  assert.deepEqual(r.get(prim.index.buf), [6, 18]);
});

test('unpackPrimitive: each attribute packed tight, and the indices', () => {
  const { prim, store } = interleaved(3, [0, 1, 2, 2, 1, 0]);
  const read = readBack(prim, store);
  assert.deepEqual([...new Float32Array(read.attrs[0].data.buffer)], [0, 0.5, -0, 1, 1.5, -1, 2, 2.5, -2]);
  assert.deepEqual([...new Float32Array(read.attrs[1].data.buffer)], [0, 1, 0, 0, 1, 1, 0, 1, 2]);
  assert.equal(read.attrs[1].loc, 1);
  assert.ok(read.indices instanceof Uint16Array);
  assert.deepEqual([...read.indices], [0, 1, 2, 2, 1, 0]);
});

test('unpackPrimitive: an index past the vertices means it is never copied or merged', () => {
  const { prim, store } = interleaved(3, [0, 1, 3]);
  assert.equal(readBack(prim, store), null);
});

test('packVertices: attributes interleaved at 4-byte aligned offsets, copies one after another', () => {
  const pos = { size: 12, data: new Uint8Array(new Float32Array([1, 2, 3, 4, 5, 6]).buffer) };
  const col = { size: 3, data: new Uint8Array([10, 11, 12, 20, 21, 22]) }; // 3 bytes: padded to 4
  const V = 2, copies = 5;
  const { verts, vertexSize, at } = packVertices([pos, col], V, copies);
  assert.deepEqual([vertexSize, at], [16, [0, 12]]);
  assert.equal(verts.length, copies * V * 16);
  const f = new DataView(verts.buffer);
  for (let k = 0; k < copies; k++) {
    for (let i = 0; i < V; i++) {
      const o = (k * V + i) * 16;
      assert.deepEqual([0, 1, 2].map((c) => f.getFloat32(o + 4 * c, true)), [1 + 3 * i, 2 + 3 * i, 3 + 3 * i]);
      assert.deepEqual([...verts.subarray(o + 12, o + 15)], [10 + 10 * i, 11 + 10 * i, 12 + 10 * i]);
    }
  }
});

test('batchIndices: copy k offset by k V; 32-bit once an index would reach 65,535', () => {
  const src = new Uint16Array([0, 1, 2, 2, 1, 3]);
  const b = batchIndices(src, 4, 3);
  assert.ok(b instanceof Uint16Array);
  assert.deepEqual([...b], [0, 1, 2, 2, 1, 3, 4, 5, 6, 6, 5, 7, 8, 9, 10, 10, 9, 11]);
  // 16,384 copies of 4 vertices: the last index is 65,535, the primitive restart: 32-bit.
  const big = batchIndices(src, 4, 16384);
  assert.ok(big instanceof Uint32Array);
  assert.equal(big[big.length - 1], 65535);
  assert.ok(batchIndices(src, 4, 16383) instanceof Uint16Array);
});

test('batchRoom: twice the copies asked for, within BATCH_MAX_TOTAL vertices, never fewer than asked', () => {
  assert.equal(batchRoom(10, 24), 20);
  const V = 200, most = Math.floor(BATCH_MAX_TOTAL / V);
  assert.equal(batchRoom(most - 10, V), most);
  assert.equal(batchRoom(most + 10, V), most + 10);
});

// Primitives for mergeGroups: what it looks at.
const material = (id) => ({ id });
const layout = (componentType = FLOAT) => [{ loc: 0, components: 3, componentType, normalized: false }];
const prim = (vertices, { mat = material(1), mode = 4, index = true, attrs = layout(), center = null } = {}) =>
  ({ vertices, material: mat, mode, index: index ? {} : null, attrs, center });
const node = (index, matrix = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]) => ({ index, matrix });

test('mergeGroups: one run per material, mode, indexing, layout and transform; lone ones left alone', () => {
  const m1 = material(1), m2 = material(2);
  const moved = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1];
  const nodes = [node(0), node(1), node(2, moved), node(3), node(4)];
  const p = {
    body: prim(24, { mat: m1 }), lead: prim(8, { mat: m1 }), other: prim(8, { mat: m2 }),
    movedLead: prim(8, { mat: m1 }), lines: prim(8, { mat: m1, mode: 1 }), strip: prim(8, { mat: m1, mode: 5 }),
    unindexed: prim(8, { mat: m1, index: false }), shorts: prim(8, { mat: m1, attrs: layout(USHORT) }),
    lead2: prim(8, { mat: m1 }), empty: prim(0, { mat: m1 }),
  };
  const primitives = new Map([[0, [p.body, p.other, p.strip, p.empty]], [1, [p.lead, p.lines, p.unindexed]],
                              [2, [p.movedLead]], [3, [p.shorts, p.lead2]]]);
  const runs = mergeGroups(nodes, primitives);
  assert.equal(runs.length, 1);
  assert.deepEqual(runs[0].map(({ node: n, p: q }) => [n.index, q]), [[0, p.body], [1, p.lead], [3, p.lead2]]);
});

test('mergeGroups: runs are cut at MERGE_MAX_VERTICES vertices, and a run needs two', () => {
  const nodes = [node(0)];
  const big = MERGE_MAX_VERTICES / 2;
  const ps = [prim(big), prim(big), prim(big), prim(10), prim(MERGE_MAX_VERTICES + 1)];
  const runs = mergeGroups(nodes, new Map([[0, ps]]));
  assert.deepEqual(runs.map((r) => r.map(({ p }) => ps.indexOf(p))), [[0, 1], [2, 3]]);
  assert.deepEqual(mergeGroups(nodes, new Map([[0, [prim(big), prim(big + 1)]]])), []);
});

test('mergeData: vertices one after another, indices offset by the vertices before, centres averaged', () => {
  const a = interleaved(3, [0, 1, 2]), b = interleaved(2, [1, 0, 1]);
  a.prim.center = [0, 0, 0];
  b.prim.center = [2, 4, 6];
  const members = [{ node: node(0), p: a.prim }, { node: node(1), p: b.prim }];
  const d = mergeData(members, [readBack(a.prim, a.store), readBack(b.prim, b.store)]);
  assert.equal(d.V, 5);
  assert.equal(d.count, 6);
  assert.deepEqual([...d.indices], [0, 1, 2, 4, 3, 4]);
  assert.deepEqual([...new Float32Array(d.attrs[0].data.buffer)].filter((_, i) => i % 3 === 0), [0, 1, 2, 0, 1]);
  assert.deepEqual(d.center, [1, 2, 3]);
  // Without indices: every vertex drawn; without centres: none.
  const c = { vertices: 2, attrs: a.prim.attrs, index: null, center: null };
  const r = { attrs: [{ data: new Uint8Array(24) }, { data: new Uint8Array(24) }], indices: null };
  const e = mergeData([{ p: c }, { p: c }], [r, r]);
  assert.deepEqual([e.V, e.count, e.indices, e.center, e.attrs[0].data.length], [4, 4, null, null, 48]);
});

test('indices that would reach 65,535 in a merge are 32-bit', () => {
  const p = { vertices: 40000, attrs: [], index: { type: UBYTE }, center: null };
  const r = { attrs: [], indices: new Uint8Array([0, 1, 2]) };
  const d = mergeData([{ p }, { p }], [r, r]);
  assert.ok(d.indices instanceof Uint32Array);
  assert.deepEqual([...d.indices], [0, 1, 2, 40000, 40001, 40002]);
});
