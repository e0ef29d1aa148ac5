/* The OBJ parser, through vt_model_convert on in-memory file sets (and vt_obj_parse). */
#include "unit_util.c"

#include <fcntl.h>
#include <unistd.h>

static const float P000[3] = {0, 0, 0}, P100[3] = {1, 0, 0}, P010[3] = {0, 1, 0},
                   P110[3] = {1, 1, 0};

/* Converts text and expects failure with exactly `want` from vt_error_string. */
static void expect_error(const char *name, const char *text, enum vt_status st, const char *want)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, name, text);
    struct conv c;
    conv_set(&c, fs, name, NULL);
    if (c.st != st)
        fail_msg("%s: status %s, expected %s (%s)", want, vt_status_name(c.st), vt_status_name(st),
                 c.st ? conv_errstr(&c) : "");
    assert_string_equal(conv_errstr(&c), want);
    conv_free(&c);
}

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

/* ---- o, g, usemtl, mtllib, s ---- */

static const char *node_name(const struct vt_model *m, uint32_t i)
{
    assert_true(i < m->node_count);
    return m->nodes[i].name;
}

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

/* ---- line structure ---- */

static const char *const plain_model =
    "# a model\n"
    "mtllib m.mtl\n"
    "o thing\n"
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
    "usemtl red\n"
    "s 1\n"
    "f 1/1 2/2 3/3\n"
    "f 2/2 4/1 3/3\n"
    "l 1 4\n"
    "foo bar\n";

/* plain_model with every "\n" replaced by `eol`. */
static char *with_eol(const char *text, const char *eol)
{
    struct sbuf b = {0};
    for (const char *p = text; *p; p++) {
        if (*p == '\n')
            sb_puts(&b, eol);
        else
            sb_add(&b, p, 1);
    }
    return b.p;
}

static char *manifest_of(const char *obj_text, size_t len)
{
    struct vt_fileset *fs = fs_new();
    fs_add_bytes(fs, "m.obj", obj_text, len);
    fs_add(fs, "m.mtl", "newmtl red\nKd 1 0 0\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    if (c.st != VT_OK)
        fail_msg("%s", conv_errstr(&c));
    struct vt_error err;
    char *s = vt_gltf_manifest(c.m, &err);
    assert_non_null(s);
    conv_free(&c);
    return s;
}

static void obj_crlf_and_cr_only_lines_same_as_lf(void **state)
{
    (void)state;
    char *lf = manifest_of(plain_model, strlen(plain_model));
    assert_non_null(strstr(lf, "\"line\":16")); /* the unknown statement's warning */
    static const char *const eols[] = {"\r\n", "\r"};
    for (size_t i = 0; i < VT_ARRAY_LEN(eols); i++) {
        char *t = with_eol(plain_model, eols[i]);
        char *m = manifest_of(t, strlen(t));
        assert_string_equal(m, lf);
        free(m);
        free(t);
    }
    free(lf);
    expect_error("m.obj", "v 0 0 0\r\nv 1 x 0\r\n", VT_ERR_PARSE, "m.obj:2:5: invalid number 'x'");
    expect_error("m.obj", "v 0 0 0\rv 1 0 0\rv 1 x 0\r", VT_ERR_PARSE,
                 "m.obj:3:5: invalid number 'x'");
    expect_error("m.obj", "v 0 0 0\r\rv 1 x 0", VT_ERR_PARSE, "m.obj:3:5: invalid number 'x'");
}

static void obj_no_final_newline(void **state)
{
    (void)state;
    size_t n = strlen(plain_model) - 1; /* drop the last '\n' */
    char *a = manifest_of(plain_model, strlen(plain_model));
    char *b = manifest_of(plain_model, n);
    assert_string_equal(a, b);
    free(a);
    free(b);
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3", NULL);
    assert_int_equal(conv_stats(&c).triangles, 1);
    conv_free(&c);
    expect_error("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4", VT_ERR_PARSE,
                 "m.obj:4:7: vertex index 4 out of range (3 positions)");
}

static void obj_backslash_continuation_joins_lines(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "v 0 0 \\\n0\n"
            "v 1 \\\r\n 0 0\n"
            "v 0 1 0\nv 1 1 0\n"
            "f 1 \\\n2 \\\n3\n"
            "f 2 4 3 \\\n", /* a '\' on the last line continues into nothing */
            NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 4);
    assert_int_equal(s.faces, 2);
    assert_true(has_triangle(c.m, P000, P100, P010));
    assert_true(has_triangle(c.m, P100, P110, P010));
    assert_int_equal(vt_model_warning_count(c.m), 0);
    conv_free(&c);
    /* Lines after a continued statement keep their physical numbers. */
    expect_error("m.obj", "v 0 0 0\nf 1 \\\n 1 \\\n 1\nv x 0 0\n", VT_ERR_PARSE,
                 "m.obj:5:3: invalid number 'x'");
    /* An error inside a continued statement is reported where it is: line 3, column 4. */
    conv_text(&c, "v 0 0 0\nv 1 \\\n 0 x\nv 0 1 0\n", NULL);
    assert_int_equal(c.st, VT_ERR_PARSE);
    assert_int_equal(c.err.line, 3);
    assert_int_equal(c.err.column, 4);
    assert_string_equal(c.err.message, "invalid number 'x'");
    conv_free(&c);
}

static void obj_inline_comments_and_tabs(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c,
            "# header comment\n"
            "\n"
            "   \t\n"
            "v 0 0 0 # origin\n"
            "v\t1\t0\t0#no space before\n"
            "\tv 0 1 0\t\n"
            "o  named thing   # comment\n"
            "f 1 2 3# comment\n"
            "f\t3\t2\t1\t\n",
            NULL);
    struct vt_model_stats s = conv_stats(&c);
    assert_int_equal(s.positions, 3);
    assert_int_equal(s.faces, 2);
    assert_int_equal(vt_model_warning_count(c.m), 0);
    assert_string_equal(node_name(c.m, 0), "named thing");
    assert_true(has_triangle(c.m, P000, P100, P010));
    conv_free(&c);
}

static void obj_utf8_bom_is_skipped(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL);
    assert_int_equal(vt_model_warning_count(c.m), 0);
    assert_int_equal(conv_stats(&c).positions, 3);
    conv_free(&c);
    /* Columns on the first line count from after the BOM. */
    expect_error("m.obj", "\xEF\xBB\xBFv 0 0 x\n", VT_ERR_PARSE, "m.obj:1:7: invalid number 'x'");
}

static void obj_utf16_is_rejected(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    static const char utf16[] = "\xFF\xFEv\0 \0"
                                "0\0";
    fs_add_bytes(fs, "m.obj", utf16, sizeof utf16 - 1);
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_ERR_PARSE);
    assert_int_equal(c.err.line, 1);
    assert_non_null(strstr(c.err.message, "UTF-16"));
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

static void obj_error_string_formats(void **state)
{
    (void)state;
    struct vt_error e;
    memset(&e, 0, sizeof e);
    char buf[128];
    snprintf(e.message, sizeof e.message, "broken");
    assert_string_equal(vt_error_string(&e, buf, sizeof buf), "broken");
    snprintf(e.file, sizeof e.file, "a.obj");
    assert_string_equal(vt_error_string(&e, buf, sizeof buf), "a.obj: broken");
    e.line = 12;
    assert_string_equal(vt_error_string(&e, buf, sizeof buf), "a.obj:12: broken");
    e.column = 3;
    assert_string_equal(vt_error_string(&e, buf, sizeof buf), "a.obj:12:3: broken");
    char small[8];
    assert_string_equal(vt_error_string(&e, small, sizeof small), "a.obj:1");
    assert_string_equal(vt_status_name(VT_ERR_LIMIT), "limit");
    assert_string_equal(vt_status_name(VT_ERR_PARSE), "parse");
}

/* ---- limits ---- */

static void expect_limit(struct conv *c, const char *limit_name)
{
    if (c->st != VT_ERR_LIMIT)
        fail_msg("expected a limit error naming %s, got %s (%s)", limit_name, vt_status_name(c->st),
                 c->st ? conv_errstr(c) : "");
    if (!strstr(c->err.message, limit_name))
        fail_msg("message '%s' does not name %s", c->err.message, limit_name);
}

static void obj_limit_max_input_bytes(void **state)
{
    (void)state;
    const char *text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_input_bytes = strlen(text);
    struct conv c;
    conv_text(&c, text, &o);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
    o.limits.max_input_bytes = strlen(text) - 1;
    conv_text(&c, text, &o);
    expect_limit(&c, "max_input_bytes");
    conv_free(&c);
}

static void obj_limit_max_vertices(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_vertices = 5; /* v + vt + vn */
    struct conv c;
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1 2 3\n", &o);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nvt 1 1\nf 1 2 3\n", &o);
    expect_limit(&c, "max_vertices");
    assert_int_equal(c.err.line, 6);
    conv_free(&c);
}

static void obj_limit_max_triangles(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_triangles = 4; /* triangles + line segments + points */
    struct conv c;
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\nl 1 2\np 3\n", &o);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\nl 1 2\np 3 4\n", &o);
    expect_limit(&c, "max_triangles");
    assert_int_equal(c.err.line, 7);
    conv_free(&c);
}

static void obj_limit_max_face_vertices(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_face_vertices = 4;
    struct conv c;
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nf 1 2 3 4\n", &o);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nf 1 2 3 5 4\n", &o);
    expect_limit(&c, "max_face_vertices");
    assert_int_equal(c.err.line, 6);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nl 1 2 3 4 5\n", &o);
    expect_limit(&c, "max_face_vertices");
    conv_free(&c);
}

static void obj_limit_max_line_length_continued(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_line_length = 64;
    struct sbuf b = {0};
    sb_puts(&b, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n");
    for (int i = 0; i < 40; i++)
        sb_puts(&b, "2 \\\n");
    sb_puts(&b, "3\n");
    struct conv c;
    conv_text(&c, b.p, &o);
    expect_limit(&c, "max_line_length");
    conv_free(&c);
    sb_free(&b);
}

static void obj_limit_max_line_length_single_line(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_line_length = 64;
    struct sbuf b = {0};
    sb_puts(&b, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3");
    for (int i = 0; i < 40; i++)
        sb_puts(&b, " 3");
    sb_puts(&b, "\n");
    struct conv c;
    conv_text(&c, b.p, &o);
    expect_limit(&c, "max_line_length");
    assert_int_equal(c.err.line, 4);
    conv_free(&c);
    sb_free(&b);
}

static void obj_limit_max_materials(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_materials = 3; /* over all MTL files */
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", "mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    fs_add(fs, "a.mtl", "newmtl a1\nnewmtl a2\n");
    fs_add(fs, "b.mtl", "newmtl b1\nnewmtl b2\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", &o);
    expect_limit(&c, "max_materials");
    assert_string_equal(c.err.file, "b.mtl");
    assert_int_equal(c.err.line, 2);
    conv_free(&c);
    o.limits.max_materials = 4;
    fs = fs_new();
    fs_add(fs, "m.obj", "mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    fs_add(fs, "a.mtl", "newmtl a1\nnewmtl a2\n");
    fs_add(fs, "b.mtl", "newmtl b1\nnewmtl b2\n");
    conv_set(&c, fs, "m.obj", &o);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
}

static void obj_limit_max_texture_pixels(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_texture_pixels = 12;
    for (int big = 0; big < 2; big++) {
        struct vt_fileset *fs = fs_new();
        fs_add(fs, "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\nf 1 2 3\n");
        fs_add(fs, "m.mtl", "newmtl t\nmap_Kd t.png\n");
        fs_add_png(fs, "t.png", 4, big ? 4 : 3);
        struct conv c;
        conv_set(&c, fs, "m.obj", &o);
        if (big)
            expect_limit(&c, "max_texture_pixels");
        else
            assert_int_equal(c.st, VT_OK);
        conv_free(&c);
    }
}

static void obj_limit_max_groups(void **state)
{
    (void)state;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.limits.max_groups = 2;
    const char *two = "v 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nf 1 2 3\ng a\nf 1 2 3\n";
    struct conv c;
    conv_text(&c, two, &o);
    assert_int_equal(c.st, VT_OK);
    assert_int_equal(c.m->node_count, 2);
    conv_free(&c);
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nf 1 2 3\no c\nf 1 2 3\n", &o);
    expect_limit(&c, "max_groups");
    conv_free(&c);
}

/* ---- the library never prints ---- */

static void obj_convert_prints_nothing(void **state)
{
    (void)state;
    fflush(stderr);
    char path[] = "/tmp/vt_unit_stderr_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    unlink(path);
    int saved = dup(2);
    assert_true(saved >= 0);
    dup2(fd, 2);
    struct conv c;
    conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nfoo\n", NULL);
    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    off_t size = lseek(fd, 0, SEEK_END);
    close(fd);
    assert_int_equal(c.st, VT_OK);
    conv_free(&c);
    assert_int_equal(size, 0);
}

/* ---- progress and cancellation ---- */

struct progress_log {
    unsigned calls, cancel_at;
    uint64_t last_done, last_total;
    bool backwards, over;
};

static int progress_cb(void *user, uint64_t done, uint64_t total)
{
    struct progress_log *l = user;
    l->calls++;
    if (done < l->last_done && total == l->last_total)
        l->backwards = true;
    if (done > total)
        l->over = true;
    l->last_done = done;
    l->last_total = total;
    return l->cancel_at && l->calls >= l->cancel_at;
}

static void obj_progress_is_reported(void **state)
{
    (void)state;
    struct progress_log log;
    memset(&log, 0, sizeof log);
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.progress = progress_cb;
    o.progress_user = &log;
    struct conv c;
    conv_ok(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", &o);
    assert_true(log.calls > 0);
    assert_false(log.over);
    assert_false(log.backwards);
    assert_true(log.last_done == log.last_total); /* ends at 100 % */
    conv_free(&c);
}

static void obj_progress_callback_can_cancel(void **state)
{
    (void)state;
    struct progress_log log;
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = 1;
    o.progress = progress_cb;
    o.progress_user = &log;
    struct conv c;
    for (unsigned at = 1; at <= 3; at++) {
        memset(&log, 0, sizeof log);
        log.cancel_at = at;
        conv_text(&c, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", &o);
        if (log.calls >= at) {
            assert_int_equal(c.st, VT_ERR_CANCELLED);
            assert_null(c.m);
        }
        conv_free(&c);
    }
}

/* ---- two parser threads ---- */

static uint32_t big_mtllib_line;

enum big_error { BIG_OK, BIG_BAD_NUMBER, BIG_INDEX_PAST_END, BIG_BAD_RELATIVE, BIG_HUGE_INDEX };

/* A model of more than 8 MiB whose second half depends on state set in the first: relative
 * indices, o/g/usemtl/s, faces that share positions across the middle, continuation lines,
 * warnings in both halves (more than are kept). *err_line gets the line of the injected error. */
static void make_big(struct sbuf *b, enum big_error e, uint32_t *err_line)
{
    uint32_t line = 0;
#define EMIT(...)                                                                                  \
    do {                                                                                           \
        sb_printf(b, __VA_ARGS__);                                                                 \
        line++;                                                                                    \
    } while (0)
    EMIT("# big model\n");
    EMIT("mtllib big.mtl\n");
    EMIT("o Big\n");
    EMIT("g part\n");
    EMIT("usemtl red\n");
    EMIT("s 1\n");
    EMIT("vt 0 0\n");
    EMIT("vn 0 0 1\n");
    EMIT("v 0 0 0\n");
    EMIT("v 0 1 0\n");
    const int blocks = 150000;
    for (int i = 1; i <= blocks; i++) {
        double x = i * 0.01, z = sin(i * 0.003) * 0.5;
        EMIT("v %.6f 0 %.6f\n", x, z);
        EMIT("v %.6f 1 %.6f\n", x, z);
        if (i % 3 == 0)
            EMIT("vt %.4f 0.5\n", (i % 100) * 0.01);
        /* a quad with the previous pair, in rotating forms */
        switch (i % 5) {
        case 0: EMIT("f -4 -2 -1 -3\n"); break;
        case 1: EMIT("f -4/1 -2/1 -1/1 -3/1\n"); break;
        case 2: EMIT("f -4//1 -2//1 -1//-1 -3//1\n"); break;
        case 3: EMIT("f -4/-1/1 -2/-1/1 -1/-1/1 -3/-1/1\n"); break;
        default:
            sb_puts(b, "f -4 -2 \\\n-1 -3\n"); /* continued */
            line += 2;
            break;
        }
        if (i % 20000 == 7)
            EMIT("l 1 -1\n");
        if (i % 1000 == 500) /* 150 warnings of one kind: the first 100 are kept */
            EMIT("unknown_statement %d\n", i);
        if (i == blocks * 2 / 5) { /* state that must reach the second half */
            EMIT("g second half\n");
            EMIT("usemtl blue\n");
            EMIT("s 2\n");
        }
        if (i == blocks * 3 / 5) {
            EMIT("f 1 2 -1 # absolute indices from the second half\n");
            EMIT("f 1/1 2/999999 -2/1\n"); /* vt past the end: a warning */
            EMIT("o Other\n");
            EMIT("s off\n");
        }
        if (i == blocks * 3 / 4 && e != BIG_OK) {
            *err_line = line + 1;
            switch (e) {
            case BIG_BAD_NUMBER: EMIT("v 1 2 zz\n"); break;
            case BIG_INDEX_PAST_END: EMIT("f 1 2 5000000\n"); break;
            case BIG_BAD_RELATIVE: EMIT("f 1 2 -9999999\n"); break;
            case BIG_HUGE_INDEX: EMIT("f 1 2 300000000\n"); break;
            case BIG_OK: break;
            }
        }
        if (i == blocks * 4 / 5)
            EMIT("usemtl red\n");
        if (i == blocks * 7 / 10) {
            big_mtllib_line = line + 1;
            EMIT("mtllib nothere.mtl\n"); /* a missing file: a warning with this line */
        }
    }
#undef EMIT
    assert_true(b->n > (8u << 20) + (1u << 20));
}

/* The error-free big model, made once. */
static struct sbuf big_ok;

static const struct sbuf *big_ok_text(void)
{
    if (!big_ok.p)
        make_big(&big_ok, BIG_OK, NULL);
    return &big_ok;
}

static int free_big_ok(void **state)
{
    (void)state;
    sb_free(&big_ok);
    return 0;
}

static struct vt_fileset *big_set(const struct sbuf *b)
{
    struct vt_fileset *fs = fs_new();
    assert_int_equal(vt_fileset_add_memory(fs, "big.obj", b->p, b->n, 0), VT_OK);
    fs_add(fs, "big.mtl", "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n");
    return fs;
}

static void convert_big(const struct sbuf *b, unsigned threads, struct conv *c)
{
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = threads;
    conv_set(c, big_set(b), "big.obj", &o);
}

static void obj_threads_really_split_the_big_file(void **state)
{
    (void)state;
    struct vt_fileset *fs = big_set(big_ok_text());
    for (unsigned t = 1; t <= 2; t++) {
        struct vt_convert_options o;
        memset(&o, 0, sizeof o);
        o.threads = t;
        struct vt_obj obj;
        struct vt_error err;
        assert_int_equal(vt_obj_parse(&obj, fs, 0, &o, &err), VT_OK);
        assert_int_equal(obj.chunk_count, t);
        assert_int_equal(obj.position_count, 2 + 2 * 150000);
        vt_obj_destroy(&obj);
    }
    vt_fileset_destroy(fs);
}

static void obj_threads_2_same_result_as_1(void **state)
{
    (void)state;
    const struct sbuf *b = big_ok_text();
    struct conv c1, c2;
    convert_big(b, 1, &c1);
    convert_big(b, 2, &c2);
    if (c1.st != VT_OK)
        fail_msg("threads=1: %s", conv_errstr(&c1));
    if (c2.st != VT_OK)
        fail_msg("threads=2: %s", conv_errstr(&c2));

    struct vt_model_stats s1 = conv_stats(&c1), s2 = conv_stats(&c2);
    assert_int_equal(s1.positions, 2 + 2 * 150000);
    assert_int_equal(s1.faces, 150000 + 2);
    assert_int_equal(s1.lines, 8);
    assert_int_equal(s2.positions, s1.positions);
    assert_int_equal(s2.texcoords, s1.texcoords);
    assert_int_equal(s2.normals, s1.normals);
    assert_int_equal(s2.faces, s1.faces);
    assert_int_equal(s2.vertices, s1.vertices);
    assert_int_equal(s2.triangles, s1.triangles);
    assert_int_equal(s2.lines, s1.lines);
    assert_int_equal(s2.nodes, s1.nodes);
    assert_int_equal(s2.primitives, s1.primitives);
    assert_int_equal(s2.warnings, s1.warnings);
    assert_memory_equal(&s1, &s2, sizeof s1);

    /* State set before the middle reaches the faces after it. */
    assert_int_equal(c1.m->node_count, 3);
    assert_string_equal(node_name(c2.m, 0), "Big/part");
    assert_string_equal(node_name(c2.m, 1), "Big/second half");
    assert_string_equal(node_name(c2.m, 2), "Other");
    assert_int_equal(s1.warnings, 152); /* 150 unknown statements, a vt index, an mtllib */
    assert_int_equal(vt_model_warning_count(c1.m), 102);
    assert_int_equal(count_warnings(c2.m, VT_WARN_MISSING_FILE, big_mtllib_line), 1);

    size_t nw = vt_model_warning_count(c1.m);
    assert_int_equal(vt_model_warning_count(c2.m), nw);
    for (size_t i = 0; i < nw; i++) {
        const struct vt_warning *a = vt_model_warning(c1.m, i), *w = vt_model_warning(c2.m, i);
        assert_int_equal(a->code, w->code);
        assert_int_equal(a->line, w->line);
        assert_int_equal(a->column, w->column);
        assert_string_equal(a->file, w->file);
        assert_string_equal(a->message, w->message);
    }
    assert_int_equal(count_warnings(c1.m, VT_WARN_INDEX, 0), 1);

    struct vt_error err;
    char *m1 = vt_gltf_manifest(c1.m, &err), *m2 = vt_gltf_manifest(c2.m, &err);
    assert_non_null(m1);
    assert_non_null(m2);
    assert_string_equal(m1, m2);
    free(m1);
    free(m2);
    /* The buffers too, not just their sizes. */
    assert_int_equal(c1.m->prim_count, c2.m->prim_count);
    for (uint32_t i = 0; i < c1.m->prim_count; i++) {
        const struct vt_primitive *p = &c1.m->prims[i], *q = &c2.m->prims[i];
        assert_int_equal(p->vbuf.size, q->vbuf.size);
        assert_int_equal(p->ibuf.size, q->ibuf.size);
        assert_memory_equal(p->vbuf.data, q->vbuf.data, p->vbuf.size);
        assert_memory_equal(p->ibuf.data, q->ibuf.data, p->ibuf.size);
    }
    conv_free(&c1);
    conv_free(&c2);
}

static void obj_threads_2_crlf_same_result_as_1(void **state)
{
    (void)state;
    const struct sbuf *lf = big_ok_text();
    struct sbuf b = {0};
    sb_reserve(&b, lf->n + lf->n / 8);
    for (size_t i = 0; i < lf->n; i++) {
        if (lf->p[i] == '\n')
            sb_add(&b, "\r\n", 2);
        else
            sb_add(&b, lf->p + i, 1);
    }
    struct conv c1, c2;
    convert_big(&b, 1, &c1);
    convert_big(&b, 2, &c2);
    assert_int_equal(c1.st, VT_OK);
    assert_int_equal(c2.st, VT_OK);
    struct vt_error err;
    char *m1 = vt_gltf_manifest(c1.m, &err), *m2 = vt_gltf_manifest(c2.m, &err);
    assert_string_equal(m1, m2);
    assert_int_equal(count_warnings(c2.m, VT_WARN_MISSING_FILE, big_mtllib_line), 1);
    free(m1);
    free(m2);
    conv_free(&c1);
    conv_free(&c2);
    sb_free(&b);
}

/* The error in the second half comes with its line and the same message a sequential parse
 * gives; `want` is the message after "big.obj:LINE:". */
static void expect_big_error(enum big_error e, unsigned threads, const char *want)
{
    struct sbuf b = {0};
    uint32_t line = 0;
    make_big(&b, e, &line);
    struct conv c;
    convert_big(&b, threads, &c);
    char full[512];
    snprintf(full, sizeof full, "big.obj:%u:%s", line, want);
    if (c.st != VT_ERR_PARSE || strcmp(conv_errstr(&c), full) != 0)
        fail_msg("threads=%u: '%s' (%s), expected '%s'", threads, conv_errstr(&c),
                 vt_status_name(c.st), full);
    conv_free(&c);
    sb_free(&b);
}

static void obj_threads_2_bad_number_in_second_half_has_right_line(void **state)
{
    (void)state;
    expect_big_error(BIG_BAD_NUMBER, 2, "7: invalid number 'zz'");
}

static void obj_threads_2_index_past_end_in_second_half_has_right_line(void **state)
{
    (void)state;
    expect_big_error(BIG_INDEX_PAST_END, 2,
                     "7: vertex index 5000000 out of range (300002 positions)");
}

static void obj_threads_2_bad_relative_index_in_second_half_has_right_line(void **state)
{
    (void)state;
    /* 2 + 2 * 112500 positions come before the line */
    expect_big_error(BIG_BAD_RELATIVE, 2,
                     "7: relative vertex index -9999999 out of range (225002 positions so far)");
    expect_big_error(BIG_BAD_RELATIVE, 1,
                     "7: relative vertex index -9999999 out of range (225002 positions so far)");
}

static void obj_threads_2_index_over_max_vertices_reports_like_1(void **state)
{
    (void)state;
    const char *want = "7: vertex index 300000000 out of range (300002 positions)";
    expect_big_error(BIG_HUGE_INDEX, 2, want);
    expect_big_error(BIG_HUGE_INDEX, 1, want);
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
        cmocka_unit_test(obj_objects_and_groups_become_nodes),
        cmocka_unit_test(obj_faces_outside_o_and_g_go_to_default_node),
        cmocka_unit_test(obj_usemtl_splits_primitives_per_material),
        cmocka_unit_test(obj_mtllib_several_files_and_names_with_spaces),
        cmocka_unit_test(obj_missing_mtllib_is_warning_with_line),
        cmocka_unit_test(obj_smoothing_statement_forms),
        cmocka_unit_test(obj_crlf_and_cr_only_lines_same_as_lf),
        cmocka_unit_test(obj_no_final_newline),
        cmocka_unit_test(obj_backslash_continuation_joins_lines),
        cmocka_unit_test(obj_inline_comments_and_tabs),
        cmocka_unit_test(obj_utf8_bom_is_skipped),
        cmocka_unit_test(obj_utf16_is_rejected),
        cmocka_unit_test(obj_unsupported_statements_warn_with_line),
        cmocka_unit_test(obj_vertex_colors),
        cmocka_unit_test(obj_vertex_with_w_and_colour),
        cmocka_unit_test(obj_bbox_covers_only_used_positions),
        cmocka_unit_test(obj_zero_area_faces_dropped_and_counted),
        cmocka_unit_test(obj_bbox_ignores_dropped_faces),
        cmocka_unit_test(obj_group_without_object_names_the_node),
        cmocka_unit_test(obj_10000_corner_face_converts_within_budget),
        cmocka_unit_test(obj_error_string_formats),
        cmocka_unit_test(obj_limit_max_input_bytes),
        cmocka_unit_test(obj_limit_max_vertices),
        cmocka_unit_test(obj_limit_max_triangles),
        cmocka_unit_test(obj_limit_max_face_vertices),
        cmocka_unit_test(obj_limit_max_line_length_continued),
        cmocka_unit_test(obj_limit_max_line_length_single_line),
        cmocka_unit_test(obj_limit_max_materials),
        cmocka_unit_test(obj_limit_max_texture_pixels),
        cmocka_unit_test(obj_limit_max_groups),
        cmocka_unit_test(obj_convert_prints_nothing),
        cmocka_unit_test(obj_progress_is_reported),
        cmocka_unit_test(obj_progress_callback_can_cancel),
        cmocka_unit_test(obj_threads_really_split_the_big_file),
        cmocka_unit_test(obj_threads_2_same_result_as_1),
        cmocka_unit_test(obj_threads_2_crlf_same_result_as_1),
        cmocka_unit_test(obj_threads_2_bad_number_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_index_past_end_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_bad_relative_index_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_index_over_max_vertices_reports_like_1),
    };
    return cmocka_run_group_tests(tests, NULL, free_big_ok);
}
