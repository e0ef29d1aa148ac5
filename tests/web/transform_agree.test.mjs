// web/math.js and libvitrine's vitrine/transform.h compute the same transforms: the C side's
// results for a fixed table of inputs (tests/unit/transform_dump, its path in
// VITRINE_TRANSFORM_DUMP: meson sets it) against math.js's twin of each function. The two
// round some operations differently (degrees to radians, the rotation matrix's terms: see the
// header), so they agree to 1e-12 relative, not bit for bit.
import test from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import * as M from '../../web/math.js';

const DUMP = process.env.VITRINE_TRANSFORM_DUMP;
const SKIP = DUMP ? false : 'VITRINE_TRANSFORM_DUMP is unset: run through meson (meson test --suite web)';

// Each C function's math.js twin, taking the dump's arguments.
const TWINS = {
  vt_quat_from_axis_degrees: (axis, deg) => M.quatAxisDegrees(axis, deg),
  vt_quat_from_axis_angle: (axis, rad) => M.quatAxisAngle(axis, rad),
  vt_quat_from_euler: (e) => M.quatFromEuler(e[0], e[1], e[2]),
  vt_quat_normalize: (q) => M.quatNormalize(q),
  vt_quat_multiply: (a, b) => M.quatMultiply(a, b),
  vt_quat_rotate: (q, v) => M.quatRotate(q, v),
  vt_mat4_identity: () => M.identity(),
  vt_mat4_multiply: (a, b) => M.multiply(a, b),
  vt_mat4_from_quat: (q) => M.fromQuat(q),
  vt_mat4_compose: (t, q, s) => M.compose(t, q, s),
  vt_mat4_perspective: (fovy, aspect, near, far) => M.perspective(fovy, aspect, near, far),
  vt_mat4_transform_point: (m, p) => M.transformPoint(m, p),
  vt_mat4_transform_direction: (m, d) => M.transformDirection(m, d),
  vt_mat4_determinant3: (m) => [M.determinant3(m)],
  vt_mat4_normal_matrix: (m) => M.normalMatrix(m),
};

// 1e-12 relative to the larger of the two. A value that should be 0 may come out as rounding
// noise on one side (1e-17, against an exact 0), so a difference under 1e-15 of the result's
// largest entry (or of 1) passes too: far below what a wrong sign, order or convention gives.
function agrees(c, js) {
  const scale = Math.max(1, ...c.map(Math.abs));
  return c.length === js.length &&
    c.every((x, i) => Math.abs(x - js[i]) <= 1e-12 * Math.max(Math.abs(x), Math.abs(js[i])) ||
      Math.abs(x - js[i]) <= 1e-15 * scale);
}

test('math.js computes what vitrine/transform.h computes', { skip: SKIP }, () => {
  const { cases } = JSON.parse(execFileSync(DUMP, { encoding: 'utf8', maxBuffer: 64 << 20 }));
  const seen = new Set();
  const bad = [];
  for (const { fn, args, out } of cases) {
    assert.ok(TWINS[fn], `no math.js twin named for ${fn}`);
    seen.add(fn);
    const js = TWINS[fn](...args);
    if (!agrees(out, js)) bad.push(`${fn}(${JSON.stringify(args)}):\n  C  ${out}\n  JS ${js}`);
  }
  assert.deepEqual([...seen].sort(), Object.keys(TWINS).sort(), 'every function has cases');
  assert.equal(bad.length, 0, `${bad.length} of ${cases.length} disagree:\n${bad.slice(0, 10).join('\n')}`);
});
