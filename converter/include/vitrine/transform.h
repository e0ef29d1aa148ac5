/*
 * libvitrine's transforms: Euler angles, quaternions and 4x4 matrices, the one copy the daemon
 * uses (boards, scene composition, the thumbnail renderer) and the C twin of web/math.js, so a
 * scene turns the same on the server as in the viewer.
 *
 *     double q[4], m[16], p[3];
 *     vt_quat_from_euler(q, (const double[3]){0, 90, 0});    // degrees: X, then Y, then Z
 *     vt_mat4_compose(m, (const double[3]){1, 0, 0}, q,      // T * R * S, as a glTF node
 *                     (const double[3]){2, 2, 2});
 *     vt_mat4_transform_point(p, m, (const double[3]){1, 0, 0}); // (1, 0, -2)
 *
 * Conventions, stated once for every function here:
 * - Right-handed, Y up (glTF's frame); angles turn counter-clockwise looking down the axis
 *   from its positive end.
 * - A matrix is 16 doubles, column-major as glTF and WebGL store them: element (row r,
 *   column c) is m[c * 4 + r], the translation is m[12], m[13], m[14]. Matrices act on column
 *   vectors, so vt_mat4_multiply(o, a, b) is "b first, then a".
 * - A quaternion is 4 doubles (x, y, z, w), w the scalar part, as glTF's node.rotation.
 *   Rotations are unit quaternions; nothing here normalizes unless it says so.
 * - Euler angles are degrees (x, y, z) applied X first, then Y, then Z, each about the fixed
 *   scene axes: q = qz * qy * qx, as the viewer's model.setRotation(x, y, z) and a scene
 *   instance's "rotation" do.
 *
 * Every output may be the same array as an input (results are built aside, then copied).
 * Nothing allocates, fails, prints or keeps state: any function may be called from any thread.
 *
 * web/math.js has the same functions under its own names (the JS name after each one here);
 * tests/web/transform_agree.test.mjs checks that both compute the same values. Where the two
 * round differently the C side is the one the daemon has always computed, bit for bit.
 */
#ifndef VITRINE_TRANSFORM_H
#define VITRINE_TRANSFORM_H

#ifdef __cplusplus
extern "C" {
#endif

/* ---- quaternions ---------------------------------------------------------------------------- */

/* o = a * b: b's turn first, then a's (quatMultiply). */
void vt_quat_multiply(double o[4], const double a[4], const double b[4]);

/* q = a turn of `degrees` about scene axis 0 (X), 1 (Y) or 2 (Z); axis outside 0..2 gives the
 * identity (quatAxisDegrees). */
void vt_quat_from_axis_degrees(double q[4], int axis, double degrees);

/* q = a turn of `radians` about `axis`, which need not be of unit length; a zero axis turns
 * nothing but still gives w = cos(radians / 2) (quatAxisAngle). */
void vt_quat_from_axis_angle(double q[4], const double axis[3], double radians);

/* q = the Euler turn e (degrees, X then Y then Z, see above) (quatFromEuler). */
void vt_quat_from_euler(double q[4], const double e[3]);

/* o = q divided by its length; a zero q stays zero (quatNormalize). */
void vt_quat_normalize(double o[4], const double q[4]);

/* o = v turned by the unit quaternion q: q (v, 0) q* (quatRotate). */
void vt_quat_rotate(double o[3], const double q[4], const double v[3]);

/* ---- matrices ------------------------------------------------------------------------------- */

/* m = the identity (identity). */
void vt_mat4_identity(double m[16]);

/* o = a * b (multiply). */
void vt_mat4_multiply(double o[16], const double a[16], const double b[16]);

/* m = the rotation of the unit quaternion q (fromQuat). */
void vt_mat4_from_quat(double m[16], const double q[4]);

/* m = T(t) * R(q) * S(s): a glTF node's translation, rotation (unit q) and scale, scale first
 * (compose). */
void vt_mat4_compose(double m[16], const double t[3], const double q[4], const double s[3]);

/* m = the perspective projection WebGL and glTF cameras use: vertical field of view fovy
 * (radians), width / height aspect, near and far above 0, depth to [-1, 1] (perspective). */
void vt_mat4_perspective(double m[16], double fovy, double aspect, double near, double far);

/* o = m p for the point p (w = 1). m must be affine (bottom row 0 0 0 1): there is no
 * perspective divide (transformPoint divides, by 1 for such an m). */
void vt_mat4_transform_point(double o[3], const double m[16], const double p[3]);

/* o = m's upper 3x3 times the direction d (w = 0: translation ignored) (transformDirection). */
void vt_mat4_transform_direction(double o[3], const double m[16], const double d[3]);

/* The determinant of m's upper 3x3: negative when m mirrors (determinant3). */
double vt_mat4_determinant3(const double m[16]);

/* n = the 3x3 that normals go by under m (column-major 3x3): the inverse transpose of m's upper
 * 3x3 up to a positive factor, i.e. its cofactor matrix, negated when m mirrors. Directions
 * through n need normalizing; a singular m gives zeros (normalMatrix). */
void vt_mat4_normal_matrix(double n[9], const double m[16]);

#ifdef __cplusplus
}
#endif

#endif
