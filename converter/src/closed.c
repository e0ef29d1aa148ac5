/* Closed surfaces: whether a node's triangles enclose volumes, wound consistently and facing
 * out, so that no back face can be seen from outside and its materials need not be
 * double-sided (vt_primitive.closed). */
#include "mesh.h"

#include <stdlib.h>
#include <string.h>

static inline uint64_t edge_hash(uint32_t from, uint32_t to, uint64_t seed)
{
    uint64_t z = (((uint64_t)from << 32) | to) + seed; /* splitmix64's finaliser */
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* A triangle primitive that still has its canonical positions (see node_done in mesh.c). */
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
bool vt_node_closed(struct vt_build *b, const struct vt_primitive *prims, uint32_t n)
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
            volume[part_of(par, vp[ix[k]])] += x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1]) +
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
