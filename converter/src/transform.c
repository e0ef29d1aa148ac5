/* Transforms (vitrine/transform.h). Each function keeps the operation order of the copy it
 * replaces (server/board.c, server/scene_compose.c, server/render/render.c), so their results
 * stay bit for bit what they were; web/math.js rounds a few of them differently (see the
 * header), never by more than a few units in the last place. */
#define _GNU_SOURCE /* M_PI */
#include "vitrine/transform.h"

#include <math.h>
#include <string.h>

void vt_quat_multiply(double o[4], const double a[4], const double b[4])
{
    double r[4] = {a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
                   a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
                   a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
                   a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]};
    memcpy(o, r, sizeof r);
}

void vt_quat_from_axis_degrees(double q[4], int axis, double degrees)
{
    double h = degrees * M_PI / 360;
    q[0] = q[1] = q[2] = 0;
    q[3] = 1;
    if (axis < 0 || axis > 2)
        return;
    q[axis] = sin(h);
    q[3] = cos(h);
}

void vt_quat_from_axis_angle(double q[4], const double axis[3], double radians)
{
    double len = hypot(hypot(axis[0], axis[1]), axis[2]);
    double s = sin(radians / 2) / (len != 0 ? len : 1);
    q[0] = axis[0] * s, q[1] = axis[1] * s, q[2] = axis[2] * s;
    q[3] = cos(radians / 2);
}

void vt_quat_from_euler(double q[4], const double e[3])
{
    double qx[4], qy[4], qz[4], a[4];
    vt_quat_from_axis_degrees(qx, 0, e[0]);
    vt_quat_from_axis_degrees(qy, 1, e[1]);
    vt_quat_from_axis_degrees(qz, 2, e[2]);
    vt_quat_multiply(a, qy, qx);
    vt_quat_multiply(q, qz, a);
}

void vt_quat_normalize(double o[4], const double q[4])
{
    double l = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (l == 0)
        l = 1;
    for (int i = 0; i < 4; i++)
        o[i] = q[i] / l;
}

void vt_quat_rotate(double o[3], const double q[4], const double v[3])
{
    double p[4] = {v[0], v[1], v[2], 0}, conj[4] = {-q[0], -q[1], -q[2], q[3]}, t[4], r[4];
    vt_quat_multiply(t, q, p);
    vt_quat_multiply(r, t, conj);
    o[0] = r[0], o[1] = r[1], o[2] = r[2];
}

void vt_mat4_identity(double m[16])
{
    memset(m, 0, 16 * sizeof *m);
    m[0] = m[5] = m[10] = m[15] = 1;
}

void vt_mat4_multiply(double o[16], const double a[16], const double b[16])
{
    double r[16];
    for (int c = 0; c < 4; c++)
        for (int i = 0; i < 4; i++)
            r[c * 4 + i] = a[i] * b[c * 4] + a[4 + i] * b[c * 4 + 1] + a[8 + i] * b[c * 4 + 2] +
                           a[12 + i] * b[c * 4 + 3];
    memcpy(o, r, sizeof r);
}

void vt_mat4_compose(double m[16], const double t[3], const double q[4], const double s[3])
{
    double x = q[0], y = q[1], z = q[2], w = q[3];
    double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w),     2 * (x * z - y * w),
                   2 * (x * y - z * w),     1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
                   2 * (x * z + y * w),     2 * (y * z - x * w),     1 - 2 * (x * x + y * y)};
    double tt[3] = {t[0], t[1], t[2]}, ss[3] = {s[0], s[1], s[2]}; /* m may alias t or s */
    vt_mat4_identity(m);
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < 3; i++)
            m[c * 4 + i] = r[c * 3 + i] * ss[c];
    m[12] = tt[0], m[13] = tt[1], m[14] = tt[2];
}

void vt_mat4_from_quat(double m[16], const double q[4])
{
    static const double zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
    vt_mat4_compose(m, zero, q, one);
}

void vt_mat4_perspective(double m[16], double fovy, double aspect, double near, double far)
{
    double f = 1 / tan(fovy / 2);
    memset(m, 0, 16 * sizeof *m);
    m[0] = f / aspect;
    m[5] = f;
    m[10] = (far + near) / (near - far);
    m[11] = -1;
    m[14] = 2 * far * near / (near - far);
}

void vt_mat4_transform_point(double o[3], const double m[16], const double p[3])
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = m[i] * p[0] + m[4 + i] * p[1] + m[8 + i] * p[2] + m[12 + i];
    memcpy(o, r, sizeof r);
}

void vt_mat4_transform_direction(double o[3], const double m[16], const double d[3])
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = m[i] * d[0] + m[4 + i] * d[1] + m[8 + i] * d[2];
    memcpy(o, r, sizeof r);
}

double vt_mat4_determinant3(const double m[16])
{
    return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) +
           m[8] * (m[1] * m[6] - m[5] * m[2]);
}

static void cross(double *o, const double *a, const double *b)
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

void vt_mat4_normal_matrix(double n[9], const double m[16])
{
    const double *a = m, *b = m + 4, *c = m + 8;
    double r[9], sign = vt_mat4_determinant3(m) < 0 ? -1 : 1;
    cross(r, b, c);
    cross(r + 3, c, a);
    cross(r + 6, a, b);
    for (int i = 0; i < 9; i++)
        n[i] = r[i] * sign;
}
