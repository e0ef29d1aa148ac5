/* The mesh build's shared state, private to the files that make primitives from a parsed OBJ:
 * mesh.c (the driver: primitives per node, material and kind), dedup.c (positions folded,
 * vertices made and merged, one or two workers per primitive), normals.c (computed normals),
 * indices.c (16-bit windows, triangle strips) and closed.c (closed surfaces). */
#ifndef VITRINE_MESH_H
#define VITRINE_MESH_H

#include "internal.h"

#include <math.h>
#include <stdatomic.h>
#include <string.h>

/* Per-polygon scratch: position indices, vertex ids, triangles. */
struct vt_poly_scratch {
    uint32_t *idx, *vid, *tris;
    size_t cap;
};

/* Room for n corners (the common case inline: it runs for every element). */
bool vt_poly_grow(struct vt_poly_scratch *ps, size_t n);
static inline bool vt_poly_reserve(struct vt_poly_scratch *ps, size_t n)
{
    return n <= ps->cap || vt_poly_grow(ps, n);
}
void vt_poly_destroy(struct vt_poly_scratch *ps);

struct vt_normals {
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

struct vt_build {
    const struct vt_obj *obj;
    const float *pos, *uv, *nrm, *col;
    uint32_t *canon; /* canonical position index per position (0-based) */
    uint64_t *seg_face_base;
    uint64_t *chunk_base; /* global index of each chunk's first corner */
    uint64_t all_corners;
    struct vt_normals nc;
    uint32_t *head; /* the first worker's merge table: per canonical position, vertex id + 1 */
    struct vt_poly_scratch poly; /* for vt_normals_prepare */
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
    double *volume;        /* vt_node_closed's per canonical position scratch, all zero between */
};

/* Segments that make one primitive sort together by this key. */
struct vt_prim_key {
    uint32_t node, material;
    uint8_t kind;
    uint32_t seg;
};

static inline void vt_normalise3(float v[3])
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

/* ---- dedup.c ---- */

/* Fills b->canon: positions with identical values (and colours) onto the first's index. */
enum vt_status vt_fold_positions(struct vt_build *b, struct vt_error *err);
/* Builds p from the segments keys[0..nkeys) (one node, material and kind). */
enum vt_status vt_build_primitive(struct vt_build *b, struct vt_primitive *p,
                                  const struct vt_prim_key *keys, size_t nkeys,
                                  struct vt_error *err);

/* ---- normals.c ---- */

/* Face normals and, unless everything is flat, the normal clusters at each position. */
enum vt_status vt_normals_prepare(struct vt_build *b, const struct vt_convert_options *opts,
                                  uint64_t faces, struct vt_error *err);
void vt_normals_destroy(struct vt_normals *nc);

/* The computed normal of face f's corner cg (global index) at canonical position cp. */
static inline void vt_computed_normal(const struct vt_normals *nc, uint64_t f, uint64_t cg,
                                      uint32_t cp, float out[3])
{
    if (nc->flat)
        memcpy(out, nc->face_n + 3 * f, 12);
    else
        memcpy(out, nc->cl_n + 3 * ((size_t)nc->cl_base[cp] + nc->corner_cl[cg]), 12);
    if (out[0] == 0 && out[1] == 0 && out[2] == 0)
        out[2] = 1.0f;
}

/* ---- indices.c ---- */

/* 16-bit indices where they fit, in windows past 65,535 vertices. */
void vt_pack_indices(struct vt_primitive *p);
/* Big 16-bit triangle runs as strips where that is a quarter shorter at least. */
void vt_strip_triangles(struct vt_primitive *p);

/* ---- closed.c ---- */

/* Whether one node's triangles form closed, consistently outward surfaces. */
bool vt_node_closed(struct vt_build *b, const struct vt_primitive *prims, uint32_t n);

#endif
