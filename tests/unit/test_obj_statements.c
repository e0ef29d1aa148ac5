/* The OBJ parser's statements other than faces (converter/src/obj_statements.c): o and g
 * as nodes, usemtl splitting primitives, mtllib (several files, names with spaces, missing),
 * the s forms, unsupported statements warned with their line, vertex colours and w. Through
 * vt_model_convert on in-memory file sets. */
#include "unit_util.c"
#include "obj_util.c"

/* ---- o, g, usemtl, mtllib, s ---- */

static void obj_objects_and_groups_become_nodes(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
            "o Chair\n"
            "g legs\n"
            "f 1 2 3\n"
            "g seat\t  back\n" /* several names: joined by one space */
            "f 1 3 4\n"
            "o Table\n"
            "f 2 4 3\n"
            "g Table\n" /* same as the object: one node */
            "f 1 2 4\n"
            "g part#1 # a comment\n"
            "f 1 2 3\n",
            NULL);
    assert_int_equal(c.m->node_count, 4);
    assert_string_equal(node_name(c.m, 0), "Chair/legs");
    assert_string_equal(node_name(c.m, 1), "Chair/seat back");
    assert_string_equal(node_name(c.m, 2), "Table");
    assert_string_equal(node_name(c.m, 3), "Table/part#1");
    assert_int_equal(c.m->nodes[2].primitive_count, 1);
    const struct vt_primitive *p = &c.m->prims[c.m->nodes[2].first_primitive];
    assert_int_equal(p->index_count, 6);
    conv_free(&c);
}

static void obj_faces_outside_o_and_g_go_to_default_node(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\ng\nf 3 2 1\n", NULL);
    assert_int_equal(c.m->node_count, 1);
    assert_string_equal(node_name(c.m, 0), "default");
    conv_free(&c);
}

static void obj_usemtl_splits_primitives_per_material(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj",
           "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
           "usemtl red\nf 1 2 3\n"
           "usemtl blue # inline comment\nf 2 4 3\n"
           "usemtl red\nf 1 3 2\n");
    fs_add(fs, "m.mtl", "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    assert_int_equal(c.m->prim_count, 2);
    assert_int_equal(c.m->node_count, 1);
    uint64_t tris[2] = {0, 0};
    for (uint32_t i = 0; i < 2; i++) {
        const char *mn = vt_model_material_name(c.m, c.m->prims[i].material);
        assert_true(strcmp(mn, "red") == 0 || strcmp(mn, "blue") == 0);
        tris[strcmp(mn, "red") == 0] += c.m->prims[i].list_count / 3;
    }
    assert_int_equal(tris[1], 2); /* red */
    assert_int_equal(tris[0], 1); /* blue */
    assert_int_equal(count_warnings(c.m, VT_WARN_UNKNOWN_MATERIAL, 0), 0);
    assert_int_equal(conv_stats(&c).materials, 2);
    conv_free(&c);
}

/* Material `name` of the model: its Kd, or fails. */
static const struct vt_material *material(const struct vt_model *m, const char *name)
{
    for (uint32_t i = 0; i < m->material_count; i++) {
        if (strcmp(m->materials[i].name, name) == 0)
            return &m->materials[i];
    }
    fail_msg("no material '%s'", name);
    return NULL;
}

static void obj_mtllib_several_files_and_names_with_spaces(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj",
           "mtllib a.mtl b.mtl\n"
           "mtllib my materials.mtl\n"
           "mtllib sub/c.mtl # comment\n"
           "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
           "usemtl A\nf 1 2 3\nusemtl B\nf 1 2 3\nusemtl Spaced\nf 1 2 3\n"
           "usemtl my mat\nf 1 2 3\n");
    fs_add(fs, "a.mtl", "newmtl A\nKd 1 0 0\n");
    fs_add(fs, "b.mtl", "newmtl B\nKd 0 1 0\n");
    fs_add(fs, "my materials.mtl", "newmtl Spaced\nKd 0 0 1\n");
    fs_add(fs, "sub/c.mtl", "newmtl my mat\nKd 0.5 0.5 0.5\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    print_warnings(c.m);
    assert_int_equal(count_warnings(c.m, VT_WARN_UNKNOWN_MATERIAL, 0), 0);
    assert_int_equal(count_warnings(c.m, VT_WARN_MISSING_FILE, 0), 0);
    assert_true(material(c.m, "A")->kd[0] == 1.0f);
    assert_true(material(c.m, "B")->kd[1] == 1.0f);
    assert_true(material(c.m, "Spaced")->kd[2] == 1.0f);
    assert_true(material(c.m, "my mat")->kd[0] == 0.5f);
    assert_int_equal(c.m->prim_count, 4);
    conv_free(&c);
}

static void obj_missing_mtllib_is_warning_with_line(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nmtllib nothere.mtl\nusemtl x\nf 1 2 3\n", NULL);
    assert_int_equal(count_warnings(c.m, VT_WARN_MISSING_FILE, 4), 1);
    assert_int_equal(count_warnings(c.m, VT_WARN_UNKNOWN_MATERIAL, 0), 1);
    conv_free(&c);
}

static void obj_smoothing_statement_forms(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
            "s 1\nf 1 2 3\ns off\nf 1 2 3\ns 0\nf 1 2 3\ns OFF\ns 12\nf 1 2 3\n"
            "s 4 # comment\nf 1 2 3\n"
            "s\n"     /* line 15 */
            "s foo\n" /* line 16 */
            "f 1 2 3\n",
            NULL);
    assert_int_equal(count_warnings(c.m, VT_WARN_SYNTAX, 0), 2);
    assert_int_equal(count_warnings(c.m, VT_WARN_SYNTAX, 15), 1);
    assert_int_equal(count_warnings(c.m, VT_WARN_SYNTAX, 16), 1);
    conv_free(&c);
}

static void obj_unsupported_statements_warn_with_line(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 0\n"
            "call other.obj\n" /* 2 */
            "  csh rm -rf /\n" /* 3 */
            "cstype bspline\n" /* 4 */
            "deg 3\n"          /* 5 */
            "curv 0 1 1 2\n"   /* 6 */
            "v 1 0 0\nv 0 1 0\n"
            "f 1 2 3\n"
            "frobnicate 1\n", /* 10 */
            NULL);
    assert_int_equal(count_warnings(c.m, VT_WARN_UNSUPPORTED_STATEMENT, 0), 5);
    for (uint32_t line = 2; line <= 6; line++)
        assert_int_equal(count_warnings(c.m, VT_WARN_UNSUPPORTED_STATEMENT, line), 1);
    for (size_t i = 0; i < vt_model_warning_count(c.m); i++) {
        const struct vt_warning *w = vt_model_warning(c.m, i);
        if (w->code == VT_WARN_UNSUPPORTED_STATEMENT && w->line == 3) {
            assert_int_equal(w->column, 3);
            assert_non_null(strstr(w->message, "csh"));
            assert_string_equal(w->file, "m.obj");
        }
    }
    assert_int_equal(count_warnings(c.m, VT_WARN_UNKNOWN_STATEMENT, 10), 1);
    assert_int_equal(conv_stats(&c).warnings, 6);
    conv_free(&c);
}

static void obj_vertex_colors(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0 1 0 0\nv 0 1 0 0 2 -1\nf 1 2 3\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_true(p->layout.color_offset >= 0);
    const float *v0 = find_vertex(p, 0, 0, 0), *v2 = find_vertex(p, 0, 1, 0);
    const float *c0 = (const float *)((const uint8_t *)v0 + p->layout.color_offset);
    const float *c2 = (const float *)((const uint8_t *)v2 + p->layout.color_offset);
    assert_true(c0[0] == 1 && c0[1] == 1 && c0[2] == 1); /* uncoloured: white */
    assert_true(c2[0] == 0 && c2[1] == 1 && c2[2] == 0); /* clamped to 0..1 */
    assert_int_equal(conv_stats(&c).colors, 3);
    conv_free(&c);
}

static void obj_vertex_with_w_and_colour(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0 1 0.5 0.25 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL);
    const struct vt_primitive *p = first_prim(c.m, 4);
    assert_true(p->layout.color_offset >= 0);
    const float *v = find_vertex(p, 0, 0, 0);
    const float *col = (const float *)((const uint8_t *)v + p->layout.color_offset);
    assert_true(col[0] == 0.5f && col[1] == 0.25f && col[2] == 0);
    assert_int_equal(vt_model_warning_count(c.m), 0);
    conv_free(&c);
}

static void obj_group_without_object_names_the_node(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\ng legs\nf 1 2 3\no\nf 1 2 3\n", NULL);
    assert_int_equal(c.m->node_count, 2);
    assert_string_equal(node_name(c.m, 0), "legs");
    assert_string_equal(node_name(c.m, 1), "default");
    conv_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(obj_objects_and_groups_become_nodes),
        cmocka_unit_test(obj_faces_outside_o_and_g_go_to_default_node),
        cmocka_unit_test(obj_usemtl_splits_primitives_per_material),
        cmocka_unit_test(obj_mtllib_several_files_and_names_with_spaces),
        cmocka_unit_test(obj_missing_mtllib_is_warning_with_line),
        cmocka_unit_test(obj_smoothing_statement_forms),
        cmocka_unit_test(obj_unsupported_statements_warn_with_line),
        cmocka_unit_test(obj_vertex_colors),
        cmocka_unit_test(obj_vertex_with_w_and_colour),
        cmocka_unit_test(obj_group_without_object_names_the_node),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
