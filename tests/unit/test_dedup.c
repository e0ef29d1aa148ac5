/* Vertex merging and index sizes. */
#include "unit_util.c"

/* A flat grid of w x h quads over (w+1) x (h+1) shared positions. With `separate`, every quad
 * writes its own four v records (as some exporters do). */
static char *grid(int w, int h, bool separate, bool with_uv)
{
    struct sbuf b = {0};
    if (separate) {
        for (int y = 0; y < h; y++) {
            for (int x = 0; x < w; x++) {
                sb_printf(&b, "v %d %d 0\nv %d %d 0\nv %d %d 0\nv %d %d 0\n", x, y, x + 1, y, x + 1,
                          y + 1, x, y + 1);
                sb_puts(&b, "f -4 -3 -2 -1\n");
            }
        }
        return b.p;
    }
    for (int y = 0; y <= h; y++) {
        for (int x = 0; x <= w; x++) {
            sb_printf(&b, "v %d %d 0\n", x, y);
            if (with_uv)
                sb_printf(&b, "vt %.6f %.6f\n", (double)x / w, (double)y / h);
        }
    }
    for (int y = 0; y < h; y++) {
        for (int x = 0; x < w; x++) {
            int a = y * (w + 1) + x + 1, c = a + w + 1;
            if (with_uv)
                sb_printf(&b, "f %d/%d %d/%d %d/%d %d/%d\n", a, a, a + 1, a + 1, c + 1, c + 1, c,
                          c);
            else
                sb_printf(&b, "f %d %d %d %d\n", a, a + 1, c + 1, c);
        }
    }
    return b.p;
}

/* Every triangle of p is one half of a unit grid cell: area 1/2, facing +z; and they are all
 * there, lists or strips. */
static void expect_grid_triangles(const struct vt_primitive *p)
{
    uint64_t n;
    uint32_t *tri = prim_triangles(p, &n);
    assert_int_equal(n, p->list_count);
    for (uint64_t t = 0; t < n; t += 3) {
        uint32_t i0 = tri[t], i1 = tri[t + 1], i2 = tri[t + 2];
        assert_true(i0 < p->vertex_count && i1 < p->vertex_count && i2 < p->vertex_count);
        const float *a = vert_pos(p, i0), *b = vert_pos(p, i1), *c = vert_pos(p, i2);
        double z = ((double)b[0] - a[0]) * ((double)c[1] - a[1]) -
                   ((double)b[1] - a[1]) * ((double)c[0] - a[0]);
        if (z != 1.0)
            fail_msg("triangle %llu has twice-area %g", (unsigned long long)(t / 3), z);
    }
    free(tri);
}

static void dedup_hundred_quads_share_corners(void **state)
{
    (void)state;
    char *text = grid(10, 10, false, false);
    struct conv c;
    conv_ok(&c, text, NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 121);
    assert_int_equal(s.faces, 100);
    assert_int_equal(s.triangles, 200);
    assert_int_equal(s.vertices, 121); /* 400 corners, 121 distinct */
    expect_grid_triangles(first_prim(c.m, 4));
    conv_free(&c);
    free(text);
}

static void dedup_positions_written_twice_are_merged(void **state)
{
    (void)state;
    char *text = grid(10, 10, true, false);
    struct conv c;
    conv_ok(&c, text, NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 400);
    assert_int_equal(s.vertices, 121);
    expect_grid_triangles(first_prim(c.m, 4));
    conv_free(&c);
    free(text);
}

static void dedup_keeps_vertices_that_differ_in_one_attribute(void **state)
{
    (void)state;
    struct conv c;
    /* The same position with two texture coordinates (a UV seam) stays two vertices. */
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
            "f 1/1 2/2 3/3\nf 1/5 3/3 4/4\n",
            NULL);
    assert_int_equal(conv_stats(&c).vertices, 5);
    conv_free(&c);
    /* Same with colours: v 0 0 0 red and v 0 0 0 blue are different vertices. */
    conv_ok(&c, "v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nv 0 0 0 0 0 1\nf 1 2 3\nf 4 2 3\n",
            NULL);
    assert_int_equal(conv_stats(&c).vertices, 4);
    conv_free(&c);
}

static void dedup_merges_lines_and_points(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 1 1 0\nl 1 2 3 1\nl 2 3\np 1 2 1 3\n", NULL);
    const struct vt_primitive *l = first_prim(c.m, 1), *p = first_prim(c.m, 0);
    assert_int_equal(l->vertex_count, 3);
    assert_int_equal(l->index_count, 8);
    assert_int_equal(p->vertex_count, 3);
    assert_int_equal(p->index_count, 4);
    conv_free(&c);
}

static int manifest_index_type(const struct vt_model *m)
{
    cJSON *j = manifest_json(m);
    const cJSON *mesh = cJSON_GetArrayItem(json_get(j, "meshes"), 0);
    const cJSON *prim = cJSON_GetArrayItem(json_get(mesh, "primitives"), 0);
    int acc = (int)json_num(prim, "indices");
    const cJSON *a = cJSON_GetArrayItem(json_get(j, "accessors"), acc);
    int type = (int)json_num(a, "componentType");
    cJSON_Delete(j);
    return type;
}

static void dedup_16_bit_indices_up_to_65535_vertices(void **state)
{
    (void)state;
    char *text = grid(254, 256, false, false); /* 255 * 257 = 65535 positions */
    struct conv c;
    conv_ok(&c, text, NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(p->vertex_count, 65535);
    assert_int_equal(p->index_size, 2);
    assert_int_equal(p->ibuf.size, p->index_count * 2);
    assert_int_equal(manifest_index_type(c.m), 5123); /* UNSIGNED_SHORT */
    expect_grid_triangles(p);
    conv_free(&c);
    free(text);
}

static void dedup_16_bit_windows_from_65536_vertices(void **state)
{
    (void)state;
    char *text = grid(255, 255, false, false); /* 256 * 256 = 65536 positions */
    struct conv c;
    conv_ok(&c, text, NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(p->vertex_count, 65536);
    assert_int_equal(p->index_size, 2);
    assert_int_equal(p->ibuf.size, p->index_count * 2);
    assert_int_equal(manifest_index_type(c.m), 5123); /* UNSIGNED_SHORT */
    /* Windows: consecutive runs covering every index, each over at most 65,535 vertices
     * (65,535 itself restarts primitives in WebGL 2). */
    assert_true(p->window_count >= 2 && p->window_count <= 4);
    uint64_t next = 0;
    for (uint32_t w = 0; w < p->window_count; w++) {
        const struct vt_window *win = &p->windows[w];
        assert_int_equal(win->first_index, next);
        assert_true(win->vertex_count <= 65535);
        assert_true(win->first_vertex + win->vertex_count <= p->vertex_count);
        next += win->index_count;
    }
    assert_int_equal(next, p->index_count);
    /* This grid's quads are written so that their triangles do not follow each other across
     * an edge: strips would barely be shorter, so the runs stay lists. */
    for (uint32_t w = 0; w < p->window_count; w++)
        assert_int_equal(p->windows[w].mode, 4);
    expect_grid_triangles(p);
    /* the largest vertex is really used */
    uint32_t mx = 0;
    for (uint64_t i = 0; i < p->index_count; i++) {
        uint32_t v = prim_index(p, i);
        mx = v > mx ? v : mx;
    }
    assert_int_equal(mx, 65535);
    /* A glTF primitive per window, each with its own POSITION bounds inside the whole. */
    cJSON *j = manifest_json(c.m);
    const cJSON *prims = json_get(cJSON_GetArrayItem(json_get(j, "meshes"), 0), "primitives");
    assert_int_equal(cJSON_GetArraySize(prims), (int)p->window_count);
    conv_free(&c);
    cJSON_Delete(j);
    free(text);
}

/* Quads written as exporters often do, each one's second triangle sharing an edge with the
 * next one's first: big runs become triangle strips, with every triangle kept, wound as in the
 * file (here facing -z), and the strips' joins left out of the counts. */
static void dedup_big_runs_of_quads_in_order_become_strips(void **state)
{
    (void)state;
    const int w = 300, h = 300;
    struct sbuf b = {0};
    for (int y = 0; y <= h; y++)
        for (int x = 0; x <= w; x++)
            sb_printf(&b, "v %d %d 0\n", x, y);
    for (int y = 0; y < h; y++) {
        for (int x = 0; x < w; x++) {
            int a = y * (w + 1) + x + 1, c = a + w + 1;
            sb_printf(&b, "f %d %d %d %d\n", a, c, c + 1, a + 1);
        }
    }
    struct conv c;
    conv_ok(&c, b.p, NULL);
    sb_free(&b);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(conv_stats(&c).triangles, 2 * w * h);
    assert_int_equal(p->list_count, 6 * w * h);
    assert_true(p->window_count >= 2);
    assert_int_equal(p->windows[0].mode, 5);
    assert_true(p->index_count < p->list_count / 2);
    uint64_t n;
    uint32_t *tri = prim_triangles(p, &n);
    assert_int_equal(n, p->list_count);
    for (uint64_t t = 0; t < n; t += 3) {
        const float *p0 = vert_pos(p, tri[t]), *p1 = vert_pos(p, tri[t + 1]),
                    *p2 = vert_pos(p, tri[t + 2]);
        double z = ((double)p1[0] - p0[0]) * ((double)p2[1] - p0[1]) -
                   ((double)p1[1] - p0[1]) * ((double)p2[0] - p0[0]);
        if (z != -1.0)
            fail_msg("triangle %llu has twice-area %g", (unsigned long long)(t / 3), z);
    }
    free(tri);
    /* The manifest: a primitive per run, strips as mode 5. */
    cJSON *j = manifest_json(c.m);
    const cJSON *prims = json_get(cJSON_GetArrayItem(json_get(j, "meshes"), 0), "primitives");
    assert_int_equal(cJSON_GetArraySize(prims), (int)p->window_count);
    assert_int_equal(json_num(cJSON_GetArrayItem(prims, 0), "mode"), 5);
    cJSON_Delete(j);
    conv_free(&c);
}

static void dedup_32_bit_indices_when_a_triangle_spans_65535_vertices(void **state)
{
    (void)state;
    char *grid_text = grid(255, 255, false, false);
    struct sbuf b = {0};
    sb_puts(&b, grid_text);
    sb_puts(&b, "f 1 2 65536\n"); /* the first vertex and the last */
    free(grid_text);
    struct conv c;
    conv_ok(&c, b.p, NULL);
    sb_free(&b);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(p->vertex_count, 65536);
    assert_int_equal(p->index_size, 4);
    assert_int_equal(p->window_count, 0);
    assert_int_equal(manifest_index_type(c.m), 5125); /* UNSIGNED_INT */
    conv_free(&c);
}

static void dedup_grid_with_texcoords(void **state)
{
    (void)state;
    char *text = grid(30, 20, false, true);
    struct conv c;
    conv_ok(&c, text, NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.vertices, 31 * 21);
    const struct vt_primitive *p = first_prim(c.m, 4);
    expect_grid_triangles(p);
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        const float *v = vert_pos(p, i), *uv = vert_attr(p, i, p->layout.texcoord_offset);
        assert_true(near(uv[0], v[0] / 30.0, 1e-6));
        assert_true(near(uv[1], 1.0 - v[1] / 20.0, 1e-6));
    }
    conv_free(&c);
    free(text);
}

/* Big primitives are built by two threads and merged: the result must be the same bytes. */
static void dedup_threads_2_build_the_same_buffers(void **state)
{
    (void)state;
    const int w = 300, h = 300; /* 360,000 corners in one primitive */
    struct sbuf b = {0};
    for (int y = 0; y <= h; y++) {
        for (int x = 0; x <= w; x++) {
            sb_printf(&b, "v %d %d %.5f\n", x, y, sin(x * 0.05) * cos(y * 0.07) * 3);
            sb_printf(&b, "vt %.5f %.5f\n", (double)x / w, (double)y / h);
        }
    }
    for (int y = 0; y < h; y++) {
        for (int x = 0; x < w; x++) {
            int a = y * (w + 1) + x + 1, c = a + w + 1;
            if ((x + y) % 7 == 0) /* some corners with a different uv: not merged */
                sb_printf(&b, "f %d/1 %d/%d %d/%d %d/%d\n", a, a + 1, a + 1, c + 1, c + 1, c, c);
            else
                sb_printf(&b, "f %d/%d %d/%d %d/%d %d/%d\n", a, a, a + 1, a + 1, c + 1, c + 1, c,
                          c);
        }
    }
    struct conv c1, c2;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    conv_ok(&c1, b.p, &o);
    o.threads = 2;
    conv_ok(&c2, b.p, &o);
    sb_free(&b);
    struct vt_model_stats s1 = conv_stats(&c1), s2 = conv_stats(&c2);
    assert_int_equal(s1.triangles, 2 * w * h);
    assert_true(s1.vertices > (uint64_t)(w + 1) * (h + 1));
    assert_true(s1.vertices < (uint64_t)(w + 1) * (h + 1) * 2);
    assert_memory_equal(&s1, &s2, sizeof s1);
    assert_int_equal(c1.m->prim_count, 1);
    assert_int_equal(c2.m->prim_count, 1);
    const struct vt_primitive *p = &c1.m->prims[0], *q = &c2.m->prims[0];
    assert_int_equal(p->vertex_count, q->vertex_count);
    assert_int_equal(p->index_count, q->index_count);
    assert_int_equal(p->index_size, 2); /* in windows */
    assert_int_equal(q->index_size, p->index_size);
    assert_int_equal(q->window_count, p->window_count);
    assert_memory_equal(p->windows, q->windows, p->window_count * sizeof *p->windows);
    assert_memory_equal(p->vbuf.data, q->vbuf.data, p->vertex_count * p->layout.stride);
    assert_memory_equal(p->ibuf.data, q->ibuf.data, p->index_count * p->index_size);
    assert_memory_equal(p->min, q->min, sizeof p->min);
    assert_memory_equal(p->max, q->max, sizeof p->max);
    conv_free(&c1);
    conv_free(&c2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(dedup_hundred_quads_share_corners),
        cmocka_unit_test(dedup_positions_written_twice_are_merged),
        cmocka_unit_test(dedup_keeps_vertices_that_differ_in_one_attribute),
        cmocka_unit_test(dedup_merges_lines_and_points),
        cmocka_unit_test(dedup_16_bit_indices_up_to_65535_vertices),
        cmocka_unit_test(dedup_16_bit_windows_from_65536_vertices),
        cmocka_unit_test(dedup_32_bit_indices_when_a_triangle_spans_65535_vertices),
        cmocka_unit_test(dedup_big_runs_of_quads_in_order_become_strips),
        cmocka_unit_test(dedup_grid_with_texcoords),
        cmocka_unit_test(dedup_threads_2_build_the_same_buffers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
