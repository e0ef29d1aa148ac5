// vitrine/gltf.js: what a glTF manifest says, read the way the viewer takes it: the node tree
// of its scene, its bounds, which bufferViews hold indices, which bytes of a buffer each view
// holds, and its materials as the shaders take them. Pure functions of the parsed JSON (no
// GL, no fetch): tests/web/gltf.test.mjs checks them under node.
import * as M from '../math.js';
import { VitrineError } from './loader.js';

export const GL_TRIANGLES = 4;
// The shaders' attribute locations (mesh.vert) for the glTF attributes the viewer draws.
export const ATTRIBUTES = { POSITION: 0, NORMAL: 1, TEXCOORD_0: 2, COLOR_0: 3 };
export const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
export const COMPONENT_BYTES = { 5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4 };

// The nodes of the manifest's scene (every node as a root where there is no scene), each
// before its children: {index, name, depth, parent, matrix (in file space), mirrored, mesh,
// children}.
export function sceneNodes(gltf) {
  const nodes = [];
  const walk = (index, parent, depth) => {
    const n = gltf.nodes[index];
    const local = n.matrix ? n.matrix.slice()
                           : M.compose(n.translation || [0, 0, 0], n.rotation || [0, 0, 0, 1],
                                       n.scale || [1, 1, 1]);
    const matrix = parent ? M.multiply(parent.matrix, local) : local;
    const node = { index, name: n.name || `node ${index}`, depth, parent, matrix,
                   mirrored: M.determinant3(matrix) < 0, mesh: n.mesh, children: [] };
    if (parent) parent.children.push(node);
    nodes.push(node);
    for (const c of n.children || []) walk(c, node, depth + 1);
  };
  const scene = (gltf.scenes || [])[gltf.scene || 0];
  for (const r of scene ? scene.nodes : (gltf.nodes || []).map((_, i) => i)) walk(r, null, 0);
  return nodes;
}

// The file-space box around every POSITION accessor's min/max corners, through its node's
// matrix; a point at the origin where no accessor has bounds.
export function sceneBounds(gltf, nodes) {
  const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
  for (const node of nodes) {
    if (node.mesh === undefined) continue;
    for (const p of gltf.meshes[node.mesh].primitives) {
      const a = gltf.accessors[p.attributes.POSITION];
      if (a && a.min && a.max) M.growBox(min, max, node.matrix, a.min, a.max);
    }
  }
  if (!(min[0] <= max[0])) return { min: [0, 0, 0], max: [0, 0, 0] };
  return { min, max };
}

// The bufferViews that some primitive's indices use. `target` is optional in glTF, and WebGL
// will not bind one buffer both ways: these are index buffers, the rest vertex buffers.
export function indexViews(gltf) {
  const views = new Set();
  for (const mesh of gltf.meshes || []) {
    for (const p of mesh.primitives) {
      if (p.indices !== undefined) views.add(gltf.accessors[p.indices].bufferView);
    }
  }
  return views;
}

// Where each bufferView lies: [{buffer, from, to}] (byte offsets into its buffer). Throws
// where a view reaches outside its buffer (or names none).
export function viewRanges(gltf) {
  const buffers = gltf.buffers || [], views = gltf.bufferViews || [];
  for (const [i, bv] of views.entries()) {
    const b = buffers[bv.buffer];
    if (!b || !(bv.byteLength >= 0) || !((bv.byteOffset || 0) + bv.byteLength <= b.byteLength))
      throw new VitrineError('format', `bufferView ${i} is outside its buffer`);
  }
  return views.map((bv) => ({ buffer: bv.buffer, from: bv.byteOffset || 0,
                              to: (bv.byteOffset || 0) + bv.byteLength }));
}

// The parts of bytes [at, at + length) of buffer `index` that each view ({buffer, from, to})
// holds: [{view, offset (into the view), begin, end (into the chunk)}], in the views' order.
export function chunkSpans(views, index, at, length) {
  const end = at + length, spans = [];
  for (const view of views) {
    if (view.buffer !== index || view.to <= at || view.from >= end) continue;
    const a = Math.max(at, view.from), b = Math.min(end, view.to);
    spans.push({ view, offset: a - view.from, begin: a - at, end: b - at });
  }
  return spans;
}

// A node by name or index among nodes (sceneNodes); -1 where there is none.
export function nodeIndex(nodes, geometry) {
  if (typeof geometry === 'number') return nodes.some((n) => n.index === geometry) ? geometry : -1;
  const n = nodes.find((x) => x.name === geometry);
  return n ? n.index : -1;
}

// KHR_texture_transform as a column-major mat3: T * R * S, as the extension defines it.
export function uvTransform(ext) {
  if (!ext) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  const [ox, oy] = ext.offset || [0, 0], [sx, sy] = ext.scale || [1, 1];
  const r = ext.rotation || 0, c = Math.cos(r), s = Math.sin(r);
  return [c * sx, -s * sx, 0, s * sy, c * sy, 0, ox, oy, 1];
}

let materialIds = 0;

// A material as the shaders take it: Blinn-Phong, its specular colour and shininess those the
// converter resolved and wrote into extras.vitrine (converter/include/vitrine/shading.h), else
// legacyShading's. Each gets an id of its own (the draw list sorts by it, so state changes are
// few).
export function shadingOf(mat) {
  const pbr = mat.pbrMetallicRoughness || {};
  const base = pbr.baseColorFactor || [1, 1, 1, 1];
  const vx = mat.extras && mat.extras.vitrine;
  const finite = (x) => typeof x === 'number' && Number.isFinite(x);
  const written = vx && Array.isArray(vx.specular) && vx.specular.length === 3 &&
                  vx.specular.every(finite) && finite(vx.shininess);
  const { specular, shininess } = written ? vx : legacyShading(mat);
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

// LEGACY, for documents without extras.vitrine: models stored before the converter wrote it
// (their model.gltf is immutable and browsers cache it) and glTF made elsewhere. The twin of
// vt_shading_read's fallback in libvitrine (converter/src/shading.c), the one C implementation;
// tests/web/shading_agree.test.mjs checks both give the same 32-bit floats on a table of
// materials. Blinn-Phong from the MTL's Ks and Ns in extras.mtl, else derived from the glTF
// metallic-roughness values. It goes once every stored model's web copy is remade with the
// extras (issue 16); change it only together with shading.c.
export function legacyShading(mat) {
  const pbr = mat.pbrMetallicRoughness || {};
  const base = pbr.baseColorFactor || [1, 1, 1, 1];
  const mtl = (mat.extras && mat.extras.mtl) || null;
  const metallic = pbr.metallicFactor ?? 1, rough = pbr.roughnessFactor ?? 1;
  if (mtl && mtl.Ks) return { specular: mtl.Ks, shininess: mtl.Ns ?? 10 };
  const f = (1 - rough) * (1 - rough);
  return {
    specular: [0, 1, 2].map((i) => (0.04 + (base[i] - 0.04) * metallic) * f),
    shininess: Math.min(1000, 2 / Math.max(rough ** 4, 1e-4) - 2),
  };
}

// What a primitive without a material is drawn with.
export const DEFAULT_MATERIAL = shadingOf({ pbrMetallicRoughness: { metallicFactor: 0, roughnessFactor: 0.8 },
                                            doubleSided: true });
