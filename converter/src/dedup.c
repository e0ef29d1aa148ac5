/* Vertices: every corner becomes an interleaved vertex (position, normal, texcoord, colour),
 * and identical vertices are merged through a chain per position, so the lookup touches one
 * small array instead of a hash of the whole vertex. Positions with identical values are first
 * folded onto one index (vt_fold_positions), which lets duplicates that an exporter wrote twice
 * merge, and lets smoothing see through such seams. A primitive is built by one worker, or by
 * two on threads when it is big; the second's vertices are then merged into the first's. The
 * elements are triangulated here as their vertices are made. */
#include "mesh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

enum vt_status vt_fold_positions(struct vt_build *b, struct vt_error *err)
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

/* One thread's share of a primitive: a run of its elements, with its own merge table. Two
 * workers split a big primitive in halves; the second's vertices are then merged into the
 * first's, which gives exactly the vertices and indices one worker would have made. */
struct worker {
    struct vt_build *b;
    const struct vt_attr_layout *L;
    uint8_t kind;
    const struct vt_prim_key *keys;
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
    struct vt_poly_scratch poly;
    float min[3], max[3];
    uint64_t degenerate, corners_done, fanned;
    bool report;          /* runs on the calling thread: may call the progress callback */
    const char *released; /* with b->consume: corners before this were given back */
    enum vt_status st;
};

static void worker_free(struct worker *w)
{
    vt_vec_destroy(&w->chain);
    vt_vec_destroy(&w->vpos);
    free(w->hslots);
    vt_tri_scratch_destroy(&w->tri);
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

/* The vertices of one element (n corners at k; face f, its first corner cg0 by global
 * index), made in vtx and merged: their ids into poly.vid, their positions into poly.idx, and
 * the element's bounding box into fmin and fmax. */
static inline enum vt_status element_vertices(struct worker *w, const struct vt_corner *k,
                                              uint32_t n, uint64_t f, uint64_t cg0, uint8_t *vtx,
                                              float fmin[3], float fmax[3])
{
    const struct vt_build *b = w->b;
    const struct vt_attr_layout *L = w->L;
    const bool has_n = L->normal_offset >= 0, has_uv = L->texcoord_offset >= 0;
    float face_n[3];
    bool have_face_n = false, nomem = false;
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
                vt_computed_normal(&b->nc, f, cg0 + j, cp, nn);
            else
                nn[0] = nn[1] = nn[2] = 0;
            if (nn[0] == 0 && nn[1] == 0 && nn[2] == 0) {
                /* A zero or broken normal in the file: use the face's. */
                if (!have_face_n) {
                    for (uint32_t q = 0; q < n; q++)
                        w->poly.idx[q] = k[q].v - 1;
                    vt_polygon_normal(b->pos, w->poly.idx, n, face_n);
                    vt_normalise3(face_n);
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
        if (VT_UNLIKELY(nomem))
            return VT_ERR_NOMEM;
    }
    return VT_OK;
}

/* The element's primitives (its vertices in poly.vid) appended to iout at *oi: triangles,
 * line segments or points, each dropped where two of its corners are one vertex. */
static inline enum vt_status element_indices(struct worker *w, uint32_t n, uint64_t *oi)
{
    uint32_t *out = w->iout;
    const uint32_t *vid = w->poly.vid;
    if (w->kind == VT_ELEM_FACE) {
        uint32_t t = vt_triangulate(w->b->pos, w->poly.idx, n, w->poly.tris, &w->tri);
        if (t == UINT32_MAX)
            return VT_ERR_NOMEM;
        if (VT_UNLIKELY(w->tri.over_budget)) {
            w->fanned++;
            w->tri.over_budget = false;
        }
        uint32_t kept = 0;
        for (uint32_t q = 0; q < t; q++) {
            uint32_t i0 = vid[w->poly.tris[3 * q]];
            uint32_t i1 = vid[w->poly.tris[3 * q + 1]];
            uint32_t i2 = vid[w->poly.tris[3 * q + 2]];
            if (i0 == i1 || i1 == i2 || i0 == i2)
                continue;
            out[(*oi)++] = i0;
            out[(*oi)++] = i1;
            out[(*oi)++] = i2;
            kept++;
        }
        if (kept == 0)
            w->degenerate++;
    } else if (w->kind == VT_ELEM_LINE) {
        for (uint32_t j = 0; j + 1 < n; j++) {
            if (vid[j] == vid[j + 1])
                continue;
            out[(*oi)++] = vid[j];
            out[(*oi)++] = vid[j + 1];
        }
    } else {
        for (uint32_t j = 0; j < n; j++)
            out[(*oi)++] = vid[j];
    }
    return VT_OK;
}

/* An element is done: one that drew nothing takes back its new vertices (the last ones made,
 * from nv0 on, each at the head of its chain) and does not count towards the bounding box. */
static inline void element_done(struct worker *w, bool drawn, uint64_t nv0, const float fmin[3],
                                const float fmax[3])
{
    if (!drawn) {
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
}

/* With b->consume, this model's only primitive has read the corners before k for good: give
 * their pages back while the vertex and index buffers grow. Only whole pages past this
 * worker's first corner: the page it starts in may hold the other's. */
static inline void release_corners(struct worker *w, const struct vt_corner *k)
{
    if (w->b->consume && (const char *)k >= w->released + (2u << 20)) {
        const char *to = (const char *)((uintptr_t)k & ~(uintptr_t)4095);
        madvise((void *)w->released, (size_t)(to - w->released), MADV_DONTNEED);
        w->released = to;
    }
}

/* Reports progress when due (only the worker on the calling thread has next_report below
 * UINT64_MAX); VT_ERR_CANCELLED once the callback or the other worker cancelled. */
static inline enum vt_status check_progress(struct worker *w, uint64_t *next_report)
{
    struct vt_build *b = w->b;
    if (VT_UNLIKELY(w->corners_done >= *next_report)) {
        /* The other worker's share is about as far along. */
        uint64_t done = b->corners_done + w->corners_done * (b->split ? 2 : 1);
        *next_report = w->corners_done + (1u << 20);
        if (b->opts->progress(b->opts->progress_user, done, b->corners_total))
            atomic_store(&b->cancel, 1);
    }
    if (VT_UNLIKELY(atomic_load_explicit(&b->cancel, memory_order_relaxed)))
        return VT_ERR_CANCELLED;
    return VT_OK;
}

/* One worker's run of elements: keys[s0] element e0 to keys[s1] element e1. */
static void *worker_run(void *arg)
{
    struct worker *w = arg;
    const struct vt_build *b = w->b;
    const struct vt_obj *obj = b->obj;
    uint64_t oi = 0;
    uint8_t vtx[64];
    memset(vtx, 0, sizeof vtx);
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
            if (!vt_poly_reserve(&w->poly, n)) {
                w->st = VT_ERR_NOMEM;
                return NULL;
            }
            uint64_t nv0 = w->nv; /* to take back the vertices of an element that is dropped */
            float fmin[3] = {INFINITY, INFINITY, INFINITY},
                  fmax[3] = {-INFINITY, -INFINITY, -INFINITY};
            uint64_t oi0 = oi;
            enum vt_status st =
                element_vertices(w, k, n, f, kbase + (uint64_t)(k - k0), vtx, fmin, fmax);
            if (st == VT_OK)
                st = element_indices(w, n, &oi);
            if (st != VT_OK) {
                w->st = st;
                return NULL;
            }
            element_done(w, oi != oi0, nv0, fmin, fmax);
            k += n;
            w->corners_done += n;
            release_corners(w, k);
            if ((st = check_progress(w, &next_report)) != VT_OK) {
                w->st = st;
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

/* The vertex layout of a primitive of this kind: a normal for triangles, texture coordinates
 * if a corner has some, colours if a position has one. */
static void choose_layout(struct vt_attr_layout *L, const struct vt_obj *obj, uint8_t kind,
                          bool has_uv)
{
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
}

/* Big primitives: B takes over from A at the element where half the corners are done, with
 * its own merge table, writing its vertices and indices where A's can end at the most. Sets
 * b->split when it does. */
static void split_in_halves(struct vt_build *b, struct vt_primitive *p, struct worker *A,
                            struct worker *B, size_t nkeys, uint64_t corners)
{
    const struct vt_obj *obj = b->obj;
    const struct vt_prim_key *keys = A->keys;
    size_t np = obj->position_count ? obj->position_count : 1;
    if (!b->head2)
        b->head2 = calloc(np, sizeof *b->head2);
    if (!b->clen2)
        b->clen2 = calloc(np, 1);
    if (!b->head2 || !b->clen2)
        return;
    uint64_t half = corners / 2, seen = 0, prims_a = 0;
    bool found = false;
    for (size_t si = 0; si < nkeys && !found; si++) {
        const struct vt_segment *seg = &obj->segments[keys[si].seg];
        const uint32_t *sz = (const uint32_t *)obj->chunks[seg->chunk].sizes.data + seg->first_elem;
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
            prims_a += elem_prims(A->kind, sz[e]);
        }
    }
    if (found) {
        B->s1 = nkeys - 1;
        B->e1 = obj->segments[keys[nkeys - 1].seg].elem_count;
        B->head = b->head2;
        B->clen = b->clen2;
        B->vout = (uint8_t *)p->vbuf.data + seen * A->L->stride;
        B->iout = (uint32_t *)p->ibuf.data + prims_indices(A->kind, prims_a);
        b->split = true;
    }
}

/* Runs the workers (B on a second thread when split) and merges B's share into A's. */
static enum vt_status run_workers(struct vt_build *b, struct vt_primitive *p, struct worker w[2],
                                  uint64_t corners)
{
    struct worker *A = &w[0], *B = &w[1];
    uint64_t share[2] = {b->split ? corners / 2 + 1 : corners, corners};
    enum vt_status st = VT_OK;
    for (int i = 0; i < (b->split ? 2 : 1); i++) {
        if (!vt_vec_reserve(&w[i].chain, share[i] * sizeof(uint32_t)) ||
            !vt_vec_reserve(&w[i].vpos, share[i] * sizeof(uint32_t)))
            st = VT_ERR_NOMEM;
    }
    if (st != VT_OK)
        return st;
    vt_run_pair(worker_run, A, b->split ? B : NULL);
    st = A->st != VT_OK ? A->st : B->st;
    if (st == VT_OK && b->split && !merge_workers(A, B, p))
        st = VT_ERR_NOMEM;
    return st;
}

enum vt_status vt_build_primitive(struct vt_build *b, struct vt_primitive *p,
                                  const struct vt_prim_key *keys, size_t nkeys,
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
    choose_layout(L, obj, kind, has_uv);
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
    struct worker *A = &w[0];
    A->s0 = 0;
    A->s1 = nkeys - 1;
    A->e1 = obj->segments[keys[nkeys - 1].seg].elem_count;
    A->head = b->head;
    A->clen = b->clen;
    A->vout = p->vbuf.data;
    A->iout = p->ibuf.data;
    A->report = true;
    b->split = false;
    if (b->threads > 1 && corners >= (1u << 18))
        split_in_halves(b, p, A, &w[1], nkeys, corners);
    enum vt_status st = run_workers(b, p, w, corners);
    /* Reset the chain heads the workers touched. */
    for (int i = 0; i < 2; i++) {
        const uint32_t *vp = w[i].vpos.data;
        for (uint64_t v = 0; v < w[i].vpos.size / sizeof(uint32_t); v++) {
            w[i].head[vp[v]] = 0;
            w[i].clen[vp[v]] = 0;
        }
    }
    if (st == VT_OK && kind == VT_ELEM_FACE) { /* for vt_node_closed() */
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
