/* The OBJ parser's faces, lines and points (converter/src/obj_faces.c): the corner forms
 * (v, v/vt, v/vt/vn, v//vn), negative and forward indices, index errors with their place, a
 * texcoord index out of range as a warning, lines and points, elements too short, zero-area
 * faces dropped, the bounding box of used positions only, a 10,000-corner face within budget.
 * Through vt_model_convert on in-memory file sets. */
#include "unit_util.c"
#include "obj_util.c"

/* ---- face forms ---- */

static void obj_face_v_only(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 3);
    assert_int_equal(s.faces, 1);
    assert_int_equal(s.triangles, 1);
    assert_int_equal(s.vertices, 3);
    assert_int_equal(vt_model_warning_count(c.m), 0);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_non_null(p);
    assert_int_equal(p->layout.texcoord_offset, -1);
    assert_true(p->layout.normal_offset >= 0);
    assert_true(has_triangle(c.m, P000, P100, P010));
    conv_free(&c);
}

static void obj_face_v_vt_sets_texcoords(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0.25\nvt 0 1\nf 1/1 2/2 3/3\n", NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.texcoords, 3);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_true(p->layout.texcoord_offset >= 0);
    const float *v = find_vertex(p, 1, 0, 0);
    assert_non_null(v);
    const float *uv = (const float *)((const uint8_t *)v + p->layout.texcoord_offset);
    assert_true(uv[0] == 1.0f);
    assert_true(uv[1] == 0.75f); /* glTF's v runs down: 1 - 0.25 */
    conv_free(&c);
}

static void obj_face_v_vt_vn_keeps_given_normal(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 -3\nf 1/1/1 2/1/1 3/1/1\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_true(p->layout.texcoord_offset >= 0);
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        const float *n = vert_attr(p, i, p->layout.normal_offset);
        assert_true(n[0] == 0 && n[1] == 0 && n[2] == -1.0f);
    }
    conv_free(&c);
}

static void obj_face_v_vn_has_no_texcoords(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 1 0 0\nf 1//1 2//1 3//1\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_int_equal(p->layout.texcoord_offset, -1);
    const float *n = vert_attr(p, 0, p->layout.normal_offset);
    assert_true(n[0] == 1.0f && n[1] == 0 && n[2] == 0);
    assert_int_equal(conv_stats(&c).normals, 1);
    conv_free(&c);
}

static void obj_face_forms_mixed_in_one_file(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n"
            "f 1 2 3\n"
            "f 2/2 4/1 3/3\n"
            "f 1/1/1 2/2/1 4/1/1\n"
            "f 1//1 4//1 3//1\n"
            "f 1/1 2 3//1\n", /* mixed within one face */
            NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.faces, 5);
    assert_int_equal(s.triangles, 5);
    assert_true(has_triangle(c.m, P100, P110, P010));
    assert_true(has_triangle(c.m, P000, P110, P010));
    conv_free(&c);
}

static void obj_negative_indices_refer_to_latest_records(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
            "f -3 -2 -1\n"
            "v 5 5 5\nv 6 5 5\nv 5 6 5\nvt 0.5 0.5\nvn 0 1 0\n"
            "f -3/-1/-1 -2/-1/-1 -1/-1/-1\n"
            "f -6//1 -2//-1 -1//-1\n",
            NULL);
    const float a[3] = {5, 5, 5}, b[3] = {6, 5, 5}, d[3] = {5, 6, 5};
    assert_true(has_triangle(c.m, P000, P100, P010));
    assert_true(has_triangle(c.m, a, b, d));
    assert_true(has_triangle(c.m, P000, b, d));
    assert_int_equal(conv_stats(&c).triangles, 3);
    conv_free(&c);
}

static void obj_forward_reference_within_file_is_accepted(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n", NULL);
    assert_true(has_triangle(c.m, P000, P100, P010));
    conv_free(&c);
}

/* ---- index errors ---- */

static void obj_rejects_index_out_of_range(void **state)
{
    (void)state;
    expect_error("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 9\nv 0 1 0\nv 1 1 0\n", VT_ERR_PARSE,
                 "bad.obj:3:7: vertex index 9 out of range (4 positions)");
}

static void obj_rejects_relative_index_out_of_range(void **state)
{
    (void)state;
    expect_error("m.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", VT_ERR_PARSE,
                 "m.obj:3:9: relative vertex index -3 out of range (2 positions so far)");
}

static void obj_rejects_index_zero(void **state)
{
    (void)state;
    expect_error("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 2\n", VT_ERR_PARSE,
                 "m.obj:4:5: vertex index 0 is invalid (OBJ indices start at 1)");
    expect_error("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/0 3/1\n", VT_ERR_PARSE,
                 "m.obj:5:9: texture coordinate index 0 is invalid (OBJ indices start at 1)");
}

static void obj_rejects_malformed_corners_with_column(void **state)
{
    (void)state;
    static const struct {
        const char *line, *want;
    } cases[] = {
        {"f 1 2 a", "m.obj:4:7: invalid vertex index 'a'"},
        {"f 1 2/x 3", "m.obj:4:7: invalid texture coordinate index 'x'"},
        {"f 1 2 3x", "m.obj:4:7: invalid vertex index '3x'"},
        {"f 1 2 3/1/1/1", "m.obj:4:12: unexpected '/' in f vertex '3/1/1/1'"},
        {"f 1 2 1.5", "m.obj:4:7: invalid vertex index '1.5'"},
        {"l 1 2,3", "m.obj:4:5: invalid vertex index '2,3'"},
        {"f 0x1 2 3", "m.obj:4:3: invalid vertex index '0x1'"},
        {"v 1 2 x", "m.obj:4:7: invalid number 'x'"},
        {"vn 0 1", "m.obj:4:3: 'vn' needs 3 values, found 2"},
        {"vt", "m.obj:4:3: 'vt' needs at least 1 coordinate"},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        char text[256];
        snprintf(text, sizeof text, "v 0 0 0\nv 1 0 0\nv 0 1 0\n%s\n", cases[i].line);
        expect_error("m.obj", text, VT_ERR_PARSE, cases[i].want);
    }
}

static void obj_texcoord_index_out_of_range_is_warning(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/7 3/1\nf 1//4 2//4 3//4\n", NULL);
    assert_int_equal(count_warnings(c.m, VT_WARN_INDEX, 5), 1);
    assert_int_equal(count_warnings(c.m, VT_WARN_INDEX, 6), 1);
    const struct vt_warning *w = find_warning(c.m, VT_WARN_INDEX);
    assert_int_equal(w->column, 9);
    assert_string_equal(w->message,
                        "texture coordinate index 7 out of range (1 texture coordinates); "
                        "ignored");
    assert_int_equal(conv_stats(&c).triangles, 2);
    conv_free(&c);
}

/* ---- lines and points ---- */

static void obj_lines_and_points(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 1\n"
            "l 1 2 3 4 1\n"
            "l 1/1 3/2\n"
            "p 1 3\n"
            "p 2\n",
            NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.lines, 5);
    assert_int_equal(s.points, 3);
    assert_int_equal(s.triangles, 0);
    assert_int_equal(s.primitives, 2);
    const struct vt_primitive *l = first_prim(c.m, 1), *p = first_prim(c.m, 0);
    assert_non_null(l);
    assert_non_null(p);
    assert_int_equal(l->index_count, 10);
    assert_int_equal(p->index_count, 3);
    assert_int_equal(l->layout.normal_offset, -1); /* lines have no normals */
    assert_int_equal(p->layout.normal_offset, -1);
    const float *v = vert_pos(p, prim_index(p, 1));
    assert_true(v[0] == 1 && v[1] == 1 && v[2] == 0);
    conv_free(&c);
}

static void obj_too_short_elements_dropped_with_warning(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nl 1\np\nf 1 2 3\n", NULL);
    assert_int_equal(count_warnings(c.m, VT_WARN_DEGENERATE_FACE, 4), 1);
    assert_int_equal(count_warnings(c.m, VT_WARN_DEGENERATE_FACE, 5), 1);
    assert_int_equal(count_warnings(c.m, VT_WARN_DEGENERATE_FACE, 6), 1);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.faces, 1);
    assert_int_equal(s.degenerate_faces, 3);
    conv_free(&c);
}

static void obj_without_elements_is_empty(void **state)
{
    (void)state;
    struct conv c;
    conv_text(&c, "", NULL);
    assert_int_equal(c.st, VT_ERR_EMPTY);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\n# no faces\n", NULL);
    assert_int_equal(c.st, VT_ERR_EMPTY);
    conv_free(&c);
}

static void obj_bbox_covers_only_used_positions(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 -2\nv 0 1 0\nv 100 100 100\nv -7 3 1\nf 1 2 3\np 5\n", NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_true(s.bbox_min[0] == -7 && s.bbox_min[1] == 0 && s.bbox_min[2] == -2);
    assert_true(s.bbox_max[0] == 1 && s.bbox_max[1] == 3 && s.bbox_max[2] == 1);
    conv_free(&c);
}

static void obj_zero_area_faces_dropped_and_counted(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 50 50 50\n"
            "f 1 2 3\n"
            "f 1 2 4\n"    /* collinear */
            "f 5 5 5\n"    /* one point */
            "f 1 2 2 3\n", /* a repeated corner, still a triangle */
            NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.faces, 4);
    assert_int_equal(s.triangles, 2);
    assert_int_equal(s.degenerate_faces, 2);
    assert_true(count_warnings(c.m, VT_WARN_DEGENERATE_FACE, 0) >= 1);
    conv_free(&c);
}

static void obj_bbox_ignores_dropped_faces(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 50 50 50\nf 1 2 3\nf 4 4 4\n", NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.degenerate_faces, 1);
    assert_true(s.bbox_max[0] == 1 && s.bbox_max[1] == 1 && s.bbox_max[2] == 0);
    assert_int_equal(s.vertices, 3);
    conv_free(&c);
}

/* A 10,000-corner star face (the default face limit; every other corner reflex) is ear-clipped
 * within the clipper's budget: no triangulation warning, all 9,998 triangles. A triangulation
 * that does several times today's point-in-triangle tests runs out of budget and warns, on
 * any machine (test_triangulate.c's star uses 28% of it). The CPU-time bound (0.26 s
 * optimised, 1.9 s under AddressSanitizer: tests/bench/unit_timing.c) is a backstop for work
 * the budget does not count, such as a parser or de-duplication that turns quadratic on one
 * long line. */
static void obj_10000_corner_face_converts_within_budget(void **state)
{
    (void)state;
    struct sbuf b = {0};
    for (int i = 0; i < 10000; i++) {
        double r = i % 2 ? 9 : 10; /* a star: concave everywhere */
        sb_printf(&b, "v %.6f %.6f 0\n", r * cos(2 * M_PI * i / 10000),
                  r * sin(2 * M_PI * i / 10000));
    }
    sb_puts(&b, "f");
    for (int i = 1; i <= 10000; i++)
        sb_printf(&b, " %d", i);
    sb_puts(&b, "\n");
    double t0 = cpu_s();
    struct conv c;
    conv_ok(&c, b.p, NULL);
    double dt = cpu_s() - t0;
    assert_int_equal(conv_stats(&c).triangles, 9998);
    assert_int_equal(count_warnings(c.m, VT_WARN_TRIANGULATION, 0), 0);
    expect_cpu_within(dt, 5, "converting a 10,000-corner star face");
    conv_free(&c);
    sb_free(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(obj_face_v_only),
        cmocka_unit_test(obj_face_v_vt_sets_texcoords),
        cmocka_unit_test(obj_face_v_vt_vn_keeps_given_normal),
        cmocka_unit_test(obj_face_v_vn_has_no_texcoords),
        cmocka_unit_test(obj_face_forms_mixed_in_one_file),
        cmocka_unit_test(obj_negative_indices_refer_to_latest_records),
        cmocka_unit_test(obj_forward_reference_within_file_is_accepted),
        cmocka_unit_test(obj_rejects_index_out_of_range),
        cmocka_unit_test(obj_rejects_relative_index_out_of_range),
        cmocka_unit_test(obj_rejects_index_zero),
        cmocka_unit_test(obj_rejects_malformed_corners_with_column),
        cmocka_unit_test(obj_texcoord_index_out_of_range_is_warning),
        cmocka_unit_test(obj_lines_and_points),
        cmocka_unit_test(obj_too_short_elements_dropped_with_warning),
        cmocka_unit_test(obj_without_elements_is_empty),
        cmocka_unit_test(obj_bbox_covers_only_used_positions),
        cmocka_unit_test(obj_zero_area_faces_dropped_and_counted),
        cmocka_unit_test(obj_bbox_ignores_dropped_faces),
        cmocka_unit_test(obj_10000_corner_face_converts_within_budget),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
