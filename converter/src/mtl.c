/* Wavefront MTL parser.
 *
 * MTL files are small, so they are read whole. Errors in an MTL never fail a conversion (the
 * model still shows, with what could be read); only limits do. */
#include "internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int parse_numbers(const char *p, const char *end, float *out, int max, bool *bad)
{
    int n = 0;
    *bad = false;
    for (;;) {
        p = vt_skip_blanks(p, end);
        if (p >= end || *p == '#')
            break;
        float f;
        if (vt_parse_float(&p, end, &f) != 0 || (p < end && !vt_is_blank(*p) && *p != '#')) {
            *bad = true;
            break;
        }
        if (n < max)
            out[n] = f;
        n++;
    }
    return n;
}

struct opt_spec {
    const char *name;
    int min_args, max_args; /* numeric options take up to max numbers */
    bool numeric;
};

static const struct opt_spec tex_opts[] = {
    {"-blendu", 1, 1, false}, {"-blendv", 1, 1, false},  {"-boost", 1, 1, true},
    {"-mm", 1, 2, true},      {"-o", 1, 3, true},        {"-s", 1, 3, true},
    {"-t", 1, 3, true},       {"-texres", 1, 1, false},  {"-clamp", 1, 1, false},
    {"-bm", 1, 1, true},      {"-imfchan", 1, 1, false}, {"-type", 1, 1, false},
    {"-cc", 1, 1, false},
};

bool vt_texref_parse(struct vt_texref *ref, const char *args, size_t len)
{
    memset(ref, 0, sizeof *ref);
    ref->file = -1;
    ref->scale[0] = ref->scale[1] = ref->scale[2] = 1.0f;
    ref->bump_multiplier = 1.0f;
    const char *p = args, *end = args + len;
    for (;;) {
        p = vt_skip_blanks(p, end);
        if (p >= end)
            return false;
        if (*p != '-')
            break;
        const char *t = p;
        while (p < end && !vt_is_blank(*p))
            p++;
        size_t tn = (size_t)(p - t);
        const struct opt_spec *spec = NULL;
        for (size_t i = 0; i < VT_ARRAY_LEN(tex_opts); i++) {
            if (strlen(tex_opts[i].name) == tn && memcmp(tex_opts[i].name, t, tn) == 0)
                spec = &tex_opts[i];
        }
        if (!spec) {
            /* A file name that starts with '-' (or an option we do not know): take the rest. */
            p = t;
            break;
        }
        float vals[3] = {0, 0, 0};
        int got = 0;
        for (int a = 0; a < spec->max_args; a++) {
            const char *q = vt_skip_blanks(p, end);
            if (q >= end)
                break;
            const char *r = q;
            if (spec->numeric) {
                float f;
                if (vt_parse_float(&r, end, &f) != 0 || (r < end && !vt_is_blank(*r)))
                    break;
                vals[got < 3 ? got : 2] = f;
            } else {
                while (r < end && !vt_is_blank(*r))
                    r++;
                if (strncmp(spec->name, "-clamp", 6) == 0)
                    ref->clamp = (size_t)(r - q) == 2 && strncmp(q, "on", 2) == 0;
            }
            got++;
            p = r;
        }
        if (got < spec->min_args)
            return false;
        if (strcmp(spec->name, "-s") == 0) {
            ref->has_scale = true;
            ref->scale[0] = vals[0];
            ref->scale[1] = got > 1 ? vals[1] : 1.0f;
            ref->scale[2] = got > 2 ? vals[2] : 1.0f;
        } else if (strcmp(spec->name, "-o") == 0) {
            ref->has_offset = true;
            ref->offset[0] = vals[0];
            ref->offset[1] = got > 1 ? vals[1] : 0.0f;
            ref->offset[2] = got > 2 ? vals[2] : 0.0f;
        } else if (strcmp(spec->name, "-bm") == 0) {
            ref->has_bm = true;
            ref->bump_multiplier = vals[0];
        }
    }
    const char *s;
    size_t n;
    vt_text_rest(p, end, &s, &n);
    if (n >= 2 && ((s[0] == '"' && s[n - 1] == '"') || (s[0] == '\'' && s[n - 1] == '\''))) {
        s++;
        n -= 2;
    }
    if (n == 0)
        return false;
    ref->name = vt_strndup(s, n);
    return ref->name != NULL;
}

struct slot_kw {
    const char *kw;
    enum vt_tex_slot slot;
};

static const struct slot_kw slot_kws[] = {
    {"map_Ka", VT_TEX_KA},     {"map_Kd", VT_TEX_KD},     {"map_Ks", VT_TEX_KS},
    {"map_Ns", VT_TEX_NS},     {"map_d", VT_TEX_D},       {"map_Tr", VT_TEX_D},
    {"map_bump", VT_TEX_BUMP}, {"map_Bump", VT_TEX_BUMP}, {"bump", VT_TEX_BUMP},
    {"norm", VT_TEX_NORM},     {"map_norm", VT_TEX_NORM}, {"disp", VT_TEX_DISP},
    {"refl", VT_TEX_REFL},     {"map_refl", VT_TEX_REFL}, {"map_Ke", VT_TEX_KE},
    {"map_Pr", VT_TEX_PR},     {"map_Pm", VT_TEX_PM},     {"map_Ps", VT_TEX_PS},
};

/* Statements we know and deliberately do not use. */
static const char *const ignored_kws[] = {"Tf", "sharpness", "map_aat", "decal", "Km", "Pcr"};

static void texref_free(struct vt_texref *t)
{
    free(t->name);
    t->name = NULL;
}

void vt_mtl_destroy(struct vt_mtl *mtl)
{
    if (!mtl)
        return;
    for (size_t i = 0; i < mtl->count; i++) {
        free(mtl->items[i].name);
        free(mtl->items[i].source);
        for (int s = 0; s < VT_TEX_SLOT_COUNT; s++)
            texref_free(&mtl->items[i].tex[s]);
    }
    free(mtl->items);
    memset(mtl, 0, sizeof *mtl);
}

static bool kw_eq(const char *k, size_t n, const char *s)
{
    return strlen(s) == n && memcmp(k, s, n) == 0;
}

/* One MTL file as it is parsed. */
struct mtl_parse {
    struct vt_mtl *mtl;
    const char *name; /* the MTL file's */
    const struct vt_fileset *files;
    const struct vt_limits *limits;
    struct vt_warnings *warnings;
    struct vt_error *err;
    uint32_t line;
    struct vt_material *cur; /* NULL before the first newmtl, or after a bad one */
};

/* One statement: its line [ls, le), keyword [kw, kw + kn) at column col, arguments at args. */
struct mtl_stmt {
    const char *ls, *le, *kw, *args;
    size_t kn;
    uint32_t col;
};

static enum vt_status parse_newmtl(struct mtl_parse *m, const struct mtl_stmt *t)
{
    struct vt_mtl *mtl = m->mtl;
    const char *s;
    size_t n;
    vt_text_rest(t->args, t->le, &s, &n);
    if (n == 0) {
        vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, t->col, "'newmtl' without a name");
        m->cur = NULL;
        return VT_OK;
    }
    if (mtl->count >= m->limits->max_materials)
        return vt_fail(m->err, VT_ERR_LIMIT, m->name, m->line, t->col,
                       "more than %u materials; raise max_materials", m->limits->max_materials);
    if (!vt_grow((void **)&mtl->items, &mtl->cap, mtl->count + 1, sizeof *mtl->items))
        return vt_fail_nomem(m->err);
    struct vt_material *cur = m->cur = &mtl->items[mtl->count++];
    memset(cur, 0, sizeof *cur);
    cur->name = vt_strndup(s, n);
    cur->source = vt_strndup(m->name, strlen(m->name));
    cur->line = m->line;
    cur->illum = -1;
    for (int i = 0; i < VT_TEX_SLOT_COUNT; i++)
        cur->tex[i].file = -1;
    if (!cur->name || !cur->source)
        return vt_fail_nomem(m->err);
    return VT_OK;
}

/* Ka, Kd, Ks, Ke: 1 or 3 numbers. false if t is none of them. */
static bool parse_color(struct mtl_parse *m, const struct mtl_stmt *t)
{
    struct vt_material *cur = m->cur;
    float *rgb = NULL;
    bool *has = NULL;
    if (kw_eq(t->kw, t->kn, "Ka")) {
        rgb = cur->ka;
        has = &cur->has_ka;
    } else if (kw_eq(t->kw, t->kn, "Kd")) {
        rgb = cur->kd;
        has = &cur->has_kd;
    } else if (kw_eq(t->kw, t->kn, "Ks")) {
        rgb = cur->ks;
        has = &cur->has_ks;
    } else if (kw_eq(t->kw, t->kn, "Ke")) {
        rgb = cur->ke;
        has = &cur->has_ke;
    }
    if (!rgb)
        return false;
    const char *a = vt_skip_blanks(t->args, t->le);
    if (a < t->le && (*a == 's' || *a == 'x')) {
        vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, (uint32_t)(a - t->ls) + 1,
                "'%.*s' spectral or CIEXYZ colours are not supported; ignored", (int)t->kn, t->kw);
        return true;
    }
    float v[4] = {0, 0, 0, 0};
    bool bad = false;
    int n = parse_numbers(t->args, t->le, v, 3, &bad);
    if (bad || n == 0) {
        vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, (uint32_t)(a - t->ls) + 1,
                "'%.*s' needs 1 or 3 numbers; ignored", (int)t->kn, t->kw);
        return true;
    }
    rgb[0] = v[0];
    rgb[1] = n >= 3 ? v[1] : v[0];
    rgb[2] = n >= 3 ? v[2] : v[0];
    *has = true;
    return true;
}

/* Ns, Ni, d, Tr, Pr, Pm, Ps, Pc, Pcr, aniso, anisor: one number. false if t is none. */
static bool parse_scalar(struct mtl_parse *m, const struct mtl_stmt *t)
{
    struct vt_material *cur = m->cur;
    struct {
        const char *kw;
        float *dst;
        bool *has;
    } scalars[] = {
        {"Ns", &cur->ns, &cur->has_ns},
        {"Ni", &cur->ni, &cur->has_ni},
        {"d", &cur->d, &cur->has_d},
        {"Tr", &cur->tr, &cur->has_tr},
        {"Pr", &cur->pr, &cur->has_pr},
        {"Pm", &cur->pm, &cur->has_pm},
        {"Ps", &cur->ps, &cur->has_ps},
        {"Pc", &cur->pc, &cur->has_pc},
        {"Pcr", &cur->pcr, &cur->has_pcr},
        {"aniso", &cur->aniso, &cur->has_aniso},
        {"anisor", &cur->anisor, &cur->has_anisor},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(scalars); i++) {
        if (!kw_eq(t->kw, t->kn, scalars[i].kw))
            continue;
        const char *a = vt_skip_blanks(t->args, t->le);
        if (kw_eq(t->kw, t->kn, "d") && t->le - a >= 5 && strncmp(a, "-halo", 5) == 0)
            a += 5; /* "d -halo 0.5": the halo form; use the factor */
        float v[4] = {0, 0, 0, 0};
        bool bad = false;
        int n = parse_numbers(a, t->le, v, 1, &bad);
        if (bad || n != 1) {
            vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, (uint32_t)(a - t->ls) + 1,
                    "'%.*s' needs one number; ignored", (int)t->kn, t->kw);
            return true;
        }
        *scalars[i].dst = v[0];
        *scalars[i].has = true;
        return true;
    }
    return false;
}

static void parse_illum(struct mtl_parse *m, const struct mtl_stmt *t)
{
    float v[4] = {0, 0, 0, 0};
    bool bad = false;
    int n = parse_numbers(t->args, t->le, v, 1, &bad);
    if (bad || n != 1 || v[0] < 0 || v[0] > 10) {
        vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, t->col,
                "'illum' needs a model number 0-10; ignored");
    } else {
        m->cur->illum = (int)v[0];
        m->cur->has_illum = true;
    }
}

/* map_Kd and the other texture statements: options and a file name, resolved among the
 * model's files. false if t is none of them. */
static bool parse_map(struct mtl_parse *m, const struct mtl_stmt *t)
{
    for (size_t i = 0; i < VT_ARRAY_LEN(slot_kws); i++) {
        if (!kw_eq(t->kw, t->kn, slot_kws[i].kw))
            continue;
        struct vt_texref ref;
        if (!vt_texref_parse(&ref, t->args, (size_t)(t->le - t->args))) {
            vt_warn(m->warnings, VT_WARN_TEXTURE, m->name, m->line, t->col,
                    "'%.200s' without a file name; ignored", slot_kws[i].kw);
            return true;
        }
        struct vt_texref *dst = &m->cur->tex[slot_kws[i].slot];
        texref_free(dst);
        *dst = ref;
        enum vt_resolve_how how;
        dst->file = vt_fileset_resolve_how(m->files, m->name, ref.name, &how);
        if (dst->file >= 0 && how == VT_RESOLVED_BASENAME)
            vt_warn(m->warnings, VT_WARN_REFERENCE, m->name, m->line, t->col,
                    "texture '%.200s' is not a path inside the model's files; using '%s', "
                    "found by its name",
                    ref.name, vt_fileset_name(m->files, (size_t)dst->file));
        if (dst->file < 0)
            vt_warn(m->warnings, VT_WARN_MISSING_FILE, m->name, m->line, t->col,
                    "texture '%.200s' (%s) not found among the model's files", ref.name,
                    slot_kws[i].kw);
        return true;
    }
    return false;
}

/* One statement; an error only for a limit or memory. */
static enum vt_status parse_statement(struct mtl_parse *m, const struct mtl_stmt *t)
{
    if (kw_eq(t->kw, t->kn, "newmtl"))
        return parse_newmtl(m, t);
    if (!m->cur) {
        vt_warn(m->warnings, VT_WARN_MATERIAL, m->name, m->line, t->col,
                "'%.*s' before any 'newmtl' ignored", (int)(t->kn < 32 ? t->kn : 32), t->kw);
        return VT_OK;
    }
    if (parse_color(m, t) || parse_scalar(m, t))
        return VT_OK;
    if (kw_eq(t->kw, t->kn, "illum")) {
        parse_illum(m, t);
        return VT_OK;
    }
    if (parse_map(m, t))
        return VT_OK;
    for (size_t i = 0; i < VT_ARRAY_LEN(ignored_kws); i++) {
        if (kw_eq(t->kw, t->kn, ignored_kws[i]))
            return VT_OK;
    }
    vt_warn(m->warnings, VT_WARN_UNKNOWN_STATEMENT, m->name, m->line, t->col,
            "unknown MTL statement '%.*s' ignored", (int)(t->kn < 32 ? t->kn : 32), t->kw);
    return VT_OK;
}

/* The line [ls, le): over-long is an error; blank, comment and NUL lines are skipped. */
static enum vt_status parse_line(struct mtl_parse *m, const char *ls, const char *le)
{
    if ((size_t)(le - ls) > m->limits->max_line_length)
        return vt_fail(m->err, VT_ERR_LIMIT, m->name, m->line, 1,
                       "line longer than %u bytes; raise max_line_length",
                       m->limits->max_line_length);
    const char *q = vt_skip_blanks(ls, le);
    if (q >= le || *q == '#')
        return VT_OK;
    struct mtl_stmt t = {.ls = ls, .le = le, .kw = q};
    while (q < le && !vt_is_blank(*q))
        q++;
    t.kn = (size_t)(q - t.kw);
    t.args = q;
    t.col = (uint32_t)(t.kw - ls) + 1;
    if (memchr(ls, 0, (size_t)(le - ls))) {
        vt_warn(m->warnings, VT_WARN_SYNTAX, m->name, m->line, t.col,
                "NUL byte in line; line ignored");
        return VT_OK;
    }
    return parse_statement(m, &t);
}

enum vt_status vt_mtl_parse(struct vt_mtl *mtl, const char *name, const uint8_t *data, size_t size,
                            const struct vt_fileset *files, const struct vt_limits *limits,
                            struct vt_warnings *warnings, struct vt_error *err)
{
    const char *p = (const char *)data, *end = p + size;
    if (size >= 3 && (uint8_t)p[0] == 0xef && (uint8_t)p[1] == 0xbb && (uint8_t)p[2] == 0xbf)
        p += 3;
    if (size >= 2 && (((uint8_t)p[0] == 0xff && (uint8_t)p[1] == 0xfe) ||
                      ((uint8_t)p[0] == 0xfe && (uint8_t)p[1] == 0xff))) {
        vt_warn(warnings, VT_WARN_MATERIAL, name, 1, 1,
                "UTF-16 MTL file is not supported; its materials are ignored");
        return VT_OK;
    }
    struct mtl_parse m = {mtl, name, files, limits, warnings, err, 0, NULL};
    while (p < end) {
        const char *ls = p;
        while (p < end && *p != '\n' && *p != '\r')
            p++;
        const char *le = p;
        if (p < end && *p == '\r')
            p++;
        if (p < end && *p == '\n')
            p++;
        m.line++;
        enum vt_status st = parse_line(&m, ls, le);
        if (st != VT_OK)
            return st;
    }
    return VT_OK;
}
