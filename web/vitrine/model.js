// vitrine/model.js: one placement of a glTF file (a Geometry) in the scene: whether it shows,
// where it is, its colours, textures and filter, which of its nodes are hidden. Setting any of
// these tells the viewer what to redo: placed() (its matrix or tint: the instance slots are
// rewritten in place) or changed() (the draw list is rebuilt).
import * as M from '../math.js';
import { fetchImage, VitrineError } from './loader.js';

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
    const image = await fetchImage(url);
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
