/* The primitives' shapes (vitrine.h, "Primitives"): each builder reads its parameters and
 * appends vertices (position, normal, uv: 8 floats) and triangles to one mesh. Winding is
 * counter-clockwise seen from outside (or from the side a flat shape faces); normals are unit
 * length and point out; round shapes are polygons inscribed in their circle, so a part never
 * pokes past the size it was given. */
#include "primitive_internal.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static bool reserve(struct vt_primitive_mesh *p, size_t more_v, size_t more_t)
{
    if (p->nv + more_v > p->max_v)
        return false;
    if (p->nv + more_v > p->cap_v) {
        size_t cap = (p->nv + more_v) * 2;
        float *v = realloc(p->v, cap * 8 * sizeof *v);
        if (!v)
            return false;
        p->v = v;
        p->cap_v = cap;
    }
    if (p->nt + more_t > p->cap_t) {
        size_t cap = (p->nt + more_t) * 2;
        uint32_t *ix = realloc(p->ix, cap * 3 * sizeof *ix);
        if (!ix)
            return false;
        p->ix = ix;
        p->cap_t = cap;
    }
    return true;
}

/* Callers reserve first. Returns the vertex's index. */
static uint32_t vertex(struct vt_primitive_mesh *p, double x, double y, double z, double nx,
                       double ny, double nz, double u, double v)
{
    float *o = p->v + p->nv * 8;
    o[0] = (float)x, o[1] = (float)y, o[2] = (float)z;
    o[3] = (float)nx, o[4] = (float)ny, o[5] = (float)nz;
    o[6] = (float)u, o[7] = (float)v;
    return (uint32_t)p->nv++;
}

static void tri(struct vt_primitive_mesh *p, uint32_t a, uint32_t b, uint32_t c)
{
    uint32_t *o = p->ix + p->nt * 3;
    o[0] = a, o[1] = b, o[2] = c;
    p->nt++;
}

static enum vt_status too_big(struct args *a)
{
    return vt_fail(a->err, VT_ERR_LIMIT, NULL, 0, 0, "%s: more than %zu vertices", a->p->type,
                   a->p->max_v);
}

/* A failed reserve of more_v vertices: over the limit, or out of memory. */
static enum vt_status not_reserved(struct args *a, size_t more_v)
{
    return a->p->nv + more_v > a->p->max_v ? too_big(a) : vt_fail_nomem(a->err);
}

enum vt_status vt_prim_build_box(struct args *a)
{
    double e[3];
    enum vt_status st;
    if ((st = vt_prim_number(a, "w", 1, 0, 1e9, true, &e[0])) ||
        (st = vt_prim_number(a, "h", 1, 0, 1e9, true, &e[1])) ||
        (st = vt_prim_number(a, "d", 1, 0, 1e9, true, &e[2])))
        return st;
    static const double faces[6][3][3] = {
        /* normal, u, v with u x v = normal */
        {{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}, {{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}},
        {{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}, {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}},
        {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}},  {{0, 0, -1}, {-1, 0, 0}, {0, 1, 0}},
    };
    if (!reserve(a->p, 24, 12))
        return not_reserved(a, 24);
    for (int f = 0; f < 6; f++) {
        const double *n = faces[f][0], *u = faces[f][1], *v = faces[f][2];
        uint32_t first = (uint32_t)a->p->nv;
        static const int corner[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        for (int c = 0; c < 4; c++) {
            double s = corner[c][0] * 2.0 - 1, t = corner[c][1] * 2.0 - 1, q[3];
            for (int i = 0; i < 3; i++)
                q[i] = (n[i] + s * u[i] + t * v[i]) * e[i] / 2;
            vertex(a->p, q[0], q[1], q[2], n[0], n[1], n[2], corner[c][0], 1 - corner[c][1]);
        }
        tri(a->p, first, first + 1, first + 2);
        tri(a->p, first, first + 2, first + 3);
    }
    return VT_OK;
}

/* A convex planar polygon of n corners (counter-clockwise about normal n), fanned from corner 0;
 * uv from the corners' given uvs. */
static void polygon(struct vt_primitive_mesh *p, const double (*q)[3], const double (*uv)[2], int n,
                    const double *nrm)
{
    uint32_t first = (uint32_t)p->nv;
    for (int i = 0; i < n; i++)
        vertex(p, q[i][0], q[i][1], q[i][2], nrm[0], nrm[1], nrm[2], uv[i][0], uv[i][1]);
    for (int i = 1; i + 1 < n; i++)
        tri(p, first, first + (uint32_t)i, first + (uint32_t)i + 1);
}

/* Newell's normal of n points, normalised; false when degenerate. */
static bool newell(const double (*q)[3], int n, double *out)
{
    double x = 0, y = 0, z = 0;
    for (int i = 0; i < n; i++) {
        const double *a = q[i], *b = q[(i + 1) % n];
        x += (a[1] - b[1]) * (a[2] + b[2]);
        y += (a[2] - b[2]) * (a[0] + b[0]);
        z += (a[0] - b[0]) * (a[1] + b[1]);
    }
    double l = sqrt(x * x + y * y + z * z);
    if (!(l > 1e-12))
        return false;
    out[0] = x / l, out[1] = y / l, out[2] = z / l;
    return true;
}

enum vt_status vt_prim_build_rectangle(struct args *a)
{
    double w, h;
    enum vt_status st;
    if ((st = vt_prim_number(a, "w", 1, 0, 1e9, true, &w)) ||
        (st = vt_prim_number(a, "h", 1, 0, 1e9, true, &h)))
        return st;
    const double q[4][3] = {
        {-w / 2, -h / 2, 0}, {w / 2, -h / 2, 0}, {w / 2, h / 2, 0}, {-w / 2, h / 2, 0}};
    const double uv[4][2] = {{0, 1}, {1, 1}, {1, 0}, {0, 0}}, n[3] = {0, 0, 1};
    if (!reserve(a->p, 4, 2))
        return not_reserved(a, 4);
    polygon(a->p, q, uv, 4, n);
    return VT_OK;
}

enum vt_status vt_prim_build_corners(struct args *a, int n)
{
    double flat[12], q[4][3], nrm[3];
    enum vt_status st = vt_prim_numbers(a, "p",
                                        n == 4 ? "-0.5,-0.5,0,0.5,-0.5,0,0.5,0.5,0,-0.5,0.5,0"
                                               : "-0.5,-0.5,0,0.5,-0.5,0,0,0.5,0",
                                        flat, n * 3);
    if (st)
        return st;
    for (int i = 0; i < n; i++)
        for (int k = 0; k < 3; k++)
            q[i][k] = flat[i * 3 + k];
    if (!newell((const double(*)[3])q, n, nrm))
        return vt_prim_bad(a, "the corners lie on a line or a point: no face to draw");
    static const double uv4[4][2] = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
    static const double uv3[3][2] = {{0, 1}, {1, 1}, {0.5, 0}};
    if (!reserve(a->p, 4, 2))
        return not_reserved(a, 4);
    polygon(a->p, (const double(*)[3])q, n == 4 ? uv4 : uv3, n, nrm);
    return VT_OK;
}

enum vt_status vt_prim_build_circle(struct args *a)
{
    double r;
    long n;
    enum vt_status st;
    if ((st = vt_prim_number(a, "r", 0.5, 0, 1e9, true, &r)) ||
        (st = vt_prim_integer(a, "segments", 32, 3, MAX_SEGMENTS, &n)))
        return st;
    if (!reserve(a->p, (size_t)n + 1, (size_t)n))
        return not_reserved(a, (size_t)n + 1);
    uint32_t c = vertex(a->p, 0, 0, 0, 0, 0, 1, 0.5, 0.5);
    for (long i = 0; i < n; i++) {
        double t = 2 * M_PI * (double)i / (double)n;
        vertex(a->p, r * cos(t), r * sin(t), 0, 0, 0, 1, 0.5 + 0.5 * cos(t), 0.5 - 0.5 * sin(t));
    }
    for (long i = 0; i < n; i++)
        tri(a->p, c, c + 1 + (uint32_t)i, c + 1 + (uint32_t)((i + 1) % n));
    return VT_OK;
}

enum vt_status vt_prim_build_cylinder(struct args *a)
{
    double r, h;
    long n, capped;
    enum vt_status st;
    if ((st = vt_prim_number(a, "r", 0.5, 0, 1e9, true, &r)) ||
        (st = vt_prim_number(a, "h", 1, 0, 1e9, true, &h)) ||
        (st = vt_prim_integer(a, "segments", 32, 3, MAX_SEGMENTS, &n)) ||
        (st = vt_prim_integer(a, "capped", 1, 0, 1, &capped)))
        return st;
    size_t nv = (size_t)(n + 1) * 2 + (capped ? (size_t)(n + 1) * 2 : 0);
    if (!reserve(a->p, nv, (size_t)n * (capped ? 4 : 2)))
        return not_reserved(a, nv);
    /* The side: a seam of duplicated vertices at angle 0 (+Z) for the texture's wrap. */
    uint32_t side = (uint32_t)a->p->nv;
    for (long i = 0; i <= n; i++) {
        double t = 2 * M_PI * (double)(i % n) / (double)n, s = sin(t), c = cos(t);
        double u = (double)i / (double)n;
        vertex(a->p, r * s, -h / 2, r * c, s, 0, c, u, 1);
        vertex(a->p, r * s, h / 2, r * c, s, 0, c, u, 0);
    }
    for (long i = 0; i < n; i++) {
        uint32_t b0 = side + (uint32_t)i * 2, t0 = b0 + 1, b1 = b0 + 2, t1 = b0 + 3;
        tri(a->p, b0, b1, t1);
        tri(a->p, b0, t1, t0);
    }
    if (capped) {
        for (int top = 0; top < 2; top++) {
            double y = top ? h / 2 : -h / 2, ny = top ? 1 : -1;
            uint32_t c = vertex(a->p, 0, y, 0, 0, ny, 0, 0.5, 0.5);
            for (long i = 0; i < n; i++) {
                double t = 2 * M_PI * (double)i / (double)n, s = sin(t), co = cos(t);
                vertex(a->p, r * s, y, r * co, 0, ny, 0, 0.5 + 0.5 * s, 0.5 - 0.5 * co * ny);
            }
            for (long i = 0; i < n; i++) {
                uint32_t p0 = c + 1 + (uint32_t)i, p1 = c + 1 + (uint32_t)((i + 1) % n);
                if (top)
                    tri(a->p, c, p0, p1);
                else
                    tri(a->p, c, p1, p0);
            }
        }
    }
    return VT_OK;
}

enum vt_status vt_prim_build_sphere(struct args *a)
{
    double r;
    long n;
    enum vt_status st;
    if ((st = vt_prim_number(a, "r", 0.5, 0, 1e9, true, &r)) ||
        (st = vt_prim_integer(a, "segments", 32, 3, MAX_SEGMENTS, &n)))
        return st;
    long m = n / 2 < 2 ? 2 : n / 2; /* bands from pole to pole */
    if ((size_t)(m + 1) * (size_t)(n + 1) > a->p->max_v)
        return too_big(a);
    if (!reserve(a->p, (size_t)(m + 1) * (size_t)(n + 1), (size_t)m * (size_t)n * 2))
        return not_reserved(a, (size_t)(m + 1) * (size_t)(n + 1));
    for (long j = 0; j <= m; j++) {
        double phi = M_PI * (double)j / (double)m, sp = sin(phi), cp = cos(phi);
        if (j == 0 || j == m)
            sp = 0, cp = j == 0 ? 1 : -1; /* the poles exactly */
        for (long i = 0; i <= n; i++) {
            double t = 2 * M_PI * (double)(i % n) / (double)n, x = sp * sin(t), z = sp * cos(t);
            vertex(a->p, r * x, r * cp, r * z, x, cp, z, (double)i / (double)n,
                   (double)j / (double)m);
        }
    }
    for (long j = 0; j < m; j++) {
        for (long i = 0; i < n; i++) {
            uint32_t p0 = (uint32_t)(j * (n + 1) + i), p1 = p0 + (uint32_t)(n + 1);
            if (j != m - 1)
                tri(a->p, p0, p1, p1 + 1); /* not at the south pole, where p1 = p1 + 1 */
            if (j != 0)
                tri(a->p, p0, p1 + 1, p0 + 1); /* not at the north pole */
        }
    }
    return VT_OK;
}

/* A thick line from (x1, y1) to (x2, y2) at height z with round caps, one convex outline fanned
 * from its middle; normal +Z (or -Z, wound the other way, for the bottom side). */
static bool stadium(struct vt_primitive_mesh *p, double x1, double y1, double x2, double y2,
                    double width, double z, long k, bool bottom)
{
    double dx = x2 - x1, dy = y2 - y1, len = sqrt(dx * dx + dy * dy), hw = width / 2;
    if (!(len > 1e-12))
        dx = 1, dy = 0, len = 0;
    else
        dx /= len, dy /= len;
    double base = atan2(dy, dx), nz = bottom ? -1 : 1;
    size_t nv = (size_t)(k + 1) * 2 + 1;
    if (!reserve(p, nv, nv - 1))
        return false;
    double span = len + width;
    double mx = (x1 + x2) / 2, my = (y1 + y2) / 2;
    uint32_t c = vertex(p, mx, my, z, 0, 0, nz, 0.5, 0.5);
    for (int end = 0; end < 2; end++) {
        double cx = end ? x1 : x2, cy = end ? y1 : y2;
        for (long i = 0; i <= k; i++) {
            double t = base - M_PI / 2 + M_PI * (double)i / (double)k + (end ? M_PI : 0);
            double x = cx + hw * cos(t), y = cy + hw * sin(t);
            /* u along the line, v across it */
            double along = (x - mx) * dx + (y - my) * dy, across = -(x - mx) * dy + (y - my) * dx;
            vertex(p, x, y, z, 0, 0, nz, 0.5 + along / span, 0.5 - across / width);
        }
    }
    uint32_t ring = (uint32_t)(k + 1) * 2;
    for (uint32_t i = 0; i < ring; i++) {
        uint32_t a = c + 1 + i, b = c + 1 + (i + 1) % ring;
        if (bottom)
            tri(p, c, b, a);
        else
            tri(p, c, a, b);
    }
    return true;
}

/* What thick lines take: width (def_width by default), z, segments per cap (def_k), side. */
static enum vt_status line_common(struct args *a, double def_width, long def_k, double *width,
                                  double *z, long *k, bool *bottom)
{
    enum vt_status st;
    if ((st = vt_prim_number(a, "width", def_width, 0, 1e9, true, width)) ||
        (st = vt_prim_number(a, "z", 0, -1e9, 1e9, false, z)) ||
        (st = vt_prim_integer(a, "segments", def_k, 1, 256, k)))
        return st;
    const char *side = a->get(a->user, "side");
    if (side && strcmp(side, "top") && strcmp(side, "bottom"))
        return vt_prim_bad(a, "side must be top or bottom, not '%.20s'", side);
    *bottom = side && !strcmp(side, "bottom");
    return vt_prim_query_add(a->p, "side", *bottom ? "bottom" : "top") ? VT_OK
                                                                       : vt_fail_nomem(a->err);
}

enum vt_status vt_prim_build_line(struct args *a)
{
    double pa[2], pb[2], width, z;
    long k;
    bool bottom;
    enum vt_status st;
    if ((st = vt_prim_numbers(a, "a", "0,0", pa, 2)) ||
        (st = vt_prim_numbers(a, "b", "1,0", pb, 2)) ||
        (st = line_common(a, 0.1, 8, &width, &z, &k, &bottom)))
        return st;
    return stadium(a->p, pa[0], pa[1], pb[0], pb[1], width, z, k, bottom) ? VT_OK : too_big(a);
}

/* "x,y;x,y;..." or "x1,y1,x2,y2[,w[,z]];..." into a list of numbers, each item from least to
 * per numbers long (its count in counts). Returns the count of items; -1 on a malformed list,
 * -2 past max. */
static long parse_list(const char *s, int per, int least, double *out, long max, int *counts)
{
    long items = 0;
    const char *p = s;
    while (*p) {
        if (items == max)
            return -2;
        int got = 0;
        for (;;) {
            char *end;
            errno = 0;
            double v = strtod(p, &end);
            if (end == p || errno || !isfinite(v) || fabs(v) > 1e9 || got == per)
                return -1;
            out[items * per + got++] = v;
            p = end;
            if (*p == ',') {
                p++;
                continue;
            }
            break;
        }
        if (got < least)
            return -1;
        counts[items] = got;
        items++;
        if (*p == ';')
            p++;
        else if (*p)
            return -1;
    }
    return items;
}

enum vt_status vt_prim_build_polyline(struct args *a)
{
    double width, z;
    long k;
    bool bottom;
    const char *lines = a->get(a->user, "lines"), *points = a->get(a->user, "points");
    if (!lines == !points)
        return vt_prim_bad(
            a, "give either lines (x1,y1,x2,y2[,width[,z]];...) or points (x,y;x,y;...)");
    const char *list = lines ? lines : points;
    size_t n = strlen(list) / 2 + 2; /* items are at least "x,y": an upper bound */
    if (n > MAX_LINES)
        n = MAX_LINES;
    int per = lines ? 6 : 2;
    double *v = malloc(n * (size_t)per * sizeof *v);
    int *counts = malloc(n * sizeof *counts);
    if (!v || !counts) {
        free(v);
        free(counts);
        return vt_fail_nomem(a->err);
    }
    long items = parse_list(list, per, lines ? 4 : 2, v, (long)n, counts);
    enum vt_status st = VT_OK;
    if (items == -2)
        st = vt_fail(a->err, VT_ERR_LIMIT, NULL, 0, 0, "polyline: more than %u lines", MAX_LINES);
    else if (items < (lines ? 1 : 2))
        st = vt_prim_bad(a, lines ? "lines must be x1,y1,x2,y2[,width[,z]] groups separated by ';'"
                                  : "points must be at least two x,y pairs separated by ';'");
    if (!st)
        st = line_common(a, 0.1, 8, &width, &z, &k, &bottom);
    if (!st && !vt_prim_query_add(a->p, lines ? "lines" : "points", list))
        st = vt_fail_nomem(a->err);
    for (long i = 0; !st && i < (lines ? items : items - 1); i++) {
        bool ok;
        if (lines) {
            const double *q = v + i * 6;
            double w = counts[i] >= 5 ? q[4] : width, lz = counts[i] == 6 ? q[5] : z;
            if (!(w > 0)) {
                st = vt_prim_bad(a, "line %ld has a width of %g: it must be above 0", i + 1, w);
                break;
            }
            ok = stadium(a->p, q[0], q[1], q[2], q[3], w, lz, k, bottom);
        } else {
            ok = stadium(a->p, v[i * 2], v[i * 2 + 1], v[i * 2 + 2], v[i * 2 + 3], width, z, k,
                         bottom);
        }
        if (!ok)
            st = too_big(a);
    }
    free(v);
    free(counts);
    return st;
}

/* A simple polygon (points x,y;... in XY, either winding) extruded from z = 0 to z = h: a
 * circuit board's outline. Top and bottom ear-clipped, sides flat. */
enum vt_status vt_prim_build_slab(struct args *a)
{
    double h;
    enum vt_status st = vt_prim_number(a, "h", 1.6, 0, 1e9, true, &h);
    if (st)
        return st;
    const char *list = a->get(a->user, "points");
    if (!list)
        return vt_prim_bad(a, "points is required: x,y;x,y;... (3 or more corners)");
    size_t cap = strlen(list) / 2 + 2;
    if (cap > MAX_LINES)
        cap = MAX_LINES;
    double *v = malloc(cap * 2 * sizeof *v);
    int *counts = malloc(cap * sizeof *counts);
    if (!v || !counts) {
        free(v);
        free(counts);
        return vt_fail_nomem(a->err);
    }
    long n = parse_list(list, 2, 2, v, (long)cap, counts);
    free(counts);
    if (n < 3) {
        free(v);
        return n == -2 ? too_big(a)
                       : vt_prim_bad(a, "points must be 3 or more x,y corners separated by ';'");
    }
    double area = 0;
    for (long i = 0; i < n; i++) {
        long j = (i + 1) % n;
        area += v[i * 2] * v[j * 2 + 1] - v[j * 2] * v[i * 2 + 1];
    }
    if (!(fabs(area) > 1e-12)) {
        free(v);
        return vt_prim_bad(a, "the corners enclose no area");
    }
    if (area < 0) /* clockwise: turned round, so that the top's winding faces +Z */
        for (long i = 0, j = n - 1; i < j; i++, j--)
            for (int k = 0; k < 2; k++) {
                double t = v[i * 2 + k];
                v[i * 2 + k] = v[j * 2 + k];
                v[j * 2 + k] = t;
            }
    if (!vt_prim_query_add(a->p, "points", list)) {
        free(v);
        return vt_fail_nomem(a->err);
    }
    double mn[2] = {INFINITY, INFINITY}, mx[2] = {-INFINITY, -INFINITY};
    for (long i = 0; i < n; i++)
        for (int k = 0; k < 2; k++) {
            mn[k] = fmin(mn[k], v[i * 2 + k]);
            mx[k] = fmax(mx[k], v[i * 2 + k]);
        }
    float *pos = malloc((size_t)n * 3 * sizeof *pos);
    uint32_t *idx = malloc((size_t)n * sizeof *idx), *tris = malloc((size_t)n * 3 * sizeof *tris);
    struct vt_tri_scratch scratch = {0};
    uint32_t nt = 0;
    if (pos && idx && tris) {
        for (long i = 0; i < n; i++) {
            pos[i * 3] = (float)v[i * 2];
            pos[i * 3 + 1] = (float)v[i * 2 + 1];
            pos[i * 3 + 2] = 0;
            idx[i] = (uint32_t)i;
        }
        nt = vt_triangulate(pos, idx, (uint32_t)n, tris, &scratch);
    }
    vt_tri_scratch_destroy(&scratch);
    st = !pos || !idx || !tris ? vt_fail_nomem(a->err)
         : !nt                 ? vt_prim_bad(a, "the outline cannot be triangulated")
         : !reserve(a->p, (size_t)n * 6, nt * 2 + (size_t)n * 2) ? too_big(a)
                                                                 : VT_OK;
    if (!st) {
        double sx = mx[0] - mn[0] > 0 ? mx[0] - mn[0] : 1,
               sy = mx[1] - mn[1] > 0 ? mx[1] - mn[1] : 1;
        for (int side = 0; side < 2; side++) { /* top (+Z at z = h), then bottom (-Z at 0) */
            uint32_t first = (uint32_t)a->p->nv;
            double z = side ? 0 : h, nz = side ? -1 : 1;
            for (long i = 0; i < n; i++)
                vertex(a->p, v[i * 2], v[i * 2 + 1], z, 0, 0, nz, (v[i * 2] - mn[0]) / sx,
                       1 - (v[i * 2 + 1] - mn[1]) / sy);
            for (uint32_t t = 0; t < nt; t++) {
                uint32_t p0 = first + tris[t * 3], p1 = first + tris[t * 3 + 1],
                         p2 = first + tris[t * 3 + 2];
                if (side)
                    tri(a->p, p0, p2, p1);
                else
                    tri(a->p, p0, p1, p2);
            }
        }
        /* Sides: each edge a flat quad facing out (the outline runs counter-clockwise). */
        double along = 0;
        for (long i = 0; i < n; i++) {
            long j = (i + 1) % n;
            double dx = v[j * 2] - v[i * 2], dy = v[j * 2 + 1] - v[i * 2 + 1], l = hypot(dx, dy);
            if (!(l > 1e-12))
                continue;
            double nx = dy / l, ny = -dx / l;
            uint32_t q = (uint32_t)a->p->nv;
            vertex(a->p, v[i * 2], v[i * 2 + 1], 0, nx, ny, 0, along, 1);
            vertex(a->p, v[j * 2], v[j * 2 + 1], 0, nx, ny, 0, along + l, 1);
            vertex(a->p, v[j * 2], v[j * 2 + 1], h, nx, ny, 0, along + l, 0);
            vertex(a->p, v[i * 2], v[i * 2 + 1], h, nx, ny, 0, along, 0);
            tri(a->p, q, q + 1, q + 2);
            tri(a->p, q, q + 2, q + 3);
            along += l;
        }
    }
    free(pos);
    free(idx);
    free(tris);
    free(v);
    return st;
}

/* A label: vt_text_strokes' segments as thick lines, centred on the origin. */
enum vt_status vt_prim_build_text(struct args *a)
{
    const char *text = a->get(a->user, "text");
    if (!text || !text[0])
        return vt_prim_bad(a, "text is required: what the label says");
    if (strlen(text) > MAX_TEXT)
        return vt_prim_bad(a, "text is longer than %d bytes", MAX_TEXT);
    for (const unsigned char *c = (const unsigned char *)text; *c; c++)
        if (*c < 0x20 || *c == 0x7f)
            return vt_prim_bad(a, "text has a control character (byte %u)", *c);
    double size, width, z;
    long k;
    enum vt_status st;
    bool bottom;
    if ((st = vt_prim_number(a, "size", 1, 0, 1e9, true, &size)) ||
        (st = line_common(a, size * 0.15, 4, &width, &z, &k, &bottom)))
        return st;
    if (!vt_prim_query_add(a->p, "text", text))
        return vt_fail_nomem(a->err);
    double w;
    size_t n = vt_text_strokes(text, NULL, 0, &w);
    if (!n)
        return vt_prim_bad(a, "text has nothing to draw (only spaces)");
    double(*seg)[4] = malloc(n * sizeof *seg);
    if (!seg)
        return vt_fail_nomem(a->err);
    vt_text_strokes(text, seg, n, &w);
    /* Centred; mirrored in x for the bottom side, so that it reads from below. */
    double m = bottom ? -1 : 1;
    st = VT_OK;
    for (size_t i = 0; !st && i < n; i++) {
        double x1 = (seg[i][0] - w / 2) * size * m, y1 = (seg[i][1] - 0.5) * size;
        double x2 = (seg[i][2] - w / 2) * size * m, y2 = (seg[i][3] - 0.5) * size;
        if (!stadium(a->p, x1, y1, x2, y2, width, z, k, bottom))
            st = too_big(a);
    }
    free(seg);
    return st;
}
