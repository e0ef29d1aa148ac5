/* Wavefront OBJ parser.
 *
 * The file is streamed through a small reused buffer (reading it whole into one new allocation
 * costs more in page faults than the parse). Large files are split at line breaks into chunks
 * that are parsed on separate threads; what a chunk cannot know (the counts before it, for
 * relative indices; the state set before it by o/g/usemtl/s; its first line number) is fixed up
 * when the chunks are merged. If an error can only be detected after the merge (an index past
 * the final count), the file is scanned again sequentially to report its exact location. */
#include "internal.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define ST_INHERIT UINT32_MAX       /* state set by an earlier chunk */
#define ST_NONE    (UINT32_MAX - 1) /* no name */
#define NEG_FLAG   0x80000000u      /* relative index waiting for the chunk's base count */
#define NEG_BIAS   0x40000000u

#define BUF_MIN (4u << 20)

struct chunk {
    /* input */
    const struct vt_source *src;
    const char *file;
    uint64_t begin, end;
    bool base_known; /* counts before this chunk are zero: chunk 0 or a locating rescan */
    bool locate;     /* rescan: totals below are final, check every index against them */
    uint64_t tot_v, tot_vt, tot_vn;
    const struct vt_limits *lim;
    atomic_int *cancel;
    atomic_uint_fast64_t *progress;
    vt_progress_fn report; /* set on the chunk the calling thread runs */
    void *report_user;
    uint64_t report_total;

    char *buf;
    size_t bufcap;
    char *join;
    size_t join_len, join_cap;
    uint32_t join_line;
    /* where each physical line starts in the joined one, to report errors where they are */
    size_t *join_off;
    uint32_t *join_lines;
    size_t join_segs, join_segcap;

    /* output */
    struct vt_vec positions, colors, texcoords, normals;
    uint64_t nv, nvt, nvn;
    bool has_colors, has_smoothing, has_negative;
    uint64_t max_v, max_vt, max_vn;
    uint64_t bad_attr; /* vt/vn indices dropped for pointing at nothing */
    uint32_t warned_line;
    bool relative_unknown; /* failed on a relative index whose base only a rescan knows */
    struct vt_obj_chunk out;
    struct vt_segment *segs;
    size_t seg_count, seg_cap;
    struct vt_strtab names;
    struct vt_strtab node_keys; /* distinct (o, g) pairs, to enforce max_groups */
    struct vt_strtab mtllibs;
    uint32_t *mtllib_lines;
    size_t mtllib_lines_cap;
    uint64_t faces, lines, points, degenerate, prims;
    uint32_t line; /* current local line number */
    struct vt_warnings warnings;
    struct vt_error err;
    enum vt_status status;

    /* state */
    uint32_t st_obj, st_grp, st_mtl, st_smooth;
    bool dirty;
};

static inline bool is_ws(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

static inline const char *skip_ws(const char *p, const char *end)
{
    while (p < end && is_ws(*p))
        p++;
    return p;
}

/* End of the data on a line: at '#' (an inline comment) or the end. */
static inline bool at_eol(const char *p, const char *end)
{
    return p >= end || *p == '#';
}

static enum vt_status chunk_fail(struct chunk *c, enum vt_status st, const char *line_start,
                                 const char *at, const char *fmt, ...) VT_PRINTF(5, 6);

static enum vt_status chunk_fail(struct chunk *c, enum vt_status st, const char *line_start,
                                 const char *at, const char *fmt, ...)
{
    if (c->status != VT_OK)
        return c->status;
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    uint32_t col = line_start && at ? (uint32_t)(at - line_start) + 1 : 0;
    uint32_t line = c->line;
    if (line_start && line_start == c->join && at && c->join_segs) {
        /* In a line joined from '\' continuations: back to the physical line. */
        size_t off = (size_t)(at - line_start), k = 0;
        while (k + 1 < c->join_segs && c->join_off[k + 1] <= off)
            k++;
        line = c->join_lines[k];
        col = (uint32_t)(off - c->join_off[k]) + 1;
    }
    vt_fail(&c->err, st, c->file, line, col, "%s", msg);
    c->status = st;
    return st;
}

/* A printable copy of a token for messages. */
static void token_text(char *dst, size_t cap, const char *p, const char *end)
{
    size_t n = 0;
    while (p < end && !is_ws(*p) && n + 1 < cap) {
        unsigned char ch = (unsigned char)*p++;
        dst[n++] = (ch >= 0x20 && ch < 0x7f) ? (char)ch : '?';
    }
    if (p < end && !is_ws(*p) && n >= 4) {
        dst[n - 3] = dst[n - 2] = dst[n - 1] = '.';
    }
    dst[n] = 0;
}

/* ---- segments and state ---- */

static bool new_segment(struct chunk *c, uint8_t kind)
{
    if (!vt_grow((void **)&c->segs, &c->seg_cap, c->seg_count + 1, sizeof *c->segs))
        return false;
    struct vt_segment *s = &c->segs[c->seg_count++];
    memset(s, 0, sizeof *s);
    s->kind = kind;
    /* During the chunk, node holds the object name id and material the usemtl name id; the
     * group id rides in first_elem's high half until the merge. Simpler: keep them apart. */
    s->node = c->st_obj;
    s->material = c->st_mtl;
    s->smooth = c->st_smooth;
    s->chunk = c->st_grp; /* the group name id until the merge puts the chunk index here */
    s->first_elem = c->out.sizes.size / sizeof(uint32_t);
    s->first_corner = c->out.corners.size / sizeof(struct vt_corner);
    c->dirty = false;
    return true;
}

static bool count_node(struct chunk *c)
{
    char key[32];
    int n = snprintf(key, sizeof key, "%x/%x", c->st_obj, c->st_grp);
    if (vt_strtab_intern(&c->node_keys, key, (size_t)n) == UINT32_MAX) {
        chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return false;
    }
    if (c->node_keys.count > c->lim->max_groups) {
        static const char one[] = " "; /* column 1: the statement that starts the group */
        chunk_fail(c, VT_ERR_LIMIT, one, one,
                   "more than %u distinct objects and groups; raise max_groups",
                   c->lim->max_groups);
        return false;
    }
    return true;
}

static inline struct vt_segment *current_segment(struct chunk *c, uint8_t kind)
{
    if (VT_UNLIKELY(c->seg_count == 0 || c->dirty || c->segs[c->seg_count - 1].kind != kind)) {
        if (!count_node(c))
            return NULL;
        if (c->seg_count && c->segs[c->seg_count - 1].elem_count == 0) {
            /* Nothing was added under the previous state: reuse the segment. */
            c->seg_count--;
        }
        if (!new_segment(c, kind))
            return NULL;
    }
    return &c->segs[c->seg_count - 1];
}

/* ---- statements ---- */

static enum vt_status parse_floats(struct chunk *c, const char *ls, const char **pp,
                                   const char *end, float *vals, int max, int *count)
{
    const char *p = *pp;
    int n = 0;
    for (;;) {
        p = skip_ws(p, end);
        if (at_eol(p, end))
            break;
        const char *start = p;
        float f;
        int r = vt_parse_float(&p, end, &f);
        if (VT_UNLIKELY(r != 0 || (p < end && !is_ws(*p) && *p != '#'))) {
            char tok[48];
            token_text(tok, sizeof tok, start, end);
            if (r == 2)
                return chunk_fail(c, VT_ERR_PARSE, ls, start, "number '%s' is not finite", tok);
            return chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid number '%s'", tok);
        }
        if (n < max)
            vals[n] = f;
        n++;
    }
    *pp = p;
    *count = n;
    return VT_OK;
}

static enum vt_status check_vertex_limit(struct chunk *c, const char *ls, const char *p)
{
    uint64_t total = c->nv + c->nvt + c->nvn;
    if (VT_UNLIKELY(total >= c->lim->max_vertices))
        return chunk_fail(c, VT_ERR_LIMIT, ls, p,
                          "more than %llu vertex records (v, vt, vn); raise max_vertices",
                          (unsigned long long)c->lim->max_vertices);
    return VT_OK;
}

static enum vt_status parse_v(struct chunk *c, const char *ls, const char *p, const char *end)
{
    float v[8];
    int n;
    const char *start = p;
    if (parse_floats(c, ls, &p, end, v, 8, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n < 3))
        return chunk_fail(c, VT_ERR_PARSE, ls, start, "'v' needs 3 coordinates, found %d", n);
    if (check_vertex_limit(c, ls, start) != VT_OK)
        return c->status;
    float *dst = vt_vec_push(&c->positions, 3 * sizeof(float));
    if (!dst)
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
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
                    return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
                w[0] = w[1] = w[2] = 1.0f;
            }
        }
        float *col = vt_vec_push(&c->colors, 3 * sizeof(float));
        if (!col)
            return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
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
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(start - ls) + 1,
                "'v' with %d values; using x y z%s", n, n >= 6 ? " r g b" : "");
    c->nv++;
    return VT_OK;
}

static enum vt_status parse_vt(struct chunk *c, const char *ls, const char *p, const char *end)
{
    float v[3] = {0, 0, 0};
    int n;
    const char *start = p;
    if (parse_floats(c, ls, &p, end, v, 3, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n < 1))
        return chunk_fail(c, VT_ERR_PARSE, ls, start, "'vt' needs at least 1 coordinate");
    if (VT_UNLIKELY(n > 3))
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(start - ls) + 1,
                "'vt' with %d values; using u v", n);
    if (check_vertex_limit(c, ls, start) != VT_OK)
        return c->status;
    float *dst = vt_vec_push(&c->texcoords, 2 * sizeof(float));
    if (!dst)
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    dst[0] = v[0];
    dst[1] = n >= 2 ? v[1] : 0.0f;
    c->nvt++;
    return VT_OK;
}

static enum vt_status parse_vn(struct chunk *c, const char *ls, const char *p, const char *end)
{
    float v[3];
    int n;
    const char *start = p;
    if (parse_floats(c, ls, &p, end, v, 3, &n) != VT_OK)
        return c->status;
    if (VT_UNLIKELY(n != 3)) {
        if (n < 3)
            return chunk_fail(c, VT_ERR_PARSE, ls, start, "'vn' needs 3 values, found %d", n);
        vt_warn(&c->warnings, VT_WARN_SYNTAX, c->file, c->line, (uint32_t)(start - ls) + 1,
                "'vn' with %d values; using the first 3", n);
    }
    if (check_vertex_limit(c, ls, start) != VT_OK)
        return c->status;
    float *dst = vt_vec_push(&c->normals, 3 * sizeof(float));
    if (!dst)
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    dst[0] = v[0];
    dst[1] = v[1];
    dst[2] = v[2];
    c->nvn++;
    return VT_OK;
}

static const char *const attr_noun[3] = {"positions", "texture coordinates", "normals"};
static const char *const attr_what[3] = {"vertex", "texture coordinate", "normal"};

/* Parses one index of a face corner and resolves it; returns false after failing the chunk. */
static inline bool parse_index(struct chunk *c, const char *ls, const char **pp, const char *end,
                               int attr, const char *what, uint32_t *out)
{
    const char *p = *pp;
    const char *start = p;
    bool neg = false;
    if (p < end && *p == '-') {
        neg = true;
        p++;
    } else if (p < end && *p == '+') {
        p++;
    }
    if (VT_UNLIKELY(p >= end || (unsigned char)(*p - '0') >= 10)) {
        char tok[48];
        token_text(tok, sizeof tok, start, end);
        if (p >= end || is_ws(*p) || *p == '#')
            chunk_fail(c, VT_ERR_PARSE, ls, start, "missing %s index in '%s'", attr_what[attr],
                       what);
        else
            chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid %s index '%s'", attr_what[attr], tok);
        return false;
    }
    uint64_t v = 0;
    while (p < end && (unsigned char)(*p - '0') < 10) {
        if (v < (1ull << 40))
            v = v * 10 + (uint64_t)(*p - '0');
        p++;
    }
    if (VT_UNLIKELY(p < end && !is_ws(*p) && *p != '/' && *p != '#')) {
        char tok[48];
        token_text(tok, sizeof tok, start, end);
        chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid %s index '%s'", attr_what[attr], tok);
        return false;
    }
    *pp = p;
    /* The index as written, for messages: only made on the paths that report one (this
     * function runs for every corner). */
#define INDEX_TEXT(buf) token_text(buf, sizeof buf, neg ? start + 1 : start, p)
    uint64_t count = attr == 0 ? c->nv : attr == 1 ? c->nvt : c->nvn;
    uint64_t total = attr == 0 ? c->tot_v : attr == 1 ? c->tot_vt : c->tot_vn;
    if (VT_UNLIKELY(v == 0)) {
        chunk_fail(c, VT_ERR_PARSE, ls, start, "%s index 0 is invalid (OBJ indices start at 1)",
                   attr_what[attr]);
        return false;
    }
    if (attr != 0 && ((neg && c->base_known && v > count) || (!neg && c->locate && v > total))) {
        /* Texture coordinates and normals are optional: a corner that names one the file
         * does not have keeps its position and loses that attribute. */
        c->bad_attr++;
        if (c->locate && c->warned_line != c->line && (c->warned_line = c->line)) {
            char num[48];
            INDEX_TEXT(num);
            vt_warn(&c->warnings, VT_WARN_INDEX, c->file, c->line, (uint32_t)(start - ls) + 1,
                    "%s index %s%s out of range (%llu %s%s); ignored", attr_what[attr],
                    neg ? "-" : "", num, (unsigned long long)(neg ? count : total), attr_noun[attr],
                    neg ? " so far" : "");
        }
        *out = 0;
        return true;
    }
    if (!neg) {
        if (VT_UNLIKELY(c->locate && v > total)) {
            char tok[48];
            token_text(tok, sizeof tok, start, p);
            chunk_fail(c, VT_ERR_PARSE, ls, start, "%s index %s out of range (%llu %s)",
                       attr_what[attr], tok, (unsigned long long)total, attr_noun[attr]);
            return false;
        }
        if (VT_UNLIKELY(v > c->lim->max_vertices)) {
            if (attr != 0) {
                c->bad_attr++; /* dropped; the rescan reports where */
                *out = 0;
                return true;
            }
            /* Cannot be valid; the rescan after parsing says where, with the file's total. */
            c->max_v = UINT64_MAX;
            *out = 1;
            return true;
        }
        uint64_t *mx = attr == 0 ? &c->max_v : attr == 1 ? &c->max_vt : &c->max_vn;
        if (v > *mx)
            *mx = v;
        *out = (uint32_t)v;
        return true;
    }
    /* Relative: -1 is the last record defined so far. */
    if (c->base_known) {
        if (VT_UNLIKELY(v > count)) {
            char num[48];
            INDEX_TEXT(num);
            chunk_fail(c, VT_ERR_PARSE, ls, start,
                       "relative %s index -%s out of range (%llu %s so far)", attr_what[attr], num,
                       (unsigned long long)count, attr_noun[attr]);
            return false;
        }
        *out = (uint32_t)(count - v + 1);
        return true;
    }
    if (VT_UNLIKELY(v > c->lim->max_vertices)) {
        char num[48];
        INDEX_TEXT(num);
        c->relative_unknown = true; /* the message needs the counts before this chunk */
        chunk_fail(c, VT_ERR_PARSE, ls, start, "relative %s index -%s out of range",
                   attr_what[attr], num);
        return false;
    }
    c->has_negative = true;
    *out = NEG_FLAG | (uint32_t)((int64_t)count - (int64_t)v + 1 + NEG_BIAS);
    return true;
}
#undef INDEX_TEXT

static enum vt_status parse_element(struct chunk *c, const char *ls, const char *p, const char *end,
                                    uint8_t kind)
{
    static const char *const kw[3] = {"f", "l", "p"};
    struct vt_segment *seg = current_segment(c, kind);
    if (!seg)
        return c->status != VT_OK ? c->status
                                  : chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    size_t corner0 = c->out.corners.size;
    uint32_t n = 0, no_vt = 0, no_vn = 0;
    const uint32_t maxn = c->lim->max_face_vertices;
    for (;;) {
        while (p < end && is_ws(*p))
            p++;
        if (p >= end || *p == '#')
            break;
        if (VT_UNLIKELY(n >= maxn))
            return chunk_fail(c, VT_ERR_LIMIT, ls, p,
                              "'%s' has more than %u vertices; raise max_face_vertices", kw[kind],
                              maxn);
        struct vt_corner *k = vt_vec_push(&c->out.corners, sizeof *k);
        if (VT_UNLIKELY(!k))
            return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        const char *cstart = p;
        k->vt = k->vn = 0;
        if (!parse_index(c, ls, &p, end, 0, kw[kind], &k->v))
            return c->status;
        if (p < end && *p == '/') {
            p++;
            if (p < end && *p == '/') {
                p++;
                if (!parse_index(c, ls, &p, end, 2, kw[kind], &k->vn))
                    return c->status;
            } else {
                if (!parse_index(c, ls, &p, end, 1, kw[kind], &k->vt))
                    return c->status;
                if (p < end && *p == '/') {
                    p++;
                    if (!parse_index(c, ls, &p, end, 2, kw[kind], &k->vn))
                        return c->status;
                }
            }
        }
        if (VT_UNLIKELY(p < end && !is_ws(*p) && *p != '#')) {
            char tok[48];
            token_text(tok, sizeof tok, cstart, end);
            return chunk_fail(c, VT_ERR_PARSE, ls, p, "unexpected '%c' in %s vertex '%s'",
                              (*p >= 0x20 && *p < 0x7f) ? *p : '?', kw[kind], tok);
        }
        no_vt += k->vt == 0;
        no_vn += k->vn == 0;
        n++;
    }
    uint32_t need = kind == VT_ELEM_FACE ? 3 : kind == VT_ELEM_LINE ? 2 : 1;
    if (VT_UNLIKELY(n < need)) {
        c->out.corners.size = corner0;
        c->degenerate++;
        vt_warn(&c->warnings, VT_WARN_DEGENERATE_FACE, c->file, c->line, 1,
                "'%s' with %u vertices dropped (needs %u)", kw[kind], n, need);
        return VT_OK;
    }
    uint32_t *sz = vt_vec_push(&c->out.sizes, sizeof *sz);
    if (VT_UNLIKELY(!sz))
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    *sz = n;
    uint64_t prims = kind == VT_ELEM_FACE ? n - 2 : kind == VT_ELEM_LINE ? n - 1 : n;
    seg->elem_count++;
    seg->corner_count += n;
    seg->prims += prims;
    seg->corners_without_vt += no_vt;
    seg->corners_without_vn += no_vn;
    c->prims += prims;
    if (VT_UNLIKELY(c->prims > c->lim->max_triangles))
        return chunk_fail(c, VT_ERR_LIMIT, ls, ls,
                          "more than %llu triangles, line segments and points; raise "
                          "max_triangles",
                          (unsigned long long)c->lim->max_triangles);
    if (kind == VT_ELEM_FACE)
        c->faces++;
    else if (kind == VT_ELEM_LINE)
        c->lines++;
    else
        c->points++;
    return VT_OK;
}

static uint32_t intern_name(struct chunk *c, const char *s, size_t n)
{
    uint32_t id = vt_strtab_intern(&c->names, s, n);
    if (id == UINT32_MAX)
        chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    return id;
}

/* g names: several names separated by blanks become one name joined by single spaces. */
static uint32_t group_name(struct chunk *c, const char *s, size_t n)
{
    char small[256];
    char *buf = n < sizeof small ? small : malloc(n + 1);
    if (!buf) {
        chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return UINT32_MAX;
    }
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        if (is_ws(s[i])) {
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

static bool ends_with_mtl(const char *s, size_t n)
{
    return n >= 4 && strncasecmp(s + n - 4, ".mtl", 4) == 0;
}

static enum vt_status add_mtllib(struct chunk *c, const char *s, size_t n)
{
    uint32_t before = c->mtllibs.count;
    uint32_t id = vt_strtab_intern(&c->mtllibs, s, n);
    if (id == UINT32_MAX)
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    if (c->mtllibs.count > before) {
        if (!vt_grow((void **)&c->mtllib_lines, &c->mtllib_lines_cap, c->mtllibs.count,
                     sizeof *c->mtllib_lines))
            return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        c->mtllib_lines[id] = c->line;
    }
    return VT_OK;
}

static enum vt_status parse_mtllib(struct chunk *c, const char *ls, const char *p, const char *end)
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
        while (q < s + n && is_ws(*q))
            q++;
        const char *t = q;
        while (q < s + n && !is_ws(*q))
            q++;
        if (q < s + n)
            spaced = true;
        if (q > t && !ends_with_mtl(t, (size_t)(q - t)))
            all_mtl = false;
    }
    if (spaced && !all_mtl && ends_with_mtl(s, n))
        return add_mtllib(c, s, n);
    for (const char *q = s; q < s + n;) {
        while (q < s + n && is_ws(*q))
            q++;
        const char *t = q;
        while (q < s + n && !is_ws(*q))
            q++;
        if (q > t && add_mtllib(c, t, (size_t)(q - t)) != VT_OK)
            return c->status;
    }
    return VT_OK;
}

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

static enum vt_status parse_statement(struct chunk *c, const char *ls, const char *end)
{
    const char *p = skip_ws(ls, end);
    if (p >= end || *p == '#')
        return VT_OK;
    const char *kw = p;
    while (p < end && !is_ws(*p) && *p != '#')
        p++;
    size_t kn = (size_t)(p - kw);
    const char *args = p;

    /* Hot statements first. */
    if (kn == 1 && kw[0] == 'v')
        return parse_v(c, ls, args, end);
    if (kn == 1 && kw[0] == 'f')
        return parse_element(c, ls, args, end, VT_ELEM_FACE);
    if (kn == 2 && kw[0] == 'v' && kw[1] == 't')
        return parse_vt(c, ls, args, end);
    if (kn == 2 && kw[0] == 'v' && kw[1] == 'n')
        return parse_vn(c, ls, args, end);
    if (kn == 1 && kw[0] == 'l')
        return parse_element(c, ls, args, end, VT_ELEM_LINE);
    if (kn == 1 && kw[0] == 'p')
        return parse_element(c, ls, args, end, VT_ELEM_POINT);

    const char *s;
    size_t n;
    if (kn == 1 && kw[0] == 'o') {
        vt_text_rest(args, end, &s, &n);
        uint32_t id = n ? intern_name(c, s, n) : ST_NONE;
        if (id == UINT32_MAX)
            return c->status;
        c->st_obj = id;
        c->st_grp = ST_NONE; /* a new object starts outside any group */
        c->dirty = true;
        return VT_OK;
    }
    if (kn == 1 && kw[0] == 'g') {
        vt_text_rest(args, end, &s, &n);
        uint32_t id = n ? group_name(c, s, n) : ST_NONE;
        if (id == UINT32_MAX)
            return c->status;
        c->st_grp = id;
        c->dirty = true;
        return VT_OK;
    }
    if (kn == 6 && memcmp(kw, "usemtl", 6) == 0) {
        vt_text_rest(args, end, &s, &n);
        uint32_t id = n ? intern_name(c, s, n) : ST_NONE;
        if (id == UINT32_MAX)
            return c->status;
        if (id != c->st_mtl) {
            c->st_mtl = id;
            c->dirty = true;
        }
        return VT_OK;
    }
    if (kn == 1 && kw[0] == 's') {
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
                token_text(tok, sizeof tok, s, end);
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
    if (kn == 6 && memcmp(kw, "mtllib", 6) == 0)
        return parse_mtllib(c, ls, args, end);

    char tok[48];
    token_text(tok, sizeof tok, kw, end);
    if (kw_is(kw, kn, "call") || kw_is(kw, kn, "csh")) {
        vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line,
                (uint32_t)(kw - ls) + 1,
                "'%s' ignored: OBJ includes and shell commands are "
                "never run",
                tok);
        return VT_OK;
    }
    for (size_t i = 0; i < VT_ARRAY_LEN(freeform_kw); i++) {
        if (kw_is(kw, kn, freeform_kw[i])) {
            vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line,
                    (uint32_t)(kw - ls) + 1,
                    "'%s' ignored: free-form curves and surfaces are not supported", tok);
            return VT_OK;
        }
    }
    for (size_t i = 0; i < VT_ARRAY_LEN(display_kw); i++) {
        if (kw_is(kw, kn, display_kw[i])) {
            vt_warn(&c->warnings, VT_WARN_UNSUPPORTED_STATEMENT, c->file, c->line,
                    (uint32_t)(kw - ls) + 1,
                    "'%s' ignored: display and rendering attributes are not supported", tok);
            return VT_OK;
        }
    }
    vt_warn(&c->warnings, VT_WARN_UNKNOWN_STATEMENT, c->file, c->line, (uint32_t)(kw - ls) + 1,
            "unknown statement '%s' ignored", tok);
    return VT_OK;
}

/* ---- lines ---- */

/* Handles one physical line [ls, le) (without its '\n'); joins '\' continuations. */
static enum vt_status handle_line(struct chunk *c, const char *ls, const char *le)
{
    c->line++;
    if (VT_UNLIKELY((size_t)(le - ls) > c->lim->max_line_length))
        return chunk_fail(c, VT_ERR_LIMIT, ls, ls + c->lim->max_line_length,
                          "line longer than %u bytes; raise max_line_length",
                          c->lim->max_line_length);
    const char *e = le;
    if (e > ls && e[-1] == '\r')
        e--;
    bool cont = e > ls && e[-1] == '\\';
    if (VT_LIKELY(!cont && c->join_len == 0))
        return parse_statement(c, ls, e);
    size_t add = (size_t)(e - ls) - (cont ? 1 : 0);
    if (c->join_len == 0)
        c->join_line = c->line;
    if (c->join_len + add + 1 > c->lim->max_line_length) {
        c->line = c->join_len ? c->join_line : c->line; /* where the statement starts */
        return chunk_fail(c, VT_ERR_LIMIT, ls, ls,
                          "line longer than %u bytes (with continuations); raise max_line_length",
                          c->lim->max_line_length);
    }
    if (c->join_len == 0)
        c->join_segs = 0;
    size_t segcap = c->join_segcap;
    if (!vt_grow((void **)&c->join, &c->join_cap, c->join_len + add + 1, 1) ||
        !vt_grow((void **)&c->join_off, &c->join_segcap, c->join_segs + 1, sizeof *c->join_off) ||
        !vt_grow((void **)&c->join_lines, &segcap, c->join_segs + 1, sizeof *c->join_lines))
        return chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    c->join_off[c->join_segs] = c->join_len;
    c->join_lines[c->join_segs++] = c->line;
    memcpy(c->join + c->join_len, ls, add);
    c->join_len += add;
    c->join[c->join_len++] = ' ';
    if (cont)
        return VT_OK;
    uint32_t line = c->line;
    c->line = c->join_line;
    enum vt_status st = parse_statement(c, c->join, c->join + c->join_len);
    c->line = line;
    c->join_len = 0;
    return st;
}

static enum vt_status flush_join(struct chunk *c)
{
    if (c->join_len == 0)
        return VT_OK;
    /* A '\' on the file's last line continues into nothing. */
    uint32_t line = c->line;
    c->line = c->join_line;
    enum vt_status st = parse_statement(c, c->join, c->join + c->join_len);
    c->line = line;
    c->join_len = 0;
    return st;
}

static void *chunk_run(void *arg)
{
    struct chunk *c = arg;
    size_t bufcap = BUF_MIN;
    while (bufcap < (size_t)c->lim->max_line_length + 4096)
        bufcap *= 2;
    if (c->end - c->begin < bufcap)
        bufcap = (size_t)(c->end - c->begin) + 16; /* small input: one read holds it all */
    c->buf = malloc(bufcap);
    if (!c->buf) {
        chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return NULL;
    }
    c->bufcap = bufcap;
    uint64_t off = c->begin;
    size_t keep = 0;
    bool first = c->begin == 0;
    for (;;) {
        if (c->cancel && atomic_load(c->cancel)) {
            chunk_fail(c, VT_ERR_CANCELLED, NULL, NULL, "cancelled");
            break;
        }
        size_t want = bufcap - keep;
        if (want > c->end - off)
            want = (size_t)(c->end - off);
        long got = want ? vt_source_pread(c->src, c->buf + keep, want, off) : 0;
        if (got < 0) {
            chunk_fail(c, VT_ERR_IO, NULL, NULL, "read failed");
            break;
        }
        off += (uint64_t)got;
        if (c->progress)
            atomic_fetch_add(c->progress, (uint64_t)got);
        if (c->report && c->report(c->report_user, atomic_load(c->progress), c->report_total))
            atomic_store(c->cancel, 1);
        bool eof = off >= c->end || got == 0;
        size_t avail = keep + (size_t)got;
        char *b = c->buf;
        char *p = b;
        if (first) {
            first = false;
            if (avail >= 2 && (((unsigned char)b[0] == 0xff && (unsigned char)b[1] == 0xfe) ||
                               ((unsigned char)b[0] == 0xfe && (unsigned char)b[1] == 0xff))) {
                c->line = 1;
                chunk_fail(c, VT_ERR_PARSE, b, b,
                           "UTF-16 text is not supported; save the file as UTF-8");
                break;
            }
            if (avail >= 3 && (unsigned char)b[0] == 0xef && (unsigned char)b[1] == 0xbb &&
                (unsigned char)b[2] == 0xbf)
                p += 3;
        }
        /* A lone CR ends a line (old Mac files): turn it into LF. A CR as the last byte may
         * still be followed by LF in the next read, unless this is the end. */
        for (char *q = memchr(b, '\r', avail); q;
             q = memchr(q + 1, '\r', (size_t)(b + avail - q - 1))) {
            if (q + 1 < b + avail) {
                if (q[1] != '\n')
                    *q = '\n';
            } else {
                if (eof)
                    *q = '\n';
                break;
            }
        }
        char *end = b + avail;
        /* Text has no NUL bytes; one in a line would cut names and numbers short. */
        char *nul = memchr(p, 0, (size_t)(end - p));
        for (;;) {
            char *nl = memchr(p, '\n', (size_t)(end - p));
            if (!nl)
                break;
            if (VT_UNLIKELY(nul && nul < nl)) {
                c->line++;
                chunk_fail(c, VT_ERR_PARSE, p, nul, "NUL byte in text (is this a binary file?)");
                goto out;
            }
            if (handle_line(c, p, nl) != VT_OK)
                goto out;
            p = nl + 1;
        }
        if (eof) {
            if (VT_UNLIKELY(nul && nul >= p)) {
                c->line++;
                chunk_fail(c, VT_ERR_PARSE, p, nul, "NUL byte in text (is this a binary file?)");
                goto out;
            }
            if (p < end && handle_line(c, p, end) != VT_OK)
                goto out;
            flush_join(c);
            break;
        }
        keep = (size_t)(end - p);
        if (keep > c->lim->max_line_length) {
            c->line++;
            chunk_fail(c, VT_ERR_LIMIT, p, p + c->lim->max_line_length,
                       "line longer than %u bytes; raise max_line_length", c->lim->max_line_length);
            break;
        }
        memmove(b, p, keep);
    }
out:
    free(c->buf);
    c->buf = NULL;
    free(c->join);
    c->join = NULL;
    free(c->join_off);
    free(c->join_lines);
    c->join_off = NULL;
    c->join_lines = NULL;
    c->join_segcap = 0;
    return NULL;
}

static void chunk_free(struct chunk *c)
{
    vt_vec_free(&c->positions);
    vt_vec_free(&c->colors);
    vt_vec_free(&c->texcoords);
    vt_vec_free(&c->normals);
    vt_vec_free(&c->out.corners);
    vt_vec_free(&c->out.sizes);
    free(c->segs);
    vt_strtab_free(&c->names);
    vt_strtab_free(&c->node_keys);
    vt_strtab_free(&c->mtllibs);
    free(c->mtllib_lines);
    vt_warnings_free(&c->warnings);
    free(c->buf);
    free(c->join);
    free(c->join_off);
    free(c->join_lines);
}

static void chunk_init(struct chunk *c, const struct vt_source *src, const char *file,
                       const struct vt_limits *lim, uint64_t begin, uint64_t end)
{
    memset(c, 0, sizeof *c);
    c->src = src;
    c->file = file;
    c->lim = lim;
    c->begin = begin;
    c->end = end;
    c->base_known = begin == 0;
    bool inherit = begin != 0;
    c->st_obj = inherit ? ST_INHERIT : ST_NONE;
    c->st_grp = inherit ? ST_INHERIT : ST_NONE;
    c->st_mtl = inherit ? ST_INHERIT : ST_NONE;
    c->st_smooth = inherit ? ST_INHERIT : 0;
}

/* Finds where a chunk may start at or after `at`: just past a '\n' that does not end a
 * continued line. Returns `limit` if there is none before it. */
static uint64_t find_split(const struct vt_source *src, uint64_t at, uint64_t limit)
{
    char buf[65536];
    uint64_t off = at > 2 ? at - 2 : 0;
    while (off < limit) {
        long got = vt_source_pread(src, buf, sizeof buf, off);
        if (got <= 0)
            return limit;
        for (long i = 2; i < got; i++) {
            if (buf[i] != '\n')
                continue;
            bool cont = buf[i - 1] == '\\' || (buf[i - 1] == '\r' && buf[i - 2] == '\\');
            uint64_t pos = off + (uint64_t)i + 1;
            if (!cont && pos >= at)
                return pos < limit ? pos : limit;
        }
        if ((size_t)got < sizeof buf)
            return limit;
        off += (uint64_t)got - 2;
    }
    return limit;
}

/* ---- merge ---- */

static bool append_vec(struct vt_vec *dst, const struct vt_vec *src)
{
    if (!src->size)
        return true;
    void *p = vt_vec_push(dst, src->size);
    if (!p)
        return false;
    memcpy(p, src->data, src->size);
    return true;
}

static uint32_t node_id(struct vt_obj *obj, const char *o, const char *g)
{
    char buf[1024];
    const char *name;
    if (o && g && strcmp(o, g) != 0) {
        snprintf(buf, sizeof buf, "%s/%s", o, g);
        name = buf;
    } else {
        name = g ? g : o ? o : "default";
    }
    return vt_strtab_intern(&obj->nodes, name, strlen(name));
}

struct carry {
    const char *obj, *grp, *mtl;
    uint32_t smooth;
};

static const char *resolve_name(const struct chunk *c, uint32_t id, const char *inherited)
{
    if (id == ST_INHERIT)
        return inherited;
    if (id == ST_NONE)
        return NULL;
    return c->names.names[id];
}

static enum vt_status merge(struct vt_obj *obj, struct chunk *cs, uint32_t n, uint64_t *bad_attr,
                            struct vt_error *err)
{
    uint64_t obj_bad_attr = 0;
    struct chunk *c0 = &cs[0];
    uint64_t nv = 0, nvt = 0, nvn = 0;
    bool colors = false;
    for (uint32_t i = 0; i < n; i++) {
        nv += cs[i].nv;
        nvt += cs[i].nvt;
        nvn += cs[i].nvn;
        colors |= cs[i].has_colors;
    }
    /* Chunk 0's arrays become the model's; the others are appended. */
    obj->positions = c0->positions;
    obj->texcoords = c0->texcoords;
    obj->normals = c0->normals;
    obj->colors = c0->colors;
    memset(&c0->positions, 0, sizeof c0->positions);
    memset(&c0->texcoords, 0, sizeof c0->texcoords);
    memset(&c0->normals, 0, sizeof c0->normals);
    memset(&c0->colors, 0, sizeof c0->colors);
    if (colors && !c0->has_colors) {
        for (uint64_t k = 0; k < c0->nv; k++) {
            float *w = vt_vec_push(&obj->colors, 3 * sizeof(float));
            if (!w)
                return vt_fail_nomem(err);
            w[0] = w[1] = w[2] = 1.0f;
        }
    }
    for (uint32_t i = 1; i < n; i++) {
        if (!append_vec(&obj->positions, &cs[i].positions) ||
            !append_vec(&obj->texcoords, &cs[i].texcoords) ||
            !append_vec(&obj->normals, &cs[i].normals))
            return vt_fail_nomem(err);
        if (colors) {
            if (cs[i].has_colors) {
                if (!append_vec(&obj->colors, &cs[i].colors))
                    return vt_fail_nomem(err);
            } else {
                for (uint64_t k = 0; k < cs[i].nv; k++) {
                    float *w = vt_vec_push(&obj->colors, 3 * sizeof(float));
                    if (!w)
                        return vt_fail_nomem(err);
                    w[0] = w[1] = w[2] = 1.0f;
                }
            }
        }
        vt_vec_free(&cs[i].positions);
        vt_vec_free(&cs[i].texcoords);
        vt_vec_free(&cs[i].normals);
        vt_vec_free(&cs[i].colors);
    }
    obj->position_count = nv;
    obj->texcoord_count = nvt;
    obj->normal_count = nvn;
    obj->has_colors = colors;

    obj->chunks = calloc(n, sizeof *obj->chunks);
    if (!obj->chunks)
        return vt_fail_nomem(err);
    obj->chunk_count = n;

    size_t segs = 0;
    for (uint32_t i = 0; i < n; i++)
        segs += cs[i].seg_count;
    obj->segments = calloc(segs ? segs : 1, sizeof *obj->segments);
    if (!obj->segments)
        return vt_fail_nomem(err);

    struct carry st = {NULL, NULL, NULL, 0};
    uint64_t bv = 0, bvt = 0, bvn = 0;
    uint32_t line_base = 0;
    for (uint32_t i = 0; i < n; i++) {
        struct chunk *c = &cs[i];
        /* Relative indices: add the counts before this chunk. */
        if (c->has_negative) {
            struct vt_corner *k = c->out.corners.data;
            size_t kn = c->out.corners.size / sizeof *k;
            uint64_t base[3] = {bv, bvt, bvn};
            uint64_t tot[3] = {nv, nvt, nvn};
            for (size_t j = 0; j < kn; j++) {
                uint32_t *f = &k[j].v;
                for (int a = 0; a < 3; a++) {
                    if (f[a] & NEG_FLAG) {
                        int64_t g =
                            (int64_t)base[a] + (int64_t)(f[a] & ~NEG_FLAG) - (int64_t)NEG_BIAS;
                        if (g < 1 || (uint64_t)g > tot[a]) {
                            if (a == 0)
                                return VT_ERR_PARSE; /* located by the caller's rescan */
                            g = 0;
                            obj_bad_attr++;
                        }
                        f[a] = (uint32_t)g;
                    }
                }
            }
        }
        bv += c->nv;
        bvt += c->nvt;
        bvn += c->nvn;
        obj->chunks[i] = c->out;
        memset(&c->out, 0, sizeof c->out);

        for (size_t j = 0; j < c->seg_count; j++) {
            struct vt_segment s = c->segs[j];
            if (s.elem_count == 0)
                continue;
            const char *o = resolve_name(c, s.node, st.obj);
            const char *g = resolve_name(c, s.chunk, s.node == ST_INHERIT ? st.grp : NULL);
            if (s.node != ST_INHERIT && s.chunk == ST_INHERIT)
                g = NULL;
            const char *m = resolve_name(c, s.material, st.mtl);
            uint32_t sm = s.smooth == ST_INHERIT ? st.smooth : s.smooth;
            s.node = node_id(obj, o, g);
            s.material = m ? vt_strtab_intern(&obj->materials, m, strlen(m)) : UINT32_MAX;
            if (s.node == UINT32_MAX || (m && s.material == UINT32_MAX))
                return vt_fail_nomem(err);
            s.smooth = sm;
            s.chunk = i;
            obj->segments[obj->segment_count++] = s;
        }
        /* State after this chunk. */
        const char *fo = resolve_name(c, c->st_obj, st.obj);
        const char *fg;
        if (c->st_obj != ST_INHERIT)
            fg = c->st_grp == ST_INHERIT ? NULL : resolve_name(c, c->st_grp, NULL);
        else
            fg = resolve_name(c, c->st_grp, st.grp);
        st.obj = fo;
        st.grp = fg;
        st.mtl = resolve_name(c, c->st_mtl, st.mtl);
        st.smooth = c->st_smooth == ST_INHERIT ? st.smooth : c->st_smooth;
        /* The names live in chunk strtabs, which stay alive until vt_obj_parse returns. */

        for (uint32_t k = 0; k < c->mtllibs.count; k++) {
            uint32_t before = obj->mtllibs.count;
            const char *name = c->mtllibs.names[k];
            uint32_t id = vt_strtab_intern(&obj->mtllibs, name, strlen(name));
            if (id == UINT32_MAX)
                return vt_fail_nomem(err);
            if (obj->mtllibs.count > before) {
                uint32_t *l = realloc(obj->mtllib_lines, obj->mtllibs.count * sizeof *l);
                if (!l)
                    return vt_fail_nomem(err);
                obj->mtllib_lines = l;
                l[id] = c->mtllib_lines[k] + line_base;
            }
        }
        vt_warnings_append(&obj->warnings, &c->warnings, line_base);
        obj->faces += c->faces;
        obj->lines += c->lines;
        obj->points += c->points;
        obj->degenerate += c->degenerate;
        obj->has_smoothing |= c->has_smoothing;
        line_base += c->line;
    }
    obj->total_lines = line_base;
    *bad_attr += obj_bad_attr;
    return VT_OK;
}

/* Drops vt/vn indices past the final counts (forward references that never came). */
static uint64_t drop_bad_attrs(struct vt_obj *obj)
{
    uint64_t dropped = 0;
    for (uint32_t i = 0; i < obj->chunk_count; i++) {
        struct vt_corner *k = obj->chunks[i].corners.data;
        size_t kn = obj->chunks[i].corners.size / sizeof *k;
        for (size_t j = 0; j < kn; j++) {
            if (k[j].vt > obj->texcoord_count) {
                k[j].vt = 0;
                dropped++;
            }
            if (k[j].vn > obj->normal_count) {
                k[j].vn = 0;
                dropped++;
            }
        }
    }
    return dropped;
}

static bool indices_in_range(const struct chunk *cs, uint32_t n)
{
    uint64_t nv = 0, nvt = 0, nvn = 0, prims = 0;
    for (uint32_t i = 0; i < n; i++) {
        nv += cs[i].nv;
        nvt += cs[i].nvt;
        nvn += cs[i].nvn;
        prims += cs[i].prims;
    }
    if (nv + nvt + nvn > cs[0].lim->max_vertices || prims > cs[0].lim->max_triangles)
        return false;
    for (uint32_t i = 0; i < n; i++) {
        if (cs[i].max_v > nv)
            return false;
    }
    return true;
}

/* Sequential rescan that reports where the first error is. */
static enum vt_status locate_error(const struct vt_source *src, const char *file,
                                   const struct vt_limits *lim, uint64_t nv, uint64_t nvt,
                                   uint64_t nvn, struct vt_error *err)
{
    struct chunk c;
    chunk_init(&c, src, file, lim, 0, src->size);
    c.locate = true;
    c.tot_v = nv;
    c.tot_vt = nvt;
    c.tot_vn = nvn;
    chunk_run(&c);
    enum vt_status st = c.status;
    if (st != VT_OK && err)
        *err = c.err;
    chunk_free(&c);
    if (st == VT_OK)
        st = vt_fail(err, VT_ERR_PARSE, file, 0, 0, "index out of range");
    return st;
}

static int warning_cmp(const void *pa, const void *pb)
{
    const struct vt_warning *a = pa, *b = pb;
    if (a->line != b->line)
        return a->line < b->line ? -1 : 1;
    if (a->column != b->column)
        return a->column < b->column ? -1 : 1;
    /* Same place: any fixed order will do. */
    return a->message < b->message ? -1 : a->message > b->message;
}

/* Warnings in file order, whichever pass found them (lines of 0 last: they are summaries). */
static void sort_warnings(struct vt_warnings *w)
{
    if (w->count < 2)
        return;
    for (size_t i = 0; i < w->count; i++)
        w->items[i].line = w->items[i].line ? w->items[i].line : UINT32_MAX;
    qsort(w->items, w->count, sizeof *w->items, warning_cmp);
    for (size_t i = 0; i < w->count; i++)
        w->items[i].line = w->items[i].line == UINT32_MAX ? 0 : w->items[i].line;
}

static unsigned pick_threads(const struct vt_convert_options *opts, uint64_t size)
{
    unsigned t = opts && opts->threads ? opts->threads : 0;
    if (!t) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        t = n > 0 ? (unsigned)n : 1;
    }
    if (t > 8)
        t = 8;
    uint64_t per = 4u << 20; /* below this a thread costs more than it saves */
    if (size / per < t)
        t = (unsigned)(size / per);
    return t ? t : 1;
}

enum vt_status vt_obj_parse(struct vt_obj *obj, const struct vt_fileset *files, size_t index,
                            const struct vt_convert_options *opts, struct vt_error *err)
{
    memset(obj, 0, sizeof *obj);
    struct vt_limits lim = vt_limits_effective(opts);
    if (lim.max_vertices > (uint64_t)NEG_BIAS - 1)
        lim.max_vertices = NEG_BIAS - 1; /* indices must fit the 32-bit corner fields */

    struct vt_source src;
    enum vt_status st = vt_fileset_source(files, index, &src, err);
    if (st != VT_OK)
        return st;
    obj->name = vt_fileset_name(files, index);
    const char *file = obj->name;
    if (src.size > lim.max_input_bytes) {
        vt_source_close(&src);
        return vt_fail(err, VT_ERR_LIMIT, file, 0, 0,
                       "file is %llu bytes, over the limit of %llu; raise max_input_bytes",
                       (unsigned long long)src.size, (unsigned long long)lim.max_input_bytes);
    }

    unsigned nt = pick_threads(opts, src.size);
    struct chunk *cs = calloc(nt, sizeof *cs);
    pthread_t *tids = calloc(nt, sizeof *tids);
    bool *started = calloc(nt, sizeof *started);
    if (!cs || !tids || !started) {
        free(cs);
        free(tids);
        free(started);
        vt_source_close(&src);
        return vt_fail_nomem(err);
    }
    atomic_int cancel = 0;
    atomic_uint_fast64_t progress = 0;
    uint64_t prev = 0;
    unsigned n = 0;
    for (unsigned i = 0; i < nt && prev < src.size; i++) {
        uint64_t end = i + 1 == nt ? src.size : find_split(&src, src.size / nt * (i + 1), src.size);
        if (end <= prev)
            continue;
        chunk_init(&cs[n], &src, file, &lim, prev, end);
        cs[n].cancel = &cancel;
        cs[n].progress = &progress;
        n++;
        prev = end;
    }
    if (n == 0) { /* empty file */
        chunk_init(&cs[0], &src, file, &lim, 0, 0);
        cs[0].cancel = &cancel;
        cs[0].progress = &progress;
        n = 1;
    }
    for (unsigned i = 1; i < n; i++)
        started[i] = pthread_create(&tids[i], NULL, chunk_run, &cs[i]) == 0;
    for (unsigned i = 1; i < n; i++) {
        if (!started[i])
            chunk_run(&cs[i]);
    }
    if (opts && opts->progress) {
        /* Chunk 0 runs on the calling thread, so the callback does too. */
        cs[0].report = opts->progress;
        cs[0].report_user = opts->progress_user;
        cs[0].report_total = src.size;
    }
    chunk_run(&cs[0]);
    for (unsigned i = 1; i < n; i++) {
        if (started[i])
            pthread_join(tids[i], NULL);
    }

    /* The first failing chunk in file order holds the first error. */
    uint32_t line_base = 0;
    st = VT_OK;
    for (unsigned i = 0; i < n; i++) {
        if (cs[i].status != VT_OK) {
            st = cs[i].status;
            if (err) {
                *err = cs[i].err;
                if (err->line)
                    err->line += line_base;
            }
            if (cs[i].relative_unknown) {
                /* Which earlier count a relative index needed is known only sequentially. */
                st = locate_error(&src, file, &lim, UINT64_MAX >> 1, UINT64_MAX >> 1,
                                  UINT64_MAX >> 1, err);
            }
            break;
        }
        line_base += cs[i].line;
    }
    if (st == VT_OK && !indices_in_range(cs, n)) {
        uint64_t nv = 0, nvt = 0, nvn = 0;
        for (unsigned i = 0; i < n; i++) {
            nv += cs[i].nv;
            nvt += cs[i].nvt;
            nvn += cs[i].nvn;
        }
        st = locate_error(&src, file, &lim, nv, nvt, nvn, err);
    }
    uint64_t bad_attr = 0;
    bool attr_oob = false;
    for (unsigned i = 0; i < n; i++)
        bad_attr += cs[i].bad_attr;
    if (st == VT_OK) {
        st = merge(obj, cs, n, &bad_attr, err);
        if (st == VT_OK && obj->nodes.count > lim.max_groups)
            st = VT_ERR_PARSE; /* over the limit only together: find where */
        if (st == VT_ERR_PARSE)
            st = locate_error(&src, file, &lim, obj->position_count, obj->texcoord_count,
                              obj->normal_count, err);
        for (unsigned i = 0; i < n; i++)
            attr_oob |= cs[i].max_vt > obj->texcoord_count || cs[i].max_vn > obj->normal_count;
    }
    if (st == VT_OK && (bad_attr || attr_oob)) {
        drop_bad_attrs(obj);
        if (src.size <= (64u << 20)) {
            /* Small enough to scan again for where each one is. */
            struct chunk c;
            chunk_init(&c, &src, file, &lim, 0, src.size);
            c.locate = true;
            c.tot_v = obj->position_count;
            c.tot_vt = obj->texcoord_count;
            c.tot_vn = obj->normal_count;
            chunk_run(&c);
            struct vt_warnings only = {0};
            for (size_t i = 0; i < c.warnings.count; i++) {
                const struct vt_warning *w = &c.warnings.items[i];
                if (w->code == VT_WARN_INDEX)
                    vt_warn(&only, VT_WARN_INDEX, w->file, w->line, w->column, "%s", w->message);
            }
            only.total = only.per_code[VT_WARN_INDEX] = c.warnings.per_code[VT_WARN_INDEX];
            vt_warnings_append(&obj->warnings, &only, 0);
            chunk_free(&c);
        } else {
            vt_warn(&obj->warnings, VT_WARN_INDEX, file, 0, 0,
                    "face corners name texture coordinates or normals the file does not have "
                    "(%llu texture coordinates, %llu normals); ignored for those corners",
                    (unsigned long long)obj->texcoord_count, (unsigned long long)obj->normal_count);
        }
    }
    if (st == VT_OK) {
        sort_warnings(&obj->warnings);
        /* glTF wants unit normals; files often hold others. Once per record, not per use. */
        float *nrm = obj->normals.data;
        for (uint64_t i = 0; i < obj->normal_count; i++, nrm += 3) {
            float l = sqrtf(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
            if (l > 0 && isfinite(l)) {
                float r = 1.0f / l;
                nrm[0] *= r;
                nrm[1] *= r;
                nrm[2] *= r;
            } else {
                nrm[0] = nrm[1] = nrm[2] = 0; /* replaced by the face's normal later */
            }
        }
    }
    /* merge() copied names it needs into obj's own tables (nodes, materials, mtllibs). */
    for (unsigned i = 0; i < n; i++)
        chunk_free(&cs[i]);
    free(cs);
    free(tids);
    free(started);
    vt_source_close(&src);
    if (st != VT_OK)
        vt_obj_finish(obj);
    return st;
}

void vt_obj_finish(struct vt_obj *obj)
{
    if (!obj)
        return;
    vt_vec_free(&obj->positions);
    vt_vec_free(&obj->colors);
    vt_vec_free(&obj->texcoords);
    vt_vec_free(&obj->normals);
    for (uint32_t i = 0; i < obj->chunk_count; i++) {
        vt_vec_free(&obj->chunks[i].corners);
        vt_vec_free(&obj->chunks[i].sizes);
    }
    free(obj->chunks);
    free(obj->segments);
    vt_strtab_free(&obj->nodes);
    vt_strtab_free(&obj->materials);
    vt_strtab_free(&obj->mtllibs);
    free(obj->mtllib_lines);
    vt_warnings_free(&obj->warnings);
    const char *name = obj->name;
    memset(obj, 0, sizeof *obj);
    obj->name = name;
}
