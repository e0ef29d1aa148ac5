/* Computed normals: a face normal per polygon and, unless shading is flat, one normal per
 * cluster of faces that smooth together at a position (by smoothing group when the file has
 * `s` statements, else by the crease angle), each face's share weighted by its corner angle.
 * Positions are clustered independently, half of them on a second thread for big meshes.
 * The corners then find their normal through vt_computed_normal (mesh.h). */
#include "mesh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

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
    struct vt_normals *nc;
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
        vt_normalise3(v);
        if (v[0] == 0 && v[1] == 0 && v[2] == 0)
            v[2] = 1.0f;
    }
    memcpy(j->n + 3 * j->count, v, 12);
    j->count++;
    return true;
}

static bool cluster_big(struct cluster_job *job, uint32_t o, uint32_t d)
{
    struct vt_normals *nc = job->nc;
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
    struct vt_normals *nc = job->nc;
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
            vt_normalise3(sum);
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

/* The shading rule from the options and the file, and room for the face normals. */
static enum vt_status normals_setup(struct vt_build *b, const struct vt_convert_options *opts,
                                    uint64_t faces, struct vt_error *err)
{
    struct vt_normals *nc = &b->nc;
    double crease = opts && opts->crease_angle_deg != 0 ? opts->crease_angle_deg : 60.0;
    nc->active = true;
    nc->by_group = b->obj->has_smoothing;
    nc->flat = !nc->by_group && crease < 0;
    nc->cos_crease = (float)cos(crease * M_PI / 180.0);
    if (crease >= 180.0)
        nc->cos_crease = -2.0f;
    nc->face_n = malloc((faces ? faces : 1) * 3 * sizeof(float));
    if (nc->by_group)
        nc->face_sg = malloc((faces ? faces : 1) * sizeof(uint32_t));
    if (!nc->face_n || (nc->by_group && !nc->face_sg))
        return vt_fail_nomem(err);
    if (!nc->flat) {
        nc->inc_off = calloc(b->obj->position_count + 1, sizeof *nc->inc_off);
        if (!nc->inc_off)
            return vt_fail_nomem(err);
    }
    return VT_OK;
}

/* What a pass over the faces does with one: face f of segment seg, its corners k[0..n), the
 * first of them cg by global index. false stops the pass. */
typedef bool face_fn(struct vt_build *b, const struct vt_segment *seg, uint64_t f, uint64_t cg,
                     const struct vt_corner *k, uint32_t n, void *ctx);

/* Calls fn for every face, in file order; false if one of the calls was. Inline, so that each
 * pass gets its own loop around its own body. */
static inline bool each_face(struct vt_build *b, face_fn *fn, void *ctx)
{
    const struct vt_obj *obj = b->obj;
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        if (seg->kind != VT_ELEM_FACE)
            continue;
        const struct vt_obj_chunk *ch = &obj->chunks[seg->chunk];
        const struct vt_corner *k = (const struct vt_corner *)ch->corners.data + seg->first_corner;
        const uint32_t *sz = (const uint32_t *)ch->sizes.data + seg->first_elem;
        uint64_t f = b->seg_face_base[s];
        uint64_t cg = b->chunk_base[seg->chunk] + seg->first_corner;
        for (uint64_t e = 0; e < seg->elem_count; e++, f++) {
            uint32_t n = sz[e];
            if (!fn(b, seg, f, cg, k, n, ctx))
                return false;
            k += n;
            cg += n;
        }
    }
    return true;
}

/* Pass 1, per face: its normal and, unless flat, its corners counted at their positions (into
 * inc_off, shifted by one for the prefix sum) and in all (ctx: uint64_t). false: no memory. */
static bool face_normal(struct vt_build *b, const struct vt_segment *seg, uint64_t f, uint64_t cg,
                        const struct vt_corner *k, uint32_t n, void *ctx)
{
    struct vt_normals *nc = &b->nc;
    if (!vt_poly_reserve(&b->poly, n))
        return false;
    for (uint32_t j = 0; j < n; j++)
        b->poly.idx[j] = k[j].v - 1;
    float *fn = nc->face_n + 3 * f;
    vt_polygon_normal(b->pos, b->poly.idx, n, fn);
    vt_normalise3(fn);
    if (nc->by_group)
        nc->face_sg[f] = seg->smooth;
    if (!nc->flat) {
        for (uint32_t j = 0; j < n; j++)
            nc->inc_off[b->canon[k[j].v - 1] + 1]++;
        *(uint64_t *)ctx += n;
    }
    return true;
}

/* Pass 2, per face: its corners listed at their positions (inc_face, from the next free place
 * at each, ctx: uint32_t per position), with the corner angles there (inc_w), and each
 * corner's incidence (slot). */
static bool face_incidences(struct vt_build *b, const struct vt_segment *seg, uint64_t f,
                            uint64_t cg, const struct vt_corner *k, uint32_t n, void *ctx)
{
    struct vt_normals *nc = &b->nc;
    uint32_t *fill = ctx;
    for (uint32_t j = 0; j < n; j++, cg++) {
        uint32_t cp = b->canon[k[j].v - 1];
        uint32_t at = fill[cp]++;
        nc->inc_face[at] = (uint32_t)f;
        nc->slot[cg] = at;
        nc->inc_w[at] = corner_angle(b->pos, k[j ? j - 1 : n - 1].v - 1, k[j].v - 1,
                                     k[j + 1 < n ? j + 1 : 0].v - 1);
    }
    return true;
}

/* Pass 2: the faces at each position (inc_face, from inc_off), each with its corner angle
 * there (inc_w), and each corner's incidence (slot). */
static enum vt_status list_incidences(struct vt_build *b, uint64_t total_corners,
                                      struct vt_error *err)
{
    struct vt_normals *nc = &b->nc;
    uint64_t np = b->obj->position_count;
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
    each_face(b, face_incidences, fill);
    free(fill);
    return VT_OK;
}

/* The clusters at every position (cl_base, inc_cl, cl_n). Positions are independent here:
 * two threads take half each. */
static enum vt_status cluster_positions(struct vt_build *b, uint64_t total_corners,
                                        struct vt_error *err)
{
    struct vt_normals *nc = &b->nc;
    uint64_t np = b->obj->position_count;
    nc->cl_base = malloc((np + 1) * sizeof *nc->cl_base);
    nc->inc_cl = malloc((total_corners ? total_corners : 1) * sizeof *nc->inc_cl);
    if (!nc->cl_base || !nc->inc_cl)
        return vt_fail_nomem(err);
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
    vt_run_pair(cluster_run, jobs[0].nomem ? NULL : &jobs[0],
                nj == 2 && !jobs[1].nomem ? &jobs[1] : NULL);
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
    return VT_OK;
}

/* Each corner's cluster (corner_cl), and the scratch of clustering given back. */
static void corner_clusters(struct vt_build *b)
{
    const struct vt_obj *obj = b->obj;
    struct vt_normals *nc = &b->nc;
    free(nc->inc_w);
    nc->inc_w = NULL;
    /* Written over the slot array as it is read (a uint16 at 2c lies at or before the uint32
     * at 4c): corners need no search for their normal. */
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
}

enum vt_status vt_normals_prepare(struct vt_build *b, const struct vt_convert_options *opts,
                                  uint64_t faces, struct vt_error *err)
{
    uint64_t total_corners = 0;
    enum vt_status st = normals_setup(b, opts, faces, err);
    if (st == VT_OK && !each_face(b, face_normal, &total_corners))
        st = vt_fail_nomem(err);
    if (st != VT_OK || b->nc.flat)
        return st; /* flat: each corner takes its face's normal */
    if (total_corners > UINT32_MAX)
        return vt_fail(err, VT_ERR_LIMIT, b->obj->name, 0, 0, "too many face corners");
    if ((st = list_incidences(b, total_corners, err)) != VT_OK ||
        (st = cluster_positions(b, total_corners, err)) != VT_OK)
        return st;
    corner_clusters(b);
    return VT_OK;
}

void vt_normals_destroy(struct vt_normals *nc)
{
    if (!nc)
        return;
    free(nc->face_n);
    free(nc->face_sg);
    free(nc->inc_off);
    free(nc->inc_face);
    free(nc->slot);
    free(nc->corner_cl);
    free(nc->inc_w);
    free(nc->inc_cl);
    free(nc->cl_base);
    free(nc->cl_n);
    memset(nc, 0, sizeof *nc);
}
