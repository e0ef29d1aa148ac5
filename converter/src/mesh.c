/* From parsed OBJ to GPU-ready primitives: normals, triangulation, vertex merging.
 *
 * One primitive per (node, material, kind). Every corner becomes an interleaved vertex
 * (position, normal, texcoord, colour); identical vertices are merged through a chain per
 * position, so the lookup touches one small array instead of a hash of the whole vertex.
 * Positions with identical values are first folded onto one index, which lets duplicates that
 * an exporter wrote twice merge, and lets smoothing see through such seams. */
#include "internal.h"

#include <math.h>
#include <meshoptimizer.h>
#include <pthread.h>
#include <stdatomic.h>
#include <sys/mman.h>
#include <unistd.h>
#include <stdlib.h>
#include <string.h>

/* Per-polygon scratch: position indices, vertex ids, triangles. */
struct poly_scratch {
    uint32_t *idx, *vid, *tris;
    size_t cap;
};

struct normals_ctx {
    bool active;
    bool by_group;      /* smoothing groups rule; else crease angle */
    float cos_crease;   /* smooth if dot(n1, n2) >= this */
    bool flat;          /* crease < 0: every face flat */
    float *face_n;      /* unit normal per face (0 if degenerate); freed after clustering */
    uint32_t *face_sg;  /* smoothing group per face, when by_group */
    uint32_t *inc_off;  /* per canonical position: start in inc_face */
    uint32_t *inc_face; /* faces meeting at each position */
    float *inc_w;       /* corner angle of the face there; freed after clustering */
    /* The faces at a position that smooth with each other form a cluster; its corners share
     * one normal. cl_base[p] is the first of p's cluster normals, inc_cl the cluster of each
     * incidence. */
    uint16_t *inc_cl;
    uint32_t *slot;      /* per corner (global index): its incidence; until clustering ends */
    uint16_t *corner_cl; /* per corner: its cluster at its position (after clustering) */
    uint32_t *cl_base;
    float *cl_n;
};

struct build {
    const struct vt_obj *obj;
    const float *pos, *uv, *nrm, *col;
    uint32_t *canon; /* canonical position index per position (0-based) */
    uint64_t *seg_face_base;
    uint64_t *chunk_base; /* global index of each chunk's first corner */
    uint64_t all_corners;
    struct normals_ctx nc;
    uint32_t *head; /* the first worker's merge table: per canonical position, vertex id + 1 */
    struct poly_scratch poly; /* for prepare_normals */
    uint64_t degenerate, fanned;
    /* progress: corners done of all, reported through opts->progress every so often */
    const struct vt_convert_options *opts;
    uint64_t corners_done, corners_total;
    atomic_int cancel;
    unsigned threads;
    uint32_t *head2;       /* the second worker's merge table */
    uint8_t *clen, *clen2; /* the workers' chain lengths */
    bool split;            /* the primitive being built is split between two workers */
    bool consume;          /* one primitive uses every corner: pages of read corners can go */
    double *volume;        /* node_closed's per canonical position scratch, all zero between */
};

static void normalise3(float v[3])
{
    float l = sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0 && isfinite(l)) {
        v[0] /= l;
        v[1] /= l;
        v[2] /= l;
    } else {
        v[0] = v[1] = v[2] = 0;
    }
}

static enum vt_status fold_positions(struct build *b, struct vt_error *err)
{
    uint64_t n = b->obj->position_count;
    b->canon = malloc((n ? n : 1) * sizeof *b->canon);
    if (!b->canon)
        return vt_fail_nomem(err);
    uint64_t slots = 16;
    while (slots < n * 2)
        slots *= 2;
    uint32_t *tab = calloc(slots, sizeof *tab);
    if (!tab)
        return vt_fail_nomem(err);
    const float *col = b->col;
    for (uint64_t i = 0; i < n; i++) {
        float key[6];
        memcpy(key, b->pos + 3 * i, 12);
        size_t kl = 12;
        if (col) {
            memcpy(key + 3, col + 3 * i, 12);
            kl = 24;
        }
        uint32_t w[6];
        memcpy(w, key, kl);
        uint64_t h = ((uint64_t)w[0] * 0x9e3779b97f4a7c15ull) ^
                     ((uint64_t)w[1] * 0xc2b2ae3d27d4eb4full) ^
                     ((uint64_t)w[2] * 0x165667b19e3779f9ull);
        if (kl > 12)
            h ^= ((uint64_t)w[3] * 0x27d4eb2f165667c5ull) ^
                 ((uint64_t)w[4] * 0x94d049bb133111ebull) ^
                 ((uint64_t)w[5] * 0xbf58476d1ce4e5b9ull);
        h = (h ^ (h >> 29)) & (slots - 1);
        for (;;) {
            uint32_t e = tab[h];
            if (!e) {
                tab[h] = (uint32_t)i + 1;
                b->canon[i] = (uint32_t)i;
                break;
            }
            if (memcmp(b->pos + 3 * (size_t)(e - 1), key, 12) == 0 &&
                (!col || memcmp(col + 3 * (size_t)(e - 1), key + 3, 12) == 0)) {
                b->canon[i] = e - 1;
                break;
            }
            h = (h + 1) & (slots - 1);
        }
    }
    free(tab);
    return VT_OK;
}

static bool poly_reserve(struct poly_scratch *ps, size_t n)
{
    if (n <= ps->cap)
        return true;
    size_t cap = ps->cap ? ps->cap : 64;
    while (cap < n)
        cap *= 2;
    uint32_t *i = realloc(ps->idx, cap * sizeof *i);
    if (i)
        ps->idx = i;
    uint32_t *v = realloc(ps->vid, cap * sizeof *v);
    if (v)
        ps->vid = v;
    uint32_t *t = realloc(ps->tris, cap * 3 * sizeof *t);
    if (t)
        ps->tris = t;
    if (!i || !v || !t)
        return false;
    ps->cap = cap;
    return true;
}

static void poly_free(struct poly_scratch *ps)
{
    free(ps->idx);
    free(ps->vid);
    free(ps->tris);
    memset(ps, 0, sizeof *ps);
}

static float corner_angle(const float *pos, uint32_t a, uint32_t o, uint32_t c)
{
    const float *p = pos + 3 * (size_t)o, *pa = pos + 3 * (size_t)a, *pc = pos + 3 * (size_t)c;
    float u[3] = {pa[0] - p[0], pa[1] - p[1], pa[2] - p[2]};
    float v[3] = {pc[0] - p[0], pc[1] - p[1], pc[2] - p[2]};
    float uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    float vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    float uv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    float l = sqrtf(uu * vv);
    if (!(l > 0))
        return 0;
    float d = uv / l;
    d = d < -1.0f ? -1.0f : d > 1.0f ? 1.0f : d;
    return acosf(d);
}

/* Above this many faces at one position, clustering goes by distinct normals (or smoothing
 * groups) instead of face pairs, so that hostile fans cost O(d log d), not O(d^2). */
#define BIG_VALENCE  64
#define BIG_DISTINCT 256

struct big_entry {
    uint32_t key[3]; /* smoothing group, or the normal's bits */
    uint32_t j;      /* incidence index */
};

struct big_scratch {
    struct big_entry *e;
    size_t cap;
};

static int big_cmp(const void *pa, const void *pb)
{
    const struct big_entry *a = pa, *b = pb;
    for (int i = 0; i < 3; i++) {
        if (a->key[i] != b->key[i])
            return a->key[i] < b->key[i] ? -1 : 1;
    }
    return a->j < b->j ? -1 : a->j > b->j;
}

/* Cluster normals of a range of positions (one per thread). */
struct cluster_job {
    struct normals_ctx *nc;
    uint64_t p0, p1;
    float *n;
    size_t count, cap;
    struct big_scratch big;
    bool nomem;
};

static bool push_cluster(struct cluster_job *j, const float n[3], bool normalise)
{
    if (j->count == j->cap) {
        float *n2 = realloc(j->n, j->cap * 2 * 3 * sizeof(float));
        if (!n2)
            return false;
        j->n = n2;
        j->cap *= 2;
    }
    float v[3] = {n[0], n[1], n[2]};
    if (normalise) {
        normalise3(v);
        if (v[0] == 0 && v[1] == 0 && v[2] == 0)
            v[2] = 1.0f;
    }
    memcpy(j->n + 3 * j->count, v, 12);
    j->count++;
    return true;
}

static bool cluster_big(struct cluster_job *job, uint32_t o, uint32_t d)
{
    struct normals_ctx *nc = job->nc;
    struct big_scratch *sc = &job->big;
    size_t *count = &job->count;
    if (!vt_grow((void **)&sc->e, &sc->cap, d, sizeof *sc->e))
        return false;
    struct big_entry *e = sc->e;
    for (uint32_t j = 0; j < d; j++) {
        uint32_t f = nc->inc_face[o + j];
        if (nc->by_group && nc->face_sg[f] != 0) {
            /* A NaN pattern in the middle: never equal to a normal's bits. */
            e[j].key[0] = nc->face_sg[f];
            e[j].key[1] = 0xffffffffu;
            e[j].key[2] = 0;
        } else {
            memcpy(e[j].key, nc->face_n + 3 * (size_t)f, 12); /* flat faces: by normal */
        }
        e[j].j = j;
    }
    qsort(e, d, sizeof *e, big_cmp);
    size_t base = *count;
    /* Runs of equal keys. */
    uint32_t runs = 0;
    for (uint32_t a = 0; a < d; a++)
        runs += a == 0 || memcmp(e[a].key, e[a - 1].key, 12) != 0;
    bool pairwise = !nc->by_group && runs <= BIG_DISTINCT;
    float(*rn)[3] = NULL, *rw = NULL;
    if (pairwise) {
        rn = malloc(runs * sizeof *rn);
        rw = malloc(runs * sizeof *rw);
        if (!rn || !rw) {
            free(rn);
            free(rw);
            return false;
        }
        uint32_t r = 0;
        for (uint32_t a = 0; a < d; a++) {
            if (a && memcmp(e[a].key, e[a - 1].key, 12) == 0) {
                rw[r - 1] += nc->inc_w[o + e[a].j];
                continue;
            }
            memcpy(rn[r], nc->face_n + 3 * (size_t)nc->inc_face[o + e[a].j], 12);
            rw[r] = nc->inc_w[o + e[a].j];
            r++;
        }
    }
    uint32_t r = 0, cl = 0;
    for (uint32_t a = 0; a < d; a++) {
        bool start = a == 0 || memcmp(e[a].key, e[a - 1].key, 12) != 0;
        if (start) {
            float sum[3] = {0, 0, 0};
            if (pairwise) {
                for (uint32_t q = 0; q < runs; q++) {
                    if (rn[r][0] * rn[q][0] + rn[r][1] * rn[q][1] + rn[r][2] * rn[q][2] >=
                            nc->cos_crease ||
                        q == r) {
                        sum[0] += rw[q] * rn[q][0];
                        sum[1] += rw[q] * rn[q][1];
                        sum[2] += rw[q] * rn[q][2];
                    }
                }
            } else {
                /* A smoothing group's faces, or (too many distinct normals, or group 0)
                 * faces of one normal: sum the run. */
                for (uint32_t b = a; b < d && memcmp(e[b].key, e[a].key, 12) == 0; b++) {
                    const float *fn = nc->face_n + 3 * (size_t)nc->inc_face[o + e[b].j];
                    float w = nc->inc_w[o + e[b].j];
                    sum[0] += w * fn[0];
                    sum[1] += w * fn[1];
                    sum[2] += w * fn[2];
                }
            }
            if (*count - base < UINT16_MAX - 1) {
                if (!push_cluster(job, sum, true)) {
                    free(rn);
                    free(rw);
                    return false;
                }
            }
            cl = (uint32_t)(*count - base - 1);
            r++;
        }
        nc->inc_cl[o + e[a].j] = (uint16_t)cl;
    }
    free(rn);
    free(rw);
    return true;
}

/* Clusters: at each position, corners whose faces smooth with the same set of faces share a
 * normal. With smoothing groups the set is the faces of the same (non-zero) group; with the
 * crease angle, the faces within it of this corner's face. One job takes a range of positions;
 * its cl_base entries count from its own first cluster. */
static void *cluster_run(void *arg)
{
    struct cluster_job *job = arg;
    struct normals_ctx *nc = job->nc;
    for (uint64_t p = job->p0; p < job->p1; p++) {
        uint32_t o = nc->inc_off[p], d = nc->inc_off[p + 1] - o;
        nc->cl_base[p] = (uint32_t)job->count;
        const uint32_t *fs = nc->inc_face + o;
        if (d > BIG_VALENCE) {
            if (!cluster_big(job, o, d)) {
                job->nomem = true;
                return NULL;
            }
            continue;
        }
        for (uint32_t i = 0; i < d; i++) {
            const float *fi = nc->face_n + 3 * (size_t)fs[i];
            float sum[3] = {0, 0, 0};
            bool smooth = nc->by_group ? nc->face_sg[fs[i]] != 0 : true;
            for (uint32_t j = 0; j < d; j++) {
                const float *fj = nc->face_n + 3 * (size_t)fs[j];
                bool with;
                if (j == i)
                    with = true;
                else if (!smooth)
                    with = false;
                else if (nc->by_group)
                    with = nc->face_sg[fs[j]] == nc->face_sg[fs[i]];
                else
                    with = fi[0] * fj[0] + fi[1] * fj[1] + fi[2] * fj[2] >= nc->cos_crease;
                if (!with)
                    continue;
                float w = nc->inc_w[o + j];
                sum[0] += w * fj[0];
                sum[1] += w * fj[1];
                sum[2] += w * fj[2];
            }
            normalise3(sum);
            if (sum[0] == 0 && sum[1] == 0 && sum[2] == 0)
                memcpy(sum, fi, 12);
            if (sum[0] == 0 && sum[1] == 0 && sum[2] == 0)
                sum[2] = 1.0f;
            /* The same set of faces, summed in the same order, gives the same bits: corners
             * that smooth together find each other's cluster. */
            uint32_t c = 0, nclusters = (uint32_t)(job->count - nc->cl_base[p]);
            while (c < nclusters && memcmp(job->n + 3 * ((size_t)nc->cl_base[p] + c), sum, 12) != 0)
                c++;
            if (c == nclusters) {
                if (c >= UINT16_MAX) {
                    c = UINT16_MAX - 1; /* absurd valence: share the last cluster */
                } else {
                    if (!push_cluster(job, sum, false)) {
                        job->nomem = true;
                        return NULL;
                    }
                }
            }
            nc->inc_cl[o + i] = (uint16_t)c;
        }
    }
    return NULL;
}

/* Face normals and, unless everything is flat, which faces meet at each position. */
static enum vt_status prepare_normals(struct build *b, const struct vt_convert_options *opts,
                                      uint64_t faces, struct vt_error *err)
{
    const struct vt_obj *obj = b->obj;
    struct normals_ctx *nc = &b->nc;
    double crease = opts && opts->crease_angle_deg != 0 ? opts->crease_angle_deg : 60.0;
    nc->active = true;
    nc->by_group = obj->has_smoothing;
    nc->flat = !nc->by_group && crease < 0;
    nc->cos_crease = (float)cos(crease * M_PI / 180.0);
    if (crease >= 180.0)
        nc->cos_crease = -2.0f;
    nc->face_n = malloc((faces ? faces : 1) * 3 * sizeof(float));
    if (nc->by_group)
        nc->face_sg = malloc((faces ? faces : 1) * sizeof(uint32_t));
    if (!nc->face_n || (nc->by_group && !nc->face_sg))
        return vt_fail_nomem(err);
    uint64_t np = obj->position_count;
    bool adjacency = !nc->flat;
    uint64_t total_corners = 0;
    if (adjacency) {
        nc->inc_off = calloc(np + 1, sizeof *nc->inc_off);
        if (!nc->inc_off)
            return vt_fail_nomem(err);
    }
    /* Pass 1: face normals, incidence counts. */
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        if (seg->kind != VT_ELEM_FACE)
            continue;
        const struct vt_obj_chunk *ch = &obj->chunks[seg->chunk];
        const struct vt_corner *k = (const struct vt_corner *)ch->corners.data + seg->first_corner;
        const uint32_t *sz = (const uint32_t *)ch->sizes.data + seg->first_elem;
        uint64_t f = b->seg_face_base[s];
        for (uint64_t e = 0; e < seg->elem_count; e++, f++) {
            uint32_t n = sz[e];
            if (!poly_reserve(&b->poly, n))
                return vt_fail_nomem(err);
            for (uint32_t j = 0; j < n; j++)
                b->poly.idx[j] = k[j].v - 1;
            float *fn = nc->face_n + 3 * f;
            vt_polygon_normal(b->pos, b->poly.idx, n, fn);
            normalise3(fn);
            if (nc->by_group)
                nc->face_sg[f] = seg->smooth;
            if (adjacency) {
                for (uint32_t j = 0; j < n; j++)
                    nc->inc_off[b->canon[k[j].v - 1] + 1]++;
                total_corners += n;
            }
            k += n;
        }
    }
    if (!adjacency)
        return VT_OK;
    if (total_corners > UINT32_MAX)
        return vt_fail(err, VT_ERR_LIMIT, obj->name, 0, 0, "too many face corners");
    for (uint64_t i = 0; i < np; i++)
        nc->inc_off[i + 1] += nc->inc_off[i];
    nc->inc_face = malloc((total_corners ? total_corners : 1) * sizeof *nc->inc_face);
    nc->slot = malloc((b->all_corners ? b->all_corners : 1) * sizeof *nc->slot);
    nc->inc_w = malloc((total_corners ? total_corners : 1) * sizeof *nc->inc_w);
    uint32_t *fill = malloc((np ? np : 1) * sizeof *fill);
    if (!nc->inc_face || !nc->inc_w || !nc->slot || !fill) {
        free(fill);
        return vt_fail_nomem(err);
    }
    memcpy(fill, nc->inc_off, np * sizeof *fill);
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        if (seg->kind != VT_ELEM_FACE)
            continue;
        const struct vt_obj_chunk *ch = &obj->chunks[seg->chunk];
        const struct vt_corner *k = (const struct vt_corner *)ch->corners.data + seg->first_corner;
        const uint32_t *sz = (const uint32_t *)ch->sizes.data + seg->first_elem;
        uint64_t f = b->seg_face_base[s];
        uint64_t cg = b->chunk_base[seg->chunk] + seg->first_corner; /* global corner index */
        for (uint64_t e = 0; e < seg->elem_count; e++, f++) {
            uint32_t n = sz[e];
            for (uint32_t j = 0; j < n; j++, cg++) {
                uint32_t cp = b->canon[k[j].v - 1];
                uint32_t at = fill[cp]++;
                nc->inc_face[at] = (uint32_t)f;
                nc->slot[cg] = at;
                nc->inc_w[at] = corner_angle(b->pos, k[j ? j - 1 : n - 1].v - 1, k[j].v - 1,
                                             k[j + 1 < n ? j + 1 : 0].v - 1);
            }
            k += n;
        }
    }
    free(fill);

    nc->cl_base = malloc((np + 1) * sizeof *nc->cl_base);
    nc->inc_cl = malloc((total_corners ? total_corners : 1) * sizeof *nc->inc_cl);
    if (!nc->cl_base || !nc->inc_cl)
        return vt_fail_nomem(err);
    /* Positions are independent here: two threads take half each. */
    struct cluster_job jobs[2];
    memset(jobs, 0, sizeof jobs);
    unsigned nj = b->threads > 1 && np >= (1u << 16) ? 2 : 1;
    for (unsigned i = 0; i < nj; i++) {
        jobs[i].nc = nc;
        jobs[i].p0 = np * i / nj;
        jobs[i].p1 = np * (i + 1) / nj;
        jobs[i].cap = (jobs[i].p1 - jobs[i].p0) + 16;
        jobs[i].n = malloc(jobs[i].cap * 3 * sizeof(float));
        if (!jobs[i].n)
            jobs[i].nomem = true;
    }
    pthread_t tid;
    bool threaded =
        nj == 2 && !jobs[1].nomem && pthread_create(&tid, NULL, cluster_run, &jobs[1]) == 0;
    if (!jobs[0].nomem)
        cluster_run(&jobs[0]);
    if (threaded)
        pthread_join(tid, NULL);
    else if (nj == 2 && !jobs[1].nomem)
        cluster_run(&jobs[1]);
    bool nomem = jobs[0].nomem || jobs[1].nomem;
    if (!nomem && nj == 2) {
        /* The second half's clusters follow the first's. */
        for (uint64_t p = jobs[1].p0; p < jobs[1].p1; p++)
            nc->cl_base[p] += (uint32_t)jobs[0].count;
        float *n2 = realloc(jobs[0].n, (jobs[0].count + jobs[1].count + 1) * 3 * sizeof(float));
        if (n2) {
            jobs[0].n = n2;
            memcpy(n2 + 3 * jobs[0].count, jobs[1].n, jobs[1].count * 3 * sizeof(float));
            jobs[0].count += jobs[1].count;
        } else {
            nomem = true;
        }
    }
    for (unsigned i = 0; i < 2; i++)
        free(jobs[i].big.e);
    free(jobs[1].n);
    nc->cl_n = jobs[0].n;
    if (nomem)
        return vt_fail_nomem(err);
    nc->cl_base[np] = (uint32_t)jobs[0].count;
    free(nc->inc_w);
    nc->inc_w = NULL;
    /* Each corner's cluster, written over the slot array as it is read (a uint16 at 2c lies
     * at or before the uint32 at 4c): corners need no search for their normal. */
    uint16_t *ccl = (uint16_t *)nc->slot;
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        uint64_t cg = b->chunk_base[seg->chunk] + seg->first_corner;
        if (seg->kind != VT_ELEM_FACE)
            continue;
        for (uint64_t j = 0; j < seg->corner_count; j++, cg++)
            ccl[cg] = nc->inc_cl[nc->slot[cg]];
    }
    /* The upper half of the slot array held nothing now: give it back. */
    uint16_t *shrunk = realloc(ccl, (b->all_corners ? b->all_corners : 1) * sizeof *ccl);
    nc->corner_cl = shrunk ? shrunk : ccl;
    nc->slot = NULL;
    free(nc->inc_off); /* cl_base is all a corner needs now */
    nc->inc_off = NULL;
    free(nc->inc_cl);
    free(nc->inc_face);
    nc->inc_cl = NULL;
    nc->inc_face = NULL;
    /* Corners now find their normal through their cluster; face normals are no longer
     * needed (the build computes one itself for a corner whose normal is broken). */
    free(nc->face_n);
    nc->face_n = NULL;
    free(nc->face_sg);
    nc->face_sg = NULL;
    return VT_OK;
}

/* The normal of face f's corner cg (global index) at canonical position cp. */
static inline void computed_normal(const struct build *b, uint64_t f, uint64_t cg, uint32_t cp,
                                   float out[3])
{
    const struct normals_ctx *nc = &b->nc;
    if (nc->flat)
        memcpy(out, nc->face_n + 3 * f, 12);
    else
        memcpy(out, nc->cl_n + 3 * ((size_t)nc->cl_base[cp] + nc->corner_cl[cg]), 12);
    if (out[0] == 0 && out[1] == 0 && out[2] == 0)
        out[2] = 1.0f;
}

struct prim_key {
    uint32_t node, material;
    uint8_t kind;
    uint32_t seg;
};

static int key_cmp(const void *pa, const void *pb)
{
    const struct prim_key *a = pa, *b = pb;
    if (a->node != b->node)
        return a->node < b->node ? -1 : 1;
    if (a->material != b->material)
        return a->material < b->material ? -1 : 1;
    if (a->kind != b->kind)
        return a->kind < b->kind ? -1 : 1;
    return a->seg < b->seg ? -1 : a->seg > b->seg;
}

/* One thread's share of a primitive: a run of its elements, with its own merge table. Two
 * workers split a big primitive in halves; the second's vertices are then merged into the
 * first's, which gives exactly the vertices and indices one worker would have made. */
struct worker {
    struct build *b;
    const struct vt_attr_layout *L;
    uint8_t kind;
    const struct prim_key *keys;
    size_t s0, s1;   /* keys[s0] .. keys[s1] inclusive */
    uint64_t e0, e1; /* first element in keys[s0]'s segment, end element in keys[s1]'s */
    uint64_t k0;     /* corner offset of element e0 in keys[s0]'s segment */
    uint32_t *head;  /* per canonical position: vertex id + 1 */
    uint8_t *clen;   /* per canonical position: chain length, up to CHAIN_MAX */
    struct vt_vec chain, vpos;
    /* Vertices at positions whose chain is full (the centre of a hostile fan has thousands of
     * distinct vertices) go into a hash of their bytes instead. */
    uint32_t *hslots; /* vertex id + 1; 0 empty, UINT32_MAX removed */
    size_t hcap, hcount;
    uint8_t *vout; /* vertex output */
    uint64_t nv;
    uint32_t *iout; /* index output */
    uint64_t ni;
    struct vt_tri_scratch tri;
    struct poly_scratch poly;
    float min[3], max[3];
    uint64_t degenerate, corners_done, fanned;
    bool report;          /* runs on the calling thread: may call the progress callback */
    const char *released; /* with b->consume: corners before this were given back */
    enum vt_status st;
};

static void worker_free(struct worker *w)
{
    vt_vec_free(&w->chain);
    vt_vec_free(&w->vpos);
    free(w->hslots);
    vt_tri_scratch_free(&w->tri);
    free(w->poly.idx);
    free(w->poly.vid);
    free(w->poly.tris);
}

static inline bool same_vertex(const uint8_t *u, const uint8_t *v, uint32_t stride)
{
    /* Constant sizes let the compiler inline the compare. */
    return stride == 32   ? memcmp(u, v, 32) == 0
           : stride == 24 ? memcmp(u, v, 24) == 0
                          : memcmp(u, v, stride) == 0;
}

#define CHAIN_MAX  32
#define HSLOT_GONE UINT32_MAX

static uint64_t vertex_hash(const uint8_t *v, uint32_t stride, uint32_t cp)
{
    return vt_hash_bytes(v, stride) ^ ((uint64_t)cp * 0x9e3779b97f4a7c15ull);
}

static bool hash_grow(struct worker *w)
{
    size_t cap = w->hcap ? w->hcap * 2 : 1024;
    uint32_t *slots = calloc(cap, sizeof *slots);
    if (!slots)
        return false;
    uint32_t stride = w->L->stride;
    const uint32_t *vp = w->vpos.data;
    size_t count = 0;
    for (size_t i = 0; i < w->hcap; i++) {
        uint32_t e = w->hslots[i];
        if (!e || e == HSLOT_GONE)
            continue;
        uint64_t h = vertex_hash(w->vout + (size_t)(e - 1) * stride, stride, vp[e - 1]);
        size_t j = h & (cap - 1);
        while (slots[j])
            j = (j + 1) & (cap - 1);
        slots[j] = e;
        count++;
    }
    free(w->hslots);
    w->hslots = slots;
    w->hcap = cap;
    w->hcount = count;
    return true;
}

/* Looks up or adds the vertex `v` (stride bytes) at canonical position cp. */
static inline uint32_t dedup(struct worker *w, const uint8_t *v, uint32_t cp, bool *nomem)
{
    uint32_t stride = w->L->stride;
    const uint32_t *chain = w->chain.data;
    for (uint32_t id = w->head[cp]; id; id = chain[id - 1]) {
        if (same_vertex(w->vout + (size_t)(id - 1) * stride, v, stride))
            return id - 1;
    }
    bool full = w->clen[cp] >= CHAIN_MAX;
    uint64_t h = 0;
    if (VT_UNLIKELY(full)) {
        h = vertex_hash(v, stride, cp);
        const uint32_t *vpos = w->vpos.data;
        for (size_t j = h & (w->hcap - 1); w->hcap && w->hslots[j]; j = (j + 1) & (w->hcap - 1)) {
            uint32_t e = w->hslots[j];
            if (e != HSLOT_GONE && vpos[e - 1] == cp &&
                same_vertex(w->vout + (size_t)(e - 1) * stride, v, stride))
                return e - 1;
        }
        if ((w->hcount + 1) * 2 > w->hcap && !hash_grow(w)) {
            *nomem = true;
            return 0;
        }
    }
    uint32_t *c = vt_vec_push(&w->chain, sizeof *c);
    uint32_t *vp = vt_vec_push(&w->vpos, sizeof *vp);
    if (!c || !vp) {
        *nomem = true;
        return 0;
    }
    uint32_t id = (uint32_t)w->nv++;
    memcpy(w->vout + (size_t)id * stride, v, stride);
    *vp = cp;
    if (!full) {
        *c = w->head[cp];
        w->head[cp] = id + 1;
        w->clen[cp]++;
    } else {
        *c = 0;
        size_t j = h & (w->hcap - 1);
        while (w->hslots[j] && w->hslots[j] != HSLOT_GONE)
            j = (j + 1) & (w->hcap - 1);
        if (!w->hslots[j])
            w->hcount++;
        w->hslots[j] = id + 1;
    }
    return id;
}

/* Takes back vertex `id`, the last one added. */
static void undo_vertex(struct worker *w, uint32_t id)
{
    uint32_t cp = ((const uint32_t *)w->vpos.data)[id];
    if (w->head[cp] == id + 1) {
        w->head[cp] = ((const uint32_t *)w->chain.data)[id];
        w->clen[cp]--;
        return;
    }
    uint32_t stride = w->L->stride;
    uint64_t h = vertex_hash(w->vout + (size_t)id * stride, stride, cp);
    for (size_t j = h & (w->hcap - 1); w->hcap && w->hslots[j]; j = (j + 1) & (w->hcap - 1)) {
        if (w->hslots[j] == id + 1) {
            w->hslots[j] = HSLOT_GONE;
            return;
        }
    }
}

static void *worker_run(void *arg)
{
    struct worker *w = arg;
    struct build *b = w->b;
    const struct vt_obj *obj = b->obj;
    const struct vt_attr_layout *L = w->L;
    const uint8_t kind = w->kind;
    const bool has_n = L->normal_offset >= 0, has_uv = L->texcoord_offset >= 0;
    uint32_t *out = w->iout;
    uint64_t oi = 0;
    uint8_t vtx[64];
    memset(vtx, 0, sizeof vtx);
    bool nomem = false;
    uint64_t next_report = w->report && b->opts && b->opts->progress ? 0 : UINT64_MAX;
    for (int a = 0; a < 3; a++) {
        w->min[a] = INFINITY;
        w->max[a] = -INFINITY;
    }
    for (size_t si = w->s0; si <= w->s1; si++) {
        const struct vt_segment *seg = &obj->segments[w->keys[si].seg];
        const struct vt_obj_chunk *ch = &obj->chunks[seg->chunk];
        uint64_t e = si == w->s0 ? w->e0 : 0;
        uint64_t eend = si == w->s1 ? w->e1 : seg->elem_count;
        const struct vt_corner *k0 = ch->corners.data; /* for global corner indices */
        const uint64_t kbase = b->chunk_base[seg->chunk];
        const struct vt_corner *k = k0 + seg->first_corner + (si == w->s0 ? w->k0 : 0);
        /* The first whole page of this segment's corners that is ours alone. */
        w->released = (const char *)(((uintptr_t)k + 4095) & ~(uintptr_t)4095);
        const uint32_t *sz = (const uint32_t *)ch->sizes.data + seg->first_elem;
        uint64_t f = b->seg_face_base[w->keys[si].seg] + e;
        for (; e < eend; e++, f++) {
            uint32_t n = sz[e];
            if (!poly_reserve(&w->poly, n)) {
                w->st = VT_ERR_NOMEM;
                return NULL;
            }
            float face_n[3];
            bool have_face_n = false;
            uint64_t nv0 = w->nv; /* to take back the vertices of an element that is dropped */
            float fmin[3] = {INFINITY, INFINITY, INFINITY},
                  fmax[3] = {-INFINITY, -INFINITY, -INFINITY};
            for (uint32_t j = 0; j < n; j++) {
                const struct vt_corner *c = &k[j];
                uint32_t pi = c->v - 1;
                uint32_t cp = b->canon[pi];
                w->poly.idx[j] = pi;
                const float *pp = b->pos + 3 * (size_t)pi;
                memcpy(vtx, pp, 12);
                for (int a = 0; a < 3; a++) {
                    fmin[a] = pp[a] < fmin[a] ? pp[a] : fmin[a];
                    fmax[a] = pp[a] > fmax[a] ? pp[a] : fmax[a];
                }
                if (has_n) {
                    float nn[3];
                    if (c->vn)
                        memcpy(nn, b->nrm + 3 * (size_t)(c->vn - 1), 12); /* unit already */
                    else if (b->nc.active)
                        computed_normal(b, f, kbase + (uint64_t)(c - k0), cp, nn);
                    else
                        nn[0] = nn[1] = nn[2] = 0;
                    if (nn[0] == 0 && nn[1] == 0 && nn[2] == 0) {
                        /* A zero or broken normal in the file: use the face's. */
                        if (!have_face_n) {
                            for (uint32_t q = 0; q < n; q++)
                                w->poly.idx[q] = k[q].v - 1;
                            vt_polygon_normal(b->pos, w->poly.idx, n, face_n);
                            normalise3(face_n);
                            if (face_n[0] == 0 && face_n[1] == 0 && face_n[2] == 0)
                                face_n[2] = 1.0f;
                            have_face_n = true;
                        }
                        memcpy(nn, face_n, 12);
                    }
                    memcpy(vtx + L->normal_offset, nn, 12);
                }
                if (has_uv) {
                    float t[2] = {0, 0};
                    if (c->vt) {
                        const float *uv = b->uv + 2 * (size_t)(c->vt - 1);
                        t[0] = uv[0];
                        t[1] = 1.0f - uv[1]; /* OBJ's v runs up, glTF's down */
                    }
                    memcpy(vtx + L->texcoord_offset, t, 8);
                }
                if (L->color_offset >= 0) {
                    float cc[3];
                    memcpy(cc, b->col + 3 * (size_t)pi, 12);
                    for (int a = 0; a < 3; a++)
                        cc[a] = cc[a] < 0 ? 0 : cc[a] > 1 ? 1 : cc[a];
                    memcpy(vtx + L->color_offset, cc, 12);
                }
                w->poly.vid[j] = dedup(w, vtx, cp, &nomem);
                if (VT_UNLIKELY(nomem)) {
                    w->st = VT_ERR_NOMEM;
                    return NULL;
                }
            }
            uint64_t oi0 = oi;
            if (kind == VT_ELEM_FACE) {
                uint32_t t = vt_triangulate(b->pos, w->poly.idx, n, w->poly.tris, &w->tri);
                if (t == UINT32_MAX) {
                    w->st = VT_ERR_NOMEM;
                    return NULL;
                }
                if (VT_UNLIKELY(w->tri.over_budget)) {
                    w->fanned++;
                    w->tri.over_budget = false;
                }
                uint32_t kept = 0;
                for (uint32_t q = 0; q < t; q++) {
                    uint32_t i0 = w->poly.vid[w->poly.tris[3 * q]];
                    uint32_t i1 = w->poly.vid[w->poly.tris[3 * q + 1]];
                    uint32_t i2 = w->poly.vid[w->poly.tris[3 * q + 2]];
                    if (i0 == i1 || i1 == i2 || i0 == i2)
                        continue;
                    out[oi++] = i0;
                    out[oi++] = i1;
                    out[oi++] = i2;
                    kept++;
                }
                if (kept == 0)
                    w->degenerate++;
            } else if (kind == VT_ELEM_LINE) {
                for (uint32_t j = 0; j + 1 < n; j++) {
                    if (w->poly.vid[j] == w->poly.vid[j + 1])
                        continue;
                    out[oi++] = w->poly.vid[j];
                    out[oi++] = w->poly.vid[j + 1];
                }
            } else {
                for (uint32_t j = 0; j < n; j++)
                    out[oi++] = w->poly.vid[j];
            }
            if (oi == oi0) {
                /* Nothing drawn: its new vertices (the last ones made, each at the head of
                 * its chain) go too, and it does not count towards the bounding box. */
                for (uint64_t id = w->nv; id-- > nv0;)
                    undo_vertex(w, (uint32_t)id);
                w->chain.size = w->vpos.size = nv0 * sizeof(uint32_t);
                w->nv = nv0;
            } else {
                for (int a = 0; a < 3; a++) {
                    w->min[a] = fmin[a] < w->min[a] ? fmin[a] : w->min[a];
                    w->max[a] = fmax[a] > w->max[a] ? fmax[a] : w->max[a];
                }
            }
            k += n;
            w->corners_done += n;
            if (b->consume && (const char *)k >= w->released + (2u << 20)) {
                /* This model's only primitive has read these corners for good: give their
                 * pages back while the vertex and index buffers grow. Only whole pages past
                 * this worker's first corner: the page it starts in may hold the other's. */
                const char *to = (const char *)((uintptr_t)k & ~(uintptr_t)4095);
                madvise((void *)w->released, (size_t)(to - w->released), MADV_DONTNEED);
                w->released = to;
            }
            if (VT_UNLIKELY(w->corners_done >= next_report)) {
                /* The other worker's share is about as far along. */
                uint64_t done = b->corners_done + w->corners_done * (b->split ? 2 : 1);
                next_report = w->corners_done + (1u << 20);
                if (b->opts->progress(b->opts->progress_user, done, b->corners_total)) {
                    w->st = VT_ERR_CANCELLED;
                    atomic_store(&b->cancel, 1);
                }
            }
            if (VT_UNLIKELY(atomic_load_explicit(&b->cancel, memory_order_relaxed))) {
                w->st = VT_ERR_CANCELLED;
                return NULL;
            }
        }
    }
    w->ni = oi;
    return NULL;
}

/* Per element: primitives it makes at most. */
static inline uint64_t elem_prims(uint8_t kind, uint32_t n)
{
    return kind == VT_ELEM_FACE ? n - 2 : kind == VT_ELEM_LINE ? n - 1 : n;
}

static inline uint64_t prims_indices(uint8_t kind, uint64_t prims)
{
    return kind == VT_ELEM_FACE ? prims * 3 : kind == VT_ELEM_LINE ? prims * 2 : prims;
}

/* Merges worker B's vertices into A's (p->vbuf) and appends B's remapped indices. */
static bool merge_workers(struct worker *A, struct worker *B, struct vt_primitive *p)
{
    uint32_t stride = A->L->stride;
    uint32_t *remap = malloc((B->nv ? B->nv : 1) * sizeof *remap);
    if (!remap)
        return false;
    const uint32_t *bpos = B->vpos.data;
    bool nomem = false;
    uintptr_t released = 0;
    for (uint64_t i = 0; i < B->nv; i++) {
        /* dedup() copies into A->vout + A->nv * stride, which never lies past B's vertex i. */
        const uint8_t *v = B->vout + i * stride;
        uint8_t tmp[64];
        memcpy(tmp, v, stride);
        remap[i] = dedup(A, tmp, bpos[i], &nomem);
        if (nomem) {
            free(remap);
            return false;
        }
        if (p->vbuf.mapped && (i & 0xffff) == 0xffff) {
            /* Pages of B's copy already moved, and not yet reached by the merged vertices,
             * hold nothing: give them back as we go, so that merging costs no extra memory. */
            uintptr_t from = ((uintptr_t)(A->vout + A->nv * stride) + 4095) & ~(uintptr_t)4095;
            uintptr_t to = (uintptr_t)(B->vout + (i + 1) * stride) & ~(uintptr_t)4095;
            if (from < released)
                from = released;
            if (to > from + (1u << 20)) {
                madvise((void *)from, to - from, MADV_DONTNEED);
                released = to;
            }
        }
    }
    uint32_t *dst = A->iout + A->ni;
    for (uint64_t i = 0; i < B->ni; i++)
        dst[i] = remap[B->iout[i]];
    A->ni += B->ni;
    free(remap);
    for (int a = 0; a < 3; a++) {
        A->min[a] = B->min[a] < A->min[a] ? B->min[a] : A->min[a];
        A->max[a] = B->max[a] > A->max[a] ? B->max[a] : A->max[a];
    }
    A->degenerate += B->degenerate;
    A->fanned += B->fanned;
    /* Give back the pages of B's copy beyond the merged vertices. */
    uintptr_t from = ((uintptr_t)(A->vout + A->nv * stride) + 4095) & ~(uintptr_t)4095;
    if (from < released)
        from = released;
    uintptr_t to = (uintptr_t)(B->vout + B->nv * stride) & ~(uintptr_t)4095;
    if (p->vbuf.mapped && to > from)
        madvise((void *)from, to - from, MADV_DONTNEED);
    return true;
}

static enum vt_status build_primitive(struct build *b, struct vt_primitive *p,
                                      const struct prim_key *keys, size_t nkeys,
                                      struct vt_error *err)
{
    const struct vt_obj *obj = b->obj;
    uint8_t kind = keys[0].kind;
    bool has_uv = false;
    uint64_t corners = 0, prims = 0;
    for (size_t i = 0; i < nkeys; i++) {
        const struct vt_segment *s = &obj->segments[keys[i].seg];
        has_uv |= s->corners_without_vt < s->corner_count;
        corners += s->corner_count;
        prims += s->prims;
    }
    has_uv &= obj->texcoord_count > 0;
    struct vt_attr_layout *L = &p->layout;
    L->stride = 12;
    L->normal_offset = L->texcoord_offset = L->color_offset = -1;
    if (kind == VT_ELEM_FACE) {
        L->normal_offset = (int32_t)L->stride;
        L->stride += 12;
    }
    if (has_uv) {
        L->texcoord_offset = (int32_t)L->stride;
        L->stride += 8;
    }
    if (obj->has_colors) {
        L->color_offset = (int32_t)L->stride;
        L->stride += 12;
    }
    p->mode = kind == VT_ELEM_FACE ? 4 : kind == VT_ELEM_LINE ? 1 : 0;
    if (!vt_vec_reserve(&p->vbuf, corners * L->stride) ||
        !vt_vec_reserve(&p->ibuf, prims_indices(kind, prims) * sizeof(uint32_t)))
        return vt_fail_nomem(err);

    struct worker w[2];
    memset(w, 0, sizeof w);
    for (int i = 0; i < 2; i++) {
        w[i].b = b;
        w[i].L = L;
        w[i].kind = kind;
        w[i].keys = keys;
    }
    struct worker *A = &w[0], *B = &w[1];
    A->s0 = 0;
    A->s1 = nkeys - 1;
    A->e1 = obj->segments[keys[nkeys - 1].seg].elem_count;
    A->head = b->head;
    A->clen = b->clen;
    A->vout = p->vbuf.data;
    A->iout = p->ibuf.data;
    A->report = true;
    b->split = false;

    /* Big primitives: split at the element where half the corners are done. */
    if (b->threads > 1 && corners >= (1u << 18)) {
        size_t np = obj->position_count ? obj->position_count : 1;
        if (!b->head2)
            b->head2 = calloc(np, sizeof *b->head2);
        if (!b->clen2)
            b->clen2 = calloc(np, 1);
        if (b->head2 && b->clen2) {
            uint64_t half = corners / 2, seen = 0, prims_a = 0;
            bool found = false;
            for (size_t si = 0; si < nkeys && !found; si++) {
                const struct vt_segment *seg = &obj->segments[keys[si].seg];
                const uint32_t *sz =
                    (const uint32_t *)obj->chunks[seg->chunk].sizes.data + seg->first_elem;
                uint64_t kc = 0;
                for (uint64_t e = 0; e < seg->elem_count; e++) {
                    if (seen >= half && (si > 0 || e > 0)) {
                        A->s1 = si;
                        A->e1 = e;
                        B->s0 = si;
                        B->e0 = e;
                        B->k0 = kc;
                        found = true;
                        break;
                    }
                    seen += sz[e];
                    kc += sz[e];
                    prims_a += elem_prims(kind, sz[e]);
                }
            }
            if (found) {
                B->s1 = nkeys - 1;
                B->e1 = obj->segments[keys[nkeys - 1].seg].elem_count;
                B->head = b->head2;
                B->clen = b->clen2;
                B->vout = (uint8_t *)p->vbuf.data + seen * L->stride;
                B->iout = (uint32_t *)p->ibuf.data + prims_indices(kind, prims_a);
                b->split = true;
            }
        }
    }
    uint64_t share[2] = {b->split ? corners / 2 + 1 : corners, corners};
    enum vt_status st = VT_OK;
    for (int i = 0; i < (b->split ? 2 : 1); i++) {
        if (!vt_vec_reserve(&w[i].chain, share[i] * sizeof(uint32_t)) ||
            !vt_vec_reserve(&w[i].vpos, share[i] * sizeof(uint32_t)))
            st = VT_ERR_NOMEM;
    }
    if (st == VT_OK) {
        pthread_t tid;
        bool threaded = b->split && pthread_create(&tid, NULL, worker_run, B) == 0;
        worker_run(A);
        if (threaded)
            pthread_join(tid, NULL);
        else if (b->split)
            worker_run(B);
        st = A->st != VT_OK ? A->st : B->st;
    }
    if (st == VT_OK && b->split && !merge_workers(A, B, p))
        st = VT_ERR_NOMEM;
    /* Reset the chain heads the workers touched. */
    for (int i = 0; i < 2; i++) {
        const uint32_t *vp = w[i].vpos.data;
        for (uint64_t v = 0; v < w[i].vpos.size / sizeof(uint32_t); v++) {
            w[i].head[vp[v]] = 0;
            w[i].clen[vp[v]] = 0;
        }
    }
    if (st == VT_OK && kind == VT_ELEM_FACE) { /* for node_closed() */
        p->vpos = A->vpos;
        memset(&A->vpos, 0, sizeof A->vpos);
    }
    b->degenerate += A->degenerate;
    b->fanned += A->fanned;
    b->corners_done += corners;
    memcpy(p->min, A->min, sizeof p->min);
    memcpy(p->max, A->max, sizeof p->max);
    p->vertex_count = A->nv;
    p->vbuf.size = A->nv * L->stride;
    uint64_t oi = A->ni;
    worker_free(&w[0]);
    worker_free(&w[1]);
    if (st == VT_ERR_NOMEM)
        return vt_fail_nomem(err);
    if (st == VT_ERR_CANCELLED)
        return vt_fail(err, VT_ERR_CANCELLED, obj->name, 0, 0, "cancelled");

    p->index_count = oi;
    p->list_count = oi;
    p->index_size = 4; /* until node_done packs them */
    p->ibuf.size = oi * sizeof(uint32_t);
    return VT_OK;
}

/* 16-bit indices wherever they fit, which halves their bytes: up to 65,535 vertices (index
 * 65,535 would restart primitives in WebGL 2) as they are; beyond, in windows, runs of
 * elements that use at most 65,535 consecutive vertices, each written as a glTF primitive of
 * its own over the same vertex buffer (windows overlap; no vertex is copied). Vertices are
 * numbered in order of first use, so a mesh's elements mostly reach back a little way: the
 * 2M-triangle torus makes 16 windows. An element spanning more, or windows averaging under
 * 4,096 vertices, keep 32-bit indices (as does running out of memory: still right). */
static void pack_indices(struct vt_primitive *p)
{
    uint32_t *out = p->ibuf.data;
    uint16_t *o16 = p->ibuf.data;
    uint64_t n = p->index_count;
    if (p->vertex_count <= 65535) {
        for (uint64_t i = 0; i < n; i++)
            o16[i] = (uint16_t)out[i];
        p->index_size = 2;
        p->ibuf.size = n * 2;
        return;
    }
    uint32_t k = p->mode == 4 ? 3 : p->mode == 1 ? 2 : 1;
    size_t limit = 16 + p->vertex_count / 4096, nw = 0;
    struct vt_window *w = malloc(limit * sizeof *w);
    if (!w)
        return;
    uint32_t lo = UINT32_MAX, hi = 0;
    uint64_t start = 0;
    for (uint64_t e = 0; e + k <= n; e += k) {
        uint32_t emin = out[e], emax = out[e];
        for (uint32_t j = 1; j < k; j++) {
            emin = out[e + j] < emin ? out[e + j] : emin;
            emax = out[e + j] > emax ? out[e + j] : emax;
        }
        uint32_t nlo = emin < lo ? emin : lo, nhi = emax > hi ? emax : hi;
        if (emax - emin > 65534 || (nhi - nlo > 65534 && nw + 1 == limit)) {
            free(w);
            return;
        }
        if (nhi - nlo > 65534) {
            w[nw++] = (struct vt_window){lo, hi - lo + 1, start, e - start, {0}, {0}, p->mode};
            start = e;
            nlo = emin;
            nhi = emax;
        }
        lo = nlo;
        hi = nhi;
    }
    w[nw++] = (struct vt_window){lo, hi - lo + 1, start, n - start, {0}, {0}, p->mode};
    for (size_t i = 0; i < nw; i++) {
        const uint8_t *v = (const uint8_t *)p->vbuf.data + (size_t)w[i].first_vertex * p->layout.stride;
        memcpy(w[i].min, v, 12);
        memcpy(w[i].max, v, 12);
        for (uint32_t j = 1; j < w[i].vertex_count; j++) {
            float x[3];
            memcpy(x, v + (size_t)j * p->layout.stride, 12);
            for (int a = 0; a < 3; a++) {
                w[i].min[a] = x[a] < w[i].min[a] ? x[a] : w[i].min[a];
                w[i].max[a] = x[a] > w[i].max[a] ? x[a] : w[i].max[a];
            }
        }
        /* In place: the 16-bit index i is written at or before the 32-bit one it came from. */
        for (uint64_t j = w[i].first_index; j < w[i].first_index + w[i].index_count; j++)
            o16[j] = (uint16_t)(out[j] - w[i].first_vertex);
    }
    p->windows = w;
    p->window_count = (uint32_t)nw;
    p->index_size = 2;
    p->ibuf.size = n * 2;
}


static inline uint64_t edge_hash(uint32_t from, uint32_t to, uint64_t seed)
{
    uint64_t z = (((uint64_t)from << 32) | to) + seed; /* splitmix64's finaliser */
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* A triangle primitive that still has its canonical positions (see node_done). */
static bool has_positions(const struct vt_primitive *p)
{
    return p->mode == 4 && p->vpos.size == p->vertex_count * sizeof(uint32_t);
}

/* Union-find over canonical positions in par (parent + 1; 0: a root). */
static uint32_t part_of(uint32_t *par, uint32_t x)
{
    uint32_t r = x;
    while (par[r])
        r = par[r] - 1;
    while (par[x] && par[x] - 1 != r) {
        uint32_t next = par[x] - 1;
        par[x] = r + 1;
        x = next;
    }
    return r;
}

/* Whether the triangles of prims[0..n) (one node's; its lines and points aside) form closed
 * surfaces wound consistently, facing out: every edge, by canonical position, is used as often
 * in one direction as in the other, and every connected part encloses a positive volume (an
 * inside-out part among outward ones would otherwise pass on the sum). Then no back face can
 * be seen from outside, and culling them changes nothing but the cost. The edges are not
 * stored: the multiset of edges equals that of the reversed edges exactly when, for two
 * independent 64-bit hashes h, the sum of h(u, v) - h(v, u) over the edges is zero (wrong by
 * chance with odds about 2^-128, and then it costs a visible back face, nothing more). Its
 * scratch, per canonical position, b->head (the merge table, zero between primitives) for the
 * parts and b->volume for their volumes, is left all zero again. false also when memory runs
 * short (double-sided is always right). */
static bool node_closed(struct build *b, const struct vt_primitive *prims, uint32_t n)
{
    uint32_t *par = b->head;
    uint64_t s1 = 0, s2 = 0, tris = 0;
    bool have_origin = false, ok = true;
    float origin[3] = {0, 0, 0};
    for (uint32_t i = 0; i < n; i++) {
        const struct vt_primitive *p = &prims[i];
        if (p->mode != 4)
            continue;
        if (!has_positions(p)) {
            ok = false; /* cannot tell */
            continue;
        }
        const uint32_t *vp = p->vpos.data, *ix = p->ibuf.data;
        if (!have_origin && p->vertex_count) {
            memcpy(origin, p->vbuf.data, 12); /* volumes about a point of the part: precision */
            have_origin = true;
        }
        for (uint64_t k = 0; k + 2 < p->index_count; k += 3) {
            for (int e = 0; e < 3; e++) {
                uint32_t from = vp[ix[k + e]], to = vp[ix[k + (e + 1) % 3]];
                s1 += edge_hash(from, to, 0) - edge_hash(to, from, 0);
                s2 += edge_hash(from, to, 0x9e3779b97f4a7c15ull) -
                      edge_hash(to, from, 0x9e3779b97f4a7c15ull);
                uint32_t ra = part_of(par, from), rb = part_of(par, to);
                if (ra != rb)
                    par[ra] = rb + 1;
            }
            tris++;
        }
    }
    ok = ok && tris > 0 && s1 == 0 && s2 == 0;
    /* Six times each part's signed volume (the divergence theorem), at its root. */
    if (ok && !b->volume)
        b->volume = calloc(b->obj->position_count ? b->obj->position_count : 1, sizeof *b->volume);
    double *volume = b->volume;
    ok = ok && volume;
    for (uint32_t i = 0; ok && i < n; i++) {
        const struct vt_primitive *p = &prims[i];
        if (p->mode != 4)
            continue;
        const uint32_t *vp = p->vpos.data, *ix = p->ibuf.data;
        const uint8_t *v = p->vbuf.data;
        for (uint64_t k = 0; k + 2 < p->index_count; k += 3) {
            double x[3][3];
            for (int e = 0; e < 3; e++) {
                float f[3];
                memcpy(f, v + (size_t)ix[k + e] * p->layout.stride, 12);
                for (int a = 0; a < 3; a++)
                    x[e][a] = (double)f[a] - origin[a];
            }
            volume[part_of(par, vp[ix[k]])] +=
                x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1]) +
                x[0][1] * (x[1][2] * x[2][0] - x[1][0] * x[2][2]) +
                x[0][2] * (x[1][0] * x[2][1] - x[1][1] * x[2][0]);
        }
    }
    for (uint32_t i = 0; ok && i < n; i++) { /* every part outward */
        const struct vt_primitive *p = &prims[i];
        for (uint64_t k = 0; ok && has_positions(p) && k < p->vertex_count; k++)
            ok = volume[part_of(par, ((const uint32_t *)p->vpos.data)[k])] > 0;
    }
    for (uint32_t i = 0; i < n; i++) { /* the scratch cleared: roots are among the positions */
        const struct vt_primitive *p = &prims[i];
        for (uint64_t k = 0; has_positions(p) && k < p->vertex_count; k++) {
            uint32_t cp = ((const uint32_t *)p->vpos.data)[k];
            par[cp] = 0;
            if (volume)
                volume[cp] = 0;
        }
    }
    return ok;
}

/* Big triangle runs become triangle strips where that is a quarter shorter at least
 * (meshoptimizer's stripify, strips joined by degenerate triangles, each triangle's winding
 * kept): a third of the list's indices where faces follow each other across shared edges, as
 * rows of quads exported in order do (the 2M-triangle torus: 6M indices to 2M, its buffer
 * 44 MB to 36), and no more work for a GPU. How well it does depends on the face order: the
 * vertex cache optimisation that would make any order strip well costs more than the whole
 * conversion here (0.46 s for 2M triangles), so faces stay in the file's order, and lists
 * where strips would not pay. Small runs stay lists, which renderers can batch (mesh.vert).
 * Only 16-bit runs; each run's indices are rewritten in place, in order, so they only move
 * down. Running out of memory leaves lists, which are as right. */
#define STRIP_MIN_INDICES 65536

static void strip_triangles(struct vt_primitive *p)
{
    if (p->mode != 4 || p->index_size != 2 || p->index_count < STRIP_MIN_INDICES)
        return;
    if (!p->windows) {
        p->windows = malloc(sizeof *p->windows);
        if (!p->windows)
            return;
        *p->windows = vt_prim_run(p, 0);
        p->window_count = 1;
    }
    uint16_t *ix = p->ibuf.data;
    uint64_t at = 0, most = 0;
    for (uint32_t i = 0; i < p->window_count; i++)
        most = p->windows[i].index_count > most ? p->windows[i].index_count : most;
    unsigned int *in = malloc(most * sizeof *in);
    unsigned int *out = malloc(meshopt_stripifyBound(most) * sizeof *out);
    for (uint32_t i = 0; i < p->window_count; i++) {
        struct vt_window *w = &p->windows[i];
        size_t n = w->index_count, len = n;
        if (in && out && n >= STRIP_MIN_INDICES / 4) {
            for (size_t k = 0; k < n; k++)
                in[k] = ix[w->first_index + k];
            len = meshopt_stripify(out, in, n, w->vertex_count, 0);
        }
        if (len * 4 <= n * 3) { /* a quarter shorter at least, else not worth a change */
            for (size_t k = 0; k < len; k++)
                ix[at + k] = (uint16_t)out[k];
            w->mode = 5;
            w->index_count = len;
        } else {
            memmove(ix + at, ix + w->first_index, n * sizeof *ix);
        }
        w->first_index = at;
        at += w->index_count;
    }
    free(in);
    free(out);
    p->index_count = at;
    p->ibuf.size = at * sizeof *ix;
}

/* A node's primitives are all built: whether its triangles are closed (the positions they
 * were made from are no longer needed then), and their indices packed. */
static void node_done(struct build *b, struct vt_model *model, const struct vt_node *nd)
{
    struct vt_primitive *prims = model->prims + nd->first_primitive;
    uint32_t n = nd->primitive_count;
    bool closed = n > 0 && node_closed(b, prims, n);
    for (uint32_t i = 0; i < n; i++) {
        prims[i].closed = closed && prims[i].mode == 4;
        vt_vec_free(&prims[i].vpos);
        pack_indices(&prims[i]);
        strip_triangles(&prims[i]);
    }
}

enum vt_status vt_mesh_build(struct vt_model *model, const struct vt_obj *obj,
                             const uint32_t *material_map, const struct vt_convert_options *opts,
                             struct vt_error *err)
{
    struct build b;
    memset(&b, 0, sizeof b);
    b.obj = obj;
    b.pos = obj->positions.data;
    b.uv = obj->texcoords.data;
    b.nrm = obj->normals.data;
    b.col = obj->has_colors ? obj->colors.data : NULL;
    enum vt_status st = VT_OK;
    struct prim_key *keys = NULL;

    b.seg_face_base = malloc((obj->segment_count + 1) * sizeof *b.seg_face_base);
    b.chunk_base = malloc((obj->chunk_count + 1) * sizeof *b.chunk_base);
    if (b.chunk_base) {
        for (uint32_t i = 0; i < obj->chunk_count; i++) {
            b.chunk_base[i] = b.all_corners;
            b.all_corners += obj->chunks[i].corners.size / sizeof(struct vt_corner);
        }
    }
    if (!b.seg_face_base || !b.chunk_base) {
        st = vt_fail_nomem(err);
        goto done;
    }
    uint64_t faces = 0;
    bool need_normals = false;
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        b.seg_face_base[s] = faces;
        if (seg->kind == VT_ELEM_FACE) {
            faces += seg->elem_count;
            need_normals |= seg->corners_without_vn > 0;
        }
    }
    b.opts = opts;
    for (size_t s = 0; s < obj->segment_count; s++)
        b.corners_total += obj->segments[s].corner_count;
    if (opts && opts->threads)
        b.threads = opts->threads;
    else {
        long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
        b.threads = ncpu > 0 ? (unsigned)ncpu : 1;
    }
    if ((st = fold_positions(&b, err)) != VT_OK)
        goto done;
    if (need_normals && (st = prepare_normals(&b, opts, faces, err)) != VT_OK)
        goto done;
    b.head = calloc(obj->position_count ? obj->position_count : 1, sizeof *b.head);
    b.clen = calloc(obj->position_count ? obj->position_count : 1, 1);
    keys = malloc((obj->segment_count ? obj->segment_count : 1) * sizeof *keys);
    if (!b.head || !b.clen || !keys) {
        st = vt_fail_nomem(err);
        goto done;
    }
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        uint32_t m = seg->material == UINT32_MAX ? UINT32_MAX : material_map[seg->material];
        keys[s] = (struct prim_key){seg->node, m, seg->kind, (uint32_t)s};
    }
    qsort(keys, obj->segment_count, sizeof *keys, key_cmp);

    /* Count primitives and nodes. */
    size_t nprim = 0;
    for (size_t i = 0; i < obj->segment_count; i++) {
        if (i == 0 || keys[i].node != keys[i - 1].node ||
            keys[i].material != keys[i - 1].material || keys[i].kind != keys[i - 1].kind)
            nprim++;
    }
    /* A single primitive reads every corner exactly once, so their pages can be given back
     * as it goes (large scans and meshes: the memory peak is here). */
    b.consume = nprim == 1;
    for (uint32_t i = 0; i < obj->chunk_count; i++)
        b.consume &= obj->chunks[i].corners.mapped;
    model->prims = calloc(nprim ? nprim : 1, sizeof *model->prims);
    model->nodes = calloc(obj->nodes.count ? obj->nodes.count : 1, sizeof *model->nodes);
    if (!model->prims || !model->nodes) {
        st = vt_fail_nomem(err);
        goto done;
    }
    for (uint32_t i = 0; i < obj->nodes.count; i++) {
        model->nodes[i].name = vt_strndup(obj->nodes.names[i], strlen(obj->nodes.names[i]));
        if (!model->nodes[i].name) {
            st = vt_fail_nomem(err);
            goto done;
        }
    }
    model->node_count = obj->nodes.count;
    uint32_t default_material = model->material_count - 1; /* the model adds it last */
    for (size_t i = 0; i < obj->segment_count;) {
        size_t j = i + 1;
        while (j < obj->segment_count && keys[j].node == keys[i].node &&
               keys[j].material == keys[i].material && keys[j].kind == keys[i].kind)
            j++;
        struct vt_primitive *p = &model->prims[model->prim_count];
        p->material = keys[i].material == UINT32_MAX ? default_material : keys[i].material;
        if ((st = build_primitive(&b, p, keys + i, j - i, err)) != VT_OK) {
            vt_vec_free(&p->vbuf); /* not counted in prim_count yet: ours to free */
            vt_vec_free(&p->ibuf);
            goto done;
        }
        if (p->index_count == 0) {
            /* Everything in it was degenerate. */
            vt_vec_free(&p->vbuf);
            vt_vec_free(&p->ibuf);
            vt_vec_free(&p->vpos);
            memset(p, 0, sizeof *p);
        } else {
            struct vt_node *nd = &model->nodes[keys[i].node];
            if (nd->primitive_count == 0)
                nd->first_primitive = model->prim_count;
            nd->primitive_count++;
            model->prim_count++;
        }
        if (j == obj->segment_count || keys[j].node != keys[i].node)
            node_done(&b, model, &model->nodes[keys[i].node]);
        i = j;
    }
    model->stats.degenerate_faces = b.degenerate;
    if (b.fanned)
        vt_warn(&model->warnings, VT_WARN_TRIANGULATION, obj->name, 0, 0,
                "%llu polygon%s too costly to ear-clip (hundreds of thousands of corners, many "
                "reflex) %s fan-triangulated instead; concave parts may overlap",
                (unsigned long long)b.fanned, b.fanned == 1 ? "" : "s",
                b.fanned == 1 ? "was" : "were");

done:
    free(keys);
    free(b.canon);
    free(b.seg_face_base);
    free(b.nc.face_n);
    free(b.nc.face_sg);
    free(b.nc.inc_off);
    free(b.nc.inc_face);
    free(b.nc.slot);
    free(b.nc.corner_cl);
    free(b.chunk_base);
    free(b.nc.inc_w);
    free(b.nc.inc_cl);
    free(b.nc.cl_base);
    free(b.nc.cl_n);
    free(b.head);
    free(b.volume);
    free(b.head2);
    free(b.clen);
    free(b.clen2);
    poly_free(&b.poly);
    return st;
}
