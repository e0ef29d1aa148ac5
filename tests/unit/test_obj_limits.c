/* The OBJ parser's errors and limits: vt_error_string's forms, every vt_limits field
 * refused with its name (input bytes, vertices, triangles, face corners, line length with and
 * without continuations, materials, texture pixels, groups), the library never printing,
 * progress reported and a callback that cancels. Through vt_model_convert. */
#include "unit_util.c"
#include "obj_util.c"

#include <fcntl.h>
#include <unistd.h>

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

int main(void)
{
    const struct CMUnitTest tests[] = {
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
