/* MTL parsing (vt_mtl_parse, vt_texref_parse) and how materials reach the model. */
#include "unit_util.c"

struct mtl_run {
    struct vt_mtl mtl;
    struct vt_warnings warnings;
    struct vt_error err;
    enum vt_status st;
};

static void mtl_run(struct mtl_run *r, const struct vt_fileset *fs, const char *name,
                    const char *text, const struct vt_limits *lim)
{
    memset(r, 0, sizeof *r);
    struct vt_limits def = vt_limits_default();
    r->st = vt_mtl_parse(&r->mtl, name, (const uint8_t *)text, strlen(text), fs, lim ? lim : &def,
                         &r->warnings, &r->err);
}

static void mtl_run_free(struct mtl_run *r)
{
    vt_mtl_destroy(&r->mtl);
    vt_warnings_destroy(&r->warnings);
}

static size_t mtl_warnings(const struct mtl_run *r, enum vt_warning_code code, uint32_t line)
{
    size_t n = 0;
    for (size_t i = 0; i < r->warnings.count; i++) {
        if (r->warnings.items[i].code == code && (!line || r->warnings.items[i].line == line))
            n++;
    }
    return n;
}

static const struct vt_material *mtl_find(const struct mtl_run *r, const char *name)
{
    for (size_t i = 0; i < r->mtl.count; i++) {
        if (strcmp(r->mtl.items[i].name, name) == 0)
            return &r->mtl.items[i];
    }
    fail_msg("no material '%s'", name);
    return NULL;
}

static void expect3(const float *v, float a, float b, float c)
{
    if (v[0] != a || v[1] != b || v[2] != c)
        fail_msg("(%g %g %g), expected (%g %g %g)", (double)v[0], (double)v[1], (double)v[2],
                 (double)a, (double)b, (double)c);
}

static void mtl_parses_every_statement(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    static const char *const files[] = {"ka.png",   "kd.png",   "ks.png",   "ns.png", "d.png",
                                        "bump.png", "disp.png", "refl.png", "ke.png", "pr.png",
                                        "pm.png",   "ps.png",   "norm.png"};
    for (size_t i = 0; i < VT_ARRAY_LEN(files); i++)
        fs_add(fs, files[i], "x");
    struct mtl_run r;
    mtl_run(&r, fs, "m.mtl",
            "# every statement\n"
            "newmtl full\n"
            "Ka 0.1 0.2 0.3\nKd 0.4 0.5 0.6\nKs 0.7 0.8 0.9\nKe 0.25 0.5 0.75\n"
            "Ns 96.5\nNi 1.45\nd 0.75\nTr 0.2\n"
            "Pr 0.3\nPm 0.4\nPs 0.5\nPc 0.6\nPcr 0.7\naniso 0.8\nanisor 0.9\n"
            "illum 2\n"
            "map_Ka ka.png\nmap_Kd kd.png\nmap_Ks ks.png\nmap_Ns ns.png\nmap_d d.png\n"
            "map_bump bump.png\ndisp disp.png\nrefl refl.png\nmap_Ke ke.png\n"
            "map_Pr pr.png\nmap_Pm pm.png\nmap_Ps ps.png\nnorm norm.png\n"
            "Tf 1 1 1\nsharpness 60\nmap_aat on\ndecal decal.png\nKm 1\n",
            NULL);
    assert_int_equal(r.st, VT_OK);
    for (size_t i = 0; i < r.warnings.count; i++)
        print_message("unexpected warning: %s\n", r.warnings.items[i].message);
    assert_int_equal(r.warnings.count, 0);
    assert_int_equal(r.mtl.count, 1);
    const struct vt_material *m = &r.mtl.items[0];
    assert_string_equal(m->name, "full");
    assert_string_equal(m->source, "m.mtl");
    assert_int_equal(m->line, 2);
    assert_true(m->has_ka && m->has_kd && m->has_ks && m->has_ke);
    expect3(m->ka, 0.1f, 0.2f, 0.3f);
    expect3(m->kd, 0.4f, 0.5f, 0.6f);
    expect3(m->ks, 0.7f, 0.8f, 0.9f);
    expect3(m->ke, 0.25f, 0.5f, 0.75f);
    assert_true(m->has_ns && m->ns == 96.5f);
    assert_true(m->has_ni && m->ni == 1.45f);
    assert_true(m->has_d && m->d == 0.75f);
    assert_true(m->has_tr && m->tr == 0.2f);
    assert_true(m->has_pr && m->pr == 0.3f);
    assert_true(m->has_pm && m->pm == 0.4f);
    assert_true(m->has_ps && m->ps == 0.5f);
    assert_true(m->has_pc && m->pc == 0.6f);
    assert_true(m->has_pcr && m->pcr == 0.7f);
    assert_true(m->has_aniso && m->aniso == 0.8f);
    assert_true(m->has_anisor && m->anisor == 0.9f);
    assert_true(m->has_illum && m->illum == 2);
    static const enum vt_tex_slot slots[] = {
        VT_TEX_KA,   VT_TEX_KD, VT_TEX_KS, VT_TEX_NS, VT_TEX_D,  VT_TEX_BUMP, VT_TEX_DISP,
        VT_TEX_REFL, VT_TEX_KE, VT_TEX_PR, VT_TEX_PM, VT_TEX_PS, VT_TEX_NORM};
    for (size_t i = 0; i < VT_ARRAY_LEN(slots); i++) {
        const struct vt_texref *t = &m->tex[slots[i]];
        assert_non_null(t->name);
        assert_string_equal(t->name, files[i]);
        assert_true(t->file >= 0);
        assert_string_equal(vt_fileset_name(fs, (size_t)t->file), files[i]);
    }
    mtl_run_free(&r);
    vt_fileset_destroy(fs);
}

static void mtl_texture_statement_aliases(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl",
            "newmtl a\nmap_Tr tr.png\nmap_Bump B.png\nmap_norm n.png\nmap_refl r.png\n"
            "newmtl b\nbump b.png\n",
            NULL);
    const struct vt_material *a = mtl_find(&r, "a"), *b = mtl_find(&r, "b");
    assert_string_equal(a->tex[VT_TEX_D].name, "tr.png");
    assert_string_equal(a->tex[VT_TEX_BUMP].name, "B.png");
    assert_string_equal(a->tex[VT_TEX_NORM].name, "n.png");
    assert_string_equal(a->tex[VT_TEX_REFL].name, "r.png");
    assert_string_equal(b->tex[VT_TEX_BUMP].name, "b.png");
    assert_null(b->tex[VT_TEX_KD].name);
    mtl_run_free(&r);
}

static void mtl_single_value_colour_is_grey(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl", "newmtl g\nKd 0.5\nKa 0.25 # comment\n", NULL);
    expect3(mtl_find(&r, "g")->kd, 0.5f, 0.5f, 0.5f);
    expect3(mtl_find(&r, "g")->ka, 0.25f, 0.25f, 0.25f);
    assert_int_equal(r.warnings.count, 0);
    mtl_run_free(&r);
}

static void mtl_texture_options_leave_the_file_name(void **state)
{
    (void)state;
    static const struct {
        const char *args, *name;
        float scale[3], offset[3], bm;
        bool has_scale, has_offset, has_bm, clamp;
    } cases[] = {
        {"-s 1 1 1 -bm 0.5 t.png", "t.png", {1, 1, 1}, {0, 0, 0}, 0.5f, true, false, true, false},
        {"-s 2 3 t.png", "t.png", {2, 3, 1}, {0, 0, 0}, 1, true, false, false, false},
        {"-s 2 3 4.png", "4.png", {2, 3, 1}, {0, 0, 0}, 1, true, false, false, false},
        {"-o 0.1 0.2 0.3 t.png",
         "t.png",
         {1, 1, 1},
         {0.1f, 0.2f, 0.3f},
         1,
         false,
         true,
         false,
         false},
        {"-o 0.5 t.png", "t.png", {1, 1, 1}, {0.5f, 0, 0}, 1, false, true, false, false},
        {"-clamp on t.png", "t.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, true},
        {"-clamp off t.png", "t.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, false},
        {"-blendu on -blendv off -boost 2 -mm 0 1 -t 0.1 0.1 0 -texres 512 -imfchan l "
         "-type sphere -cc on t.png",
         "t.png",
         {1, 1, 1},
         {0, 0, 0},
         1,
         false,
         false,
         false,
         false},
        {"my texture.png", "my texture.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, false},
        {"-bm 0.3 -clamp on my bump map.png",
         "my bump map.png",
         {1, 1, 1},
         {0, 0, 0},
         0.3f,
         false,
         false,
         true,
         true},
        {"\"quoted name.png\"",
         "quoted name.png",
         {1, 1, 1},
         {0, 0, 0},
         1,
         false,
         false,
         false,
         false},
        {"  t.png   # comment", "t.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, false},
        {"textures\\wood grain.jpg",
         "textures\\wood grain.jpg",
         {1, 1, 1},
         {0, 0, 0},
         1,
         false,
         false,
         false,
         false},
        {"\tt.png\t", "t.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, false},
        {"-o -0.5 -0.25 t.png",
         "t.png",
         {1, 1, 1},
         {-0.5f, -0.25f, 0},
         1,
         false,
         true,
         false,
         false},
        {"-bm 0.5 1.png", "1.png", {1, 1, 1}, {0, 0, 0}, 0.5f, false, false, true, false},
        {"-my-file.png", "-my-file.png", {1, 1, 1}, {0, 0, 0}, 1, false, false, false, false},
        {"-clamp on -s 2 2 t.png", "t.png", {2, 2, 1}, {0, 0, 0}, 1, true, false, false, true},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        struct vt_texref t;
        if (!vt_texref_parse(&t, cases[i].args, strlen(cases[i].args)))
            fail_msg("'%s' not parsed", cases[i].args);
        assert_string_equal(t.name, cases[i].name);
        assert_int_equal(t.has_scale, cases[i].has_scale);
        assert_int_equal(t.has_offset, cases[i].has_offset);
        assert_int_equal(t.has_bm, cases[i].has_bm);
        assert_int_equal(t.clamp, cases[i].clamp);
        expect3(t.scale, cases[i].scale[0], cases[i].scale[1], cases[i].scale[2]);
        expect3(t.offset, cases[i].offset[0], cases[i].offset[1], cases[i].offset[2]);
        assert_true(t.bump_multiplier == cases[i].bm);
        free(t.name);
    }
    static const char *const no_file[] = {"", "   ", "-clamp on", "-s 1 1 1", "-bm", "# x"};
    for (size_t i = 0; i < VT_ARRAY_LEN(no_file); i++) {
        struct vt_texref t;
        if (vt_texref_parse(&t, no_file[i], strlen(no_file[i])))
            fail_msg("'%s' parsed as file '%s'", no_file[i], t.name);
        free(t.name);
    }
}

static void mtl_texture_resolved_relative_to_the_mtl(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "t.png", "root");
    fs_add(fs, "mats/t.png", "beside the mtl");
    fs_add(fs, "mats/tex/u.png", "below");
    struct mtl_run r;
    mtl_run(&r, fs, "mats/m.mtl", "newmtl a\nmap_Kd t.png\nmap_Ks tex\\u.png\n", NULL);
    const struct vt_material *a = mtl_find(&r, "a");
    assert_string_equal(vt_fileset_name(fs, (size_t)a->tex[VT_TEX_KD].file), "mats/t.png");
    assert_string_equal(vt_fileset_name(fs, (size_t)a->tex[VT_TEX_KS].file), "mats/tex/u.png");
    mtl_run_free(&r);
    vt_fileset_destroy(fs);
}

static void mtl_missing_texture_is_warning(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    struct mtl_run r;
    mtl_run(&r, fs, "m.mtl", "newmtl a\nKd 1 1 1\nmap_Kd -s 2 2 2 gone.png\n", NULL);
    assert_int_equal(r.st, VT_OK);
    assert_int_equal(mtl_warnings(&r, VT_WARN_MISSING_FILE, 3), 1);
    assert_non_null(strstr(r.warnings.items[0].message, "gone.png"));
    assert_string_equal(r.warnings.items[0].file, "m.mtl");
    const struct vt_material *a = mtl_find(&r, "a");
    assert_string_equal(a->tex[VT_TEX_KD].name, "gone.png");
    assert_int_equal(a->tex[VT_TEX_KD].file, -1);
    mtl_run_free(&r);
    vt_fileset_destroy(fs);
}

static void mtl_bad_values_warn_and_keep_the_material(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl",
            "newmtl a\n"
            "Kd a b c\n"          /* 2 */
            "Ns\n"                /* 3 */
            "illum 99\n"          /* 4 */
            "Ka spectral x.rfl\n" /* 5 */
            "Ks xyz 1 1 1\n"      /* 6 */
            "d 0.5 0.7\n"         /* 7: one number */
            "map_Kd\n"            /* 8 */
            "Ke 1 1 1\n",
            NULL);
    assert_int_equal(r.st, VT_OK);
    for (uint32_t line = 2; line <= 7; line++) {
        if (mtl_warnings(&r, VT_WARN_MATERIAL, line) != 1)
            fail_msg("no material warning on line %u", line);
    }
    assert_int_equal(mtl_warnings(&r, VT_WARN_TEXTURE, 8), 1);
    const struct vt_material *a = mtl_find(&r, "a");
    assert_false(a->has_kd);
    assert_false(a->has_ns);
    assert_false(a->has_illum);
    assert_false(a->has_ka);
    assert_false(a->has_ks);
    assert_false(a->has_d);
    assert_true(a->has_ke);
    mtl_run_free(&r);
}

static void mtl_statements_outside_a_material_warn(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl", "Kd 1 0 0\nnewmtl\nKs 1 1 1\nnewmtl a\nfrob 1\nKd 0 1 0\n", NULL);
    assert_int_equal(mtl_warnings(&r, VT_WARN_MATERIAL, 1), 1); /* before any newmtl */
    assert_int_equal(mtl_warnings(&r, VT_WARN_MATERIAL, 2), 1); /* newmtl without a name */
    assert_int_equal(mtl_warnings(&r, VT_WARN_MATERIAL, 3), 1);
    assert_int_equal(mtl_warnings(&r, VT_WARN_UNKNOWN_STATEMENT, 5), 1);
    assert_int_equal(r.mtl.count, 1);
    expect3(mtl_find(&r, "a")->kd, 0, 1, 0);
    mtl_run_free(&r);
}

static void mtl_names_line_endings_bom_comments(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl",
            "\xEF\xBB\xBF# exported\r\n"
            "newmtl my mat   # the name has a space\r\n"
            "\tKd 1 0 0\r\n"
            "\r\n"
            "newmtl other\rKd 0 0 1\r"  /* CR only */
            "newmtl last\nd -halo 0.5", /* no final newline; the halo form */
            NULL);
    assert_int_equal(r.st, VT_OK);
    assert_int_equal(r.warnings.count, 0);
    assert_int_equal(r.mtl.count, 3);
    expect3(mtl_find(&r, "my mat")->kd, 1, 0, 0);
    expect3(mtl_find(&r, "other")->kd, 0, 0, 1);
    assert_int_equal(mtl_find(&r, "other")->line, 5);
    const struct vt_material *last = mtl_find(&r, "last");
    assert_true(last->has_d && last->d == 0.5f);
    assert_int_equal(last->line, 7);
    mtl_run_free(&r);
}

static void mtl_utf16_and_nul_bytes_warn(void **state)
{
    (void)state;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl", "\xFF\xFEn\0e\0w\0", NULL);
    assert_int_equal(r.st, VT_OK);
    assert_int_equal(r.mtl.count, 0);
    assert_int_equal(mtl_warnings(&r, VT_WARN_MATERIAL, 1), 1);
    mtl_run_free(&r);
    static const char text[] = "newmtl a\nKd 1\0 1 1\nKs 1 1 1\n";
    memset(&r, 0, sizeof r);
    struct vt_limits lim = vt_limits_default();
    r.st = vt_mtl_parse(&r.mtl, "m.mtl", (const uint8_t *)text, sizeof text - 1, NULL, &lim,
                        &r.warnings, &r.err);
    assert_int_equal(r.st, VT_OK);
    assert_int_equal(mtl_warnings(&r, VT_WARN_SYNTAX, 2), 1);
    assert_false(mtl_find(&r, "a")->has_kd);
    assert_true(mtl_find(&r, "a")->has_ks);
    mtl_run_free(&r);
}

static void mtl_limit_max_materials(void **state)
{
    (void)state;
    struct vt_limits lim = vt_limits_default();
    lim.max_materials = 2;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl", "newmtl a\nnewmtl b\n", &lim);
    assert_int_equal(r.st, VT_OK);
    mtl_run_free(&r);
    mtl_run(&r, NULL, "m.mtl", "newmtl a\nnewmtl b\n\nnewmtl c\n", &lim);
    assert_int_equal(r.st, VT_ERR_LIMIT);
    assert_non_null(strstr(r.err.message, "max_materials"));
    assert_string_equal(r.err.file, "m.mtl");
    assert_int_equal(r.err.line, 4);
    mtl_run_free(&r);
}

static void mtl_limit_max_line_length(void **state)
{
    (void)state;
    struct vt_limits lim = vt_limits_default();
    lim.max_line_length = 32;
    struct mtl_run r;
    mtl_run(&r, NULL, "m.mtl", "newmtl a\nmap_Kd a_rather_long_texture_name_here.png\n", &lim);
    assert_int_equal(r.st, VT_ERR_LIMIT);
    assert_non_null(strstr(r.err.message, "max_line_length"));
    assert_int_equal(r.err.line, 2);
    mtl_run_free(&r);
}

/* ---- through the conversion ---- */

/* Converts a one-triangle OBJ using material `use` from MTL text; extra files optional. */
static void conv_with_mtl(struct conv *c, const char *mtl, const char *use, bool png)
{
    struct vt_fileset *fs = fs_new();
    char obj[256];
    snprintf(obj, sizeof obj, "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl %s\nf 1 2 3\n", use);
    fs_add(fs, "m.obj", obj);
    fs_add(fs, "m.mtl", mtl);
    if (png)
        fs_add_png(fs, "t.png", 2, 2);
    conv_set(c, fs, "m.obj", NULL);
    if (c->st != VT_OK)
        fail_msg("%s", conv_errstr(c));
}

/* The first glTF material's baseColorFactor. */
static void base_color(const struct vt_model *m, double out[4], const char **alpha_mode)
{
    cJSON *j = manifest_json(m);
    const cJSON *mat = cJSON_GetArrayItem(json_get(j, "materials"), 0);
    const cJSON *pbr = json_get(mat, "pbrMetallicRoughness");
    const cJSON *f = json_get(pbr, "baseColorFactor");
    for (int i = 0; i < 4; i++)
        out[i] = cJSON_GetArrayItem(f, i)->valuedouble;
    const cJSON *am = cJSON_GetObjectItemCaseSensitive(mat, "alphaMode");
    static char mode[32];
    snprintf(mode, sizeof mode, "%s", cJSON_IsString(am) ? am->valuestring : "OPAQUE");
    *alpha_mode = mode;
    cJSON_Delete(j);
}

static void mtl_tr_rule(void **state)
{
    (void)state;
    static const struct {
        const char *stmts;
        double alpha;
        bool warns;
    } cases[] = {
        {"d 0.5\nTr 0.9\n", 0.5, false},                             /* d wins */
        {"Tr 0.9\nd 0.5\n", 0.5, false}, {"Tr 0.25\n", 0.75, false}, /* Tr alone is transparency */
        {"Tr 0\n", 1.0, false},          {"Tr 1\n", 1.0, true}, /* read as opaque, with a warning */
        {"d 1\nTr 1\n", 1.0, false},     {"Kd 1 1 1\n", 1.0, false},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        char mtl[128];
        snprintf(mtl, sizeof mtl, "newmtl m\n%s", cases[i].stmts);
        struct conv c;
        conv_with_mtl(&c, mtl, "m", false);
        double bc[4];
        const char *mode;
        base_color(c.m, bc, &mode);
        if (!near(bc[3], cases[i].alpha, 1e-6))
            fail_msg("'%s': alpha %g, expected %g", cases[i].stmts, bc[3], cases[i].alpha);
        assert_string_equal(mode, cases[i].alpha < 1 ? "BLEND" : "OPAQUE");
        assert_int_equal(count_warnings(c.m, VT_WARN_MATERIAL, 0), cases[i].warns ? 1 : 0);
        conv_free(&c);
    }
}

static void mtl_black_kd_with_map_kd_warns_and_uses_white(void **state)
{
    (void)state;
    struct conv c;
    conv_with_mtl(&c, "newmtl m\nKd 0 0 0\nmap_Kd t.png\n", "m", true);
    assert_int_equal(count_warnings(c.m, VT_WARN_MATERIAL, 0), 1);
    const struct vt_warning *w = find_warning(c.m, VT_WARN_MATERIAL);
    assert_string_equal(w->file, "m.mtl");
    assert_int_equal(w->line, 1);
    double bc[4];
    const char *mode;
    base_color(c.m, bc, &mode);
    assert_true(bc[0] == 1 && bc[1] == 1 && bc[2] == 1);
    assert_int_equal(vt_model_texture_count(c.m), 1);
    conv_free(&c);
    /* Black without a texture is just black. */
    conv_with_mtl(&c, "newmtl m\nKd 0 0 0\n", "m", false);
    assert_int_equal(count_warnings(c.m, VT_WARN_MATERIAL, 0), 0);
    base_color(c.m, bc, &mode);
    assert_true(bc[0] == 0 && bc[1] == 0 && bc[2] == 0);
    conv_free(&c);
}

static void mtl_missing_texture_does_not_fail_the_conversion(void **state)
{
    (void)state;
    struct conv c;
    conv_with_mtl(&c, "newmtl m\nmap_Kd nothere.png\n", "m", false);
    assert_int_equal(count_warnings(c.m, VT_WARN_MISSING_FILE, 2), 1);
    assert_int_equal(vt_model_texture_count(c.m), 0);
    cJSON *j = manifest_json(c.m);
    assert_null(cJSON_GetObjectItemCaseSensitive(j, "textures"));
    cJSON_Delete(j);
    conv_free(&c);
}

static void mtl_texture_that_is_not_an_image_is_warning(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n");
    fs_add(fs, "m.mtl", "newmtl m\nmap_Kd t.png\n");
    fs_add(fs, "t.png", "this is not a PNG");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    assert_int_equal(count_warnings(c.m, VT_WARN_TEXTURE, 0), 1);
    assert_int_equal(vt_model_texture_count(c.m), 0);
    conv_free(&c);
}

static void mtl_later_definition_replaces_earlier(void **state)
{
    (void)state;
    struct conv c;
    conv_with_mtl(&c, "newmtl m\nKd 1 0 0\nnewmtl m\nKd 0 1 0\n", "m", false);
    double bc[4];
    const char *mode;
    base_color(c.m, bc, &mode);
    assert_true(bc[0] == 0 && bc[1] == 1 && bc[2] == 0);
    conv_free(&c);
}

static void mtl_unknown_material_uses_default_with_warning(void **state)
{
    (void)state;
    struct conv c;
    conv_with_mtl(&c, "newmtl m\nKd 1 0 0\n", "other", false);
    assert_int_equal(count_warnings(c.m, VT_WARN_UNKNOWN_MATERIAL, 0), 1);
    assert_non_null(strstr(find_warning(c.m, VT_WARN_UNKNOWN_MATERIAL)->message, "other"));
    double bc[4];
    const char *mode;
    base_color(c.m, bc, &mode);
    assert_true(bc[0] == bc[1] && bc[1] == bc[2]); /* a neutral grey */
    conv_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(mtl_parses_every_statement),
        cmocka_unit_test(mtl_texture_statement_aliases),
        cmocka_unit_test(mtl_single_value_colour_is_grey),
        cmocka_unit_test(mtl_texture_options_leave_the_file_name),
        cmocka_unit_test(mtl_texture_resolved_relative_to_the_mtl),
        cmocka_unit_test(mtl_missing_texture_is_warning),
        cmocka_unit_test(mtl_bad_values_warn_and_keep_the_material),
        cmocka_unit_test(mtl_statements_outside_a_material_warn),
        cmocka_unit_test(mtl_names_line_endings_bom_comments),
        cmocka_unit_test(mtl_utf16_and_nul_bytes_warn),
        cmocka_unit_test(mtl_limit_max_materials),
        cmocka_unit_test(mtl_limit_max_line_length),
        cmocka_unit_test(mtl_tr_rule),
        cmocka_unit_test(mtl_black_kd_with_map_kd_warns_and_uses_white),
        cmocka_unit_test(mtl_missing_texture_does_not_fail_the_conversion),
        cmocka_unit_test(mtl_texture_that_is_not_an_image_is_warning),
        cmocka_unit_test(mtl_later_definition_replaces_earlier),
        cmocka_unit_test(mtl_unknown_material_uses_default_with_warning),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
