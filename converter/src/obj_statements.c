/* OBJ statements other than faces, lines and points: vertex records (v, vt, vn), the state
 * statements (o, g, usemtl, s), mtllib, and the warnings for what is read but not used
 * (free-form geometry, display attributes, call and csh, unknown statements). */
#include "obj_chunk.h"

#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* ---- vertex records ---- */

/* The numbers on the rest of the line at p: the first max into vals, how many in all into
 * *count. */
static enum vt_status parse_floats(struct vt_chunk *c, const char *ls, const char *p,
                                   const char *end, float *vals, int max, int *count)
{
    int n = 0;
    for (;;) {
        p = vt_skip_blanks(p, end);
        if (at_eol(p, end))
            break;
        const char *start = p;
        float f;
        int r = vt_parse_float(&p, end, &f);
        if (VT_UNLIKELY(r != 0 || (p < end && !vt_is_blank(*p) && *p != '#'))) {
            char tok[48];
            vt_token_text(tok, sizeof tok, start, end);
            if (r == 2)
                return vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "number '%s' is not finite", tok);
            return vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid number '%s'", tok);
        }
        if (n < max)
            vals[n] = f;
        n++;
    }
    *count = n;
    return VT_OK;
}

/* Room for one more vertex record of k floats in vec, within max_vertices (counted over v, vt
 * and vn, the record's arguments at `at`); NULL after failing the chunk. */
static float *push_record(struct vt_chunk *c, struct vt_vec *vec, size_t k, const char *ls,
                          const char *at)
{
    uint64_t total = c->nv + c->nvt + c->nvn;
    if (VT_UNLIKELY(total >= c->lim->max_vertices)) {
        vt_chunk_fail(c, VT_ERR_LIMIT, ls, at,
                      "more than %llu vertex records (v, vt, vn); raise max_vertices",
                      (unsigned long long)c->lim->max_vertices);
        return NULL;
    }
    float *dst = vt_vec_push(vec, k * sizeof(float));
    if (!dst)
        vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    return dst;
}

static enum vt_status parse_v(struct vt_chunk *c, const char *ls, const char *p, const char *end)
{
    float v[8];
    int n;
    if (parse_floats(c, ls, p, end, v, 8, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n < 3))
        return vt_chunk_fail(c, VT_ERR_PARSE, ls, p, "'v' needs 3 coordinates, found %d", n);
    float *dst = push_record(c, &c->positions, 3, ls, p);
    if (!dst)
        return c->status;
    dst[0] = v[0];
    dst[1] = v[1];
    dst[2] = v[2];
    if (VT_UNLIKELY(n >= 6 || c->has_colors)) {
        if (!c->has_colors) {
            /* First coloured vertex: earlier ones are white. */
            c->has_colors = true;
            for (uint64_t i = 0; i < c->nv; i++) {
                float *w = vt_vec_push(&c->colors, 3 * sizeof(float));
                if (!w)
                    return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
                w[0] = w[1] = w[2] = 1.0f;
            }
        }
        float *col = vt_vec_push(&c->colors, 3 * sizeof(float));
        if (!col)
            return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        /* v x y z r g b, or v x y z w r g b from some exporters */
        if (n >= 6) {
            int o = n == 7 ? 4 : 3;
            col[0] = v[o];
            col[1] = v[o + 1];
            col[2] = v[o + 2];
        } else {
            col[0] = col[1] = col[2] = 1.0f;
        }
    }
    if (VT_UNLIKELY(n == 5 || n > 7))
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(p - ls) + 1,
                "'v' with %d values; using x y z%s", n, n >= 6 ? " r g b" : "");
    c->nv++;
    return VT_OK;
}

static enum vt_status parse_vt(struct vt_chunk *c, const char *ls, const char *p, const char *end)
{
    float v[3] = {0, 0, 0};
    int n;
    if (parse_floats(c, ls, p, end, v, 3, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n < 1))
        return vt_chunk_fail(c, VT_ERR_PARSE, ls, p, "'vt' needs at least 1 coordinate");
    if (VT_UNLIKELY(n > 3))
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(p - ls) + 1,
                "'vt' with %d values; using u v", n);
    float *dst = push_record(c, &c->texcoords, 2, ls, p);
    if (!dst)
        return c->status;
    dst[0] = v[0];
    dst[1] = n >= 2 ? v[1] : 0.0f;
    c->nvt++;
    return VT_OK;
}

static enum vt_status parse_vn(struct vt_chunk *c, const char *ls, const char *p, const char *end)
{
    float v[3];
    int n;
    if (parse_floats(c, ls, p, end, v, 3, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n != 3)) {
        if (n < 3)
            return vt_chunk_fail(c, VT_ERR_PARSE, ls, p, "'vn' needs 3 values, found %d", n);
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(p - ls) + 1,
                "'vn' with %d values; using the first 3", n);
    }
    float *dst = push_record(c, &c->normals, 3, ls, p);
    if (!dst)
        return c->status;
    dst[0] = v[0];
    dst[1] = v[1];
    dst[2] = v[2];
    c->nvn++;
    return VT_OK;
}

/* ---- state ---- */

static uint32_t intern_name(struct vt_chunk *c, const char *s, size_t n)
{
    uint32_t id = vt_strtab_intern(&c->names, s, n);
    if (id == UINT32_MAX)
        vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    return id;
}

/* g names: several names separated by blanks become one name joined by single spaces. */
static uint32_t group_name(struct vt_chunk *c, const char *s, size_t n)
{
    char small[256];
    small[0] = 0; /* for gcc: with n 0 (never, but it cannot tell) nothing else is written */
    char *buf = n < sizeof small ? small : malloc(n + 1);
    if (!buf) {
        vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return UINT32_MAX;
    }
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        if (vt_is_blank(s[i])) {
            if (o && buf[o - 1] != ' ')
                buf[o++] = ' ';
        } else {
            buf[o++] = s[i];
        }
    }
    uint32_t id = intern_name(c, buf, o);
    if (buf != small)
        free(buf);
    return id;
}

/* o, g and usemtl (which: 'o', 'g' or 'u'): the name (or none) the next elements take. */
static enum vt_status parse_name_state(struct vt_chunk *c, char which, const char *args,
                                       const char *end)
{
    const char *s;
    size_t n;
    vt_text_rest(args, end, &s, &n);
    uint32_t id = !n ? ST_NONE : which == 'g' ? group_name(c, s, n) : intern_name(c, s, n);
    if (id == UINT32_MAX)
        return c->status;
    if (which == 'o') {
        c->st_obj = id;
        c->st_grp = ST_NONE; /* a new object starts outside any group */
        c->dirty = true;
    } else if (which == 'g') {
        c->st_grp = id;
        c->dirty = true;
    } else if (id != c->st_mtl) {
        c->st_mtl = id;
        c->dirty = true;
    }
    return VT_OK;
}

/* s: a smoothing group number, or off (0). Anything else warns and is read as 1. */
static enum vt_status parse_s(struct vt_chunk *c, const char *ls, const char *args, const char *end)
{
    const char *s;
    size_t n;
    c->has_smoothing = true;
    vt_text_rest(args, end, &s, &n);
    uint32_t g = 0;
    if (n == 0) {
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(args - ls) + 1,
                "'s' without a group; treated as 's off'");
    } else if (!(n == 3 && strncasecmp(s, "off", 3) == 0)) {
        uint64_t v = 0;
        size_t i = 0;
        for (; i < n && (unsigned char)(s[i] - '0') < 10; i++)
            v = v < UINT32_MAX ? v * 10 + (uint64_t)(s[i] - '0') : v;
        if (i != n || v >= ST_NONE) {
            char tok[48];
            vt_token_text(tok, sizeof tok, s, end);
            vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(s - ls) + 1,
                    "smoothing group '%s' is not a number; using 1", tok);
            v = 1;
        }
        g = (uint32_t)v;
    }
    if (g != c->st_smooth) {
        c->st_smooth = g;
        c->dirty = true;
    }
    return VT_OK;
}

/* ---- mtllib ---- */

static bool ends_with_mtl(const char *s, size_t n)
{
    return n >= 4 && strncasecmp(s + n - 4, ".mtl", 4) == 0;
}

static enum vt_status add_mtllib(struct vt_chunk *c, const char *s, size_t n)
{
    uint32_t before = c->mtllibs.count;
    uint32_t id = vt_strtab_intern(&c->mtllibs, s, n);
    if (id == UINT32_MAX)
        return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    if (c->mtllibs.count > before) {
        if (!vt_grow((void **)&c->mtllib_lines, &c->mtllib_lines_cap, c->mtllibs.count,
                     sizeof *c->mtllib_lines))
            return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        c->mtllib_lines[id] = c->line;
    }
    return VT_OK;
}

static enum vt_status parse_mtllib(struct vt_chunk *c, const char *ls, const char *p,
                                   const char *end)
{
    const char *s;
    size_t n;
    vt_text_rest(p, end, &s, &n);
    if (n == 0) {
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(p - ls) + 1,
                "'mtllib' without a file name");
        return VT_OK;
    }
    /* "mtllib a.mtl b.mtl" names two files; "mtllib my materials.mtl" one with a space. */
    bool all_mtl = true, spaced = false;
    for (const char *q = s; q < s + n;) {
        while (q < s + n && vt_is_blank(*q))
            q++;
        const char *t = q;
        while (q < s + n && !vt_is_blank(*q))
            q++;
        if (q < s + n)
            spaced = true;
        if (q > t && !ends_with_mtl(t, (size_t)(q - t)))
            all_mtl = false;
    }
    if (spaced && !all_mtl && ends_with_mtl(s, n))
        return add_mtllib(c, s, n);
    for (const char *q = s; q < s + n;) {
        while (q < s + n && vt_is_blank(*q))
            q++;
        const char *t = q;
        while (q < s + n && !vt_is_blank(*q))
            q++;
        if (q > t && add_mtllib(c, t, (size_t)(q - t)) != VT_OK)
            return c->status;
    }
    return VT_OK;
}

/* ---- read, not used ---- */

static bool kw_is(const char *p, size_t n, const char *kw)
{
    return strlen(kw) == n && memcmp(p, kw, n) == 0;
}

static const char *const freeform_kw[] = {
    "vp",   "cstype", "deg", "bmat", "step", "curv", "curv2", "surf",  "parm", "trim",
    "hole", "scrv",   "sp",  "end",  "con",  "mg",   "ctech", "stech", "res",
};

static const char *const display_kw[] = {
    "bevel", "c_interp", "d_interp", "lod", "shadow_obj", "trace_obj", "maplib", "usemap",
};

/* A statement this parser does not use: a warning that says why. */
static enum vt_status ignore_statement(struct vt_chunk *c, const char *ls, const char *kw,
                                       size_t kn, const char *end)
{
    char tok[48];
    vt_token_text(tok, sizeof tok, kw, end);
    uint32_t col = (uint32_t)(kw - ls) + 1;
    if (kw_is(kw, kn, "call") || kw_is(kw, kn, "csh")) {
        vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line, col,
                "'%s' ignored: OBJ includes and shell commands are never run", tok);
        return VT_OK;
    }
    for (size_t i = 0; i < VT_ARRAY_LEN(freeform_kw); i++) {
        if (kw_is(kw, kn, freeform_kw[i])) {
            vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line, col,
                    "'%s' ignored: free-form curves and surfaces are not supported", tok);
            return VT_OK;
        }
    }
    for (size_t i = 0; i < VT_ARRAY_LEN(display_kw); i++) {
        if (kw_is(kw, kn, display_kw[i])) {
            vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line, col,
                    "'%s' ignored: display and rendering attributes are not supported", tok);
            return VT_OK;
        }
    }
    vt_warn(&c->warnings, VT_WARN_UNKNOWN_STATEMENT, c->file, c->line, col,
            "unknown statement '%s' ignored", tok);
    return VT_OK;
}

/* ---- dispatch ---- */

enum vt_status vt_obj_statement(struct vt_chunk *c, const char *ls, const char *end)
{
    const char *p = vt_skip_blanks(ls, end);
    if (p >= end || *p == '#')
        return VT_OK;
    const char *kw = p;
    while (p < end && !vt_is_blank(*p) && *p != '#')
        p++;
    size_t kn = (size_t)(p - kw);
    const char *args = p;

    /* Hot statements first. */
    if (kn == 1 && kw[0] == 'v')
        return parse_v(c, ls, args, end);
    if (kn == 1 && kw[0] == 'f')
        return vt_obj_element(c, ls, args, end, VT_ELEM_FACE);
    if (kn == 2 && kw[0] == 'v' && kw[1] == 't')
        return parse_vt(c, ls, args, end);
    if (kn == 2 && kw[0] == 'v' && kw[1] == 'n')
        return parse_vn(c, ls, args, end);
    if (kn == 1 && kw[0] == 'l')
        return vt_obj_element(c, ls, args, end, VT_ELEM_LINE);
    if (kn == 1 && kw[0] == 'p')
        return vt_obj_element(c, ls, args, end, VT_ELEM_POINT);

    if (kn == 1 && (kw[0] == 'o' || kw[0] == 'g'))
        return parse_name_state(c, kw[0], args, end);
    if (kn == 6 && memcmp(kw, "usemtl", 6) == 0)
        return parse_name_state(c, 'u', args, end);
    if (kn == 1 && kw[0] == 's')
        return parse_s(c, ls, args, end);
    if (kn == 6 && memcmp(kw, "mtllib", 6) == 0)
        return parse_mtllib(c, ls, args, end);
    return ignore_statement(c, ls, kw, kn, end);
}
