/* Primitives: counts, bounds (inscribed in their sizes), unit normals facing out and agreeing
 * with the winding, closed surfaces where they should be, parameter errors, canonical queries
 * and the glTF they make. */
#include "unit_util.c"

#include <cjson/cJSON.h>

struct kv {
    const char *pairs[16][2];
};

static const char *lookup(void *user, const char *name)
{
    const struct kv *kv = user;
    for (int i = 0; i < 16 && kv->pairs[i][0]; i++)
        if (!strcmp(kv->pairs[i][0], name))
            return kv->pairs[i][1];
    return NULL;
}

static struct vt_primitive_mesh *make(const char *type, struct kv kv)
{
    struct vt_primitive_mesh *p = NULL;
    struct vt_error err = {0};
    enum vt_status st = vt_primitive_create(&p, type, lookup, &kv, &err);
    if (st != VT_OK)
        fail_msg("%s: %s", type, err.message);
    return p;
}

static void expect_error(const char *type, struct kv kv, const char *words)
{
    struct vt_primitive_mesh *p = NULL;
    struct vt_error err = {0};
    enum vt_status st = vt_primitive_create(&p, type, lookup, &kv, &err);
    if (st == VT_OK)
        fail_msg("%s accepted what it should refuse (%s)", type, words);
    assert_null(p);
    if (!strstr(err.message, words))
        fail_msg("%s: '%s' does not say '%s'", type, err.message, words);
}

/* The mesh as its glTF makes it: vertices (8 floats) and indices. */
struct mesh {
    float *v;
    uint32_t *ix;
    size_t nv, nt;
    cJSON *doc;
};

static struct mesh mesh_of(const struct vt_primitive_mesh *p)
{
    char *json;
    uint8_t *bin;
    size_t size;
    struct vt_error err = {0};
    assert_int_equal(vt_primitive_gltf(p, "x.bin", &json, &bin, &size, &err), VT_OK);
    struct mesh m = {0};
    m.doc = cJSON_Parse(json);
    free(json);
    assert_non_null(m.doc);
    m.nv = vt_primitive_vertex_count(p);
    m.nt = vt_primitive_triangle_count(p);
    bool wide = m.nv > 65535;
    assert_true(size >= m.nv * 32 + m.nt * 3 * (wide ? 4 : 2));
    assert_int_equal(size % 4, 0);
    m.v = malloc(m.nv * 32);
    m.ix = malloc(m.nt * 12 + 4);
    memcpy(m.v, bin, m.nv * 32);
    for (size_t i = 0; i < m.nt * 3; i++) {
        if (wide) {
            memcpy(&m.ix[i], bin + m.nv * 32 + i * 4, 4);
        } else {
            uint16_t x;
            memcpy(&x, bin + m.nv * 32 + i * 2, 2);
            m.ix[i] = x;
        }
        assert_true(m.ix[i] < m.nv);
    }
    free(bin);
    /* The manifest's counts and bounds agree with the buffer. */
    cJSON *acc = cJSON_GetObjectItem(m.doc, "accessors");
    assert_int_equal(cJSON_GetObjectItem(cJSON_GetArrayItem(acc, 0), "count")->valueint, (int)m.nv);
    assert_int_equal(cJSON_GetObjectItem(cJSON_GetArrayItem(acc, 3), "count")->valueint,
                     (int)(m.nt * 3));
    return m;
}

static void mesh_free(struct mesh *m)
{
    free(m->v);
    free(m->ix);
    cJSON_Delete(m->doc);
}

static const float *pos(const struct mesh *m, uint32_t i)
{
    return m->v + i * 8;
}
static const float *nrm(const struct mesh *m, uint32_t i)
{
    return m->v + i * 8 + 3;
}

static void face_normal(const struct mesh *m, size_t t, double *out)
{
    const float *a = pos(m, m->ix[t * 3]), *b = pos(m, m->ix[t * 3 + 1]),
                *c = pos(m, m->ix[t * 3 + 2]);
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
           v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    out[0] = u[1] * v[2] - u[2] * v[1];
    out[1] = u[2] * v[0] - u[0] * v[2];
    out[2] = u[0] * v[1] - u[1] * v[0];
}

/* Unit normals; each triangle wound so that its face normal agrees with its vertex normals;
 * no degenerate triangle. */
static void expect_normals_agree(const struct mesh *m)
{
    for (uint32_t i = 0; i < m->nv; i++) {
        const float *n = nrm(m, i);
        double l = sqrt((double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2]);
        if (fabs(l - 1) > 1e-5)
            fail_msg("vertex %u: normal of length %g", i, l);
    }
    for (size_t t = 0; t < m->nt; t++) {
        double f[3];
        face_normal(m, t, f);
        double fl = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
        if (!(fl > 1e-12))
            fail_msg("triangle %zu is degenerate", t);
        for (int k = 0; k < 3; k++) {
            const float *n = nrm(m, m->ix[t * 3 + k]);
            double d = (f[0] * n[0] + f[1] * n[1] + f[2] * n[2]) / fl;
            if (d <= 0)
                fail_msg("triangle %zu is wound against its normals (dot %g)", t, d);
        }
    }
}

/* Normals point away from the centre (convex closed shapes centred at the origin). */
static void expect_outward(const struct mesh *m)
{
    for (size_t t = 0; t < m->nt; t++) {
        double f[3], c[3] = {0, 0, 0};
        face_normal(m, t, f);
        for (int k = 0; k < 3; k++)
            for (int d = 0; d < 3; d++)
                c[d] += pos(m, m->ix[t * 3 + k])[d] / 3;
        if (f[0] * c[0] + f[1] * c[1] + f[2] * c[2] <= 0)
            fail_msg("triangle %zu faces inwards", t);
    }
}

/* Closed: every edge (by position) is shared by exactly two triangles, once each way. */
static void expect_closed(const struct mesh *m)
{
    for (size_t t = 0; t < m->nt; t++) {
        for (int e = 0; e < 3; e++) {
            const float *a = pos(m, m->ix[t * 3 + e]), *b = pos(m, m->ix[t * 3 + (e + 1) % 3]);
            int back = 0, same = 0;
            for (size_t u = 0; u < m->nt; u++) {
                for (int f = 0; f < 3; f++) {
                    const float *c = pos(m, m->ix[u * 3 + f]),
                                *d = pos(m, m->ix[u * 3 + (f + 1) % 3]);
                    if (same3(c, b) && same3(d, a))
                        back++;
                    if (same3(c, a) && same3(d, b))
                        same++;
                }
            }
            if (back != 1 || same != 1)
                fail_msg("edge of triangle %zu is open or shared oddly (%d back, %d same)", t, back,
                         same);
        }
    }
}

static void bounds(const struct mesh *m, double *mn, double *mx)
{
    for (int d = 0; d < 3; d++)
        mn[d] = INFINITY, mx[d] = -INFINITY;
    for (uint32_t i = 0; i < m->nv; i++)
        for (int d = 0; d < 3; d++) {
            mn[d] = fmin(mn[d], pos(m, i)[d]);
            mx[d] = fmax(mx[d], pos(m, i)[d]);
        }
}

static void primitive_box(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p = make("box", (struct kv){{{"w", "2"}, {"h", "3"}, {"d", "4"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 24);
    assert_int_equal(m.nt, 12);
    double mn[3], mx[3];
    bounds(&m, mn, mx);
    assert_true(mn[0] == -1 && mx[0] == 1 && mn[1] == -1.5 && mx[1] == 1.5 && mn[2] == -2 &&
                mx[2] == 2);
    expect_normals_agree(&m);
    expect_outward(&m);
    expect_closed(&m);
    assert_string_equal(vt_primitive_query(p), "w=2&h=3&d=4&color=cccccc");
    /* Solid: single-sided. */
    cJSON *mat = cJSON_GetArrayItem(cJSON_GetObjectItem(m.doc, "materials"), 0);
    assert_null(cJSON_GetObjectItem(mat, "doubleSided"));
    mesh_free(&m);
    vt_primitive_destroy(p);
}

static void primitive_flat_shapes_face_z(void **state)
{
    (void)state;
    const char *types[] = {"rectangle", "quad", "triangle", "circle", "line"};
    const size_t nv[] = {4, 4, 3, 33, 19}, nt[] = {2, 2, 1, 32, 18};
    for (int i = 0; i < 5; i++) {
        struct vt_primitive_mesh *p = make(types[i], (struct kv){{{NULL, NULL}}});
        struct mesh m = mesh_of(p);
        if (m.nv != nv[i] || m.nt != nt[i])
            fail_msg("%s: %zu vertices, %zu triangles", types[i], m.nv, m.nt);
        expect_normals_agree(&m);
        for (uint32_t v = 0; v < m.nv; v++)
            assert_true(nrm(&m, v)[2] == 1 && pos(&m, v)[2] == 0);
        cJSON *mat = cJSON_GetArrayItem(cJSON_GetObjectItem(m.doc, "materials"), 0);
        assert_true(cJSON_IsTrue(cJSON_GetObjectItem(mat, "doubleSided")));
        mesh_free(&m);
        vt_primitive_destroy(p);
    }
}

static void primitive_circle_is_inscribed(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p = make("circle", (struct kv){{{"r", "2"}, {"segments", "7"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 8);
    for (uint32_t v = 1; v < m.nv; v++) {
        double r = hypot(pos(&m, v)[0], pos(&m, v)[1]);
        assert_true(fabs(r - 2) < 1e-6);
    }
    mesh_free(&m);
    vt_primitive_destroy(p);
}

static void primitive_cylinder(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p =
        make("cylinder", (struct kv){{{"r", "1"}, {"h", "2"}, {"segments", "12"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 13 * 2 + 13 * 2);
    assert_int_equal(m.nt, 12 * 4);
    expect_normals_agree(&m);
    expect_outward(&m);
    expect_closed(&m); /* the caps close it */
    double mn[3], mx[3];
    bounds(&m, mn, mx);
    assert_true(mn[1] == -1 && mx[1] == 1 && mx[0] <= 1 + 1e-6 && mn[2] >= -1 - 1e-6);
    for (uint32_t v = 0; v < m.nv; v++)
        assert_true(hypot(pos(&m, v)[0], pos(&m, v)[2]) <= 1 + 1e-6);
    mesh_free(&m);
    vt_primitive_destroy(p);
    /* Uncapped: open at both ends, fewer triangles. */
    p = make("cylinder", (struct kv){{{"capped", "0"}, {"segments", "12"}}});
    assert_int_equal(vt_primitive_triangle_count(p), 24);
    vt_primitive_destroy(p);
}

static void primitive_sphere(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p = make("sphere", (struct kv){{{"r", "1"}, {"segments", "16"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 9 * 17);
    assert_int_equal(m.nt, 8 * 16 * 2 - 2 * 16); /* one triangle per pole segment */
    expect_normals_agree(&m);
    expect_outward(&m);
    expect_closed(&m);
    double mn[3], mx[3];
    bounds(&m, mn, mx);
    assert_true(mx[1] == 1 && mn[1] == -1);
    for (uint32_t v = 0; v < m.nv; v++) {
        const float *q = pos(&m, v), *n = nrm(&m, v);
        assert_true(
            fabs(sqrt((double)q[0] * q[0] + (double)q[1] * q[1] + (double)q[2] * q[2]) - 1) < 1e-6);
        assert_true(fabs(q[0] - n[0]) < 1e-6 && fabs(q[1] - n[1]) < 1e-6); /* radial */
    }
    mesh_free(&m);
    vt_primitive_destroy(p);
}

static void primitive_line_and_bottom_side(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p =
        make("line", (struct kv){{{"a", "0,0"}, {"b", "3,4"}, {"width", "1"}, {"segments", "16"}}});
    struct mesh m = mesh_of(p);
    double mn[3], mx[3];
    bounds(&m, mn, mx);
    /* Round caps of radius 0.5 around both ends, inscribed: within 0.5 of the segment. */
    assert_true(mn[0] >= -0.5 - 1e-6 && mx[0] <= 3.5 + 1e-6 && mn[1] >= -0.5 - 1e-6 &&
                mx[1] <= 4.5 + 1e-6);
    assert_true(mn[0] < -0.45 && mx[1] > 4.45); /* and reaching it */
    for (uint32_t v = 1; v < m.nv; v++) {
        const float *q = pos(&m, v);
        double t = fmax(0, fmin(1, (q[0] * 3 + q[1] * 4) / 25.0));
        double d = hypot(q[0] - 3 * t, q[1] - 4 * t);
        assert_true(fabs(d - 0.5) < 1e-5); /* the outline is exactly half the width away */
    }
    mesh_free(&m);
    vt_primitive_destroy(p);
    p = make("line", (struct kv){{{"side", "bottom"}}});
    m = mesh_of(p);
    expect_normals_agree(&m);
    for (uint32_t v = 0; v < m.nv; v++)
        assert_true(nrm(&m, v)[2] == -1);
    mesh_free(&m);
    vt_primitive_destroy(p);
}

static void primitive_polyline_batches(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p =
        make("polyline", (struct kv){{{"lines", "0,0,1,0;1,0,1,1,0.3;2,2,3,3"}, {"z", "0.01"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 3 * 19);
    assert_int_equal(m.nt, 3 * 18);
    expect_normals_agree(&m);
    for (uint32_t v = 0; v < m.nv; v++)
        assert_true(fabs(pos(&m, v)[2] - 0.01) < 1e-7);
    /* One primitive: one draw call for every line. */
    cJSON *prims = cJSON_GetObjectItem(cJSON_GetArrayItem(cJSON_GetObjectItem(m.doc, "meshes"), 0),
                                       "primitives");
    assert_int_equal(cJSON_GetArraySize(prims), 1);
    mesh_free(&m);
    vt_primitive_destroy(p);
    p = make("polyline", (struct kv){{{"points", "0,0;1,0;1,1;0,1"}}});
    assert_int_equal(vt_primitive_vertex_count(p), 3 * 19);
    vt_primitive_destroy(p);
}

static void primitive_slab_extrudes_a_concave_outline(void **state)
{
    (void)state;
    /* An L, given clockwise: turned round, ear-clipped, closed, every face wound outward. */
    struct vt_primitive_mesh *p =
        make("slab", (struct kv){{{"points", "0,0;0,2;1,2;1,1;2,1;2,0"}, {"h", "0.5"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 6 * 2 + 6 * 4);
    assert_int_equal(m.nt, 4 * 2 + 6 * 2);
    expect_normals_agree(&m);
    expect_closed(&m);
    double mn[3], mx[3];
    bounds(&m, mn, mx);
    assert_true(mn[0] == 0 && mx[0] == 2 && mn[1] == 0 && mx[1] == 2 && mn[2] == 0 &&
                mx[2] == 0.5f);
    /* The top's triangles cover the L's area (3), none the missing corner. */
    double area = 0;
    for (size_t t = 0; t < m.nt; t++) {
        double f[3];
        face_normal(&m, t, f);
        if (f[2] > 0)
            area += f[2] / 2;
    }
    assert_true(fabs(area - 3) < 1e-6);
    mesh_free(&m);
    vt_primitive_destroy(p);
    expect_error("slab", (struct kv){{{"points", "0,0;1,1"}}}, "3 or more");
    expect_error("slab", (struct kv){{{"points", "0,0;1,1;2,2"}}}, "no area");
    expect_error("slab", (struct kv){{{NULL, NULL}}}, "points is required");
}

static void primitive_errors_name_the_parameter(void **state)
{
    (void)state;
    expect_error("box", (struct kv){{{"w", "-1"}}}, "w must be above 0");
    expect_error("box", (struct kv){{{"w", "abc"}}}, "w must be a number, not 'abc'");
    expect_error("box", (struct kv){{{"h", "inf"}}}, "h must be a number");
    expect_error("box", (struct kv){{{"d", "nan"}}}, "d must be a number");
    expect_error("box", (struct kv){{{"d", ""}}}, "d must be a number");
    expect_error("box", (struct kv){{{"color", "zzzzzz"}}}, "color must be 6 hex digits");
    expect_error("circle", (struct kv){{{"segments", "2"}}}, "segments must be from 3");
    expect_error("sphere", (struct kv){{{"segments", "99999"}}}, "segments must be from 3 to 4096");
    expect_error("cylinder", (struct kv){{{"capped", "2"}}}, "capped must be from 0 to 1");
    expect_error("cylinder", (struct kv){{{"segments", "1.5"}}}, "segments must be a whole number");
    expect_error("quad", (struct kv){{{"p", "0,0,0,1,0,0,1,1,0,0,1"}}}, "p must be 12 numbers");
    expect_error("quad", (struct kv){{{"p", "0,0,0,1,0,0,2,0,0,3,0,0"}}}, "on a line");
    expect_error("triangle", (struct kv){{{"p", "0,0,0,0,0,0,0,0,0"}}}, "on a line");
    expect_error("line", (struct kv){{{"side", "left"}}}, "side must be top or bottom");
    expect_error("line", (struct kv){{{"a", "1"}}}, "a must be 2 numbers");
    expect_error("polyline", (struct kv){{{NULL, NULL}}}, "either lines");
    expect_error("polyline", (struct kv){{{"lines", "0,0,1,1"}, {"points", "0,0;1,1"}}},
                 "either lines");
    expect_error("polyline", (struct kv){{{"lines", "0,0,1"}}}, "lines must be");
    expect_error("polyline", (struct kv){{{"points", "0,0"}}}, "at least two");
    expect_error("polyline", (struct kv){{{"lines", "0,0,1,1,-2"}}}, "width of -2");
    expect_error("teapot", (struct kv){{{NULL, NULL}}}, "no primitive 'teapot'");
    assert_null(vt_primitive_params("teapot"));
    assert_non_null(vt_primitive_params("sphere"));
}

/* A lower vertex limit (the server's GET routes) refuses what passes it, by name and number, for
 * every kind of shape; what fits it is the same mesh as without the limit. */
static void primitive_limited_refuses_past_its_vertex_cap(void **state)
{
    (void)state;
    static const struct {
        const char *type;
        struct kv kv;
    } big[] = {
        {"sphere", {{{"segments", "2800"}}}},
        {"circle", {{{"segments", "4096"}}}},
        {"cylinder", {{{"segments", "4096"}}}},
        {"line", {{{"segments", "256"}}}},
        {"polyline", {{{"lines", "0,0,1,1;1,1,2,0;2,0,3,3"}, {"segments", "256"}}}},
        {"text", {{{"text", "R12 C3 U1"}, {"segments", "64"}}}},
    };
    for (size_t i = 0; i < sizeof big / sizeof big[0]; i++) {
        struct vt_primitive_mesh *p = NULL;
        struct vt_error err = {0};
        struct kv kv = big[i].kv;
        enum vt_status st = vt_primitive_create_limited(&p, big[i].type, lookup, &kv, 400, &err);
        if (st != VT_ERR_LIMIT)
            fail_msg("%s: status %d (%s), not a limit", big[i].type, st, err.message);
        assert_null(p);
        assert_non_null(strstr(err.message, "more than 400 vertices"));
    }
    struct vt_primitive_mesh *a = make("sphere", (struct kv){{{"segments", "16"}}}), *b = NULL;
    struct vt_error err = {0};
    struct kv kv = {{{"segments", "16"}}};
    assert_int_equal(vt_primitive_create_limited(&b, "sphere", lookup, &kv, 2000, &err), VT_OK);
    assert_int_equal(vt_primitive_vertex_count(a), vt_primitive_vertex_count(b));
    assert_true(vt_primitive_vertex_count(b) <= 2000);
    vt_primitive_destroy(a);
    vt_primitive_destroy(b);
}

static void primitive_canonical_query(void **state)
{
    (void)state;
    struct vt_primitive_mesh *a =
        make("sphere", (struct kv){{{"r", "0.50"}, {"color", "#FF0000"}}});
    struct vt_primitive_mesh *b = make("sphere", (struct kv){{{"color", "ff0000"}}});
    assert_string_equal(vt_primitive_query(a), vt_primitive_query(b));
    assert_string_equal(vt_primitive_query(a), "r=0.5&segments=32&color=ff0000");
    vt_primitive_destroy(a);
    vt_primitive_destroy(b);
}

static void primitive_polyline_lines_have_their_own_height(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p =
        make("polyline", (struct kv){{{"lines", "0,0,1,0,0.2,2.5;0,1,1,1"}, {"z", "0.5"}}});
    struct mesh m = mesh_of(p);
    assert_int_equal(m.nv, 2 * 19);
    for (uint32_t v = 0; v < m.nv; v++)
        assert_true(fabs(pos(&m, v)[2] - (v < 19 ? 2.5 : 0.5)) < 1e-6);
    mesh_free(&m);
    vt_primitive_destroy(p);
    expect_error("polyline", (struct kv){{{"lines", "0,0,1,0,0.2,1,7"}}},
                 "x1,y1,x2,y2[,width[,z]]");
}

static void font_strokes(void **state)
{
    (void)state;
    double w, seg[64][4];
    assert_int_equal(vt_text_strokes("", seg, 64, &w), 0);
    assert_true(w == 0);
    /* I: three strokes (the bar and two serifs), 4/6 wide. */
    assert_int_equal(vt_text_strokes("I", seg, 64, &w), 3);
    assert_true(fabs(w - 4.0 / 6) < 1e-12);
    /* R1: R's bowl (6 segments) and leg, 1's flag and stem and foot; 2 letters of 6 units less
     * the last gap. */
    size_t n = vt_text_strokes("R1", seg, 64, &w);
    assert_int_equal(n, 10);
    assert_true(fabs(w - 10.0 / 6) < 1e-12);
    for (size_t i = 0; i < n; i++)
        for (int e = 0; e < 2; e++) {
            assert_true(seg[i][e * 2] >= 0 && seg[i][e * 2] <= w + 1e-12);
            assert_true(seg[i][e * 2 + 1] >= 0 && seg[i][e * 2 + 1] <= 1 + 1e-12);
        }
    /* Counting without a buffer, writing no more than max. */
    assert_int_equal(vt_text_strokes("R1", NULL, 0, NULL), 10);
    assert_int_equal(vt_text_strokes("R1", seg, 2, NULL), 10);
    /* Lower case is drawn in capitals; unknown characters (a UTF-8 sequence is one) as ?. */
    double a[64][4], b[64][4], wa, wb;
    size_t na = vt_text_strokes("ab", a, 64, &wa), nb = vt_text_strokes("AB", b, 64, &wb);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na * sizeof a[0]);
    na = vt_text_strokes("\xc2\xb5", a, 64, &wa); /* U+00B5, micro */
    nb = vt_text_strokes("?", b, 64, &wb);
    assert_int_equal(na, nb);
    assert_true(wa == wb);
    assert_memory_equal(a, b, na * sizeof a[0]);
    /* Every character the font names has strokes of its own: none is drawn as ?. */
    const char *all = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.,+/()*:#=";
    double q[64][4];
    size_t nq = vt_text_strokes("?", q, 64, NULL);
    for (const char *c = all; *c; c++) {
        char one[2] = {*c, 0};
        size_t k = vt_text_strokes(one, a, 64, NULL);
        assert_true(k > 0);
        assert_false(k == nq && !memcmp(a, q, k * sizeof a[0]));
    }
}

static void primitive_text(void **state)
{
    (void)state;
    struct vt_primitive_mesh *p =
        make("text", (struct kv){{{"text", "R1"}, {"size", "2"}, {"width", "0.2"}}});
    struct mesh m = mesh_of(p);
    double mn[3], mx[3], w;
    bounds(&m, mn, mx);
    vt_text_strokes("R1", NULL, 0, &w);
    /* Centred: within the text's box (2 w by 2) and half a stroke; R's stem reaches the left. */
    assert_true(fabs(mn[0] + w + 0.1) < 0.011 && mx[0] <= w + 0.1 + 1e-6);
    assert_true(fabs(mn[1] + 1.1) < 0.011 && fabs(mx[1] - 1.1) < 0.011);
    assert_true(mn[2] == 0 && mx[2] == 0);
    expect_normals_agree(&m);
    /* 10 strokes of 2 (4 segments a half circle) + 1 + 1 vertices. */
    assert_int_equal(m.nv, 10 * 11);
    mesh_free(&m);
    vt_primitive_destroy(p);
    /* Underneath: mirrored in x (reads from -Z), facing -Z. */
    struct vt_primitive_mesh *t = make("text", (struct kv){{{"text", "F"}}});
    struct vt_primitive_mesh *b = make("text", (struct kv){{{"text", "F"}, {"side", "bottom"}}});
    struct mesh mt = mesh_of(t), mb = mesh_of(b);
    assert_int_equal(mt.nv, mb.nv);
    for (uint32_t v = 0; v < mb.nv; v++) { /* each vertex underneath is one on top mirrored */
        bool found = false;
        for (uint32_t u = 0; u < mt.nv && !found; u++)
            found = fabs(pos(&mt, u)[0] + pos(&mb, v)[0]) < 1e-6 &&
                    fabs(pos(&mt, u)[1] - pos(&mb, v)[1]) < 1e-6;
        assert_true(found);
        assert_true(nrm(&mb, v)[2] == -1);
    }
    expect_normals_agree(&mb);
    mesh_free(&mt);
    mesh_free(&mb);
    vt_primitive_destroy(t);
    vt_primitive_destroy(b);
    expect_error("text", (struct kv){{{"size", "1"}}}, "text is required");
    expect_error("text", (struct kv){{{"text", "a\tb"}}}, "control character");
    expect_error("text", (struct kv){{{"text", "   "}}}, "nothing to draw");
    expect_error("text", (struct kv){{{"text", "R1"}, {"size", "0"}}}, "size must be above 0");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(primitive_box),
        cmocka_unit_test(primitive_flat_shapes_face_z),
        cmocka_unit_test(primitive_circle_is_inscribed),
        cmocka_unit_test(primitive_cylinder),
        cmocka_unit_test(primitive_sphere),
        cmocka_unit_test(primitive_line_and_bottom_side),
        cmocka_unit_test(primitive_polyline_batches),
        cmocka_unit_test(primitive_polyline_lines_have_their_own_height),
        cmocka_unit_test(font_strokes),
        cmocka_unit_test(primitive_text),
        cmocka_unit_test(primitive_slab_extrudes_a_concave_outline),
        cmocka_unit_test(primitive_errors_name_the_parameter),
        cmocka_unit_test(primitive_canonical_query),
        cmocka_unit_test(primitive_limited_refuses_past_its_vertex_cap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
