/* The OBJ parser's reading of lines (converter/src/obj_read.c): CRLF and lone CR as LF, no
 * final newline, '\' continuations, inline comments and tabs, a UTF-8 BOM skipped, UTF-16
 * refused. Through vt_model_convert on in-memory file sets. */
#include "unit_util.c"
#include "obj_util.c"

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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(obj_crlf_and_cr_only_lines_same_as_lf),
        cmocka_unit_test(obj_no_final_newline),
        cmocka_unit_test(obj_backslash_continuation_joins_lines),
        cmocka_unit_test(obj_inline_comments_and_tabs),
        cmocka_unit_test(obj_utf8_bom_is_skipped),
        cmocka_unit_test(obj_utf16_is_rejected),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
