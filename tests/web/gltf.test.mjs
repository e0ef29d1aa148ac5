// web/vitrine/gltf.js: a manifest read the way the viewer takes it.
import test from 'node:test';
import assert from 'node:assert/strict';
import * as M from '../../web/math.js';
import { chunkSpans, DEFAULT_MATERIAL, indexViews, nodeIndex, sceneBounds, sceneNodes, shadingOf,
         uvTransform, viewRanges } from '../../web/vitrine/gltf.js';
import { VitrineError } from '../../web/vitrine/loader.js';

const close = (a, b, eps = 1e-9) => {
  assert.equal(a.length, b.length);
  a.forEach((x, i) => assert.ok(Math.abs(x - b[i]) <= eps, `[${i}] ${x} != ${b[i]}`));
};

// A table (root, moved up 1) with a leg (moved by 0.5 in x, mirrored in x) that has a foot;
// node 3 is not in the scene.
const TABLE = {
  asset: { version: '2.0' },
  scene: 0,
  scenes: [{ nodes: [0] }],
  nodes: [
    { name: 'table', translation: [0, 1, 0], children: [1], mesh: 0 },
    { name: 'leg', translation: [0.5, 0, 0], scale: [-1, 1, 1], children: [2], mesh: 0 },
    { matrix: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -1, 0, 1], mesh: 1 },
    { name: 'stray', mesh: 0 },
  ],
  meshes: [
    { primitives: [{ attributes: { POSITION: 0 }, indices: 1 }] },
    { primitives: [{ attributes: { POSITION: 2 } }, { attributes: { POSITION: 3 } }] },
  ],
  accessors: [
    { bufferView: 0, min: [-1, 0, -1], max: [1, 0.1, 1] },
    { bufferView: 2 },
    { bufferView: 1, min: [0, 0, 0], max: [0.1, 0.1, 0.1] },
    { bufferView: 1 }, // no bounds: left out of them
  ],
};

test('sceneNodes: the scene\'s tree, parents first, matrices composed down it', () => {
  const nodes = sceneNodes(TABLE);
  assert.deepEqual(nodes.map((n) => [n.index, n.name, n.depth]),
                   [[0, 'table', 0], [1, 'leg', 1], [2, 'node 2', 2]]);
  assert.equal(nodes[2].parent, nodes[1]);
  assert.deepEqual(nodes[0].children, [nodes[1]]);
  // The foot's origin: down 1 (its matrix), mirrored (no effect on 0), right 0.5, up 1.
  close(M.transformPoint(nodes[2].matrix, [0, 0, 0]), [0.5, 0, 0]);
  close(M.transformPoint(nodes[2].matrix, [1, 0, 0]), [-0.5, 0, 0]);
  assert.deepEqual(nodes.map((n) => n.mirrored), [false, true, true]);
});

test('sceneNodes without scenes: every node is a root', () => {
  const g = { nodes: [{ mesh: 0 }, { name: 'b', rotation: [0, 0, 1, 0] }] };
  const nodes = sceneNodes(g);
  assert.deepEqual(nodes.map((n) => [n.index, n.depth, n.parent]), [[0, 0, null], [1, 0, null]]);
  close(M.transformPoint(nodes[1].matrix, [1, 0, 0]), [-1, 0, 0]); // half a turn about Z
});

test('sceneBounds: every POSITION box through its node, accessors without min/max left out', () => {
  const b = sceneBounds(TABLE, sceneNodes(TABLE));
  // table top at y 1..1.1 over x, z in [-1, 1]; the leg's copy of it mirrored and moved 0.5
  // (x in [-0.5, 1.5]); the foot's box at x 0.5 - [0, 0.1], y 0..0.1.
  close(b.min, [-1, 0, -1]);
  close(b.max, [1.5, 1.1, 1]);
  assert.deepEqual(sceneBounds({ nodes: [{}] }, sceneNodes({ nodes: [{}] })), { min: [0, 0, 0], max: [0, 0, 0] });
});

test('indexViews: the views that primitives take indices from', () => {
  assert.deepEqual([...indexViews(TABLE)], [2]);
  assert.deepEqual([...indexViews({})], []);
});

test('viewRanges: where each view lies in its buffer; a view outside it is refused', () => {
  const g = { buffers: [{ byteLength: 100 }, { byteLength: 8 }],
              bufferViews: [{ buffer: 0, byteLength: 40 }, { buffer: 0, byteOffset: 40, byteLength: 60 },
                            { buffer: 1, byteOffset: 0, byteLength: 8 }] };
  assert.deepEqual(viewRanges(g), [{ buffer: 0, from: 0, to: 40 }, { buffer: 0, from: 40, to: 100 },
                                   { buffer: 1, from: 0, to: 8 }]);
  for (const bad of [{ buffer: 0, byteOffset: 90, byteLength: 11 }, { buffer: 2, byteLength: 1 },
                     { buffer: 0, byteLength: -1 }, { buffer: 0 }]) {
    assert.throws(() => viewRanges({ ...g, bufferViews: [g.bufferViews[0], bad] }),
                  (e) => e instanceof VitrineError && e.code === 'format' && /bufferView 1 /.test(e.message));
  }
});

test('chunkSpans: a chunk across view boundaries lands in each view at its own offset', () => {
  const views = [{ buffer: 0, from: 0, to: 40 }, { buffer: 0, from: 40, to: 100 },
                 { buffer: 1, from: 0, to: 50 }, { buffer: 0, from: 30, to: 50 }];
  const spans = chunkSpans(views, 0, 32, 16); // bytes 32..48 of buffer 0
  assert.deepEqual(spans.map(({ view, offset, begin, end }) => [views.indexOf(view), offset, begin, end]),
                   [[0, 32, 0, 8], [1, 0, 8, 16], [3, 2, 0, 16]]);
  // Reassembled, every view gets each of its bytes exactly once over a buffer's chunks.
  const got = views.map((v) => new Array(v.to - v.from).fill(0));
  for (const [at, len] of [[0, 7], [7, 33], [40, 1], [41, 59]]) {
    for (const s of chunkSpans(views, 0, at, len))
      for (let i = s.begin; i < s.end; i++) got[views.indexOf(s.view)][s.offset + i - s.begin]++;
  }
  assert.ok(got[0].every((n) => n === 1) && got[1].every((n) => n === 1) && got[3].every((n) => n === 1));
  assert.ok(got[2].every((n) => n === 0)); // buffer 1's view
  assert.deepEqual(chunkSpans(views, 0, 100, 5), []);
});

test('nodeIndex: by name or by index, -1 where there is none', () => {
  const nodes = sceneNodes(TABLE);
  assert.equal(nodeIndex(nodes, 'leg'), 1);
  assert.equal(nodeIndex(nodes, 2), 2);
  assert.equal(nodeIndex(nodes, 3), -1); // not in the scene
  assert.equal(nodeIndex(nodes, 'stray'), -1);
  assert.equal(nodeIndex(nodes, '1'), -1);
});

test('uvTransform: offset, rotation and scale as KHR_texture_transform applies them', () => {
  close(uvTransform(null), [1, 0, 0, 0, 1, 0, 0, 0, 1]);
  const ext = { offset: [0.5, 0.25], rotation: Math.PI / 2, scale: [2, 3] };
  const m = uvTransform(ext), uv = [0.1, 0.2];
  const apply = (a, p) => [a[0] * p[0] + a[3] * p[1] + a[6], a[1] * p[0] + a[4] * p[1] + a[7]];
  // The extension's order: scale, then rotate (its rotation matrix [[c, s], [-s, c]]), then offset.
  const s = [uv[0] * 2, uv[1] * 3], c = Math.cos(ext.rotation), n = Math.sin(ext.rotation);
  close(apply(m, uv), [c * s[0] + n * s[1] + 0.5, -n * s[0] + c * s[1] + 0.25]);
});

test('shadingOf: Blinn-Phong from the MTL values where the converter kept them', () => {
  const m = shadingOf({ pbrMetallicRoughness: { baseColorFactor: [0.2, 0.4, 0.6, 0.5] },
                        extras: { mtl: { Ks: [0.3, 0.3, 0.3], Ns: 50 } }, alphaMode: 'BLEND' });
  assert.deepEqual([m.diffuse, m.specular, m.shininess, m.blend, m.cutoff, m.texture],
                   [[0.2, 0.4, 0.6, 0.5], [0.3, 0.3, 0.3], 50, true, -1, -1]);
  assert.equal(shadingOf({ extras: { mtl: { Ks: [1, 1, 1] } } }).shininess, 10);
});

test('shadingOf: from metallic-roughness otherwise', () => {
  // Fully rough: no highlight at all.
  assert.deepEqual(shadingOf({}).specular, [0, 0, 0]);
  // Roughness 0.5, dielectric: 4% reflectance times (1 - 0.5)^2; shininess 2 / 0.5^4 - 2.
  const d = shadingOf({ pbrMetallicRoughness: { metallicFactor: 0, roughnessFactor: 0.5 } });
  close(d.specular, [0.01, 0.01, 0.01]);
  close([d.shininess], [30]);
  // A metal reflects its base colour.
  const metal = shadingOf({ pbrMetallicRoughness: { baseColorFactor: [1, 0.5, 0, 1], roughnessFactor: 0 } });
  close(metal.specular, [1, 0.5, 0]);
  assert.equal(metal.shininess, 1000);
  const mask = shadingOf({ alphaMode: 'MASK', doubleSided: true, emissiveFactor: [1, 0, 0],
                           pbrMetallicRoughness: { baseColorTexture: { index: 3 } } });
  assert.deepEqual([mask.cutoff, mask.doubleSided, mask.emissive, mask.texture], [0.5, true, [1, 0, 0], 3]);
});

test('every material gets an id of its own, after the default one', () => {
  const a = shadingOf({}), b = shadingOf({});
  assert.ok(b.id === a.id + 1 && a.id > DEFAULT_MATERIAL.id);
  assert.ok(DEFAULT_MATERIAL.doubleSided && !DEFAULT_MATERIAL.blend);
});
