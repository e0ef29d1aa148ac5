// web/vitrine/drawlist.js: the draw items and the instance data, from real Models (model.js)
// on stand-in geometries (what a Geometry holds once uploaded: nodes, primitives, merges),
// without GL.
import test from 'node:test';
import assert from 'node:assert/strict';
import * as M from '../../web/math.js';
import { Model } from '../../web/vitrine/model.js';
import { nodeIndex, sceneNodes } from '../../web/vitrine/gltf.js';
import { BATCH_MIN_COPIES } from '../../web/vitrine/batch.js';
import { INSTANCE_FLOATS, drawBlocks, layoutDrawList, rewriteSlots, sameTint } from '../../web/vitrine/drawlist.js';

const close = (a, b, eps = 1e-6) => {
  assert.equal(a.length, b.length);
  a.forEach((x, i) => assert.ok(Math.abs(x - b[i]) <= eps, `[${i}] ${x} != ${b[i]}`));
};

// A part: a body (node 0, two primitives) with a lead (node 1, moved up 2) and a label (node 2).
function geometry({ merged = false } = {}) {
  const gltf = { scenes: [{ nodes: [0] }], nodes: [{ name: 'body', mesh: 0, children: [1, 2] },
                         { name: 'lead', mesh: 1, translation: [0, 2, 0] },
                         { name: 'label', mesh: 2 }] };
  const opaque = { id: 10, texture: -1 }, glass = { id: 5, blend: true, texture: 0 }, red = { id: 3, texture: -1 };
  const prim = (material, vertices, center = [0, 1, 0]) =>
    ({ material, vertices, batchable: vertices <= 256, center, mode: 4 });
  const p = { body: prim(opaque, 24), window: prim(glass, 6), lead: prim(opaque, 8), label: prim(red, 4) };
  const geo = {
    url: 'part.gltf', models: [], nodes: sceneNodes(gltf), textures: ['texture 0'],
    bounds: { min: [-1, 0, -1], max: [1, 3, 1] },
    primitives: new Map([[0, [p.body, p.window]], [1, [p.lead]], [2, [p.label]]]),
    merges: [], batches: [],
    batchOf(q, copies) { this.batches.push([q, copies]); return { copies }; },
    nodeIndex(g) { return nodeIndex(this.nodes, g); },
  };
  if (merged) {
    const mergedPrim = prim(opaque, 32);
    geo.merges = [{ nodes: [geo.nodes[0], geo.nodes[1]], prims: new Set([p.body, p.lead]), node: geo.nodes[0],
                    prim: mergedPrim }];
    p.merged = mergedPrim;
  }
  return { geo, p };
}

const viewer = { changes: 0, sceneChanged() { this.changes++; }, instanceChanged() { this.changes++; } };
function place(geo, n) {
  const models = [];
  for (let i = 0; i < n; i++) {
    const m = new Model(viewer, geo).setPosition(i * 3, 0, 0);
    geo.models.push(m);
    models.push(m);
  }
  return models;
}
const summary = (blocks) => blocks.map((b) => [b.node.name, b.prims.length, b.models.length, b.mirrored]);

test('one block per node for all placements, instanced; a block per placement without instancing', () => {
  const { geo } = geometry();
  place(geo, 3);
  assert.deepEqual(summary(drawBlocks([geo], true)),
                   [['body', 2, 3, false], ['lead', 1, 3, false], ['label', 1, 3, false]]);
  assert.equal(drawBlocks([geo], false).length, 9);
});

test('hidden models and hidden nodes are left out; mirrored placements get blocks of their own', () => {
  const { geo } = geometry();
  const [a, b, c, d] = place(geo, 4);
  a.setVisible(false);
  b.setNodeVisible('lead', false);
  c.setScale(-1, 1, 1);
  const blocks = drawBlocks([geo], true);
  assert.deepEqual(summary(blocks), [['body', 2, 2, false], ['body', 2, 1, true], ['lead', 1, 1, false],
                                     ['lead', 1, 1, true], ['label', 1, 2, false], ['label', 1, 1, true]]);
  assert.deepEqual(blocks[2].models, [d]);
  assert.ok(blocks.every((blk) => blk.pickable));
});

test('unpickable placements and ones with texture overrides are drawn in blocks of their own', () => {
  const { geo } = geometry();
  const [a, b, c] = place(geo, 3);
  b.setPickable(false);
  c.textureOverrides.set(2, 'sticker');
  const blocks = drawBlocks([geo], true);
  const of = (m) => blocks.filter((blk) => blk.models.includes(m));
  assert.ok(of(a).every((blk) => blk.pickable && blk.models.length === 1 && !blk.override));
  assert.ok(of(b).every((blk) => !blk.pickable));
  assert.deepEqual(of(c).map((blk) => [blk.node.name, blk.override ?? null]),
                   [['body', null], ['lead', null], ['label', 'sticker']]);
});

test('a merge draws the placements that show all its nodes in one colour; the others draw by node', () => {
  const { geo, p } = geometry({ merged: true });
  const [a, b, c, d] = place(geo, 4);
  a.setColor(1, 0, 0); // all of it one colour: still merged
  b.setColor(0, 1, 0, 'lead'); // its lead apart
  c.setNodeVisible('lead', false); // a node of the merge hidden
  const blocks = drawBlocks([geo], true);
  const merged = blocks.find((blk) => blk.prims[0] === p.merged);
  assert.deepEqual(merged.models, [a, d]);
  const rest = blocks.filter((blk) => blk !== merged);
  // body and lead primitives for b and c (c's lead hidden), the label (not merged) for all.
  assert.deepEqual(rest.map((blk) => [blk.node.name, blk.prims.map((q) => Object.keys(p).find((k) => p[k] === q)),
                                      blk.models.length]),
                   [['body', ['body'], 2], ['body', ['window'], 4], ['lead', ['lead'], 1], ['label', ['label'], 4]]);
  assert.ok(sameTint(null, null) && sameTint([1, 0, 0], [1, 0, 0]) && !sameTint([1, 0, 0], null) &&
            !sameTint([1, 0, 0], [1, 0, 0.5]));
});

test('layout: each placement\'s matrix (model times node) and tint in its slots; owners for pick', () => {
  const { geo } = geometry();
  const [a, b] = place(geo, 2);
  b.setRotation(0, 90, 0).setColor(0.5, 0.25, 1, 'lead');
  const { list, rows } = layoutDrawList(drawBlocks([geo], true), true);
  assert.equal(rows, 1);
  assert.equal(list.owners.length, 6);
  assert.deepEqual(list.owners, [a, b, a, b, a, b]);
  const slot = list.slots.get(b).find((s) => s.block.node.name === 'lead');
  const floats = list.all.subarray(slot.at, slot.at + INSTANCE_FLOATS);
  // The lead's origin (up 2 in the part) for b: turned about Y (no effect), moved to x = 3.
  close(M.transformPoint([...floats.subarray(0, 16)], [0, 0, 0]), [3, 2, 0]);
  close(M.transformPoint([...floats.subarray(0, 16)], [1, 0, 0]), [3, 2, -1]);
  close([...floats.subarray(16)], [0.5, 0.25, 1, 1]);
  const body = list.slots.get(b).find((s) => s.block.node.name === 'body');
  close([...list.all.subarray(body.at + 16, body.at + 20)], [0, 0, 0, 0]); // no tint: alpha 0
  assert.equal(list.dirtyFrom, Infinity);
});

test('layout: opaque items by material, blended apart; each item knows its instances and texture', () => {
  const { geo, p } = geometry();
  place(geo, 2);
  const { list } = layoutDrawList(drawBlocks([geo], true), true);
  assert.deepEqual(list.opaque.map((i) => i.material.id), [3, 10, 10]);
  assert.deepEqual(list.blend.map((i) => i.prim), [p.window]);
  assert.equal(list.blend[0].texture, 'texture 0');
  const label = list.opaque[0];
  assert.deepEqual([label.base, label.count, label.texture], [4, 2, null]);
  // A blended item's centre: its primitive's (0, 1, 0) in the first placement (x = 0).
  close(list.blend[0].center, [0, 1, 0]);
});

test('layout: batches for primitives placed often enough, one batch for the most copies', () => {
  const { geo, p } = geometry();
  const models = place(geo, BATCH_MIN_COPIES + 2);
  models[0].setScale(-1, 1, 1); // a mirrored block of 1, and one of BATCH_MIN_COPIES + 1
  let { list } = layoutDrawList(drawBlocks([geo], true), true);
  const big = BATCH_MIN_COPIES + 1;
  // Every batchable primitive asked once per block that batches it, always for the most copies.
  assert.deepEqual(geo.batches.map(([q, n]) => [Object.keys(p).find((k) => p[k] === q), n]),
                   [['body', big], ['window', big], ['lead', big], ['label', big]]);
  assert.ok(list.opaque.every((i) => (i.count >= BATCH_MIN_COPIES) === !!i.batch));
  geo.batches = [];
  ({ list } = layoutDrawList(drawBlocks([geo], true), false)); // batching off
  assert.ok(geo.batches.length === 0 && list.opaque.every((i) => !i.batch));
});

test('rewriteSlots: a moved model\'s floats change in place, the changed range marked', () => {
  const { geo } = geometry();
  const [a, b, c] = place(geo, 3);
  const { list } = layoutDrawList(drawBlocks([geo], true), true);
  const before = list.all.slice();
  b.setPosition(0, 5, 0);
  assert.equal(rewriteSlots(list, b), true);
  const changed = [];
  list.all.forEach((x, i) => { if (x !== before[i]) changed.push(i); });
  const slots = list.slots.get(b).map((s) => s.at);
  assert.ok(changed.every((i) => slots.some((at) => i >= at && i < at + INSTANCE_FLOATS)));
  assert.equal(list.dirtyFrom, Math.min(...slots));
  assert.equal(list.dirtyTo, Math.max(...slots) + INSTANCE_FLOATS);
  const rebuilt = layoutDrawList(drawBlocks([geo], true), true).list;
  assert.deepEqual([...list.all], [...rebuilt.all]); // the same as building it anew
  c.setScale(1, -1, 1); // now mirrored: other blocks
  assert.equal(rewriteSlots(list, c), false);
  assert.equal(rewriteSlots(list, new Model(viewer, geo)), false); // not in the list
  assert.equal(rewriteSlots(null, a), false);
});
