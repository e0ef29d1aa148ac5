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
//
// The library is the modules in vitrine/, one concern each; this file gathers them. It imports
// every one itself, so that the browser finds them all once it has this file (no deeper
// waterfall; the daemon's Link header preloads them with it):
//   loader.js    fetches (manifests, streamed buffers, textures) and VitrineError
//   gltf.js      the manifest read as the viewer takes it: nodes, bounds, views, materials
//   program.js   the mesh and pick programs and their uniforms
//   textures.js  textures, samplers and texture filters
//   batch.js     small primitives in few draws: batches of copies, merges
//   geometry.js  one glTF file on the GPU, shared by its placements
//   model.js     one placement of a file (Model)
//   camera.js    the camera as numbers: view, framing, projection, pan and zoom
//   drawlist.js  the draw items and the instance data they draw with
//   render.js    one frame of the draw list
//   picking.js   which model is under a point
//   controls.js  mouse, touch and keys
//   viewer.js    the Viewer, the state all of them are handed
import './math.js';
import './vitrine/loader.js';
import './vitrine/gltf.js';
import './vitrine/program.js';
import './vitrine/textures.js';
import './vitrine/batch.js';
import './vitrine/geometry.js';
import './vitrine/camera.js';
import './vitrine/drawlist.js';
import './vitrine/render.js';
import './vitrine/picking.js';
import './vitrine/controls.js';

export { VitrineError, NO_WEBGL2 } from './vitrine/loader.js';
export { Model } from './vitrine/model.js';
export { Viewer } from './vitrine/viewer.js';
