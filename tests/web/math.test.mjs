// web/math.js: column-major matrices as WebGL takes them, quaternions [x, y, z, w]. Each check
// compares against a value worked out another way (by hand, or by a second route through
// the functions), never against what the function printed once.
import test from 'node:test';
import assert from 'node:assert/strict';
import * as M from '../../web/math.js';

const close = (a, b, eps = 1e-9) => {
  assert.equal(a.length, b.length);
  a.forEach((x, i) => assert.ok(Math.abs(x - b[i]) <= eps, `[${i}] ${x} != ${b[i]} (${a} vs ${b})`));
};
const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];

test('multiply is column-major: translation then scaling moves the scaled point', () => {
  const m = M.multiply(M.translation(1, 2, 3), M.scaling(2, 3, 4));
  close(M.transformPoint(m, [1, 1, 1]), [3, 5, 7]); // scale first, then move
  const n = M.multiply(M.scaling(2, 3, 4), M.translation(1, 2, 3));
  close(M.transformPoint(n, [1, 1, 1]), [4, 9, 16]); // move first, then scale
  close(M.multiply(IDENTITY, m), m);
});

test('multiply is associative', () => {
  const a = M.compose([1, -2, 0.5], M.quatAxisAngle([1, 2, 3], 0.7), [2, 1, 0.5]);
  const b = M.perspective(1, 1.5, 0.1, 10), c = M.fromQuat(M.quatAxisAngle([0, 1, 0], -1.1));
  close(M.multiply(M.multiply(a, b), c), M.multiply(a, M.multiply(b, c)), 1e-9);
});

test('a quarter turn about Z takes X to Y; about Y takes Z to X', () => {
  close(M.transformPoint(M.fromQuat(M.quatAxisAngle([0, 0, 1], Math.PI / 2)), [1, 0, 0]), [0, 1, 0]);
  close(M.transformPoint(M.fromQuat(M.quatAxisAngle([0, 2, 0], Math.PI / 2)), [0, 0, 1]), [1, 0, 0]);
});

test('quatMultiply(a, b) rotates by b, then a', () => {
  const a = M.quatAxisAngle([1, 0, 0], 0.4), b = M.quatAxisAngle([0, 1, 1], 1.3);
  const p = [0.3, -1, 2];
  close(M.transformPoint(M.fromQuat(M.quatMultiply(a, b)), p),
        M.transformPoint(M.fromQuat(a), M.transformPoint(M.fromQuat(b), p)));
});

test('quatFromEuler turns about X, then Y, then Z (the 2012 rotate)', () => {
  const q = M.quatFromEuler(90, 90, 0);
  // X first: Y goes to Z; then Y: Z goes to X.
  close(M.transformPoint(M.fromQuat(q), [0, 1, 0]), [1, 0, 0]);
  const r = M.quatFromEuler(10, 20, 30), p = [1, 2, 3];
  const stepwise = [[1, 0, 0, 10], [0, 1, 0, 20], [0, 0, 1, 30]]
    .reduce((x, [ax, ay, az, deg]) => M.transformPoint(M.fromQuat(M.quatAxisAngle([ax, ay, az], deg * M.DEG)), x), p);
  close(M.transformPoint(M.fromQuat(r), p), stepwise);
});

test('quatNormalize gives unit length; the zero quaternion stays finite', () => {
  const q = M.quatNormalize([1, 2, 3, 4]);
  assert.ok(Math.abs(Math.hypot(...q) - 1) < 1e-12);
  close(q.map((x) => x * Math.sqrt(30)), [1, 2, 3, 4]);
  assert.ok(M.quatNormalize([0, 0, 0, 0]).every(Number.isFinite));
});

test('compose is T * R * S, as a glTF node', () => {
  const t = [1, 2, 3], q = M.quatAxisAngle([0, 0, 1], Math.PI / 2), s = [2, 2, 2];
  // (1, 0, 0) scaled to (2, 0, 0), turned to (0, 2, 0), moved to (1, 4, 3).
  close(M.transformPoint(M.compose(t, q, s), [1, 0, 0]), [1, 4, 3]);
});

test('perspective maps the near plane to depth -1 and the far plane to +1', () => {
  const p = M.perspective(60 * M.DEG, 2, 0.5, 20);
  close([M.transformPoint(p, [0, 0, -0.5])[2], M.transformPoint(p, [0, 0, -20])[2]], [-1, 1]);
  // The top edge of the field of view at depth 3 maps to y = 1, the right edge (aspect 2) to x = 1.
  const y = 3 * Math.tan(30 * M.DEG);
  close(M.transformPoint(p, [2 * y, y, -3]).slice(0, 2), [1, 1]);
});

test('determinant3 is negative exactly when the matrix mirrors', () => {
  assert.ok(M.determinant3(M.scaling(2, 3, 4)) > 0);
  assert.ok(Math.abs(M.determinant3(M.scaling(2, 3, 4)) - 24) < 1e-12);
  assert.ok(M.determinant3(M.scaling(-1, 1, 1)) < 0);
  assert.ok(M.determinant3(M.compose([5, 5, 5], M.quatAxisAngle([1, 1, 0], 2), [1, -2, 1])) < 0);
});

test('normalMatrix keeps normals perpendicular to the surface under any transform', () => {
  for (const s of [[1, 3, 0.5], [-2, 1, 1]]) {
    const m = M.compose([1, 2, 3], M.quatAxisAngle([1, 2, -1], 0.9), s);
    const n = M.normalMatrix(m);
    // A plane's tangents t1, t2 and normal t1 x t2, in object space.
    const t1 = [1, 0.5, 0], t2 = [0, 1, 2], normal = M.cross(t1, t2);
    const lin = (v) => M.sub(M.transformPoint(m, v), M.transformPoint(m, [0, 0, 0]));
    const nn = [0, 1, 2].map((r) => n[r] * normal[0] + n[3 + r] * normal[1] + n[6 + r] * normal[2]);
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    assert.ok(Math.abs(dot(nn, lin(t1))) < 1e-9 && Math.abs(dot(nn, lin(t2))) < 1e-9);
    // and it points out the same side: the transformed t1 x t2, as the winding the GPU sees.
    const seen = M.cross(lin(t1), lin(t2)), sign = M.determinant3(m) < 0 ? -1 : 1;
    assert.ok(dot(nn, seen) * sign > 0);
  }
});

test('normalize, length, sub, cross', () => {
  close(M.normalize([3, 0, 4]), [0.6, 0, 0.8]);
  close(M.normalize([0, 0, 0]), [0, 0, 0]);
  assert.equal(M.length([2, 3, 6]), 7);
  close(M.sub([5, 5, 5], [1, 2, 3]), [4, 3, 2]);
  close(M.cross([1, 0, 0], [0, 1, 0]), [0, 0, 1]);
  close(M.cross([0, 1, 0], [1, 0, 0]), [0, 0, -1]);
});
