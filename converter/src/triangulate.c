/* Polygon triangulation.
 *
 * Browser loaders fan every polygon from its first vertex, which folds concave polygons over
 * themselves. Here a polygon is projected onto its best-fit plane (the Newell normal's
 * dominant axis) and, unless it is convex, ear-clipped. Work is O(n) for convex polygons and
 * O(n * r) for concave ones (r reflex vertices); memory is a scratch buffer reused across
 * polygons, never a stack array sized by the input. */
#include "internal.h"

#include <math.h>
#include <stdlib.h>

void vt_polygon_normal(const float *pos, const uint32_t *idx, uint32_t n, float out[3])
{
    double nx = 0, ny = 0, nz = 0;
    const float *a = pos + 3 * (size_t)idx[n - 1];
    for (uint32_t i = 0; i < n; i++) {
        const float *b = pos + 3 * (size_t)idx[i];
        nx += ((double)a[1] - b[1]) * ((double)a[2] + b[2]);
        ny += ((double)a[2] - b[2]) * ((double)a[0] + b[0]);
        nz += ((double)a[0] - b[0]) * ((double)a[1] + b[1]);
        a = b;
    }
    /* A self-intersecting polygon (a bow-tie quad) can have no net area though its parts
     * have some: then take the normal of its largest fan triangle. */
    double len2 = nx * nx + ny * ny + nz * nz;
    double edges2 = 0; /* sum of squared edge lengths: the polygon's scale, squared */
    if (n > 3) {
        const float *e0 = pos + 3 * (size_t)idx[n - 1];
        for (uint32_t i = 0; i < n; i++) {
            const float *e1 = pos + 3 * (size_t)idx[i];
            double dx = (double)e1[0] - e0[0], dy = (double)e1[1] - e0[1],
                   dz = (double)e1[2] - e0[2];
            edges2 += dx * dx + dy * dy + dz * dz;
            e0 = e1;
        }
    }
    if (n > 3 && len2 <= 1e-12 * edges2 * edges2) {
        double len = sqrt(len2);
        const float *o = pos + 3 * (size_t)idx[0];
        double best = 0, sum = 0, bx = 0, by = 0, bz = 0;
        for (uint32_t i = 1; i + 1 < n; i++) {
            const float *p = pos + 3 * (size_t)idx[i], *q = pos + 3 * (size_t)idx[i + 1];
            double ux = (double)p[0] - o[0], uy = (double)p[1] - o[1], uz = (double)p[2] - o[2];
            double vx = (double)q[0] - o[0], vy = (double)q[1] - o[1], vz = (double)q[2] - o[2];
            double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
            double l = sqrt(cx * cx + cy * cy + cz * cz);
            sum += l;
            if (l > best) {
                best = l;
                bx = cx;
                by = cy;
                bz = cz;
            }
        }
        if (len <= 1e-6 * sum) {
            nx = bx;
            ny = by;
            nz = bz;
        }
    }
    /* Positions near FLT_MAX give an area past it: keep the direction, which is what every
     * caller needs, within float range. */
    double m = fmax(fabs(nx), fmax(fabs(ny), fabs(nz)));
    if (m > 1e30) {
        nx /= m;
        ny /= m;
        nz /= m;
    }
    out[0] = (float)nx;
    out[1] = (float)ny;
    out[2] = (float)nz;
}

static bool scratch_reserve(struct vt_tri_scratch *s, uint32_t n)
{
    if (n <= s->cap)
        return true;
    uint32_t cap = s->cap ? s->cap : 64;
    while (cap < n)
        cap *= 2;
    float *xy = realloc(s->xy, (size_t)cap * 2 * sizeof *xy);
    if (xy)
        s->xy = xy;
    uint32_t *next = realloc(s->next, (size_t)cap * sizeof *next);
    if (next)
        s->next = next;
    uint32_t *prev = realloc(s->prev, (size_t)cap * sizeof *prev);
    if (prev)
        s->prev = prev;
    uint8_t *reflex = realloc(s->reflex, cap);
    if (reflex)
        s->reflex = reflex;
    uint32_t *rl = realloc(s->rl, (size_t)cap * 2 * sizeof *rl);
    if (rl)
        s->rl = rl;
    if (!xy || !next || !prev || !reflex || !rl)
        return false;
    s->cap = cap;
    return true;
}

void vt_tri_scratch_free(struct vt_tri_scratch *s)
{
    free(s->xy);
    free(s->next);
    free(s->prev);
    free(s->reflex);
    free(s->rl);
    s->rl = NULL;
    s->xy = NULL;
    s->next = s->prev = NULL;
    s->reflex = NULL;
    s->cap = 0;
}

static inline double cross2(const float *xy, uint32_t a, uint32_t b, uint32_t c)
{
    double ax = xy[2 * a], ay = xy[2 * a + 1];
    return ((double)xy[2 * b] - ax) * ((double)xy[2 * c + 1] - ay) -
           ((double)xy[2 * b + 1] - ay) * ((double)xy[2 * c] - ax);
}

static bool same_point(const float *xy, uint32_t a, uint32_t b)
{
    return xy[2 * a] == xy[2 * b] && xy[2 * a + 1] == xy[2 * b + 1];
}

/* Is p inside or on triangle abc (counter-clockwise)? */
static bool in_triangle(const float *xy, uint32_t a, uint32_t b, uint32_t c, uint32_t p)
{
    return cross2(xy, a, b, p) >= 0 && cross2(xy, b, c, p) >= 0 && cross2(xy, c, a, p) >= 0;
}

uint32_t vt_triangulate(const float *pos, const uint32_t *idx, uint32_t n, uint32_t *tris,
                        struct vt_tri_scratch *s)
{
    if (n < 3)
        return 0;
    float nrm[3];
    vt_polygon_normal(pos, idx, n, nrm);
    float ax = fabsf(nrm[0]), ay = fabsf(nrm[1]), az = fabsf(nrm[2]);
    if (!(ax + ay + az > 0) || !isfinite(ax + ay + az))
        return 0; /* zero area: degenerate */
    if (n == 3) {
        tris[0] = 0;
        tris[1] = 1;
        tris[2] = 2;
        return 1;
    }
    if (n == 4) {
        /* Most polygons are quads: decide with the corners' turn signs in 3D. */
        double c[4];
        int neg = 0, reflex = 0;
        for (uint32_t i = 0; i < 4; i++) {
            const float *p0 = pos + 3 * (size_t)idx[(i + 3) & 3], *p1 = pos + 3 * (size_t)idx[i],
                        *p2 = pos + 3 * (size_t)idx[(i + 1) & 3];
            double ux = (double)p1[0] - p0[0], uy = (double)p1[1] - p0[1],
                   uz = (double)p1[2] - p0[2];
            double vx = (double)p2[0] - p1[0], vy = (double)p2[1] - p1[1],
                   vz = (double)p2[2] - p1[2];
            c[i] = (uy * vz - uz * vy) * nrm[0] + (uz * vx - ux * vz) * nrm[1] +
                   (ux * vy - uy * vx) * nrm[2];
            if (c[i] < 0) {
                neg++;
                reflex = (int)i;
            }
        }
        if (neg <= 1) {
            uint32_t r = (uint32_t)reflex; /* split at the reflex corner, if any */
            uint32_t t = 0;
            if (c[(r + 1) & 3] != 0) {
                tris[0] = r;
                tris[1] = (r + 1) & 3;
                tris[2] = (r + 2) & 3;
                t++;
            }
            if (c[(r + 3) & 3] != 0) {
                tris[3 * t] = r;
                tris[3 * t + 1] = (r + 2) & 3;
                tris[3 * t + 2] = (r + 3) & 3;
                t++;
            }
            return t;
        }
    }
    if (!scratch_reserve(s, n))
        return UINT32_MAX;
    /* Drop the dominant axis; keep the winding counter-clockwise in 2D. */
    int u, v;
    bool flip;
    if (az >= ax && az >= ay) {
        u = 0;
        v = 1;
        flip = nrm[2] < 0;
    } else if (ax >= ay) {
        u = 1;
        v = 2;
        flip = nrm[0] < 0;
    } else {
        u = 2;
        v = 0;
        flip = nrm[1] < 0;
    }
    float *xy = s->xy;
    for (uint32_t i = 0; i < n; i++) {
        const float *p = pos + 3 * (size_t)idx[i];
        xy[2 * i] = p[u];
        xy[2 * i + 1] = flip ? -p[v] : p[v];
    }

    /* Convex (no reflex corner): fan. */
    bool convex = true;
    for (uint32_t i = 0; i < n && convex; i++) {
        uint32_t a = i ? i - 1 : n - 1, c = i + 1 < n ? i + 1 : 0;
        if (cross2(xy, a, i, c) < 0)
            convex = false;
    }
    uint32_t t = 0;
    if (convex) {
        for (uint32_t i = 1; i + 1 < n; i++) {
            if (cross2(xy, 0, i, i + 1) == 0)
                continue; /* collinear corner: no area */
            tris[3 * t] = 0;
            tris[3 * t + 1] = i;
            tris[3 * t + 2] = i + 1;
            t++;
        }
        return t;
    }

    uint32_t *next = s->next, *prev = s->prev, *rl = s->rl;
    uint8_t *reflex = s->reflex; /* bit 0: reflex now; bit 1: in the list rl */
    for (uint32_t i = 0; i < n; i++) {
        next[i] = i + 1 < n ? i + 1 : 0;
        prev[i] = i ? i - 1 : n - 1;
    }
    /* Only reflex corners can lie inside an ear: test against those alone. */
    uint32_t nr = 0;
    for (uint32_t i = 0; i < n; i++) {
        reflex[i] = cross2(xy, prev[i], i, next[i]) < 0;
        if (reflex[i]) {
            reflex[i] |= 2;
            rl[nr++] = i;
        }
    }
    /* Hostile polygons (a million near-collinear corners) must not take hours: past this many
     * tests the rest is fanned, and the caller is told. */
    uint64_t budget = 100000000, tests = 0;

    uint32_t remaining = n, cur = 0, misses = 0;
    while (remaining > 3) {
        uint32_t a = prev[cur], c = next[cur];
        bool ear = !(reflex[cur] & 1);
        if (ear) {
            for (uint32_t q = 0; q < nr; q++) {
                uint32_t k = rl[q];
                if (!(reflex[k] & 1) || k == a || k == cur || k == c)
                    continue;
                tests++;
                if (!same_point(xy, k, a) && !same_point(xy, k, cur) && !same_point(xy, k, c) &&
                    in_triangle(xy, a, cur, c, k)) {
                    ear = false;
                    break;
                }
            }
        }
        if (VT_UNLIKELY(tests > budget)) {
            s->over_budget = true;
            break;
        }
        /* A polygon that crosses itself may have no ear left: clip anyway so that the loop
         * ends; the output then covers the polygon as well as it can be. */
        if (ear || misses > remaining) {
            if (cross2(xy, a, cur, c) != 0) {
                tris[3 * t] = a;
                tris[3 * t + 1] = cur;
                tris[3 * t + 2] = c;
                t++;
            }
            next[a] = c;
            prev[c] = a;
            reflex[cur] = 0;
            remaining--;
            uint32_t nb[2] = {a, c};
            for (int q = 0; q < 2; q++) {
                uint32_t x = nb[q];
                bool r = cross2(xy, prev[x], x, next[x]) < 0;
                reflex[x] = (uint8_t)((reflex[x] & 2) | r);
                if (r && !(reflex[x] & 2)) {
                    /* Only a self-crossing polygon turns a corner reflex again. */
                    reflex[x] |= 2;
                    rl[nr++] = x;
                }
            }
            cur = a;
            misses = 0;
            if (nr > 64 && (remaining & 1023) == 0) {
                /* Drop the corners that are no longer reflex from the list. */
                uint32_t w = 0;
                for (uint32_t q = 0; q < nr; q++) {
                    if (reflex[rl[q]] & 1)
                        rl[w++] = rl[q];
                    else
                        reflex[rl[q]] &= 1;
                }
                nr = w;
            }
        } else {
            cur = c;
            misses++;
        }
    }
    if (remaining > 3) {
        /* Over budget: fan what is left. */
        uint32_t o = cur;
        for (uint32_t y = next[o]; next[y] != o; y = next[y]) {
            if (cross2(xy, o, y, next[y]) == 0)
                continue;
            tris[3 * t] = o;
            tris[3 * t + 1] = y;
            tris[3 * t + 2] = next[y];
            t++;
        }
        return t;
    }
    uint32_t a = prev[cur], c = next[cur];
    if (cross2(xy, a, cur, c) != 0) {
        tris[3 * t] = a;
        tris[3 * t + 1] = cur;
        tris[3 * t + 2] = c;
        t++;
    }
    return t;
}
