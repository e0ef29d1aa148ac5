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

void vt_tri_scratch_destroy(struct vt_tri_scratch *s)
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

/* A quad, decided with the corners' turn signs in 3D about the polygon normal nrm: with at
 * most one reflex corner it is split there (or anywhere) into up to two triangles, *t of them,
 * and true is returned; false for a bow-tie, which goes to the general case. */
static inline bool split_quad(const float *pos, const uint32_t *idx, const float nrm[3],
                              uint32_t *tris, uint32_t *t)
{
    double c[4];
    int neg = 0, reflex = 0;
    for (uint32_t i = 0; i < 4; i++) {
        const float *p0 = pos + 3 * (size_t)idx[(i + 3) & 3], *p1 = pos + 3 * (size_t)idx[i],
                    *p2 = pos + 3 * (size_t)idx[(i + 1) & 3];
        double ux = (double)p1[0] - p0[0], uy = (double)p1[1] - p0[1], uz = (double)p1[2] - p0[2];
        double vx = (double)p2[0] - p1[0], vy = (double)p2[1] - p1[1], vz = (double)p2[2] - p1[2];
        c[i] = (uy * vz - uz * vy) * nrm[0] + (uz * vx - ux * vz) * nrm[1] +
               (ux * vy - uy * vx) * nrm[2];
        if (c[i] < 0) {
            neg++;
            reflex = (int)i;
        }
    }
    if (neg > 1)
        return false;
    uint32_t r = (uint32_t)reflex; /* split at the reflex corner, if any */
    *t = 0;
    if (c[(r + 1) & 3] != 0) {
        tris[0] = r;
        tris[1] = (r + 1) & 3;
        tris[2] = (r + 2) & 3;
        (*t)++;
    }
    if (c[(r + 3) & 3] != 0) {
        tris[3 * *t] = r;
        tris[3 * *t + 1] = (r + 2) & 3;
        tris[3 * *t + 2] = (r + 3) & 3;
        (*t)++;
    }
    return true;
}

/* The polygon into xy, 2D: the normal's dominant axis dropped, the winding kept
 * counter-clockwise. */
static void project(const float *pos, const uint32_t *idx, uint32_t n, const float nrm[3],
                    float *xy)
{
    float ax = fabsf(nrm[0]), ay = fabsf(nrm[1]), az = fabsf(nrm[2]);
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
    for (uint32_t i = 0; i < n; i++) {
        const float *p = pos + 3 * (size_t)idx[i];
        xy[2 * i] = p[u];
        xy[2 * i + 1] = flip ? -p[v] : p[v];
    }
}

/* Whether no corner of the projected polygon is reflex. */
static bool is_convex(const float *xy, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        uint32_t a = i ? i - 1 : n - 1, c = i + 1 < n ? i + 1 : 0;
        if (cross2(xy, a, i, c) < 0)
            return false;
    }
    return true;
}

/* A convex polygon fanned from corner 0; collinear corners make no triangle. */
static uint32_t fan_convex(const float *xy, uint32_t n, uint32_t *tris)
{
    uint32_t t = 0;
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

/* Appends triangle (a, b, c) to tris at *t unless it has no area. */
static inline void emit(const float *xy, uint32_t a, uint32_t b, uint32_t c, uint32_t *tris,
                        uint32_t *t)
{
    if (cross2(xy, a, b, c) != 0) {
        tris[3 * *t] = a;
        tris[3 * *t + 1] = b;
        tris[3 * *t + 2] = c;
        (*t)++;
    }
}

/* The ear-clipping state: the remaining polygon as a ring (next, prev), its reflex corners
 * (reflex: bit 0 reflex now, bit 1 in the list rl of nr). */
struct ring {
    const float *xy;
    uint32_t *next, *prev, *rl;
    uint8_t *reflex;
    uint32_t nr;
};

/* Whether the ear at cur (between a and c) holds no reflex corner; each test counted. */
static bool is_ear(const struct ring *g, uint32_t a, uint32_t cur, uint32_t c, uint64_t *tests)
{
    const float *xy = g->xy;
    if (g->reflex[cur] & 1)
        return false;
    for (uint32_t q = 0; q < g->nr; q++) {
        uint32_t k = g->rl[q];
        if (!(g->reflex[k] & 1) || k == a || k == cur || k == c)
            continue;
        (*tests)++;
        if (!same_point(xy, k, a) && !same_point(xy, k, cur) && !same_point(xy, k, c) &&
            in_triangle(xy, a, cur, c, k))
            return false;
    }
    return true;
}

/* Cuts corner cur (between a and c) off the ring; a and c may turn reflex again (only in a
 * self-crossing polygon) or stop being so. */
static void clip(struct ring *g, uint32_t a, uint32_t cur, uint32_t c, uint32_t remaining)
{
    const float *xy = g->xy;
    g->next[a] = c;
    g->prev[c] = a;
    g->reflex[cur] = 0;
    uint32_t nb[2] = {a, c};
    for (int q = 0; q < 2; q++) {
        uint32_t x = nb[q];
        bool r = cross2(xy, g->prev[x], x, g->next[x]) < 0;
        g->reflex[x] = (uint8_t)((g->reflex[x] & 2) | r);
        if (r && !(g->reflex[x] & 2)) {
            /* Only a self-crossing polygon turns a corner reflex again. */
            g->reflex[x] |= 2;
            g->rl[g->nr++] = x;
        }
    }
    if (g->nr > 64 && (remaining & 1023) == 0) {
        /* Drop the corners that are no longer reflex from the list. */
        uint32_t w = 0;
        for (uint32_t q = 0; q < g->nr; q++) {
            if (g->reflex[g->rl[q]] & 1)
                g->rl[w++] = g->rl[q];
            else
                g->reflex[g->rl[q]] &= 1;
        }
        g->nr = w;
    }
}

/* Ear-clips the projected polygon (s->xy) of n corners into tris; returns the triangles. */
static uint32_t ear_clip(uint32_t n, uint32_t *tris, struct vt_tri_scratch *s)
{
    struct ring g = {s->xy, s->next, s->prev, s->rl, s->reflex, 0};
    const float *xy = g.xy;
    for (uint32_t i = 0; i < n; i++) {
        g.next[i] = i + 1 < n ? i + 1 : 0;
        g.prev[i] = i ? i - 1 : n - 1;
    }
    /* Only reflex corners can lie inside an ear: test against those alone. */
    for (uint32_t i = 0; i < n; i++) {
        g.reflex[i] = cross2(xy, g.prev[i], i, g.next[i]) < 0;
        if (g.reflex[i]) {
            g.reflex[i] |= 2;
            g.rl[g.nr++] = i;
        }
    }
    /* Hostile polygons (a million near-collinear corners) must not take hours: past this many
     * tests the rest is fanned, and the caller is told. */
    uint64_t budget = 100000000, tests = 0;

    uint32_t remaining = n, cur = 0, misses = 0, t = 0;
    while (remaining > 3) {
        uint32_t a = g.prev[cur], c = g.next[cur];
        bool ear = is_ear(&g, a, cur, c, &tests);
        if (VT_UNLIKELY(tests > budget)) {
            s->over_budget = true;
            break;
        }
        /* A polygon that crosses itself may have no ear left: clip anyway so that the loop
         * ends; the output then covers the polygon as well as it can be. */
        if (ear || misses > remaining) {
            emit(xy, a, cur, c, tris, &t);
            remaining--;
            clip(&g, a, cur, c, remaining);
            cur = a;
            misses = 0;
        } else {
            cur = c;
            misses++;
        }
    }
    if (remaining > 3) {
        /* Over budget: fan what is left. */
        uint32_t o = cur;
        for (uint32_t y = g.next[o]; g.next[y] != o; y = g.next[y])
            emit(xy, o, y, g.next[y], tris, &t);
        return t;
    }
    emit(xy, g.prev[cur], cur, g.next[cur], tris, &t);
    return t;
}

uint32_t vt_triangulate(const float *pos, const uint32_t *idx, uint32_t n, uint32_t *tris,
                        struct vt_tri_scratch *s)
{
    if (n < 3)
        return 0;
    float nrm[3];
    vt_polygon_normal(pos, idx, n, nrm);
    float sum = fabsf(nrm[0]) + fabsf(nrm[1]) + fabsf(nrm[2]);
    if (!(sum > 0) || !isfinite(sum))
        return 0; /* zero area: degenerate */
    if (n == 3) {
        tris[0] = 0;
        tris[1] = 1;
        tris[2] = 2;
        return 1;
    }
    uint32_t t;
    /* Most polygons are quads. */
    if (n == 4 && split_quad(pos, idx, nrm, tris, &t))
        return t;
    if (!scratch_reserve(s, n))
        return UINT32_MAX;
    project(pos, idx, n, nrm, s->xy);
    if (is_convex(s->xy, n))
        return fan_convex(s->xy, n, tris);
    return ear_clip(n, tris, s);
}
