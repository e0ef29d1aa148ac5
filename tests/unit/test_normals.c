/* Computed and given normals: smoothing groups, the crease angle, flat shading. */
#include "unit_util.c"

/* The distinct normals of the vertices at position xyz, over all triangle primitives. */
static size_t normals_at(const struct vt_model *m, float x, float y, float z, float out[][3],
                         size_t max)
{
    size_t n = 0;
    for (uint32_t pi = 0; pi < m->prim_count; pi++) {
        const struct vt_primitive *p = &m->prims[pi];
        if (p->mode != 4)
            continue;
        for (uint64_t i = 0; i < p->vertex_count; i++) {
            const float *v = vert_pos(p, i);
            if (v[0] != x || v[1] != y || v[2] != z)
                continue;
            const float *nv = vert_attr(p, i, p->layout.normal_offset);
            bool seen = false;
            for (size_t k = 0; k < n && !seen; k++)
                seen = same3(out[k], nv);
            if (!seen && n < max) {
                memcpy(out[n], nv, 12);
                n++;
            }
        }
    }
    return n;
}

static void expect_normal(const float *n, double x, double y, double z, double eps)
{
    if (!near(n[0], x, eps) || !near(n[1], y, eps) || !near(n[2], z, eps))
        fail_msg("normal (%.6f %.6f %.6f), expected (%.6f %.6f %.6f)", (double)n[0], (double)n[1],
                 (double)n[2], x, y, z);
}

static void expect_unit_normals(const struct vt_model *m)
{
    for (uint32_t pi = 0; pi < m->prim_count; pi++) {
        const struct vt_primitive *p = &m->prims[pi];
        if (p->mode != 4)
            continue;
        for (uint64_t i = 0; i < p->vertex_count; i++) {
            const float *nv = vert_attr(p, i, p->layout.normal_offset);
            double l = sqrt((double)nv[0] * nv[0] + (double)nv[1] * nv[1] + (double)nv[2] * nv[2]);
            if (!near(l, 1.0, 1e-5))
                fail_msg("normal of length %.7f", l);
        }
    }
}

/* Two quads meeting at a right angle along the edge (0,0,0)-(1,0,0): A faces +z, B faces +y.
 * `sa` and `sb` are the statements before each (e.g. "s 1"). */
static void hinge(struct conv *c, const char *sa, const char *sb,
                  const struct vt_convert_options *o)
{
    char text[512];
    snprintf(text, sizeof text,
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 1\nv 0 0 1\n"
             "%s\nf 1 2 3 4\n%s\nf 1 6 5 2\n",
             sa, sb);
    conv_ok(c, text, o);
}

static void normals_smoothing_group_shares_normal(void **state)
{
    (void)state;
    struct conv c;
    hinge(&c, "s 1", "s 1", NULL);
    assert_int_equal(conv_stats(&c).vertices, 6);
    float n[4][3];
    const double h = sqrt(0.5);
    assert_int_equal(normals_at(c.m, 0, 0, 0, n, 4), 1);
    expect_normal(n[0], 0, h, h, 1e-6);
    assert_int_equal(normals_at(c.m, 1, 0, 0, n, 4), 1);
    expect_normal(n[0], 0, h, h, 1e-6);
    assert_int_equal(normals_at(c.m, 1, 1, 0, n, 4), 1); /* only in A */
    expect_normal(n[0], 0, 0, 1, 1e-6);
    assert_int_equal(normals_at(c.m, 0, 0, 1, n, 4), 1); /* only in B */
    expect_normal(n[0], 0, 1, 0, 1e-6);
    expect_unit_normals(c.m);
    conv_free(&c);
}

static void normals_s_off_faces_are_flat(void **state)
{
    (void)state;
    static const char *const off[] = {"s off", "s 0"};
    for (size_t i = 0; i < VT_ARRAY_LEN(off); i++) {
        struct conv c;
        hinge(&c, off[i], off[i], NULL);
        assert_int_equal(conv_stats(&c).vertices, 8);
        float n[4][3];
        assert_int_equal(normals_at(c.m, 0, 0, 0, n, 4), 2);
        bool up = n[0][2] > 0.5f;
        expect_normal(n[up ? 0 : 1], 0, 0, 1, 1e-6);
        expect_normal(n[up ? 1 : 0], 0, 1, 0, 1e-6);
        conv_free(&c);
    }
}

static void normals_different_groups_do_not_share(void **state)
{
    (void)state;
    struct conv c;
    hinge(&c, "s 1", "s 2", NULL);
    assert_int_equal(conv_stats(&c).vertices, 8);
    conv_free(&c);
    /* One smooth face next to a flat one: the smooth one does not take the flat one in. */
    hinge(&c, "s 1", "s off", NULL);
    float n[4][3];
    assert_int_equal(normals_at(c.m, 0, 0, 0, n, 4), 2);
    bool up = n[0][2] > 0.5f;
    expect_normal(n[up ? 0 : 1], 0, 0, 1, 1e-6);
    expect_normal(n[up ? 1 : 0], 0, 1, 0, 1e-6);
    conv_free(&c);
}

/* With smoothing groups in the file, the crease angle plays no part: a 90 degree fold in
 * one group is smoothed. */
static void normals_smoothing_groups_override_crease_angle(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.crease_angle_deg = 10;
    struct conv c;
    hinge(&c, "s 3", "s 3", &o);
    assert_int_equal(conv_stats(&c).vertices, 6);
    conv_free(&c);
}

/* Smoothing is by position, whichever primitive (material) each face lands in. */
static void normals_smoothing_spans_materials(void **state)
{
    (void)state;
    struct conv c;
    hinge(&c, "s 1\nusemtl a", "usemtl b", NULL);
    assert_int_equal(c.m->prim_count, 2);
    float n[4][3];
    const double h = sqrt(0.5);
    assert_int_equal(normals_at(c.m, 0, 0, 0, n, 4), 1);
    expect_normal(n[0], 0, h, h, 1e-6);
    conv_free(&c);
}

/* An exporter that wrote the shared edge's positions twice: smoothing sees through it. */
static void normals_smoothing_sees_through_duplicate_positions(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
            "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
            "s 1\nf 1 2 3 4\nf 5 8 7 6\n",
            NULL);
    float n[4][3];
    const double h = sqrt(0.5);
    assert_int_equal(normals_at(c.m, 0, 0, 0, n, 4), 1);
    expect_normal(n[0], 0, h, h, 1e-6);
    assert_int_equal(conv_stats(&c).vertices, 6);
    conv_free(&c);
}

static const char *const cube_obj =
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
    "f 1 4 3 2\n"  /* -z */
    "f 5 6 7 8\n"  /* +z */
    "f 1 2 6 5\n"  /* -y */
    "f 3 4 8 7\n"  /* +y */
    "f 1 5 8 4\n"  /* -x */
    "f 2 3 7 6\n"; /* +x */

static void normals_cube_without_s_is_flat_at_default_crease(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, cube_obj, NULL);
    assert_int_equal(conv_stats(&c).vertices, 24);
    assert_int_equal(conv_stats(&c).triangles, 12);
    const struct vt_primitive *p = first_prim(c.m, 4);
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        const float *v = vert_pos(p, i), *nv = vert_attr(p, i, p->layout.normal_offset);
        int axis = -1;
        for (int k = 0; k < 3; k++) {
            if (fabsf(nv[k]) == 1.0f)
                axis = k;
            else
                assert_true(nv[k] == 0.0f);
        }
        assert_true(axis >= 0);
        /* outward: the normal points the way the vertex lies from the centre */
        assert_true((nv[axis] > 0) == (v[axis] > 0.5f));
    }
    /* Each corner's three normals are the three faces'. */
    float n[4][3];
    assert_int_equal(normals_at(c.m, 1, 1, 1, n, 4), 3);
    conv_free(&c);
}

static void normals_cube_with_s_1_is_smooth(void **state)
{
    (void)state;
    char text[512];
    snprintf(text, sizeof text, "s 1\n%s", cube_obj);
    struct conv c;
    conv_ok(&c, text, NULL);
    assert_int_equal(conv_stats(&c).vertices, 8);
    float n[4][3];
    const double t = 1 / sqrt(3.0);
    assert_int_equal(normals_at(c.m, 1, 1, 1, n, 4), 1);
    expect_normal(n[0], t, t, t, 1e-6);
    assert_int_equal(normals_at(c.m, 0, 1, 0, n, 4), 1);
    expect_normal(n[0], -t, t, -t, 1e-6);
    conv_free(&c);
}

static void normals_crease_angle_above_90_smooths_cube(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.crease_angle_deg = 91;
    struct conv c;
    conv_ok(&c, cube_obj, &o);
    assert_int_equal(conv_stats(&c).vertices, 8);
    conv_free(&c);
    o.crease_angle_deg = 89;
    conv_ok(&c, cube_obj, &o);
    assert_int_equal(conv_stats(&c).vertices, 24);
    conv_free(&c);
}

/* A tube of `seg` segments around z and `rings` rows of quads, optionally capped. */
static char *tube(int seg, int rings, bool caps)
{
    struct sbuf b = {0};
    for (int r = 0; r <= rings; r++) {
        for (int i = 0; i < seg; i++)
            sb_printf(&b, "v %.9g %.9g %d\n", cos(2 * M_PI * i / seg), sin(2 * M_PI * i / seg), r);
    }
    for (int r = 0; r < rings; r++) {
        for (int i = 0; i < seg; i++) {
            int a = r * seg + i + 1, bb = r * seg + (i + 1) % seg + 1;
            sb_printf(&b, "f %d %d %d %d\n", a, bb, bb + seg, a + seg);
        }
    }
    if (caps) {
        sb_puts(&b, "f");
        for (int i = seg - 1; i >= 0; i--)
            sb_printf(&b, " %d", i + 1);
        sb_puts(&b, "\nf");
        for (int i = 0; i < seg; i++)
            sb_printf(&b, " %d", rings * seg + i + 1);
        sb_puts(&b, "\n");
    }
    return b.p;
}

static void normals_fine_cylinder_is_smooth(void **state)
{
    (void)state;
    char *text = tube(64, 4, false);
    struct conv c;
    conv_ok(&c, text, NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 64 * 5);
    assert_int_equal(s.vertices, s.positions); /* one normal per position */
    const struct vt_primitive *p = first_prim(c.m, 4);
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        const float *v = vert_pos(p, i), *nv = vert_attr(p, i, p->layout.normal_offset);
        double l = sqrt((double)v[0] * v[0] + (double)v[1] * v[1]);
        expect_normal(nv, v[0] / l, v[1] / l, 0, 1e-3); /* radial */
    }
    expect_unit_normals(c.m);
    conv_free(&c);
    free(text);
    /* With caps: the rims crease (90 degrees), everything else is smooth. */
    text = tube(64, 4, true);
    conv_ok(&c, text, NULL);
    s = conv_stats(&c);
    assert_int_equal(s.vertices, 64 * 5 + 2 * 64);
    float n[4][3];
    assert_int_equal(normals_at(c.m, 1, 0, 4, n, 4), 2);
    conv_free(&c);
    free(text);
}

static char *uv_sphere(int lat, int lon)
{
    struct sbuf b = {0};
    sb_puts(&b, "v 0 0 1\n");
    for (int i = 1; i < lat; i++) {
        double th = M_PI * i / lat;
        for (int j = 0; j < lon; j++) {
            double ph = 2 * M_PI * j / lon;
            sb_printf(&b, "v %.9g %.9g %.9g\n", sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
        }
    }
    sb_puts(&b, "v 0 0 -1\n");
    int south = 2 + (lat - 1) * lon;
    for (int j = 0; j < lon; j++)
        sb_printf(&b, "f 1 %d %d\n", 2 + j, 2 + (j + 1) % lon);
    for (int i = 0; i < lat - 2; i++) {
        for (int j = 0; j < lon; j++) {
            int a = 2 + i * lon + j, bb = 2 + i * lon + (j + 1) % lon;
            sb_printf(&b, "f %d %d %d %d\n", a, a + lon, bb + lon, bb);
        }
    }
    for (int j = 0; j < lon; j++) {
        int base = 2 + (lat - 2) * lon;
        sb_printf(&b, "f %d %d %d\n", base + j, south, base + (j + 1) % lon);
    }
    return b.p;
}

static void normals_fine_sphere_is_smooth(void **state)
{
    (void)state;
    char *text = uv_sphere(24, 48);
    struct conv c;
    conv_ok(&c, text, NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 2 + 23 * 48);
    assert_int_equal(s.vertices, s.positions);
    assert_int_equal(s.degenerate_faces, 0);
    const struct vt_primitive *p = first_prim(c.m, 4);
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        const float *v = vert_pos(p, i), *nv = vert_attr(p, i, p->layout.normal_offset);
        double d = (double)v[0] * nv[0] + (double)v[1] * nv[1] + (double)v[2] * nv[2];
        if (d < 0.999)
            fail_msg("normal at (%g %g %g) is %.4f off the radius", (double)v[0], (double)v[1],
                     (double)v[2], d);
    }
    expect_unit_normals(c.m);
    conv_free(&c);
    free(text);
}

/* opts.crease_angle_deg < 0 (--crease-angle 0): every face flat. */
static void normals_negative_crease_is_flat(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.crease_angle_deg = -1;
    char *text = tube(32, 2, false);
    struct conv c;
    conv_ok(&c, text, &o);
    /* Flat: quads side by side share no vertex; quads stacked in a column have the same
     * normal and share their middle edge. */
    assert_int_equal(conv_stats(&c).vertices, 32 * 2 * 3);
    const struct vt_primitive *p = first_prim(c.m, 4);
    for (uint64_t t = 0; t < p->index_count; t += 3) {
        const float *n0 = vert_attr(p, prim_index(p, t), p->layout.normal_offset);
        const float *n1 = vert_attr(p, prim_index(p, t + 1), p->layout.normal_offset);
        const float *n2 = vert_attr(p, prim_index(p, t + 2), p->layout.normal_offset);
        assert_true(same3(n0, n1) && same3(n1, n2));
        assert_true(fabsf(n0[2]) < 1e-6f);
    }
    conv_free(&c);
    free(text);
    /* Smoothing groups still win over the flat option. */
    struct conv h;
    hinge(&h, "s 1", "s 1", &o);
    assert_int_equal(conv_stats(&h).vertices, 6);
    conv_free(&h);
}

static void normals_given_normals_kept_normalised(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 5\nvn 3 4 0\nvn 0 -0.001 0\n"
            "s 1\n" /* given normals win over smoothing */
            "f 1//1 2//2 3//3\n",
            NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    const float *v = find_vertex(p, 0, 0, 0);
    expect_normal((const float *)((const uint8_t *)v + p->layout.normal_offset), 0, 0, 1, 1e-7);
    v = find_vertex(p, 1, 0, 0);
    expect_normal((const float *)((const uint8_t *)v + p->layout.normal_offset), 0.6, 0.8, 0, 1e-6);
    v = find_vertex(p, 0, 1, 0);
    expect_normal((const float *)((const uint8_t *)v + p->layout.normal_offset), 0, -1, 0, 1e-6);
    conv_free(&c);
}

static void normals_zero_given_normal_falls_back_to_face(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 0\nf 1//1 2//1 3//1\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    for (uint64_t i = 0; i < p->vertex_count; i++)
        expect_normal(vert_attr(p, i, p->layout.normal_offset), 1, 0, 0, 1e-6);
    conv_free(&c);
}

/* Faces with and without vn in one file: the given ones are kept, the others computed. */
static void normals_partly_given(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 1\nv 0 0 1\nvn 1 0 0\n"
            "f 1//1 2//1 3//1 4//1\nf 1 6 5 2\n",
            NULL);
    float n[4][3];
    assert_int_equal(normals_at(c.m, 1, 1, 0, n, 4), 1);
    expect_normal(n[0], 1, 0, 0, 1e-7);
    assert_int_equal(normals_at(c.m, 0, 0, 1, n, 4), 1);
    expect_normal(n[0], 0, 1, 0, 1e-6);
    conv_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(normals_smoothing_group_shares_normal),
        cmocka_unit_test(normals_s_off_faces_are_flat),
        cmocka_unit_test(normals_different_groups_do_not_share),
        cmocka_unit_test(normals_smoothing_groups_override_crease_angle),
        cmocka_unit_test(normals_smoothing_spans_materials),
        cmocka_unit_test(normals_smoothing_sees_through_duplicate_positions),
        cmocka_unit_test(normals_cube_without_s_is_flat_at_default_crease),
        cmocka_unit_test(normals_cube_with_s_1_is_smooth),
        cmocka_unit_test(normals_crease_angle_above_90_smooths_cube),
        cmocka_unit_test(normals_fine_cylinder_is_smooth),
        cmocka_unit_test(normals_fine_sphere_is_smooth),
        cmocka_unit_test(normals_negative_crease_is_flat),
        cmocka_unit_test(normals_given_normals_kept_normalised),
        cmocka_unit_test(normals_zero_given_normal_falls_back_to_face),
        cmocka_unit_test(normals_partly_given),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
