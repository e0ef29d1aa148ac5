// vitrine/drawlist.js: what a frame draws, and the instance data it draws it with. Draw items:
// one per (file, texture overrides, node, primitive), each drawing every placement of that file
// in one call (instanced, or a batch for small primitives: batch.js), sorted by material so
// state changes are few. Each placement's model matrix and tint live in one float texture
// (mesh.vert reads them by instance), so moving or tinting a model rewrites its slots there
// instead of rebuilding the list. drawBlocks and layoutDrawList are pure given the geometries
// and models (tests/web/drawlist.test.mjs); the rest sends the instance data to GL.
import * as M from '../math.js';
import { VitrineError } from './loader.js';
import { BATCH_MAX_TOTAL, BATCH_MIN_COPIES } from './batch.js';

// Instance data (see mesh.vert): 5 RGBA32F texels an instance, INSTANCES_PER_ROW a row.
export const INSTANCE_FLOATS = 20; // model matrix (16) with the node's transform, and tint (4)
const INSTANCES_PER_ROW = 400;
const ROW_FLOATS = INSTANCES_PER_ROW * INSTANCE_FLOATS;
const ROW_TEXELS = ROW_FLOATS / 4; // RGBA32F: 4 floats a texel

// One instance's floats: the model's matrix times the node's, then its tint for the node
// (alpha 0: none).
function writeInstance(out, at, model, node) {
  out.set(M.multiply(model.matrix(), node.matrix), at);
  const tint = model.tintOf(node.index);
  out.set(tint ? [...tint, 1] : [0, 0, 0, 0], at + 16);
}

// Two tints ([r, g, b] or null) the same.
export function sameTint(a, b) {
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

// Blocks: the models that show a node of a file (with the same texture overrides), one
// instance each, drawn by one item per primitive of the node: [{geo, node, prims, models,
// override, pickable, mirrored, items: []}]. geometries: the loaded Geometries; instancing
// false gives every model blocks of its own.
export function drawBlocks(geometries, instancing) {
  const blocks = [];
  const addBlocks = (geo, node, prims, models, override, pickable) => {
    // Mirrored placements (a negative determinant) wind their faces the other way, so
    // they are drawn with the other front face, in a block of their own.
    const sides = [[], []]; // plain, mirrored
    for (const m of models) sides[+(m.mirrored() !== node.mirrored)].push(m);
    sides.forEach((shown, mirrored) => {
      if (!shown.length) return;
      // instancing: false draws every copy by itself (for comparisons).
      const groupsOf = instancing ? [shown] : shown.map((m) => [m]);
      for (const g of groupsOf)
        blocks.push({ geo, node, prims, models: g, override, pickable, mirrored: !!mirrored, items: [] });
    });
  };
  for (const geo of geometries) {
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
  return blocks;
}

// The draw list for blocks (drawBlocks) that fit the instance texture: {opaque (sorted by
// material), blend, all (the instance data, whole rows), slots (model -> [{block, at (float
// index), first}]), owners (instance -> model, for pick), dirtyFrom, dirtyTo}, and rows (of
// all). batching: whether small primitives placed often are drawn as batches (each block's
// geo.batchOf makes them).
export function layoutDrawList(blocks, batching) {
  const instances = blocks.reduce((n, b) => n + b.models.length, 0);
  const rows = Math.max(1, Math.ceil(instances / INSTANCES_PER_ROW));
  const all = new Float32Array(rows * ROW_FLOATS);
  const slots = new Map();
  const owners = [];
  const items = [];
  // A batch is made once for the most copies any block draws of its primitive (the plain and
  // the mirrored copies of a node share it), so no item holds one made anew after it.
  const batchable = (p, copies) => batching && p.batchable && copies >= BATCH_MIN_COPIES &&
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
  const opaque = items.filter((i) => !i.material.blend), blend = items.filter((i) => i.material.blend);
  opaque.sort((a, b) => a.material.id - b.material.id);
  return { list: { opaque, blend, all, slots, owners, dirtyFrom: Infinity, dirtyTo: -Infinity }, rows };
}

// The viewer's draw list, built anew, its instance data sent to the instance texture. More
// placements than the texture holds: the rest are not drawn, and an 'error' event says so.
export function buildDrawList(v) {
  const blocks = drawBlocks(v.loaded.values(), v.instancing);
  let instances = 0;
  const fits = blocks.filter((b) => (instances + b.models.length <= v.maxInstances
    ? (instances += b.models.length, true) : false));
  if (fits.length < blocks.length) {
    v.dispatchEvent(new CustomEvent('error', { detail: { url: null, error: new VitrineError('limit',
      `more placements than this GPU holds (${v.maxInstances}): some are not drawn`) } }));
  }
  const { list, rows } = layoutDrawList(fits, v.batching);
  const gl = v.gl;
  gl.activeTexture(gl.TEXTURE1);
  gl.bindTexture(gl.TEXTURE_2D, v.instanceTexture);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, ROW_TEXELS, rows, 0, gl.RGBA, gl.FLOAT, list.all);
  gl.activeTexture(gl.TEXTURE0);
  return list;
}

// A model's matrix or tint changed (see Model.placed): its slots in list's instance data are
// rewritten, and the changed range marked to go to the GPU before the next frame. False where
// the list must be rebuilt instead (the model is not in it, or it now mirrors where it did
// not, which changes blocks).
export function rewriteSlots(list, model) {
  const slots = list && list.slots.get(model);
  if (!slots) return false;
  if (slots.some(({ block }) => (model.mirrored() !== block.node.mirrored) !== block.mirrored)) return false;
  for (const { block, at, first } of slots) {
    writeInstance(list.all, at, model, block.node);
    if (first) for (const item of block.items) item.center = itemCenter(item);
    list.dirtyFrom = Math.min(list.dirtyFrom, at);
    list.dirtyTo = Math.max(list.dirtyTo, at + INSTANCE_FLOATS);
  }
  return true;
}

// The texture the instance data goes to (one RGBA32F texel = 4 floats, read with texelFetch).
export function createInstanceTexture(gl) {
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  gl.bindTexture(gl.TEXTURE_2D, null);
  return tex;
}

// How many placements fit the instance texture: 819,200 where only WebGL 2's minimum
// texture size (2048 rows) is offered.
export function maxInstances(gl) {
  return gl.getParameter(gl.MAX_TEXTURE_SIZE) * INSTANCES_PER_ROW;
}

// The instance texture bound to unit 1, the slots changed since the last frame sent first.
export function bindInstances(gl, texture, list) {
  gl.activeTexture(gl.TEXTURE1);
  gl.bindTexture(gl.TEXTURE_2D, texture);
  gl.bindSampler(1, null);
  if (list.dirtyFrom < list.dirtyTo) { // the rows that hold the changed slots
    const r0 = Math.floor(list.dirtyFrom / ROW_FLOATS), r1 = Math.ceil(list.dirtyTo / ROW_FLOATS);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, r0, ROW_TEXELS, r1 - r0, gl.RGBA, gl.FLOAT,
                     list.all, r0 * ROW_FLOATS);
    list.dirtyFrom = Infinity;
    list.dirtyTo = -Infinity;
  }
  gl.activeTexture(gl.TEXTURE0);
}
