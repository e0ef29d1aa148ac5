/* Index buffers as they are written: 16-bit indices wherever they fit, in windows of at most
 * 65,535 consecutive vertices past that, and big triangle runs as strips. Both run once a
 * node's primitives are built (see node_done in mesh.c). */
#include "mesh.h"

#include <meshoptimizer.h>
#include <stdlib.h>
#include <string.h>

/* 16-bit indices wherever they fit, which halves their bytes: up to 65,535 vertices (index
 * 65,535 would restart primitives in WebGL 2) as they are; beyond, in windows, runs of
 * elements that use at most 65,535 consecutive vertices, each written as a glTF primitive of
 * its own over the same vertex buffer (windows overlap; no vertex is copied). Vertices are
 * numbered in order of first use, so a mesh's elements mostly reach back a little way: the
 * 2M-triangle torus makes 16 windows. An element spanning more, or windows averaging under
 * 4,096 vertices, keep 32-bit indices (as does running out of memory: still right). */
void vt_pack_indices(struct vt_primitive *p)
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
        const uint8_t *v =
            (const uint8_t *)p->vbuf.data + (size_t)w[i].first_vertex * p->layout.stride;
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

void vt_strip_triangles(struct vt_primitive *p)
{
    if (p->mode != 4 || p->index_size != 2 || p->index_count < STRIP_MIN_INDICES)
        return;
    if (!p->windows) {
        struct vt_window all = vt_prim_run(p, 0); /* before p->windows is set: as a list */
        p->windows = malloc(sizeof *p->windows);
        if (!p->windows)
            return;
        *p->windows = all;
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
