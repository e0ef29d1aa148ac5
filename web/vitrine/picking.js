// vitrine/picking.js: which model's triangles are under a point. The scene is drawn again into
// a 1 x 1 offscreen target, the projection narrowed to that one pixel (camera.js projection),
// each instance in a colour of its own (shaders/pick.frag: its index + 1), and the pixel read
// back. Hidden models and ones set unpickable (setPickable(false): a board's labels) are left
// out, so a click goes through them to what is behind.
import * as M from '../math.js';
import { bindInstances } from './drawlist.js';
import { cameraUniforms, drawItem, setMaterial } from './render.js';

// The 1 x 1 target: a colour and a depth renderbuffer.
function pickTarget(gl) {
  const t = { fb: gl.createFramebuffer(), rb: [gl.createRenderbuffer(), gl.createRenderbuffer()] };
  gl.bindFramebuffer(gl.FRAMEBUFFER, t.fb);
  [[gl.RGBA8, gl.COLOR_ATTACHMENT0], [gl.DEPTH_COMPONENT24, gl.DEPTH_ATTACHMENT]].forEach(([f, at], i) => {
    gl.bindRenderbuffer(gl.RENDERBUFFER, t.rb[i]);
    gl.renderbufferStorage(gl.RENDERBUFFER, f, 1, 1);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, at, gl.RENDERBUFFER, t.rb[i]);
  });
  gl.bindRenderbuffer(gl.RENDERBUFFER, null);
  return t;
}

// The pixel of a W x H canvas under client coordinates, for its bounding rect (GL's rows count
// from the bottom); null outside the canvas.
export function canvasPixel(rect, W, H, clientX, clientY) {
  const x = Math.floor(((clientX - rect.left) / rect.width) * W);
  const y = H - 1 - Math.floor(((clientY - rect.top) / rect.height) * H);
  return x < 0 || y < 0 || x >= W || y >= H ? null : [x, y];
}

// The model whose triangles are nearest under (clientX, clientY), or null (viewer.pick).
export function pick(v, clientX, clientY) {
  const gl = v.gl, rect = v.canvas.getBoundingClientRect();
  if (!rect.width || !rect.height || v.lost || v.restoring || !v.pickProgram ||
      gl.isContextLost()) return null;
  v.resize();
  const W = v.canvas.width, H = v.canvas.height;
  const pixel = canvasPixel(rect, W, H, clientX, clientY);
  if (!pixel) return null;
  if (!v.drawList) v.buildDrawList();
  const list = v.drawList;
  if (!v.pickTarget) v.pickTarget = pickTarget(gl); // made at the first pick (and after a lost context)
  gl.bindFramebuffer(gl.FRAMEBUFFER, v.pickTarget.fb);
  gl.viewport(0, 0, 1, 1);
  gl.clearColor(0, 0, 0, 0);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  gl.disable(gl.BLEND);
  gl.depthMask(true);
  gl.useProgram(v.pickProgram);
  const u = v.pickUniforms;
  const view = cameraUniforms(v, u, pixel);
  gl.uniform1f(u.u_point_size, Math.max(2, window.devicePixelRatio || 1) * 2);
  gl.uniform1i(u.u_texture, 0);
  bindInstances(gl, v.instanceTexture, list); // moved since the last frame: where they are now
  const viewMirrored = M.determinant3(view) < 0, calls = v.drawCalls;
  for (const item of [...list.opaque, ...list.blend]) {
    if (!item.pickable) continue;
    setMaterial(gl, item, u); // (pick.frag reads the diffuse, cutoff and texture of it)
    gl.frontFace(item.mirrored !== viewMirrored ? gl.CW : gl.CCW);
    drawItem(v, item, u);
  }
  v.drawCalls = calls; // a pick is not a frame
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
