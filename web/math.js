// Small vector math for the viewer: column-major 4x4 matrices (as WebGL takes them), unit
// quaternions [x, y, z, w], vectors as plain arrays.

export const DEG = Math.PI / 180;

export function multiply(a, b) {
  const o = new Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      o[c * 4 + r] = a[r] * b[c * 4] + a[4 + r] * b[c * 4 + 1] + a[8 + r] * b[c * 4 + 2] +
                     a[12 + r] * b[c * 4 + 3];
    }
  }
  return o;
}

export function translation(x, y, z) {
  return [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, x, y, z, 1];
}

export function scaling(x, y, z) {
  return [x, 0, 0, 0, 0, y, 0, 0, 0, 0, z, 0, 0, 0, 0, 1];
}

export function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
}

export function fromQuat(q) {
  const [x, y, z, w] = q;
  const x2 = x + x, y2 = y + y, z2 = z + z;
  const xx = x * x2, yx = y * x2, yy = y * y2, zx = z * x2, zy = z * y2, zz = z * z2;
  const wx = w * x2, wy = w * y2, wz = w * z2;
  return [1 - yy - zz, yx + wz, zx - wy, 0, yx - wz, 1 - xx - zz, zy + wx, 0,
          zx + wy, zy - wx, 1 - xx - yy, 0, 0, 0, 0, 1];
}

// The glTF node transform: translation * rotation * scale.
export function compose(t, q, s) {
  return multiply(translation(t[0], t[1], t[2]), multiply(fromQuat(q), scaling(s[0], s[1], s[2])));
}

export function transformPoint(m, p) {
  const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15] || 1;
  return [(m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12]) / w,
          (m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13]) / w,
          (m[2] * p[0] + m[6] * p[1] + m[10] * p[2] + m[14]) / w];
}

export function quatAxisAngle(axis, angle) {
  const len = Math.hypot(axis[0], axis[1], axis[2]) || 1;
  const s = Math.sin(angle / 2) / len;
  return [axis[0] * s, axis[1] * s, axis[2] * s, Math.cos(angle / 2)];
}

export function quatMultiply(a, b) {
  const [ax, ay, az, aw] = a, [bx, by, bz, bw] = b;
  return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
          aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz];
}

export function quatNormalize(q) {
  const l = Math.hypot(q[0], q[1], q[2], q[3]) || 1;
  return [q[0] / l, q[1] / l, q[2] / l, q[3] / l];
}

// Rotations about X, then Y, then Z (degrees), each about the fixed view axes: the 2012
// library's rotate(x, y, z).
export function quatFromEuler(x, y, z) {
  const qx = quatAxisAngle([1, 0, 0], x * DEG), qy = quatAxisAngle([0, 1, 0], y * DEG);
  const qz = quatAxisAngle([0, 0, 1], z * DEG);
  return quatMultiply(qz, quatMultiply(qy, qx));
}

export function sub(a, b) {
  return [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
}

export function length(a) {
  return Math.hypot(a[0], a[1], a[2]);
}

export function normalize(a) {
  const l = length(a) || 1;
  return [a[0] / l, a[1] / l, a[2] / l];
}

// The matrix normals go by for the 4x4 m: the inverse transpose of its upper 3x3, up to a
// positive factor (its cofactor matrix, negated when m mirrors), column-major 3x3.
export function normalMatrix(m) {
  const a = [m[0], m[1], m[2]], b = [m[4], m[5], m[6]], c = [m[8], m[9], m[10]];
  const sign = determinant3(m) < 0 ? -1 : 1;
  return [cross(b, c), cross(c, a), cross(a, b)].flat().map((x) => x * sign);
}

// The determinant of the 4x4 m's upper 3x3: negative when m mirrors.
export function determinant3(m) {
  return m[0] * (m[5] * m[10] - m[6] * m[9]) - m[4] * (m[1] * m[10] - m[2] * m[9]) +
         m[8] * (m[1] * m[6] - m[2] * m[5]);
}

export function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

// Grows the box [lo, hi] (arrays of 3, changed in place) to hold the box [min, max] through m:
// its 8 corners transformed.
export function growBox(lo, hi, m, min, max) {
  for (let c = 0; c < 8; c++) {
    const q = transformPoint(m, [c & 1 ? max[0] : min[0], c & 2 ? max[1] : min[1], c & 4 ? max[2] : min[2]]);
    for (let i = 0; i < 3; i++) {
      lo[i] = Math.min(lo[i], q[i]);
      hi[i] = Math.max(hi[i], q[i]);
    }
  }
}

// The twins of vitrine/transform.h's functions that math.js had no name for (the header lists
// both names; tests/web/transform_agree.test.mjs checks that the two agree).

export function identity() {
  return [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
}

// A turn of `degrees` about axis 0 (X), 1 (Y) or 2 (Z), as quatFromEuler makes each of its
// three; any other axis turns nothing.
export function quatAxisDegrees(axis, degrees) {
  if (!(axis >= 0 && axis <= 2)) return [0, 0, 0, 1];
  const u = [0, 0, 0];
  u[axis] = 1;
  return quatAxisAngle(u, degrees * DEG);
}

// v turned by the unit quaternion q: q (v, 0) q*.
export function quatRotate(q, v) {
  const r = quatMultiply(quatMultiply(q, [v[0], v[1], v[2], 0]), [-q[0], -q[1], -q[2], q[3]]);
  return [r[0], r[1], r[2]];
}

// The direction d under m: its upper 3x3 only (no translation, no divide).
export function transformDirection(m, d) {
  return [m[0] * d[0] + m[4] * d[1] + m[8] * d[2], m[1] * d[0] + m[5] * d[1] + m[9] * d[2],
          m[2] * d[0] + m[6] * d[1] + m[10] * d[2]];
}
