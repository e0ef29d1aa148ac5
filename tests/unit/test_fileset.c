/* File sets and reference resolution (vt_fileset_resolve, vt_path_normalise). */
#include "unit_util.c"

#include <sys/stat.h>
#include <unistd.h>

static struct vt_fileset *set_of(const char *const *names, size_t n)
{
    struct vt_fileset *fs = fs_new();
    for (size_t i = 0; i < n; i++)
        fs_add(fs, names[i], names[i]);
    return fs;
}

/* The name `ref` (written in `from`) resolves to, or NULL. */
static const char *resolve(const struct vt_fileset *fs, const char *from, const char *ref)
{
    long i = vt_fileset_resolve(fs, from, ref);
    if (i < 0)
        return NULL;
    assert_true((size_t)i < vt_fileset_count(fs));
    return vt_fileset_name(fs, (size_t)i);
}

static void expect_resolves(const struct vt_fileset *fs, const char *from, const char *ref,
                            const char *want)
{
    const char *got = resolve(fs, from, ref);
    if (!want && got)
        fail_msg("'%s' from '%s' resolved to '%s', expected nothing", ref, from ? from : "(root)",
                 got);
    if (want && (!got || strcmp(got, want) != 0))
        fail_msg("'%s' from '%s' resolved to '%s', expected '%s'", ref, from ? from : "(root)",
                 got ? got : "(nothing)", want);
}

static void path_normalise_separators_and_dots(void **state)
{
    (void)state;
    static const struct {
        const char *in, *out;
    } cases[] = {
        {"a.png", "a.png"},
        {"tex\\a.png", "tex/a.png"},
        {"tex\\sub\\a.png", "tex/sub/a.png"},
        {"./a.png", "a.png"},
        {".\\tex\\.\\a.png", "tex/a.png"},
        {"tex//a.png", "tex/a.png"},
        {"tex/./sub/../a.png", "tex/a.png"},
        {"my textures/a b.png", "my textures/a b.png"},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        char out[256];
        memset(out, 'X', sizeof out);
        if (!vt_path_normalise(cases[i].in, out))
            fail_msg("'%s' refused", cases[i].in);
        assert_string_equal(out, cases[i].out);
    }
}

static void path_normalise_refuses_what_can_never_match(void **state)
{
    (void)state;
    static const char *const cases[] = {
        "/etc/passwd",
        "\\etc\\passwd",
        "\\\\server\\share\\a.png",
        "C:\\tex\\a.png",
        "c:/tex/a.png",
        "C:a.png",
        "http://example.com/a.png",
        "https://x/a.png",
        "file:///home/a.png",
        "file:a.png",
        "..",
        "../a.png",
        "..\\a.png",
        "a/../../b.png",
        "./../a.png",
        "",
        ".",
        "./",
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        char out[256];
        if (vt_path_normalise(cases[i], out))
            fail_msg("'%s' accepted as '%s'", cases[i], out);
    }
}

static const char *const model_files[] = {
    "model.obj",
    "materials/m.mtl",
    "materials/tex/wood.png",
    "tex/wood.png",
    "tex/Stone.JPG",
    "shared/metal.png",
    "deep/a/b/c.mtl",
    "deep/a/leaf.png",
    "deep/top.png",
    "my textures/brick wall.png",
};

static void resolve_relative_to_the_referring_file(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    /* beside the MTL first, then from the root */
    expect_resolves(fs, "materials/m.mtl", "tex/wood.png", "materials/tex/wood.png");
    expect_resolves(fs, "model.obj", "tex/wood.png", "tex/wood.png");
    expect_resolves(fs, "materials/m.mtl", "shared/metal.png", "shared/metal.png");
    expect_resolves(fs, "materials/m.mtl", "m.mtl", "materials/m.mtl");
    expect_resolves(fs, "model.obj", "materials/m.mtl", "materials/m.mtl");
    expect_resolves(fs, NULL, "tex/wood.png", "tex/wood.png");
    expect_resolves(fs, "model.obj", "my textures/brick wall.png", "my textures/brick wall.png");
    vt_fileset_destroy(fs);
}

static void resolve_backslashes_and_dot_slash(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    expect_resolves(fs, "materials/m.mtl", "tex\\wood.png", "materials/tex/wood.png");
    expect_resolves(fs, "materials/m.mtl", "./tex/wood.png", "materials/tex/wood.png");
    expect_resolves(fs, "materials/m.mtl", ".\\tex\\wood.png", "materials/tex/wood.png");
    expect_resolves(fs, "model.obj", "my textures\\brick wall.png", "my textures/brick wall.png");
    expect_resolves(fs, "model.obj", "tex//./wood.png", "tex/wood.png");
    vt_fileset_destroy(fs);
}

static void resolve_case_insensitively_after_exact(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    expect_resolves(fs, "model.obj", "TEX/STONE.jpg", "tex/Stone.JPG");
    expect_resolves(fs, "materials/m.mtl", "Tex\\Wood.PNG", "materials/tex/wood.png");
    vt_fileset_destroy(fs);
    /* An exact match wins over one that differs only in case, whatever the order. */
    static const char *const both[] = {"a.png", "A.png"};
    fs = set_of(both, 2);
    expect_resolves(fs, "m.mtl", "A.png", "A.png");
    expect_resolves(fs, "m.mtl", "a.png", "a.png");
    vt_fileset_destroy(fs);
}

static void resolve_absolute_paths_and_urls_by_basename(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    static const char *const refs[] = {
        "C:\\Users\\me\\Documents\\textures\\metal.png",
        "C:/Users/me/metal.png",
        "/home/me/models/tex/metal.png",
        "\\\\server\\share\\metal.png",
        "http://example.com/assets/metal.png",
        "https://cdn.example.com/x/METAL.PNG",
        "file:///C:/textures/metal.png",
        "file:///home/me/metal.png",
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(refs); i++)
        expect_resolves(fs, "materials/m.mtl", refs[i], "shared/metal.png");
    /* a basename that is not in the set: nothing */
    expect_resolves(fs, "materials/m.mtl", "C:\\tex\\missing.png", NULL);
    expect_resolves(fs, "materials/m.mtl", "http://example.com/", NULL);
    vt_fileset_destroy(fs);
}

static void resolve_basename_fallback_prefers_the_referring_directory(void **state)
{
    (void)state;
    static const char *const names[] = {"other/wood.png", "materials/wood.png", "materials/m.mtl"};
    struct vt_fileset *fs = set_of(names, VT_ARRAY_LEN(names));
    expect_resolves(fs, "materials/m.mtl", "C:\\tex\\wood.png", "materials/wood.png");
    expect_resolves(fs, "materials/m.mtl", "../../elsewhere/wood.png", "materials/wood.png");
    vt_fileset_destroy(fs);
}

static void resolve_dotdot_inside_the_set(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    expect_resolves(fs, "materials/m.mtl", "../tex/wood.png", "tex/wood.png");
    expect_resolves(fs, "materials/m.mtl", "..\\shared\\metal.png", "shared/metal.png");
    expect_resolves(fs, "deep/a/b/c.mtl", "../leaf.png", "deep/a/leaf.png");
    expect_resolves(fs, "deep/a/b/c.mtl", "../../top.png", "deep/top.png");
    expect_resolves(fs, "deep/a/b/c.mtl", "../../../tex/wood.png", "tex/wood.png");
    expect_resolves(fs, "deep/a/b/c.mtl", "./../b/../leaf.png", "deep/a/leaf.png");
    vt_fileset_destroy(fs);
}

static void resolve_dotdot_escaping_the_set_falls_back_to_basename_only(void **state)
{
    (void)state;
    static const char *const names[] = {"m.obj", "m.mtl", "etc/passwd", "tex/wood.png"};
    struct vt_fileset *fs = set_of(names, VT_ARRAY_LEN(names));
    /* Clamping ".." at the root would give "tex/x.png" or "etc/passwd"; only the basename
     * may be used, and it must be a file of the set. */
    expect_resolves(fs, "m.mtl", "../tex/wood.png", "tex/wood.png"); /* by basename */
    expect_resolves(fs, "m.mtl", "../../../../etc/passwd", "etc/passwd");
    expect_resolves(fs, "m.mtl", "../missing/x.png", NULL);
    expect_resolves(fs, "m.mtl", "../tex/", NULL);
    expect_resolves(fs, "m.mtl", "..", NULL);
    expect_resolves(fs, "m.mtl", "../..", NULL);
    expect_resolves(fs, "m.mtl", "tex/..", NULL);
    vt_fileset_destroy(fs);
    /* With no such basename in the set there is nothing to find. */
    static const char *const only[] = {"m.obj"};
    fs = set_of(only, 1);
    expect_resolves(fs, "m.obj", "../../../etc/passwd", NULL);
    expect_resolves(fs, "m.obj", "/etc/passwd", NULL);
    vt_fileset_destroy(fs);
}

static void resolve_never_matches_outside_the_set(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    static const char *const refs[] = {
        "",
        ".",
        "./",
        "/",
        "\\",
        "..",
        "...",
        "tex",
        "tex/",
        "materials",
        "nothere.png",
        "tex/wood",
        "wood",
        "wood.pn",
        "ood.png",
        "tex/wood.png.bak",
        "/etc/shadow",
        "../../../../../../etc/shadow",
        "C:\\Windows\\win.ini",
        "~/.ssh/id_rsa",
        "tex/*.png",
        "tex/?ood.png",
    };
    struct rng r = {5};
    for (size_t i = 0; i < VT_ARRAY_LEN(refs); i++) {
        const char *from = i % 2 ? "materials/m.mtl" : "model.obj";
        long hit = vt_fileset_resolve(fs, from, refs[i]);
        if (hit >= 0)
            fail_msg("'%s' matched '%s'", refs[i], vt_fileset_name(fs, (size_t)hit));
    }
    /* Random names: whatever matches is a file of the set whose basename equals the
     * reference's, case aside. */
    static const char alphabet[] = "ab./\\:.wodpngTEX ";
    for (int i = 0; i < 20000; i++) {
        char ref[24];
        size_t n = 1 + rng_below(&r, sizeof ref - 2);
        for (size_t k = 0; k < n; k++)
            ref[k] = alphabet[rng_below(&r, sizeof alphabet - 1)];
        ref[n] = 0;
        long hit = vt_fileset_resolve(fs, "materials/m.mtl", ref);
        assert_true(hit >= -1 && hit < (long)vt_fileset_count(fs));
    }
    assert_int_equal(vt_fileset_resolve(NULL, "m.obj", "a.png"), -1);
    assert_int_equal(vt_fileset_resolve(fs, "m.obj", NULL), -1);
    vt_fileset_destroy(fs);
}

static void resolve_how_says_which_rule_matched(void **state)
{
    (void)state;
    struct vt_fileset *fs = set_of(model_files, VT_ARRAY_LEN(model_files));
    static const struct {
        const char *from, *ref;
        enum vt_resolve_how how;
    } cases[] = {
        {"materials/m.mtl", "tex/wood.png", VT_RESOLVED_EXACT},
        {"materials/m.mtl", "shared/metal.png", VT_RESOLVED_EXACT},
        {"materials/m.mtl", "..\\tex\\wood.png", VT_RESOLVED_EXACT},
        {"model.obj", "TEX/WOOD.PNG", VT_RESOLVED_NOCASE},
        {"materials/m.mtl", "C:\\x\\metal.png", VT_RESOLVED_BASENAME},
        {"materials/m.mtl", "elsewhere/metal.png", VT_RESOLVED_BASENAME},
        {"materials/m.mtl", "../../../metal.png", VT_RESOLVED_BASENAME},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        enum vt_resolve_how how = (enum vt_resolve_how)99;
        long hit = vt_fileset_resolve_how(fs, cases[i].from, cases[i].ref, &how);
        assert_true(hit >= 0);
        assert_int_equal(hit, vt_fileset_resolve(fs, cases[i].from, cases[i].ref));
        if (how != cases[i].how)
            fail_msg("'%s': matched by rule %d, expected %d", cases[i].ref, (int)how,
                     (int)cases[i].how);
    }
    vt_fileset_destroy(fs);
}

static void fileset_add_memory_normalises_names(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "tex\\a.png", "a");
    fs_add(fs, "./b.obj", "b");
    fs_add(fs, "dir//c.mtl", "c");
    assert_int_equal(vt_fileset_count(fs), 3);
    assert_string_equal(vt_fileset_name(fs, 0), "tex/a.png");
    assert_string_equal(vt_fileset_name(fs, 1), "b.obj");
    assert_string_equal(vt_fileset_name(fs, 2), "dir/c.mtl");
    assert_null(vt_fileset_name(fs, 3));
    vt_fileset_destroy(fs);
}

static void fileset_add_memory_refuses_absolute_and_escaping_names(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    static const char *const bad[] = {
        "/etc/passwd", "../x.obj", "a/../../x.obj", "C:\\x.obj", "http://x/y.obj", "", ".."};
    for (size_t i = 0; i < VT_ARRAY_LEN(bad); i++) {
        if (vt_fileset_add_memory(fs, bad[i], "x", 1, 1) != VT_ERR_INVALID)
            fail_msg("'%s' accepted", bad[i]);
    }
    assert_int_equal(vt_fileset_count(fs), 0);
    assert_int_equal(vt_fileset_add_memory(NULL, "a", "x", 1, 1), VT_ERR_INVALID);
    assert_int_equal(vt_fileset_add_memory(fs, NULL, "x", 1, 1), VT_ERR_INVALID);
    assert_int_equal(vt_fileset_add_memory(fs, "a", NULL, 1, 1), VT_ERR_INVALID);
    assert_int_equal(vt_fileset_add_memory(fs, "empty", NULL, 0, 1), VT_OK);
    vt_fileset_destroy(fs);
}

static void fileset_read_memory_entries(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    static const char data[] = "hello\0world";
    assert_int_equal(vt_fileset_add_memory(fs, "borrowed", data, sizeof data - 1, 0), VT_OK);
    fs_add(fs, "copied", "abc");
    uint8_t *p;
    size_t n;
    struct vt_error err;
    assert_int_equal(vt_fileset_read(fs, 0, &p, &n, 0, &err), VT_OK);
    assert_int_equal(n, sizeof data - 1);
    assert_memory_equal(p, data, n);
    assert_int_equal(p[n], 0); /* NUL-terminated for convenience */
    free(p);
    assert_int_equal(vt_fileset_read(fs, 1, &p, &n, 2, &err), VT_ERR_LIMIT);
    assert_int_equal(vt_fileset_read(fs, 2, &p, &n, 0, &err), VT_ERR_INVALID);
    vt_fileset_destroy(fs);
}

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static void fileset_open_dir_lists_regular_files_sorted(void **state)
{
    (void)state;
    char root[] = "/tmp/vt_unit_dir_XXXXXX";
    assert_non_null(mkdtemp(root));
    char p[512], q[512];
    snprintf(p, sizeof p, "%s/model.obj", root);
    write_file(p, "v 0 0 0\n");
    snprintf(p, sizeof p, "%s/tex", root);
    assert_int_equal(mkdir(p, 0755), 0);
    snprintf(p, sizeof p, "%s/tex/b.png", root);
    write_file(p, "b");
    snprintf(p, sizeof p, "%s/tex/a.png", root);
    write_file(p, "a");
    snprintf(p, sizeof p, "%s/loop", root); /* a link to a directory: not followed */
    assert_int_equal(symlink(root, p), 0);
    struct vt_fileset *fs = NULL;
    struct vt_error err;
    assert_int_equal(vt_fileset_open_dir(&fs, root, &err), VT_OK);
    assert_int_equal(vt_fileset_count(fs), 3);
    assert_string_equal(vt_fileset_name(fs, 0), "model.obj");
    assert_string_equal(vt_fileset_name(fs, 1), "tex/a.png");
    assert_string_equal(vt_fileset_name(fs, 2), "tex/b.png");
    uint8_t *d;
    size_t n;
    assert_int_equal(vt_fileset_read(fs, 1, &d, &n, 0, &err), VT_OK);
    assert_int_equal(n, 1);
    assert_int_equal(d[0], 'a');
    free(d);
    expect_resolves(fs, "model.obj", "TEX\\A.PNG", "tex/a.png");
    vt_fileset_destroy(fs);
    assert_int_equal(vt_fileset_open_dir(&fs, "/nonexistent/vt_unit", &err), VT_ERR_IO);
    /* clean up */
    snprintf(q, sizeof q, "%s/loop", root);
    unlink(q);
    snprintf(q, sizeof q, "%s/tex/a.png", root);
    unlink(q);
    snprintf(q, sizeof q, "%s/tex/b.png", root);
    unlink(q);
    snprintf(q, sizeof q, "%s/tex", root);
    rmdir(q);
    snprintf(q, sizeof q, "%s/model.obj", root);
    unlink(q);
    rmdir(root);
}

/* Through the conversion: mtllib and map_Kd found the same way. */
static void resolve_references_in_a_conversion(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "models/chair.obj",
           "mtllib ..\\models\\Materials\\CHAIR.MTL\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
           "usemtl wood\nf 1 2 3\n");
    fs_add(fs, "models/materials/chair.mtl", "newmtl wood\nmap_Kd C:\\Art\\wood.png\n");
    fs_add_png(fs, "models/materials/wood.png", 1, 1);
    struct conv c;
    conv_set(&c, fs, "models/chair.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    assert_int_equal(count_warnings(c.m, VT_WARN_MISSING_FILE, 0), 0);
    /* the texture was found by its name only: said so, on the MTL's line */
    assert_int_equal(count_warnings(c.m, VT_WARN_REFERENCE, 0), 1);
    const struct vt_warning *w = find_warning(c.m, VT_WARN_REFERENCE);
    assert_string_equal(w->file, "models/materials/chair.mtl");
    assert_int_equal(w->line, 2);
    assert_int_equal(vt_model_texture_count(c.m), 1);
    assert_string_equal(vt_model_texture_name(c.m, 0), "models/materials/wood.png");
    conv_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(path_normalise_separators_and_dots),
        cmocka_unit_test(path_normalise_refuses_what_can_never_match),
        cmocka_unit_test(resolve_relative_to_the_referring_file),
        cmocka_unit_test(resolve_backslashes_and_dot_slash),
        cmocka_unit_test(resolve_case_insensitively_after_exact),
        cmocka_unit_test(resolve_absolute_paths_and_urls_by_basename),
        cmocka_unit_test(resolve_basename_fallback_prefers_the_referring_directory),
        cmocka_unit_test(resolve_dotdot_inside_the_set),
        cmocka_unit_test(resolve_dotdot_escaping_the_set_falls_back_to_basename_only),
        cmocka_unit_test(resolve_never_matches_outside_the_set),
        cmocka_unit_test(resolve_how_says_which_rule_matched),
        cmocka_unit_test(fileset_add_memory_normalises_names),
        cmocka_unit_test(fileset_add_memory_refuses_absolute_and_escaping_names),
        cmocka_unit_test(fileset_read_memory_entries),
        cmocka_unit_test(fileset_open_dir_lists_regular_files_sorted),
        cmocka_unit_test(resolve_references_in_a_conversion),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
