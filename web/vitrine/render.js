// vitrine/render.js: one frame of the draw list (drawlist.js) with the mesh program: opaque
// items sorted by material, then blended ones back to front without writing depth. The
// functions take the viewer (its gl, programs, camera, lights and list) as their state;
// picking.js draws with the same setMaterial and drawItem.
import * as M from '../math.js';
import { projection, viewMatrix } from './camera.js';
import { bindInstances } from './drawlist.js';

// The camera's uniforms of a program (its locations u); returns the view matrix. With a pixel
// [x, y] (of the canvas), the projection is narrowed to that one pixel, drawn into a 1 x 1
// target (picking.js).
export function cameraUniforms(v, u, pixel = null) {
  const gl = v.gl, view = viewMatrix(v.camera);
  const proj = projection(v.camera, v.radius, v.canvas.width, v.canvas.height, pixel);
  gl.uniformMatrix4fv(u.u_projection, false, proj);
  gl.uniformMatrix4fv(u.u_view, false, view);
  gl.uniformMatrix3fv(u.u_view_normal, false, M.normalMatrix(view));
  gl.uniform1i(u.u_instances, 1);
  return view;
}

export function setMaterial(gl, item, u) {
  const m = item.material;
  gl.uniform4fv(u.u_diffuse, m.diffuse);
  gl.uniform3fv(u.u_specular, m.specular);
  gl.uniform1f(u.u_shininess, m.shininess);
  gl.uniform3fv(u.u_emissive, m.emissive);
  gl.uniform1f(u.u_alpha_cutoff, m.cutoff);
  gl.uniformMatrix3fv(u.u_uv_transform, false, m.uv);
  const t = item.prim.hasUV ? item.texture : null;
  gl.uniform1i(u.u_has_texture, t ? 1 : 0);
  gl.bindTexture(gl.TEXTURE_2D, t ? t.tex : null);
  gl.bindSampler(0, t ? t.sampler : null);
  if (m.doubleSided) gl.disable(gl.CULL_FACE);
  else gl.enable(gl.CULL_FACE);
}

// One draw call for an item: its batch as a plain draw, else its primitive instanced. Counted
// in v.drawCalls.
export function drawItem(v, item, u) {
  const gl = v.gl, p = item.prim, b = item.batch;
  gl.bindVertexArray(b ? b.vao : p.vao);
  if (!p.hasColors) gl.vertexAttrib4f(3, 1, 1, 1, 1);
  gl.uniform1i(u.u_has_normals, p.hasNormals ? 1 : 0);
  gl.uniform1i(u.u_instance_base, item.base);
  gl.uniform1i(u.u_batch_vertices, b ? p.vertices : 0);
  if (b && b.indexType) gl.drawElements(p.mode, p.count * item.count, b.indexType, 0);
  else if (b) gl.drawArrays(p.mode, 0, p.vertices * item.count);
  else if (p.indexType) gl.drawElementsInstanced(p.mode, p.count, p.indexType, p.indexOffset, item.count);
  else gl.drawArraysInstanced(p.mode, 0, p.count, item.count);
  v.drawCalls++;
}

// The frame: v.drawList (built) drawn into the canvas, which is sized already.
export function drawFrame(v) {
  const gl = v.gl, list = v.drawList;
  bindInstances(gl, v.instanceTexture, list);
  gl.viewport(0, 0, v.canvas.width, v.canvas.height);
  const bg = v.background;
  gl.clearColor(bg[0], bg[1], bg[2], 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  gl.useProgram(v.program);
  const u = v.uniforms;
  const view = cameraUniforms(v, u);
  gl.uniform1i(u.u_lighting, v.lighting ? 1 : 0);
  gl.uniform3fv(u.u_ambient_light, v.ambient);
  gl.uniform3fv(u.u_light_color, v.light.color);
  gl.uniform3fv(u.u_light_direction, M.normalize(v.light.direction));
  gl.uniform1f(u.u_point_size, Math.max(2, window.devicePixelRatio || 1) * 2);
  gl.uniform1i(u.u_texture, 0);
  v.drawCalls = 0;
  let lastMaterial = null, lastTexture = null, lastFront = gl.CCW;
  const viewMirrored = M.determinant3(view) < 0;
  gl.frontFace(gl.CCW);
  const draw = (item) => {
    if (item.material !== lastMaterial || item.texture !== lastTexture) setMaterial(gl, item, u);
    lastMaterial = item.material;
    lastTexture = item.texture;
    const front = item.mirrored !== viewMirrored ? gl.CW : gl.CCW;
    if (front !== lastFront) gl.frontFace(front);
    lastFront = front;
    drawItem(v, item, u);
  };
  gl.disable(gl.BLEND);
  gl.depthMask(true);
  list.opaque.forEach(draw);
  if (list.blend.length) {
    // Back to front in view space, after everything opaque, without writing depth.
    const sorted = list.blend.map((i) => [M.transformPoint(view, i.center)[2], i])
      .sort((a, b) => a[0] - b[0]).map(([, i]) => i);
    gl.enable(gl.BLEND);
    gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    gl.depthMask(false);
    lastMaterial = null;
    sorted.forEach(draw);
    gl.depthMask(true);
  }
  gl.bindVertexArray(null);
}
