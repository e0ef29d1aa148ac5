/* Faces, lines and points: each corner's indices read and resolved (relative ones, and those
 * a chunk cannot check until the merge, marked), and the elements grouped into segments, runs
 * under one state (object, group, material, smoothing group). */
#include "obj_chunk.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- segments and state ---- */

static bool new_segment(struct vt_chunk *c, uint8_t kind)
{
    if (!vt_grow((void **)&c->segs, &c->seg_cap, c->seg_count + 1, sizeof *c->segs))
        return false;
    struct vt_segment *s = &c->segs[c->seg_count++];
    memset(s, 0, sizeof *s);
    s->kind = kind;
    /* During the chunk, node holds the object name id, material the usemtl name id and chunk
     * the group name id; the merge makes them the node, the material and the chunk index. */
    s->node = c->st_obj;
    s->material = c->st_mtl;
    s->smooth = c->st_smooth;
    s->chunk = c->st_grp; /* the group name id until the merge puts the chunk index here */
    s->first_elem = c->out.sizes.size / sizeof(uint32_t);
    s->first_corner = c->out.corners.size / sizeof(struct vt_corner);
    c->dirty = false;
    return true;
}

static bool count_node(struct vt_chunk *c)
{
    char key[32];
    int n = snprintf(key, sizeof key, "%x/%x", c->st_obj, c->st_grp);
    if (vt_strtab_intern(&c->node_keys, key, (size_t)n) == UINT32_MAX) {
        vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return false;
    }
    if (c->node_keys.count > c->lim->max_groups) {
        static const char one[] = " "; /* column 1: the statement that starts the group */
        vt_chunk_fail(c, VT_ERR_LIMIT, one, one,
                      "more than %u distinct objects and groups; raise max_groups",
                      c->lim->max_groups);
        return false;
    }
    return true;
}

static inline struct vt_segment *current_segment(struct vt_chunk *c, uint8_t kind)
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

static const char *const attr_noun[3] = {"positions", "texture coordinates", "normals"};
static const char *const attr_what[3] = {"vertex", "texture coordinate", "normal"};

/* Parses one index of a face corner and resolves it; returns false after failing the chunk. */
static inline bool parse_index(struct vt_chunk *c, const char *ls, const char **pp, const char *end,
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
        vt_token_text(tok, sizeof tok, start, end);
        if (p >= end || vt_is_blank(*p) || *p == '#')
            vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "missing %s index in '%s'", attr_what[attr],
                          what);
        else
            vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid %s index '%s'", attr_what[attr],
                          tok);
        return false;
    }
    uint64_t v = 0;
    while (p < end && (unsigned char)(*p - '0') < 10) {
        if (v < (1ull << 40))
            v = v * 10 + (uint64_t)(*p - '0');
        p++;
    }
    if (VT_UNLIKELY(p < end && !vt_is_blank(*p) && *p != '/' && *p != '#')) {
        char tok[48];
        vt_token_text(tok, sizeof tok, start, end);
        vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "invalid %s index '%s'", attr_what[attr], tok);
        return false;
    }
    *pp = p;
    /* The index as written, for messages: only made on the paths that report one (this
     * function runs for every corner). */
#define INDEX_TEXT(buf) vt_token_text(buf, sizeof buf, neg ? start + 1 : start, p)
    uint64_t count = attr == 0 ? c->nv : attr == 1 ? c->nvt : c->nvn;
    uint64_t total = attr == 0 ? c->tot_v : attr == 1 ? c->tot_vt : c->tot_vn;
    if (VT_UNLIKELY(v == 0)) {
        vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "%s index 0 is invalid (OBJ indices start at 1)",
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
            vt_token_text(tok, sizeof tok, start, p);
            vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "%s index %s out of range (%llu %s)",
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
            vt_chunk_fail(c, VT_ERR_PARSE, ls, start,
                          "relative %s index -%s out of range (%llu %s so far)", attr_what[attr],
                          num, (unsigned long long)count, attr_noun[attr]);
            return false;
        }
        *out = (uint32_t)(count - v + 1);
        return true;
    }
    if (VT_UNLIKELY(v > c->lim->max_vertices)) {
        char num[48];
        INDEX_TEXT(num);
        c->relative_unknown = true; /* the message needs the counts before this chunk */
        vt_chunk_fail(c, VT_ERR_PARSE, ls, start, "relative %s index -%s out of range",
                      attr_what[attr], num);
        return false;
    }
    c->has_negative = true;
    *out = NEG_FLAG | (uint32_t)((int64_t)count - (int64_t)v + 1 + NEG_BIAS);
    return true;
}
#undef INDEX_TEXT

enum vt_status vt_obj_element(struct vt_chunk *c, const char *ls, const char *p, const char *end,
                              uint8_t kind)
{
    static const char *const kw[3] = {"f", "l", "p"};
    struct vt_segment *seg = current_segment(c, kind);
    if (!seg)
        return c->status != VT_OK ? c->status
                                  : vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    size_t corner0 = c->out.corners.size;
    uint32_t n = 0, no_vt = 0, no_vn = 0;
    const uint32_t maxn = c->lim->max_face_vertices;
    for (;;) {
        while (p < end && vt_is_blank(*p))
            p++;
        if (p >= end || *p == '#')
            break;
        if (VT_UNLIKELY(n >= maxn))
            return vt_chunk_fail(c, VT_ERR_LIMIT, ls, p,
                                 "'%s' has more than %u vertices; raise max_face_vertices",
                                 kw[kind], maxn);
        struct vt_corner *k = vt_vec_push(&c->out.corners, sizeof *k);
        if (VT_UNLIKELY(!k))
            return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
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
        if (VT_UNLIKELY(p < end && !vt_is_blank(*p) && *p != '#')) {
            char tok[48];
            vt_token_text(tok, sizeof tok, cstart, end);
            return vt_chunk_fail(c, VT_ERR_PARSE, ls, p, "unexpected '%c' in %s vertex '%s'",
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
        return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    *sz = n;
    uint64_t prims = kind == VT_ELEM_FACE ? n - 2 : kind == VT_ELEM_LINE ? n - 1 : n;
    seg->elem_count++;
    seg->corner_count += n;
    seg->prims += prims;
    seg->corners_without_vt += no_vt;
    seg->corners_without_vn += no_vn;
    c->prims += prims;
    if (VT_UNLIKELY(c->prims > c->lim->max_triangles))
        return vt_chunk_fail(c, VT_ERR_LIMIT, ls, ls,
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
