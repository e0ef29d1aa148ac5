/* Transforms (vitrine/transform.h): every expected value here is worked out by hand (a quarter
 * turn moves the unit vectors between axes, a scale's cofactors are products of the other two
 * factors) or by a second route through the functions (an Euler turn is its three axis turns). */
#include "unit_util.c"

#include "vitrine/transform.h"

#define EPS 1e-12

static void near3(const double *got, double x, double y, double z)
{
    const double want[3] = {x, y, z};
    for (int i = 0; i < 3; i++)
        if (fabs(got[i] - want[i]) > EPS)
            fail_msg("[%d] %.17g, want %.17g (got %g %g %g)", i, got[i], want[i], got[0], got[1],
                     got[2]);
}

static void near_n(const double *got, const double *want, int n)
{
    for (int i = 0; i < n; i++)
        if (fabs(got[i] - want[i]) > EPS)
            fail_msg("[%d] %.17g, want %.17g", i, got[i], want[i]);
}

static const double ex[3] = {1, 0, 0}, ey[3] = {0, 1, 0}, ez[3] = {0, 0, 1};

/* Rotates v by the quaternion and by its matrix: both must give (x, y, z). */
static void turns(const double *q, const double *v, double x, double y, double z)
{
    double o[3], m[16];
    vt_quat_rotate(o, q, v);
    near3(o, x, y, z);
    vt_mat4_from_quat(m, q);
    vt_mat4_transform_point(o, m, v);
    near3(o, x, y, z);
}

static void transform_quarter_turns_move_the_unit_vectors(void **state)
{
    (void)state;
    double q[4];
    vt_quat_from_axis_degrees(q, 0, 90); /* about X: Y to Z, Z to -Y */
    turns(q, ex, 1, 0, 0);
    turns(q, ey, 0, 0, 1);
    turns(q, ez, 0, -1, 0);
    vt_quat_from_axis_degrees(q, 1, 90); /* about Y: Z to X, X to -Z */
    turns(q, ex, 0, 0, -1);
    turns(q, ey, 0, 1, 0);
    turns(q, ez, 1, 0, 0);
    vt_quat_from_axis_degrees(q, 2, 90); /* about Z: X to Y, Y to -X */
    turns(q, ex, 0, 1, 0);
    turns(q, ey, -1, 0, 0);
    turns(q, ez, 0, 0, 1);
    vt_quat_from_axis_degrees(q, 2, 180);
    turns(q, ex, -1, 0, 0);
    vt_quat_from_axis_degrees(q, 0, -45);
    turns(q, ey, 0, sqrt(0.5), -sqrt(0.5));
    /* The same turns from the Euler form. */
    vt_quat_from_euler(q, (const double[3]){0, 90, 0});
    turns(q, ez, 1, 0, 0);
    vt_quat_from_euler(q, (const double[3]){0, 0, 90});
    turns(q, ex, 0, 1, 0);
}

static void transform_quaternion_is_x_y_z_w_and_half_angle(void **state)
{
    (void)state;
    double q[4], h = sqrt(0.5);
    vt_quat_from_axis_degrees(q, 1, 90);
    near_n(q, (const double[4]){0, h, 0, h}, 4);
    vt_quat_from_axis_degrees(q, 5, 90); /* no such axis: the identity */
    near_n(q, (const double[4]){0, 0, 0, 1}, 4);
    /* The axis need not be unit length; radians there, degrees here. */
    double r[4];
    vt_quat_from_axis_angle(r, (const double[3]){0, 2, 0}, M_PI / 2);
    near_n(r, (const double[4]){0, h, 0, h}, 4);
    vt_quat_from_axis_angle(r, (const double[3]){0, 0, 0}, 1);
    near_n(r, (const double[4]){0, 0, 0, cos(0.5)}, 4);
}

static void transform_euler_is_x_then_y_then_z(void **state)
{
    (void)state;
    const double e[3] = {30, -45, 100};
    double q[4], qx[4], qy[4], qz[4], a[4], b[4];
    vt_quat_from_euler(q, e);
    vt_quat_from_axis_degrees(qx, 0, e[0]);
    vt_quat_from_axis_degrees(qy, 1, e[1]);
    vt_quat_from_axis_degrees(qz, 2, e[2]);
    vt_quat_multiply(a, qy, qx);
    vt_quat_multiply(b, qz, a);
    near_n(q, b, 4);
    /* Turning a vector by it is turning it about X, then Y, then Z. */
    const double v[3] = {0.3, -1.2, 2.5};
    double o[3], s[3];
    vt_quat_rotate(o, q, v);
    vt_quat_rotate(s, qx, v);
    vt_quat_rotate(s, qy, s);
    vt_quat_rotate(s, qz, s);
    near3(o, s[0], s[1], s[2]);
    /* X then Y is not Y then X: (90, 90, 0) takes Y to Z (about X), Z to X (about Y). */
    vt_quat_from_euler(q, (const double[3]){90, 90, 0});
    turns(q, ey, 1, 0, 0);
}

static void transform_quat_multiply_applies_the_right_one_first(void **state)
{
    (void)state;
    double qx[4], qz[4], q[4];
    vt_quat_from_axis_degrees(qx, 0, 90);
    vt_quat_from_axis_degrees(qz, 2, 90);
    vt_quat_multiply(q, qz, qx); /* X first: Y to Z, then Z stays */
    turns(q, ey, 0, 0, 1);
    vt_quat_multiply(q, qx, qz); /* Z first: Y to -X, then -X stays */
    turns(q, ey, -1, 0, 0);
    const double id[4] = {0, 0, 0, 1};
    vt_quat_multiply(q, id, qx);
    near_n(q, qx, 4);
    vt_quat_multiply(qx, qx, qx); /* out may be an input: two quarter turns about X */
    turns(qx, ey, 0, -1, 0);
}

static void transform_normalize_divides_by_the_length(void **state)
{
    (void)state;
    double q[4] = {0, 0, 3, 4};
    vt_quat_normalize(q, q);
    near_n(q, (const double[4]){0, 0, 0.6, 0.8}, 4);
    double z[4] = {0, 0, 0, 0};
    vt_quat_normalize(z, z);
    near_n(z, (const double[4]){0, 0, 0, 0}, 4);
}

static void transform_compose_scales_then_turns_then_moves(void **state)
{
    (void)state;
    double q[4], m[16], o[3];
    vt_quat_from_axis_degrees(q, 2, 90);
    vt_mat4_compose(m, (const double[3]){1, 2, 3}, q, (const double[3]){2, 3, 4});
    /* (1, 0, 0): scaled to (2, 0, 0), turned to (0, 2, 0), moved to (1, 4, 3). */
    vt_mat4_transform_point(o, m, ex);
    near3(o, 1, 4, 3);
    vt_mat4_transform_point(o, m, ey); /* (0, 3, 0), (-3, 0, 0), (-2, 2, 3) */
    near3(o, -2, 2, 3);
    vt_mat4_transform_direction(o, m, ey); /* no translation */
    near3(o, -3, 0, 0);
    vt_mat4_transform_point(o, m, ez);
    near3(o, 1, 2, 7);
    /* Column-major: the translation is m[12..14], the bottom row 0 0 0 1. */
    near3(m + 12, 1, 2, 3);
    near_n((const double[4]){m[3], m[7], m[11], m[15]}, (const double[4]){0, 0, 0, 1}, 4);
    /* A negative scale mirrors. */
    const double id[4] = {0, 0, 0, 1};
    vt_mat4_compose(m, (const double[3]){0, 0, 0}, id, (const double[3]){-1, 1, 1});
    vt_mat4_transform_point(o, m, (const double[3]){2, 3, 4});
    near3(o, -2, 3, 4);
    assert_true(vt_mat4_determinant3(m) < 0);
}

static void transform_multiply_applies_the_right_one_first(void **state)
{
    (void)state;
    const double id[4] = {0, 0, 0, 1}, zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
    double t[16], s[16], m[16], o[3];
    vt_mat4_compose(t, (const double[3]){1, 2, 3}, id, one);
    vt_mat4_compose(s, zero, id, (const double[3]){2, 3, 4});
    vt_mat4_multiply(m, t, s); /* scale, then move */
    vt_mat4_transform_point(o, m, one);
    near3(o, 3, 5, 7);
    vt_mat4_multiply(m, s, t); /* move, then scale */
    vt_mat4_transform_point(o, m, one);
    near3(o, 4, 9, 16);
    double i[16], r[16];
    vt_mat4_identity(i);
    vt_mat4_multiply(r, i, m);
    near_n(r, m, 16);
    vt_mat4_multiply(s, s, s); /* out may be an input: scaled twice */
    near_n((const double[3]){s[0], s[5], s[10]}, (const double[3]){4, 9, 16}, 3);
}

static void transform_normal_matrix_is_the_cofactor_matrix(void **state)
{
    (void)state;
    const double id[4] = {0, 0, 0, 1}, zero[3] = {0, 0, 0};
    double m[16], n[9];
    /* diag(2, 3, 4): inverse transpose diag(1/2, 1/3, 1/4), times its determinant 24. */
    vt_mat4_compose(m, (const double[3]){5, 6, 7}, id, (const double[3]){2, 3, 4});
    assert_true(fabs(vt_mat4_determinant3(m) - 24) <= EPS);
    vt_mat4_normal_matrix(n, m);
    near_n(n, (const double[9]){12, 0, 0, 0, 8, 0, 0, 0, 6}, 9);
    /* A mirror: diag(-1, 1, 1) is its own inverse transpose; the factor stays positive. */
    vt_mat4_compose(m, zero, id, (const double[3]){-1, 1, 1});
    vt_mat4_normal_matrix(n, m);
    near_n(n, (const double[9]){-1, 0, 0, 0, 1, 0, 0, 0, 1}, 9);
    /* A rotation is its own normal matrix. */
    double q[4];
    vt_quat_from_euler(q, (const double[3]){10, 20, 30});
    vt_mat4_from_quat(m, q);
    assert_true(fabs(vt_mat4_determinant3(m) - 1) <= EPS);
    vt_mat4_normal_matrix(n, m);
    for (int c = 0; c < 3; c++)
        near3(n + c * 3, m[c * 4], m[c * 4 + 1], m[c * 4 + 2]);
}

static void transform_perspective_maps_near_and_far_to_the_depth_range(void **state)
{
    (void)state;
    double p[16];
    vt_mat4_perspective(p, M_PI / 2, 2, 1, 3); /* f = 1 / tan(45 degrees) = 1 */
    near_n(p, (const double[16]){0.5, 0, 0, 0, 0, 1, 0, 0, 0, 0, -2, -1, 0, 0, -3, 0}, 16);
    for (int k = 0; k < 2; k++) {
        double z = k ? -3 : -1, clip_z = p[10] * z + p[14], clip_w = p[11] * z;
        assert_true(fabs(clip_z / clip_w - (k ? 1 : -1)) <= EPS);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(transform_quarter_turns_move_the_unit_vectors),
        cmocka_unit_test(transform_quaternion_is_x_y_z_w_and_half_angle),
        cmocka_unit_test(transform_euler_is_x_then_y_then_z),
        cmocka_unit_test(transform_quat_multiply_applies_the_right_one_first),
        cmocka_unit_test(transform_normalize_divides_by_the_length),
        cmocka_unit_test(transform_compose_scales_then_turns_then_moves),
        cmocka_unit_test(transform_multiply_applies_the_right_one_first),
        cmocka_unit_test(transform_normal_matrix_is_the_cofactor_matrix),
        cmocka_unit_test(transform_perspective_maps_near_and_far_to_the_depth_range),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
