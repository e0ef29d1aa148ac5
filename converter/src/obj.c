/* Wavefront OBJ parser: the driver.
 *
 * Large files are split at line breaks into chunks that are parsed on separate threads
 * (obj_read.c reads a chunk's lines; obj_statements.c and obj_faces.c parse them into the
 * chunk's own arrays). What a chunk cannot know (the counts before it, for relative indices;
 * the state set before it by o/g/usemtl/s; its first line number) is fixed up here, when the
 * chunks are merged into one struct vt_obj. If an error can only be detected after the merge
 * (an index past the final count), the file is scanned again sequentially to report its exact
 * location. */
#include "obj_chunk.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

static const char *resolve_name(const struct vt_chunk *c, uint32_t id, const char *inherited)
{
    if (id == ST_INHERIT)
        return inherited;
    if (id == ST_NONE)
        return NULL;
    return c->names.names[id];
}

/* Appends count white colours (for vertices without one, in a file where others have one). */
static bool push_white(struct vt_vec *colors, uint64_t count)
{
    for (uint64_t k = 0; k < count; k++) {
        float *w = vt_vec_push(colors, 3 * sizeof(float));
        if (!w)
            return false;
        w[0] = w[1] = w[2] = 1.0f;
    }
    return true;
}

/* The vertex records: chunk 0's arrays become the model's; the others are appended. */
static enum vt_status merge_records(struct vt_obj *obj, struct vt_chunk *cs, uint32_t n,
                                    struct vt_error *err)
{
    struct vt_chunk *c0 = &cs[0];
    uint64_t nv = 0, nvt = 0, nvn = 0;
    bool colors = false;
    for (uint32_t i = 0; i < n; i++) {
        nv += cs[i].nv;
        nvt += cs[i].nvt;
        nvn += cs[i].nvn;
        colors |= cs[i].has_colors;
    }
    obj->positions = c0->positions;
    obj->texcoords = c0->texcoords;
    obj->normals = c0->normals;
    obj->colors = c0->colors;
    memset(&c0->positions, 0, sizeof c0->positions);
    memset(&c0->texcoords, 0, sizeof c0->texcoords);
    memset(&c0->normals, 0, sizeof c0->normals);
    memset(&c0->colors, 0, sizeof c0->colors);
    if (colors && !c0->has_colors && !push_white(&obj->colors, c0->nv))
        return vt_fail_nomem(err);
    for (uint32_t i = 1; i < n; i++) {
        if (!append_vec(&obj->positions, &cs[i].positions) ||
            !append_vec(&obj->texcoords, &cs[i].texcoords) ||
            !append_vec(&obj->normals, &cs[i].normals))
            return vt_fail_nomem(err);
        if (colors) {
            if (cs[i].has_colors ? !append_vec(&obj->colors, &cs[i].colors)
                                 : !push_white(&obj->colors, cs[i].nv))
                return vt_fail_nomem(err);
        }
        vt_vec_destroy(&cs[i].positions);
        vt_vec_destroy(&cs[i].texcoords);
        vt_vec_destroy(&cs[i].normals);
        vt_vec_destroy(&cs[i].colors);
    }
    obj->position_count = nv;
    obj->texcoord_count = nvt;
    obj->normal_count = nvn;
    obj->has_colors = colors;
    return VT_OK;
}

/* Relative indices in chunk c: the counts before it (base) added. One past the file's
 * records (tot) is VT_ERR_PARSE for a position, for the caller's rescan to locate; for a
 * texture coordinate or normal it is dropped and counted in *bad_attr. */
static enum vt_status resolve_relative(struct vt_chunk *c, const uint64_t base[3],
                                       const uint64_t tot[3], uint64_t *bad_attr)
{
    struct vt_corner *k = c->out.corners.data;
    size_t kn = c->out.corners.size / sizeof *k;
    for (size_t j = 0; j < kn; j++) {
        uint32_t *f = &k[j].v;
        for (int a = 0; a < 3; a++) {
            if (f[a] & NEG_FLAG) {
                int64_t g = (int64_t)base[a] + (int64_t)(f[a] & ~NEG_FLAG) - (int64_t)NEG_BIAS;
                if (g < 1 || (uint64_t)g > tot[a]) {
                    if (a == 0)
                        return VT_ERR_PARSE; /* located by the caller's rescan */
                    g = 0;
                    (*bad_attr)++;
                }
                f[a] = (uint32_t)g;
            }
        }
    }
    return VT_OK;
}

/* Chunk i's segments, their names resolved against the state carried in from the chunks
 * before (st), appended to obj's; then st updated to the state after this chunk. */
static enum vt_status merge_segments(struct vt_obj *obj, const struct vt_chunk *c, uint32_t i,
                                     struct carry *st, struct vt_error *err)
{
    for (size_t j = 0; j < c->seg_count; j++) {
        struct vt_segment s = c->segs[j];
        if (s.elem_count == 0)
            continue;
        const char *o = resolve_name(c, s.node, st->obj);
        const char *g = resolve_name(c, s.chunk, s.node == ST_INHERIT ? st->grp : NULL);
        if (s.node != ST_INHERIT && s.chunk == ST_INHERIT)
            g = NULL;
        const char *m = resolve_name(c, s.material, st->mtl);
        uint32_t sm = s.smooth == ST_INHERIT ? st->smooth : s.smooth;
        s.node = node_id(obj, o, g);
        s.material = m ? vt_strtab_intern(&obj->materials, m, strlen(m)) : UINT32_MAX;
        if (s.node == UINT32_MAX || (m && s.material == UINT32_MAX))
            return vt_fail_nomem(err);
        s.smooth = sm;
        s.chunk = i;
        obj->segments[obj->segment_count++] = s;
    }
    const char *fo = resolve_name(c, c->st_obj, st->obj);
    const char *fg;
    if (c->st_obj != ST_INHERIT)
        fg = c->st_grp == ST_INHERIT ? NULL : resolve_name(c, c->st_grp, NULL);
    else
        fg = resolve_name(c, c->st_grp, st->grp);
    st->obj = fo;
    st->grp = fg;
    st->mtl = resolve_name(c, c->st_mtl, st->mtl);
    st->smooth = c->st_smooth == ST_INHERIT ? st->smooth : c->st_smooth;
    /* The names live in chunk strtabs, which stay alive until vt_obj_parse returns. */
    return VT_OK;
}

/* Chunk c's mtllib references not named before, with their lines in the file. */
static enum vt_status merge_mtllibs(struct vt_obj *obj, const struct vt_chunk *c,
                                    uint32_t line_base, struct vt_error *err)
{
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
    return VT_OK;
}

/* The chunks, in file order, as one struct vt_obj. VT_ERR_PARSE (err not filled) for an index
 * that only the rescan can place. */
static enum vt_status merge(struct vt_obj *obj, struct vt_chunk *cs, uint32_t n, uint64_t *bad_attr,
                            struct vt_error *err)
{
    uint64_t obj_bad_attr = 0;
    enum vt_status st = merge_records(obj, cs, n, err);
    if (st != VT_OK)
        return st;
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

    struct carry state = {NULL, NULL, NULL, 0};
    const uint64_t tot[3] = {obj->position_count, obj->texcoord_count, obj->normal_count};
    uint64_t base[3] = {0, 0, 0};
    uint32_t line_base = 0;
    for (uint32_t i = 0; i < n; i++) {
        struct vt_chunk *c = &cs[i];
        if (c->has_negative && (st = resolve_relative(c, base, tot, &obj_bad_attr)) != VT_OK)
            return st;
        base[0] += c->nv;
        base[1] += c->nvt;
        base[2] += c->nvn;
        obj->chunks[i] = c->out;
        memset(&c->out, 0, sizeof c->out);
        if ((st = merge_segments(obj, c, i, &state, err)) != VT_OK ||
            (st = merge_mtllibs(obj, c, line_base, err)) != VT_OK)
            return st;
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

static bool indices_in_range(const struct vt_chunk *cs, uint32_t n)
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

/* One parse of a file: its source, its chunks and what they share while they run. */
struct parse {
    struct vt_source src;
    const char *file;
    struct vt_limits lim;
    struct vt_chunk *cs;
    unsigned n;
    atomic_int cancel;
    atomic_uint_fast64_t progress;
};

/* A sequential scan of the whole file into c (caller frees) that checks every index against
 * the final counts, to say where a problem is. */
static void rescan(struct vt_chunk *c, const struct parse *ps, uint64_t nv, uint64_t nvt,
                   uint64_t nvn)
{
    vt_chunk_init(c, &ps->src, ps->file, &ps->lim, 0, ps->src.size);
    c->locate = true;
    c->tot_v = nv;
    c->tot_vt = nvt;
    c->tot_vn = nvn;
    vt_chunk_run(c);
}

/* Sequential rescan that reports where the first error is. */
static enum vt_status locate_error(const struct parse *ps, uint64_t nv, uint64_t nvt, uint64_t nvn,
                                   struct vt_error *err)
{
    struct vt_chunk c;
    rescan(&c, ps, nv, nvt, nvn);
    enum vt_status st = c.status;
    if (st != VT_OK && err)
        *err = c.err;
    vt_chunk_destroy(&c);
    if (st == VT_OK)
        st = vt_fail(err, VT_ERR_PARSE, ps->file, 0, 0, "index out of range");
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
    unsigned t = vt_threads_wanted(opts);
    if (t > 8)
        t = 8;
    uint64_t per = 4u << 20; /* below this a thread costs more than it saves */
    if (size / per < t)
        t = (unsigned)(size / per);
    return t ? t : 1;
}

/* The file split at line breaks into chunks (ps->cs, ps->n), parsed on threads; chunk 0 on
 * the calling thread, which reports progress. */
static enum vt_status parse_chunks(struct parse *ps, const struct vt_convert_options *opts,
                                   struct vt_error *err)
{
    const struct vt_source *src = &ps->src;
    unsigned nt = pick_threads(opts, src->size);
    struct vt_chunk *cs = ps->cs = calloc(nt, sizeof *cs);
    pthread_t *tids = calloc(nt, sizeof *tids);
    bool *started = calloc(nt, sizeof *started);
    if (!cs || !tids || !started) {
        free(tids);
        free(started);
        return vt_fail_nomem(err);
    }
    uint64_t prev = 0;
    unsigned n = 0;
    for (unsigned i = 0; i < nt && prev < src->size; i++) {
        uint64_t end =
            i + 1 == nt ? src->size : vt_chunk_find_split(src, src->size / nt * (i + 1), src->size);
        if (end <= prev)
            continue;
        vt_chunk_init(&cs[n], src, ps->file, &ps->lim, prev, end);
        cs[n].cancel = &ps->cancel;
        cs[n].progress = &ps->progress;
        n++;
        prev = end;
    }
    if (n == 0) { /* empty file */
        vt_chunk_init(&cs[0], src, ps->file, &ps->lim, 0, 0);
        cs[0].cancel = &ps->cancel;
        cs[0].progress = &ps->progress;
        n = 1;
    }
    ps->n = n;
    for (unsigned i = 1; i < n; i++)
        started[i] = pthread_create(&tids[i], NULL, vt_chunk_run, &cs[i]) == 0;
    for (unsigned i = 1; i < n; i++) {
        if (!started[i])
            vt_chunk_run(&cs[i]);
    }
    if (opts && opts->progress) {
        /* Chunk 0 runs on the calling thread, so the callback does too. */
        cs[0].report = opts->progress;
        cs[0].report_user = opts->progress_user;
        cs[0].report_total = src->size;
    }
    vt_chunk_run(&cs[0]);
    for (unsigned i = 1; i < n; i++) {
        if (started[i])
            pthread_join(tids[i], NULL);
    }
    free(tids);
    free(started);
    return VT_OK;
}

/* The first failing chunk in file order holds the first error: its line made the file's.
 * Then indices that only the totals show to be out of range are located. */
static enum vt_status first_error(const struct parse *ps, struct vt_error *err)
{
    const struct vt_chunk *cs = ps->cs;
    uint32_t line_base = 0;
    for (unsigned i = 0; i < ps->n; i++) {
        if (cs[i].status != VT_OK) {
            if (err) {
                *err = cs[i].err;
                if (err->line)
                    err->line += line_base;
            }
            if (cs[i].relative_unknown) {
                /* Which earlier count a relative index needed is known only sequentially. */
                return locate_error(ps, UINT64_MAX >> 1, UINT64_MAX >> 1, UINT64_MAX >> 1, err);
            }
            return cs[i].status;
        }
        line_base += cs[i].line;
    }
    if (!indices_in_range(cs, ps->n)) {
        uint64_t nv = 0, nvt = 0, nvn = 0;
        for (unsigned i = 0; i < ps->n; i++) {
            nv += cs[i].nv;
            nvt += cs[i].nvt;
            nvn += cs[i].nvn;
        }
        return locate_error(ps, nv, nvt, nvn, err);
    }
    return VT_OK;
}

/* The chunks merged into obj, and whether some corner names a texture coordinate or normal
 * the file does not have (*bad_attr counts those known so far, *attr_oob says there are
 * more). */
static enum vt_status merge_chunks(struct parse *ps, struct vt_obj *obj, uint64_t *bad_attr,
                                   bool *attr_oob, struct vt_error *err)
{
    struct vt_chunk *cs = ps->cs;
    for (unsigned i = 0; i < ps->n; i++)
        *bad_attr += cs[i].bad_attr;
    enum vt_status st = merge(obj, cs, ps->n, bad_attr, err);
    if (st == VT_OK && obj->nodes.count > ps->lim.max_groups)
        st = VT_ERR_PARSE; /* over the limit only together: find where */
    if (st == VT_ERR_PARSE)
        st = locate_error(ps, obj->position_count, obj->texcoord_count, obj->normal_count, err);
    for (unsigned i = 0; i < ps->n; i++)
        *attr_oob |= cs[i].max_vt > obj->texcoord_count || cs[i].max_vn > obj->normal_count;
    return st;
}

/* Texture coordinate and normal indices past the file's records are dropped, with a warning
 * at each (found by a rescan) where the file is small enough, else one for the file. */
static void drop_missing_attrs(const struct parse *ps, struct vt_obj *obj)
{
    drop_bad_attrs(obj);
    if (ps->src.size <= (64u << 20)) {
        /* Small enough to scan again for where each one is. */
        struct vt_chunk c;
        rescan(&c, ps, obj->position_count, obj->texcoord_count, obj->normal_count);
        struct vt_warnings only = {0};
        for (size_t i = 0; i < c.warnings.count; i++) {
            const struct vt_warning *w = &c.warnings.items[i];
            if (w->code == VT_WARN_INDEX)
                vt_warn(&only, VT_WARN_INDEX, w->file, w->line, w->column, "%s", w->message);
        }
        only.total = only.per_code[VT_WARN_INDEX] = c.warnings.per_code[VT_WARN_INDEX];
        vt_warnings_append(&obj->warnings, &only, 0);
        vt_chunk_destroy(&c);
    } else {
        vt_warn(&obj->warnings, VT_WARN_INDEX, ps->file, 0, 0,
                "face corners name texture coordinates or normals the file does not have "
                "(%llu texture coordinates, %llu normals); ignored for those corners",
                (unsigned long long)obj->texcoord_count, (unsigned long long)obj->normal_count);
    }
}

/* glTF wants unit normals; files often hold others. Once per record, not per use. */
static void unit_normals(struct vt_obj *obj)
{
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

enum vt_status vt_obj_parse(struct vt_obj *obj, const struct vt_fileset *files, size_t index,
                            const struct vt_convert_options *opts, struct vt_error *err)
{
    memset(obj, 0, sizeof *obj);
    struct parse ps;
    memset(&ps, 0, sizeof ps);
    ps.lim = vt_limits_effective(opts);
    if (ps.lim.max_vertices > (uint64_t)NEG_BIAS - 1)
        ps.lim.max_vertices = NEG_BIAS - 1; /* indices must fit the 32-bit corner fields */

    enum vt_status st = vt_fileset_source(files, index, &ps.src, err);
    if (st != VT_OK)
        return st;
    obj->name = vt_fileset_name(files, index);
    ps.file = obj->name;
    if (ps.src.size > ps.lim.max_input_bytes) {
        vt_source_destroy(&ps.src);
        return vt_fail(err, VT_ERR_LIMIT, ps.file, 0, 0,
                       "file is %llu bytes, over the limit of %llu; raise max_input_bytes",
                       (unsigned long long)ps.src.size, (unsigned long long)ps.lim.max_input_bytes);
    }
    uint64_t bad_attr = 0;
    bool attr_oob = false;
    st = parse_chunks(&ps, opts, err);
    if (st == VT_OK)
        st = first_error(&ps, err);
    if (st == VT_OK)
        st = merge_chunks(&ps, obj, &bad_attr, &attr_oob, err);
    if (st == VT_OK && (bad_attr || attr_oob))
        drop_missing_attrs(&ps, obj);
    if (st == VT_OK) {
        sort_warnings(&obj->warnings);
        unit_normals(obj);
    }
    /* merge() copied names it needs into obj's own tables (nodes, materials, mtllibs). */
    for (unsigned i = 0; i < ps.n; i++)
        vt_chunk_destroy(&ps.cs[i]);
    free(ps.cs);
    vt_source_destroy(&ps.src);
    if (st != VT_OK)
        vt_obj_destroy(obj);
    return st;
}

void vt_obj_destroy(struct vt_obj *obj)
{
    if (!obj)
        return;
    vt_vec_destroy(&obj->positions);
    vt_vec_destroy(&obj->colors);
    vt_vec_destroy(&obj->texcoords);
    vt_vec_destroy(&obj->normals);
    for (uint32_t i = 0; i < obj->chunk_count; i++) {
        vt_vec_destroy(&obj->chunks[i].corners);
        vt_vec_destroy(&obj->chunks[i].sizes);
    }
    free(obj->chunks);
    free(obj->segments);
    vt_strtab_destroy(&obj->nodes);
    vt_strtab_destroy(&obj->materials);
    vt_strtab_destroy(&obj->mtllibs);
    free(obj->mtllib_lines);
    vt_warnings_destroy(&obj->warnings);
    const char *name = obj->name;
    memset(obj, 0, sizeof *obj);
    obj->name = name;
}
