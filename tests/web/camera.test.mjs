// web/vitrine/camera.js: the camera as numbers. Points are projected through viewMatrix and
// projection as the shaders do, and the results checked against what the 2012 API promises:
// framing fits the scene, pan moves by pixels, zoom keeps the point under the cursor.
import test from 'node:test';
import assert from 'node:assert/strict';
import * as M from '../../web/math.js';
import { FOV, defaultRotation, framing, panOffset, projection, sceneBounds, viewMatrix,
         zoomOffset } from '../../web/vitrine/camera.js';
import { canvasPixel } from '../../web/vitrine/picking.js';

const close = (a, b, eps = 1e-9) => {
  assert.equal(a.length, b.length);
  a.forEach((x, i) => assert.ok(Math.abs(x - b[i]) <= eps, `[${i}] ${x} != ${b[i]} (${a} vs ${b})`));
};
const camera = (o = {}) => ({ rotation: [0, 0, 0, 1], translation: [0, 0, -10], scale: [1, 1, 1],
                              pivot: [0, 0, 0], ...o });
// A scene point in CSS pixels of a w x h canvas, through the camera.
function screen(cam, radius, w, h, p) {
  const clip = M.transformPoint(M.multiply(projection(cam, radius, w, h), viewMatrix(cam)), p);
  return [(clip[0] + 1) / 2 * w, (1 - clip[1]) / 2 * h, clip[2]];
}

test('viewMatrix: the pivot is seen at the translation; scale and rotation turn about it', () => {
  const cam = camera({ pivot: [1, 2, 3], translation: [0.5, 0, -7], scale: [2, 2, 2],
                       rotation: M.quatAxisAngle([0, 1, 0], Math.PI / 2) });
  close(M.transformPoint(viewMatrix(cam), [1, 2, 3]), [0.5, 0, -7]);
  // One unit along x from the pivot: scaled to 2, turned a quarter about Y (x to -z).
  close(M.transformPoint(viewMatrix(cam), [2, 2, 3]), [0.5, 0, -9]);
});

test('defaultRotation: 25 degrees down after 35 to the left', () => {
  const q = defaultRotation(), p = [0, 0, 1];
  const stepwise = M.transformPoint(M.fromQuat(M.quatAxisAngle([1, 0, 0], 25 * M.DEG)),
                                    M.transformPoint(M.fromQuat(M.quatAxisAngle([0, 1, 0], -35 * M.DEG)), p));
  close(M.transformPoint(M.fromQuat(q), p), stepwise);
});

test('sceneBounds: visible models only, through their matrices; a unit box when none shows', () => {
  const model = (min, max, m, visible = true) => ({ visible, bounds: { min, max }, matrix: () => m });
  const b = sceneBounds([model([0, 0, 0], [1, 1, 1], M.translation(5, 0, 0)),
                         model([-1, -1, -1], [1, 1, 1], M.scaling(2, 1, 1)),
                         model([0, 0, 0], [1, 1, 1], M.translation(100, 0, 0), false)]);
  assert.deepEqual(b, { min: [-2, -1, -1], max: [6, 1, 1] });
  assert.deepEqual(sceneBounds([]), { min: [-1, -1, -1], max: [1, 1, 1] });
});

test('framing: the bounding sphere just fits the narrower field of view, with 5% to spare', () => {
  for (const [w, h] of [[800, 600], [300, 900]]) {
    const f = framing({ min: [1, 1, 1], max: [3, 5, 5] }, w / h); // centre (2, 3, 3), radius 3
    close(f.pivot, [2, 3, 3]);
    close([f.radius], [3]);
    const cam = camera({ pivot: f.pivot, translation: [0, 0, -f.distance] });
    // The sphere's silhouette seen from distance d has half-angle asin(r / d): it spans
    // 1/1.05 of the narrower half field of view's sine, so the edge lands within the canvas.
    const halfV = FOV / 2, halfH = Math.atan(Math.tan(halfV) * w / h), half = Math.min(halfV, halfH);
    close([Math.sin(half) / (f.radius / f.distance)], [1.05]);
    // The sphere's points at the narrow side's edge of the view cone stay inside the canvas.
    const a = Math.asin(f.radius / f.distance), dir = w < h ? [1, 0] : [0, 1];
    const edge = [dir[0] * Math.tan(a) * f.distance, dir[1] * Math.tan(a) * f.distance, 0];
    const s = screen(cam, f.radius, w, h, M.transformPoint(M.translation(...f.pivot), edge));
    assert.ok(s[0] >= 0 && s[0] <= w && s[1] >= 0 && s[1] <= h, `${s} in ${w}x${h}`);
  }
  assert.ok(framing({ min: [0, 0, 0], max: [0, 0, 0] }, 1).radius > 0);
});

test('projection: near and far enclose the scene sphere (scaled); the pivot lands mid-canvas', () => {
  const cam = camera({ translation: [0, 0, -10], scale: [1, -3, 1] });
  const s = screen(cam, 2, 800, 600, [0, 0, 0]);
  close(s.slice(0, 2), [400, 300]);
  // Radius 2 scaled by 3: the sphere spans depth 4..16; both ends within the clip range.
  for (const z of [-6 + 1e-6, 6 - 1e-6]) {
    const d = screen(cam, 2, 800, 600, [0, 0, z / 1])[2];
    assert.ok(d > -1 && d < 1, `depth ${d}`);
  }
});

test('projection narrowed to a pixel: that pixel\'s centre maps to the middle of the 1 x 1 target', () => {
  const cam = camera(), W = 640, H = 480, pixel = [100, 400];
  // The scene point seen at the pixel's centre, at the pivot's depth (GL rows from the bottom).
  const t = Math.tan(FOV / 2), x = ((pixel[0] + 0.5) / W * 2 - 1) * t * W / H * 10;
  const y = ((pixel[1] + 0.5) / H * 2 - 1) * t * 10;
  const clip = M.transformPoint(M.multiply(projection(cam, 1, W, H, pixel), viewMatrix(cam)), [x, y, 0]);
  close(clip.slice(0, 2), [0, 0], 1e-6);
  // A pixel away, it is outside the target.
  const next = M.transformPoint(M.multiply(projection(cam, 1, W, H, [pixel[0] + 1, pixel[1]]), viewMatrix(cam)), [x, y, 0]);
  assert.ok(Math.abs(next[0]) > 1);
});

test('panOffset: the pivot moves by the pixels dragged', () => {
  const cam = camera({ translation: [0, 0, -8] }), w = 800, h = 600;
  const before = screen(cam, 1, w, h, [0, 0, 0]);
  const t = panOffset(cam, 30, -20, h);
  const moved = { ...cam, translation: M.sub(cam.translation, t.map((x) => -x)) };
  close(screen(moved, 1, w, h, [0, 0, 0]).slice(0, 2), [before[0] + 30, before[1] - 20], 1e-6);
});

test('zoomOffset: the point under the cursor stays under it', () => {
  const cam = camera({ translation: [0.5, -0.2, -6] }), w = 800, h = 600, cursor = [620, 140];
  // The scene point under the cursor at the pivot's depth (view z = -6).
  const t = Math.tan(FOV / 2);
  const ray = [(2 * cursor[0] / w - 1) * t * (w / h), (1 - 2 * cursor[1] / h) * t, -1];
  const view = ray.map((c) => c * 6), p = M.sub(view, cam.translation);
  close(screen(cam, 1, w, h, p).slice(0, 2), cursor, 1e-6);
  for (const f of [1.2, 1 / 1.2, 3]) {
    const o = zoomOffset(cam, cursor[0], cursor[1], f, w, h);
    const zoomed = { ...cam, translation: cam.translation.map((x, i) => x + o[i]) };
    close(screen(zoomed, 1, w, h, p).slice(0, 2), cursor, 1e-6);
    // and the scene is f times nearer along that ray.
    close([M.length(M.transformPoint(viewMatrix(zoomed), p)) * f], [M.length(view)], 1e-9);
  }
});

test('canvasPixel: client coordinates to GL pixels (rows from the bottom), null outside', () => {
  const rect = { left: 10, top: 20, width: 400, height: 300 }; // CSS pixels, canvas 800 x 600
  assert.deepEqual(canvasPixel(rect, 800, 600, 10, 20), [0, 599]);
  assert.deepEqual(canvasPixel(rect, 800, 600, 209.9, 169.9), [399, 300]);
  assert.equal(canvasPixel(rect, 800, 600, 410, 100), null);
  assert.equal(canvasPixel(rect, 800, 600, 100, 19), null);
});
