/* vt_triangulate and vt_polygon_normal: triangles cover the polygon exactly, none inverted. */
#include "unit_util.c"

struct poly {
    float *pos; /* xyz */
    uint32_t *idx;
    uint32_t n, cap;
};

static void poly_add(struct poly *p, double x, double y, double z)
{
    if (p->n == p->cap) {
        p->cap = p->cap ? p->cap * 2 : 16;
        p->pos = realloc(p->pos, (size_t)p->cap * 3 * sizeof *p->pos);
        p->idx = realloc(p->idx, (size_t)p->cap * sizeof *p->idx);
        assert_non_null(p->pos);
        assert_non_null(p->idx);
    }
    p->pos[3 * p->n] = (float)x;
    p->pos[3 * p->n + 1] = (float)y;
    p->pos[3 * p->n + 2] = (float)z;
    p->idx[p->n] = p->n;
    p->n++;
}

static void poly_free(struct poly *p)
{
    free(p->pos);
    free(p->idx);
    memset(p, 0, sizeof *p);
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double len3(const double v[3])
{
    return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/* Vector area (Newell, in double) of the polygon as given: its length is twice the area. */
static void newell(const struct poly *p, double out[3])
{
    out[0] = out[1] = out[2] = 0;
    for (uint32_t i = 0; i < p->n; i++) {
        const float *a = p->pos + 3 * p->idx[i], *b = p->pos + 3 * p->idx[(i + 1) % p->n];
        out[0] += ((double)a[1] - b[1]) * ((double)a[2] + b[2]);
        out[1] += ((double)a[2] - b[2]) * ((double)a[0] + b[0]);
        out[2] += ((double)a[0] - b[0]) * ((double)a[1] + b[1]);
    }
}

struct tri_result {
    uint32_t count;
    double area, poly_area,
        min_dot;      /* min over triangles of (unit tri normal . unit poly normal) */
    bool over_budget; /* the ear clipper ran out of its test budget and fanned the rest */
};

/* Triangulates p and checks the basics: local indices, distinct corners, at most n-2. */
static struct tri_result run_triangulate(const struct poly *p)
{
    struct vt_tri_scratch s;
    memset(&s, 0, sizeof s);
    uint32_t *tris = malloc(((size_t)p->n + 1) * 3 * sizeof *tris);
    assert_non_null(tris);
    uint32_t t = vt_triangulate(p->pos, p->idx, p->n, tris, &s);
    assert_true(t != UINT32_MAX);
    if (p->n >= 3)
        assert_true(t <= p->n - 2);
    struct tri_result r = {t, 0, 0, 1, s.over_budget};
    double pn[3];
    newell(p, pn);
    r.poly_area = len3(pn) / 2;
    double pl = len3(pn);
    for (uint32_t i = 0; i < t; i++) {
        uint32_t a = tris[3 * i], b = tris[3 * i + 1], c = tris[3 * i + 2];
        assert_true(a < p->n && b < p->n && c < p->n);
        assert_true(a != b && b != c && a != c);
        const float *A = p->pos + 3 * p->idx[a], *B = p->pos + 3 * p->idx[b],
                    *C = p->pos + 3 * p->idx[c];
        double u[3] = {(double)B[0] - A[0], (double)B[1] - A[1], (double)B[2] - A[2]};
        double v[3] = {(double)C[0] - A[0], (double)C[1] - A[1], (double)C[2] - A[2]};
        double w[3];
        cross3(u, v, w);
        double wl = len3(w);
        r.area += wl / 2;
        double d = wl > 0 && pl > 0 ? (w[0] * pn[0] + w[1] * pn[1] + w[2] * pn[2]) / (wl * pl) : 0;
        if (d < r.min_dot)
            r.min_dot = d;
    }
    free(tris);
    vt_tri_scratch_destroy(&s);
    return r;
}

/* The polygon is covered exactly (total area, to a relative tolerance) and no triangle faces
 * against the polygon's normal. */
static void expect_covers(const struct poly *p, const char *what)
{
    struct tri_result r = run_triangulate(p);
    double tol = 1e-4 * r.poly_area + 1e-9;
    if (fabs(r.area - r.poly_area) > tol)
        fail_msg("%s (%u vertices): triangles cover %.9g, the polygon has %.9g (%u triangles)",
                 what, p->n, r.area, r.poly_area, r.count);
    if (r.min_dot < 0.999)
        fail_msg("%s: a triangle is inverted or tilted (dot %.6f with the polygon normal)", what,
                 r.min_dot);
}

/* Rotation by angles (a, b, c) about x, y, z, then a translation. */
static void transform(struct poly *p, double a, double b, double c, const double t[3])
{
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    double m[3][3] = {
        {cb * cc, sa * sb * cc - ca * sc, ca * sb * cc + sa * sc},
        {cb * sc, sa * sb * sc + ca * cc, ca * sb * sc - sa * cc},
        {-sb, sa * cb, ca * cb},
    };
    for (uint32_t i = 0; i < p->n; i++) {
        double x = p->pos[3 * i], y = p->pos[3 * i + 1], z = p->pos[3 * i + 2];
        for (int k = 0; k < 3; k++)
            p->pos[3 * i + k] = (float)(m[k][0] * x + m[k][1] * y + m[k][2] * z + t[k]);
    }
}

static void reverse(struct poly *p)
{
    for (uint32_t i = 0, j = p->n - 1; i < j; i++, j--) {
        uint32_t t = p->idx[i];
        p->idx[i] = p->idx[j];
        p->idx[j] = t;
    }
}

/* Starts the polygon at corner k instead of 0. */
static void rotate_start(struct poly *p, uint32_t k)
{
    uint32_t *tmp = malloc((size_t)p->n * sizeof *tmp);
    assert_non_null(tmp);
    for (uint32_t i = 0; i < p->n; i++)
        tmp[i] = p->idx[(i + k) % p->n];
    memcpy(p->idx, tmp, (size_t)p->n * sizeof *tmp);
    free(tmp);
}

/* ---- shapes (in the xy plane) ---- */

static void make_spiral(struct poly *p, double turns, int steps_per_turn)
{
    /* A strip between r = 1 + 0.5 theta / 2pi and that plus 0.3: simple, deeply concave. */
    int steps = (int)(turns * steps_per_turn);
    for (int i = 0; i <= steps; i++) {
        double th = 2 * M_PI * i / steps_per_turn, r = 1 + 0.5 * th / (2 * M_PI);
        poly_add(p, r * cos(th), r * sin(th), 0);
    }
    for (int i = steps; i >= 0; i--) {
        double th = 2 * M_PI * i / steps_per_turn, r = 1.3 + 0.5 * th / (2 * M_PI);
        poly_add(p, r * cos(th), r * sin(th), 0);
    }
}

static void make_comb(struct poly *p, int teeth)
{
    /* A bar 1 high and teeth - 0.5 long, with teeth 0.5 wide and 5 high at x = i .. i + 0.5. */
    double w = teeth - 0.5;
    poly_add(p, 0, 0, 0);
    poly_add(p, w, 0, 0);
    for (int i = teeth - 1; i >= 0; i--) {
        if (i != teeth - 1)
            poly_add(p, i + 0.5, 1, 0);
        poly_add(p, i + 0.5, 6, 0);
        poly_add(p, i, 6, 0);
        if (i > 0)
            poly_add(p, i, 1, 0);
    }
}

/* Dart (arrowhead): concave at (2, 1). */
static void make_dart(struct poly *p)
{
    poly_add(p, 0, 0, 0);
    poly_add(p, 2, 1, 0);
    poly_add(p, 4, 0, 0);
    poly_add(p, 2, 4, 0);
}

static void triangulate_single_triangle(void **state)
{
    (void)state;
    struct poly p = {0};
    poly_add(&p, 0, 0, 0);
    poly_add(&p, 1, 0, 0);
    poly_add(&p, 0, 1, 0);
    struct tri_result r = run_triangulate(&p);
    assert_int_equal(r.count, 1);
    expect_covers(&p, "triangle");
    reverse(&p);
    expect_covers(&p, "clockwise triangle");
    poly_free(&p);
}

static void triangulate_convex_quad_two_triangles(void **state)
{
    (void)state;
    struct poly p = {0};
    poly_add(&p, 0, 0, 0);
    poly_add(&p, 2, 0, 0);
    poly_add(&p, 2, 1, 0);
    poly_add(&p, 0, 1, 0);
    assert_int_equal(run_triangulate(&p).count, 2);
    assert_true(near(run_triangulate(&p).area, 2.0, 1e-9));
    expect_covers(&p, "quad");
    reverse(&p);
    expect_covers(&p, "clockwise quad");
    poly_free(&p);
}

static void triangulate_concave_dart_covers_area(void **state)
{
    (void)state;
    for (uint32_t k = 0; k < 4; k++) {
        for (int rev = 0; rev < 2; rev++) {
            struct poly p = {0};
            make_dart(&p);
            if (rev)
                reverse(&p);
            rotate_start(&p, k);
            struct tri_result r = run_triangulate(&p);
            assert_int_equal(r.count, 2);
            assert_true(near(r.area, 6.0, 1e-6)); /* 4*4/2 - 4*1/2 */
            expect_covers(&p, "dart");
            poly_free(&p);
        }
    }
}

static void triangulate_concave_spiral_covers_area(void **state)
{
    (void)state;
    struct poly p = {0};
    make_spiral(&p, 3.5, 40);
    struct tri_result r = run_triangulate(&p);
    assert_int_equal(r.count, p.n - 2);
    expect_covers(&p, "spiral");
    for (uint32_t k = 1; k < p.n; k += 17) {
        rotate_start(&p, 17);
        expect_covers(&p, "spiral, other start");
    }
    reverse(&p);
    expect_covers(&p, "reversed spiral");
    poly_free(&p);
}

static void triangulate_comb_with_many_teeth_covers_area(void **state)
{
    (void)state;
    struct poly p = {0};
    make_comb(&p, 200);
    double want = 199.5 * 1 + 200 * 0.5 * 5; /* the bar and the teeth */
    struct tri_result r = run_triangulate(&p);
    assert_true(near(r.poly_area, want, 1e-3));
    expect_covers(&p, "comb");
    reverse(&p);
    expect_covers(&p, "reversed comb");
    rotate_start(&p, 5);
    expect_covers(&p, "comb, other start");
    poly_free(&p);
}

static void triangulate_rotated_planes(void **state)
{
    (void)state;
    struct rng g = {2024};
    for (int it = 0; it < 60; it++) {
        struct poly p = {0};
        switch (it % 3) {
        case 0: make_dart(&p); break;
        case 1: make_spiral(&p, 2, 24); break;
        default: make_comb(&p, 12); break;
        }
        double t[3] = {rng_unit(&g) * 100 - 50, rng_unit(&g) * 100 - 50, rng_unit(&g) * 100 - 50};
        transform(&p, rng_unit(&g) * 2 * M_PI, rng_unit(&g) * 2 * M_PI, rng_unit(&g) * 2 * M_PI, t);
        if (it % 2)
            reverse(&p);
        expect_covers(&p, "rotated polygon");
        poly_free(&p);
    }
    /* Exactly in the coordinate planes, both facings. */
    for (int axis = 0; axis < 3; axis++) {
        for (int rev = 0; rev < 2; rev++) {
            struct poly p = {0};
            make_comb(&p, 8);
            for (uint32_t i = 0; i < p.n; i++) {
                float x = p.pos[3 * i], y = p.pos[3 * i + 1];
                p.pos[3 * i + axis] = x;
                p.pos[3 * i + (axis + 1) % 3] = y;
                p.pos[3 * i + (axis + 2) % 3] = 3;
            }
            if (rev)
                reverse(&p);
            expect_covers(&p, "comb in a coordinate plane");
            poly_free(&p);
        }
    }
}

/* Star-shaped polygons (random radius at increasing angles) are simple but very concave. */
static void triangulate_random_star_shaped_polygons(void **state)
{
    (void)state;
    struct rng g = {77};
    for (int it = 0; it < 500; it++) {
        struct poly p = {0};
        uint32_t n = 5 + rng_below(&g, 60);
        for (uint32_t i = 0; i < n; i++) {
            double th = 2 * M_PI * (i + 0.8 * rng_unit(&g)) / n, r = 0.2 + rng_unit(&g) * 10;
            poly_add(&p, r * cos(th), r * sin(th), 0);
        }
        double t[3] = {rng_unit(&g) * 10, rng_unit(&g) * 10, rng_unit(&g) * 10};
        transform(&p, rng_unit(&g) * 6, rng_unit(&g) * 6, rng_unit(&g) * 6, t);
        expect_covers(&p, "random star-shaped polygon");
        poly_free(&p);
    }
}

static void triangulate_collinear_vertices(void **state)
{
    (void)state;
    /* A square with extra points along its edges: convex, with straight corners. */
    struct poly p = {0};
    poly_add(&p, 0, 0, 0);
    poly_add(&p, 1, 0, 0);
    poly_add(&p, 2, 0, 0);
    poly_add(&p, 2, 1, 0);
    poly_add(&p, 2, 2, 0);
    poly_add(&p, 1, 2, 0);
    poly_add(&p, 0, 2, 0);
    poly_add(&p, 0, 1, 0);
    for (uint32_t k = 0; k < p.n; k++) {
        rotate_start(&p, 1);
        expect_covers(&p, "square with edge midpoints");
        struct tri_result r = run_triangulate(&p);
        assert_true(r.count >= 2);
    }
    poly_free(&p);
    /* A quad that is a triangle with a point on one edge, from every start and winding. */
    for (int rev = 0; rev < 2; rev++) {
        struct poly q = {0};
        poly_add(&q, 0, 0, 0);
        poly_add(&q, 1, 0, 0);
        poly_add(&q, 2, 0, 0);
        poly_add(&q, 0, 2, 0);
        if (rev)
            reverse(&q);
        for (uint32_t k = 0; k < 4; k++) {
            rotate_start(&q, 1);
            expect_covers(&q, "quad with a straight corner");
            assert_true(near(run_triangulate(&q).area, 2.0, 1e-9));
        }
        poly_free(&q);
    }
    /* An L shape (concave) with collinear points on its long edges. */
    struct poly l = {0};
    poly_add(&l, 0, 0, 0);
    poly_add(&l, 1, 0, 0);
    poly_add(&l, 2, 0, 0);
    poly_add(&l, 3, 0, 0);
    poly_add(&l, 3, 1, 0);
    poly_add(&l, 2, 1, 0);
    poly_add(&l, 1, 1, 0);
    poly_add(&l, 1, 2, 0);
    poly_add(&l, 1, 3, 0);
    poly_add(&l, 0, 3, 0);
    poly_add(&l, 0, 2, 0);
    poly_add(&l, 0, 1, 0);
    for (uint32_t k = 0; k < l.n; k++) {
        rotate_start(&l, 1);
        expect_covers(&l, "L with collinear points");
        assert_true(near(run_triangulate(&l).area, 5.0, 1e-6));
    }
    poly_free(&l);
}

static void triangulate_degenerate_polygons_give_no_triangles(void **state)
{
    (void)state;
    struct poly p = {0};
    for (int i = 0; i < 5; i++)
        poly_add(&p, 1.5, -2, 3);
    assert_int_equal(run_triangulate(&p).count, 0);
    p.n = 3;
    assert_int_equal(run_triangulate(&p).count, 0);
    poly_free(&p);
    struct poly line = {0};
    for (int i = 0; i < 6; i++)
        poly_add(&line, i, 2 * i, -i);
    assert_int_equal(run_triangulate(&line).count, 0);
    poly_free(&line);
    struct poly two = {0};
    poly_add(&two, 0, 0, 0);
    poly_add(&two, 1, 0, 0);
    assert_int_equal(run_triangulate(&two).count, 0);
    poly_free(&two);
}

static void triangulate_repeated_corners_still_cover(void **state)
{
    (void)state;
    struct poly p = {0};
    poly_add(&p, 0, 0, 0);
    poly_add(&p, 2, 0, 0);
    poly_add(&p, 2, 0, 0); /* written twice */
    poly_add(&p, 2, 2, 0);
    poly_add(&p, 1, 1, 0); /* concave notch */
    poly_add(&p, 0, 2, 0);
    poly_add(&p, 0, 0, 0); /* closes on itself */
    expect_covers(&p, "polygon with repeated corners");
    poly_free(&p);
}

static void circle(struct poly *p, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++)
        poly_add(p, 50 * cos(2 * M_PI * i / n), 50 * sin(2 * M_PI * i / n), 7);
}

/* The least CPU time of `runs` triangulations of the n-gon (the least: other processes and
 * interrupts only ever add time). */
static double circle_cpu(uint32_t n, int runs)
{
    struct poly p = {0};
    circle(&p, n);
    struct vt_tri_scratch s;
    memset(&s, 0, sizeof s);
    uint32_t *tris = malloc(((size_t)n + 1) * 3 * sizeof *tris);
    assert_non_null(tris);
    double best = INFINITY;
    for (int r = 0; r < runs; r++) {
        double t0 = cpu_s();
        uint32_t t = vt_triangulate(p.pos, p.idx, p.n, tris, &s);
        double dt = cpu_s() - t0;
        assert_true(t != UINT32_MAX && t >= n - 10);
        if (dt < best)
            best = dt;
    }
    free(tris);
    vt_tri_scratch_destroy(&s);
    poly_free(&p);
    return best;
}

/* A convex polygon is triangulated in linear time. Checked by how CPU time grows from 500 to
 * 10,000 corners, not by a bound in seconds: linear work grows 20 times (measured 13-21, in
 * optimised and AddressSanitizer builds), quadratic work (an ear clipper that tests every
 * corner against every ear) 400 times; the test fails above 20^1.5 = 89. */
static void triangulate_10000_vertex_circle_in_linear_time(void **state)
{
    (void)state;
    struct poly p = {0};
    circle(&p, 10000);
    struct tri_result r = run_triangulate(&p);
    assert_true(r.count >= 9990);
    assert_false(r.over_budget);
    expect_covers(&p, "circle");
    poly_free(&p);

    double small = circle_cpu(500, 41), big = circle_cpu(10000, 9);
    double growth = big / fmax(small, 1e-7);
    if (growth > 89.4)
        fail_msg("triangulating 20 times the corners of a circle took %.0f times the CPU time "
                 "(%.6f s for 500, %.6f s for 10,000): not linear",
                 growth, small, big);
}

/* A star (every other corner reflex) is ear-clipped within the clipper's budget of 10^8
 * point-in-triangle tests. At 10,000 corners it uses about 28% of it (work grows as n^2 here;
 * a star of 19,000 corners is past it: tests/bench/unit_timing.c --budget), so a clipper doing
 * 3.6 times today's tests runs out (one that tests every corner against each ear, not only the
 * reflex ones, does) and fans the rest, which folds the star over itself: over_budget and
 * expect_covers fail, on any machine. The CPU-time bound is a backstop for work the budget
 * does not count (0.25 s optimised, 2.1 s under AddressSanitizer). */
static void triangulate_10000_vertex_star_within_budget(void **state)
{
    (void)state;
    struct poly p = {0};
    for (int i = 0; i < 10000; i++) {
        double r = i % 2 ? 40 : 50;
        poly_add(&p, r * cos(2 * M_PI * i / 10000), r * sin(2 * M_PI * i / 10000), 0);
    }
    double t0 = cpu_s();
    struct tri_result r = run_triangulate(&p);
    double dt = cpu_s() - t0;
    assert_false(r.over_budget);
    expect_covers(&p, "star");
    expect_cpu_within(dt, 5, "triangulating a 10,000-vertex star");
    poly_free(&p);
}

static void polygon_normal_is_newell_vector(void **state)
{
    (void)state;
    struct poly p = {0};
    poly_add(&p, 0, 0, 5);
    poly_add(&p, 3, 0, 5);
    poly_add(&p, 3, 2, 5);
    poly_add(&p, 0, 2, 5);
    float n[3];
    vt_polygon_normal(p.pos, p.idx, p.n, n);
    assert_true(n[0] == 0 && n[1] == 0);
    assert_float_equal(n[2], 12.0f, 1e-5); /* twice the area, along +z for CCW */
    reverse(&p);
    vt_polygon_normal(p.pos, p.idx, p.n, n);
    assert_float_equal(n[2], -12.0f, 1e-5);
    /* Rotated: the normal follows the plane. */
    double t[3] = {1, 2, 3};
    reverse(&p);
    transform(&p, 0.3, 1.1, -0.7, t);
    vt_polygon_normal(p.pos, p.idx, p.n, n);
    double e1[3] = {p.pos[3] - p.pos[0], p.pos[4] - p.pos[1], p.pos[5] - p.pos[2]};
    double e2[3] = {p.pos[9] - p.pos[0], p.pos[10] - p.pos[1], p.pos[11] - p.pos[2]};
    double want[3];
    cross3(e1, e2, want);
    for (int k = 0; k < 3; k++)
        assert_float_equal(n[k], (float)(want[k] * 2), 1e-3);
    poly_free(&p);
}

static void polygon_normal_of_bow_tie_is_not_zero(void **state)
{
    (void)state;
    struct poly p = {0};
    poly_add(&p, 0, 0, 0);
    poly_add(&p, 1, 1, 0);
    poly_add(&p, 1, 0, 0);
    poly_add(&p, 0, 1, 0);
    float n[3];
    vt_polygon_normal(p.pos, p.idx, p.n, n);
    assert_true(n[0] == 0 && n[1] == 0);
    assert_true(fabsf(n[2]) > 0.1f);
    poly_free(&p);
}

/* Through the pipeline: a concave face in the OBJ comes out as non-inverted triangles. */
static void triangulate_obj_concave_face_not_folded(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 2 1 0\nv 4 0 0\nv 2 4 0\nf 2 3 4 1\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(p->index_count, 6);
    double area = 0;
    for (uint64_t t = 0; t < p->index_count; t += 3) {
        const float *a = vert_pos(p, prim_index(p, t)), *b = vert_pos(p, prim_index(p, t + 1)),
                    *d = vert_pos(p, prim_index(p, t + 2));
        double z = ((double)b[0] - a[0]) * ((double)d[1] - a[1]) -
                   ((double)b[1] - a[1]) * ((double)d[0] - a[0]);
        assert_true(z > 0); /* counter-clockwise like the face */
        area += z / 2;
    }
    assert_true(near(area, 6.0, 1e-6));
    conv_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(triangulate_single_triangle),
        cmocka_unit_test(triangulate_convex_quad_two_triangles),
        cmocka_unit_test(triangulate_concave_dart_covers_area),
        cmocka_unit_test(triangulate_concave_spiral_covers_area),
        cmocka_unit_test(triangulate_comb_with_many_teeth_covers_area),
        cmocka_unit_test(triangulate_rotated_planes),
        cmocka_unit_test(triangulate_random_star_shaped_polygons),
        cmocka_unit_test(triangulate_collinear_vertices),
        cmocka_unit_test(triangulate_degenerate_polygons_give_no_triangles),
        cmocka_unit_test(triangulate_repeated_corners_still_cover),
        cmocka_unit_test(triangulate_10000_vertex_circle_in_linear_time),
        cmocka_unit_test(triangulate_10000_vertex_star_within_budget),
        cmocka_unit_test(polygon_normal_is_newell_vector),
        cmocka_unit_test(polygon_normal_of_bow_tie_is_not_zero),
        cmocka_unit_test(triangulate_obj_concave_face_not_folded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
