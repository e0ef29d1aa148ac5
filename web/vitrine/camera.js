// vitrine/camera.js: the camera as numbers. The viewer's camera is {rotation (a unit
// quaternion), translation, scale, pivot}: a scene point p is seen at
// T(translation) R(rotation) S(scale) (p - pivot), then projected with a 45 degree vertical
// field of view. Pure functions of that state and the canvas size (no GL, no DOM), checked by
// tests/web/camera.test.mjs; the Viewer (viewer.js) holds the state and calls them.
import * as M from '../math.js';

export const FOV = 45 * M.DEG;

// The rotation a viewer starts with (and reset() returns to) without a `rotation` option:
// 25 degrees down, 35 to the left.
export function defaultRotation() {
  return M.quatMultiply(M.quatAxisAngle([1, 0, 0], 25 * M.DEG), M.quatAxisAngle([0, 1, 0], -35 * M.DEG));
}

export function viewMatrix(camera) {
  const c = camera;
  return M.multiply(M.translation(...c.translation),
                    M.multiply(M.fromQuat(c.rotation),
                               M.multiply(M.scaling(...c.scale),
                                          M.translation(-c.pivot[0], -c.pivot[1], -c.pivot[2]))));
}

// The scene's bounds in scene space: the box around each visible model's bounds (its
// Geometry's) through its matrix; [-1, 1] on each axis where nothing is visible.
export function sceneBounds(models) {
  const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
  for (const m of models) {
    if (!m.visible) continue;
    M.growBox(min, max, m.matrix(), m.bounds.min, m.bounds.max);
  }
  return min[0] <= max[0] ? { min, max } : { min: [-1, -1, -1], max: [1, 1, 1] };
}

// What frame() sets for bounds on a canvas of that aspect (width / height): the pivot at
// their centre, the radius of their bounding sphere, and the distance that frames the sphere
// in the narrower of the two fields of view (the horizontal one on a canvas taller than
// wide), with 5% to spare, as the server's thumbnails do.
export function framing(bounds, aspect) {
  const b = bounds;
  const pivot = [0, 1, 2].map((i) => (b.min[i] + b.max[i]) / 2);
  const radius = Math.max(M.length(M.sub(b.max, b.min)) / 2, 1e-6);
  const half = aspect < 1 ? Math.atan(Math.tan(FOV / 2) * aspect) : FOV / 2;
  return { pivot, radius, distance: radius / Math.sin(half) * 1.05 };
}

// The projection for a W x H canvas, its near and far planes around the scene's sphere
// (radius, as framed, times the largest scale). With a pixel [x, y], it is narrowed to that one
// pixel (clip x' = W (x - cx w), y' likewise), for drawing it into a 1 x 1 target.
export function projection(camera, radius, W, H, pixel = null) {
  const dist = Math.max(M.length(camera.translation), 1e-6);
  const r = radius * Math.max(...camera.scale.map(Math.abs));
  const near = Math.max(dist - 2 * r, dist * 1e-3, 1e-6), far = dist + 2 * r;
  let proj = M.perspective(FOV, W / H, near, far);
  if (pixel) {
    const cx = (2 * (pixel[0] + 0.5)) / W - 1, cy = (2 * (pixel[1] + 0.5)) / H - 1;
    const narrow = [W, 0, 0, 0, 0, H, 0, 0, 0, 0, 1, 0, -cx * W, -cy * H, 0, 1];
    proj = M.multiply(narrow, proj);
  }
  return proj;
}

// The translation that moves the scene dx, dy CSS pixels on screen (of a canvas h CSS pixels
// high), at the pivot's depth.
export function panOffset(camera, dx, dy, h) {
  const perPixel = 2 * Math.abs(camera.translation[2]) * Math.tan(FOV / 2) / Math.max(h, 1);
  return [dx * perPixel, -dy * perPixel, 0];
}

// The translation that zooms by factor f toward the point under (x, y) CSS pixels of a w x h
// canvas: the scene moves along that point's ray, so the point stays under the cursor.
export function zoomOffset(camera, x, y, f, w, h) {
  w = Math.max(w, 1);
  h = Math.max(h, 1);
  const t = Math.tan(FOV / 2);
  const ray = [(2 * x / w - 1) * t * (w / h), (1 - 2 * y / h) * t, -1];
  const depth = -camera.translation[2];
  const p = ray.map((c) => c * depth);
  const k = 1 / f - 1;
  return [p[0] * k, p[1] * k, p[2] * k];
}
