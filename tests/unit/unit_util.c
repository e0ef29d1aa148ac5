/* Helpers shared by the unit tests. Each test file includes this file (it is not compiled on
 * its own), so everything here is static and marked unused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <cjson/cJSON.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "internal.h"
#include "vitrine/vitrine.h"

#define UNUSED __attribute__((unused))

/* ---- a growable string ---- */

struct sbuf {
    char *p;
    size_t n, cap;
};

UNUSED static void sb_reserve(struct sbuf *b, size_t more)
{
    if (b->n + more + 1 <= b->cap)
        return;
    size_t cap = b->cap ? b->cap : 4096;
    while (cap < b->n + more + 1)
        cap *= 2;
    char *p = realloc(b->p, cap);
    assert_non_null(p);
    b->p = p;
    b->cap = cap;
}

UNUSED static void sb_add(struct sbuf *b, const char *s, size_t n)
{
    sb_reserve(b, n);
    memcpy(b->p + b->n, s, n);
    b->n += n;
    b->p[b->n] = 0;
}

UNUSED static void sb_puts(struct sbuf *b, const char *s)
{
    sb_add(b, s, strlen(s));
}

UNUSED __attribute__((format(printf, 2, 3))) static void sb_printf(struct sbuf *b, const char *fmt,
                                                                   ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    assert_true(n >= 0);
    sb_reserve(b, (size_t)n);
    va_start(ap, fmt);
    vsnprintf(b->p + b->n, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->n += (size_t)n;
}

UNUSED static void sb_free(struct sbuf *b)
{
    free(b->p);
    memset(b, 0, sizeof *b);
}

/* ---- a deterministic random generator (xorshift64*) ---- */

struct rng {
    uint64_t s;
};

UNUSED static uint64_t rng_next(struct rng *r)
{
    r->s ^= r->s >> 12;
    r->s ^= r->s << 25;
    r->s ^= r->s >> 27;
    return r->s * 2685821657736338717ull;
}

UNUSED static uint32_t rng_below(struct rng *r, uint32_t n)
{
    return (uint32_t)((rng_next(r) >> 32) % n);
}

UNUSED static double rng_unit(struct rng *r)
{
    return (double)(rng_next(r) >> 11) / 9007199254740992.0;
}

/* ---- file sets and conversions ---- */

struct conv {
    struct vt_fileset *fs;
    struct vt_model *m;
    struct vt_error err;
    enum vt_status st;
};

UNUSED static struct vt_fileset *fs_new(void)
{
    struct vt_fileset *fs = NULL;
    assert_int_equal(vt_fileset_create(&fs), VT_OK);
    assert_non_null(fs);
    return fs;
}

UNUSED static void fs_add_bytes(struct vt_fileset *fs, const char *name, const void *data,
                                size_t size)
{
    assert_int_equal(vt_fileset_add_memory(fs, name, data, size, 1), VT_OK);
}

UNUSED static void fs_add(struct vt_fileset *fs, const char *name, const char *text)
{
    fs_add_bytes(fs, name, text, strlen(text));
}

/* Converts `obj` from a set the caller filled; the conv owns the set afterwards. */
UNUSED static void conv_set(struct conv *c, struct vt_fileset *fs, const char *obj,
                            const struct vt_convert_options *opts)
{
    memset(c, 0, sizeof *c);
    c->fs = fs;
    struct vt_convert_options zero;
    memset(&zero, 0, sizeof zero);
    zero.threads = 1;
    c->st = vt_model_convert(&c->m, fs, obj, opts ? opts : &zero, &c->err);
    if (c->st != VT_OK)
        assert_null(c->m);
}

/* Converts one OBJ text named "m.obj". */
UNUSED static void conv_text(struct conv *c, const char *text,
                             const struct vt_convert_options *opts)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", text);
    conv_set(c, fs, "m.obj", opts);
}

UNUSED static void conv_free(struct conv *c)
{
    vt_model_destroy(c->m);
    vt_fileset_destroy(c->fs);
    memset(c, 0, sizeof *c);
}

UNUSED static const char *conv_errstr(const struct conv *c)
{
    static char buf[1024];
    return vt_error_string(&c->err, buf, sizeof buf);
}

/* Converts and fails the test (printing the error) unless the conversion succeeds. */
UNUSED static void conv_ok(struct conv *c, const char *text, const struct vt_convert_options *opts)
{
    conv_text(c, text, opts);
    if (c->st != VT_OK)
        fail_msg("conversion failed: %s (%s)", conv_errstr(c), vt_status_name(c->st));
    assert_non_null(c->m);
}

UNUSED static struct vt_model_stats conv_stats(const struct conv *c)
{
    struct vt_model_stats s;
    memset(&s, 0, sizeof s);
    vt_model_stats(c->m, &s);
    return s;
}

/* Warnings with `code` (and on `line`, unless line is 0). */
UNUSED static size_t count_warnings(const struct vt_model *m, enum vt_warning_code code,
                                    uint32_t line)
{
    size_t n = 0;
    for (size_t i = 0; i < vt_model_warning_count(m); i++) {
        const struct vt_warning *w = vt_model_warning(m, i);
        if (w->code == code && (line == 0 || w->line == line))
            n++;
    }
    return n;
}

UNUSED static const struct vt_warning *find_warning(const struct vt_model *m,
                                                    enum vt_warning_code code)
{
    for (size_t i = 0; i < vt_model_warning_count(m); i++) {
        const struct vt_warning *w = vt_model_warning(m, i);
        if (w->code == code)
            return w;
    }
    return NULL;
}

UNUSED static void print_warnings(const struct vt_model *m)
{
    for (size_t i = 0; i < vt_model_warning_count(m); i++) {
        const struct vt_warning *w = vt_model_warning(m, i);
        print_message("warning %d %s:%u:%u: %s\n", (int)w->code, w->file, w->line, w->column,
                      w->message);
    }
}

UNUSED static cJSON *manifest_json(const struct vt_model *m)
{
    struct vt_error err;
    memset(&err, 0, sizeof err);
    char *s = vt_gltf_manifest(m, &err);
    assert_non_null(s);
    cJSON *j = cJSON_Parse(s);
    free(s);
    assert_non_null(j);
    return j;
}

UNUSED static double json_num(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!cJSON_IsNumber(v))
        fail_msg("'%s' is not a number", key);
    return v->valuedouble;
}

UNUSED static const cJSON *json_get(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!v)
        fail_msg("no '%s' in JSON", key);
    return v;
}

/* ---- reading primitives ---- */

UNUSED static const float *vert_attr(const struct vt_primitive *p, uint64_t i, int32_t off)
{
    assert_true(off >= 0);
    assert_true(i < p->vertex_count);
    return (const float *)((const uint8_t *)p->vbuf.data + i * p->layout.stride + (size_t)off);
}

UNUSED static const float *vert_pos(const struct vt_primitive *p, uint64_t i)
{
    return vert_attr(p, i, 0);
}

/* p's triangles as a list of vertex numbers of p (3 per triangle, *count of them), decoded
 * from its runs: lists, and strips (winding kept: odd triangles swap their first two; the
 * degenerate triangles that join strips are left out). The caller frees it. */
UNUSED static uint32_t *prim_triangles(const struct vt_primitive *p, uint64_t *count)
{
    assert_int_equal(p->mode, 4);
    uint32_t *out = malloc((p->list_count + 3) * 2 * sizeof *out);
    assert_non_null(out);
    uint64_t n = 0;
    for (uint32_t w = 0; w < vt_prim_runs(p); w++) {
        const struct vt_window run = vt_prim_run(p, w), *win = &run;
        uint32_t at[3];
        uint64_t k0 = win->first_index, k1 = win->first_index + win->index_count;
        for (uint64_t k = k0; k + 2 < k1; k += win->mode == 5 ? 1 : 3) {
            for (int c = 0; c < 3; c++)
                at[c] = p->index_size == 2
                            ? win->first_vertex + ((const uint16_t *)p->ibuf.data)[k + c]
                            : ((const uint32_t *)p->ibuf.data)[k + c];
            if (win->mode == 5 && (k - k0) % 2 == 1) {
                uint32_t t = at[0];
                at[0] = at[1];
                at[1] = t;
            }
            if (at[0] == at[1] || at[1] == at[2] || at[0] == at[2])
                continue;
            assert_true(n + 3 <= (p->list_count + 3) * 2);
            memcpy(out + n, at, sizeof at);
            n += 3;
        }
    }
    *count = n;
    return out;
}

/* Index i of p as a vertex number of p (16-bit indices in windows are relative to theirs). */
UNUSED static uint32_t prim_index(const struct vt_primitive *p, uint64_t i)
{
    assert_true(i < p->index_count);
    if (p->index_size == 2) {
        uint32_t base = 0;
        for (uint32_t w = 0; w < p->window_count; w++) {
            const struct vt_window *win = &p->windows[w];
            if (i >= win->first_index && i < win->first_index + win->index_count) {
                assert_true(((const uint16_t *)p->ibuf.data)[i] < win->vertex_count);
                base = win->first_vertex;
            }
        }
        return base + ((const uint16_t *)p->ibuf.data)[i];
    }
    assert_int_equal(p->index_size, 4);
    return ((const uint32_t *)p->ibuf.data)[i];
}

/* ---- time limits that do not depend on the machine ----
 *
 * A test never asserts that something finishes within N seconds of the wall clock: a busy
 * machine (a build on the other core, a sanitizer build) makes any such bound flaky. What the
 * big-input tests guard against is runaway work (quadratic, exponential), which shows as a
 * factor of hundreds, so they check, in this order of preference: a work counter the code
 * exposes (the ear clipper's test budget), the growth of CPU time with the input's size, and
 * last a CPU-time bound scaled by time_scale(). CPU time is not counted while other processes
 * have the CPU. The wall-clock numbers are measured by tests/bench/unit_timing.c. */

/* CPU seconds used by this process, all threads. */
UNUSED static double cpu_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define UNIT_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) ||                         \
    __has_feature(memory_sanitizer)
#define UNIT_SANITIZED 1
#endif
#endif

/* How many times slower than an optimised build this one may be: 10 under a sanitizer or
 * without optimisation (AddressSanitizer at -O0 measured 6-9 times slower on the big-polygon
 * cases), times $VITRINE_TEST_TIME_SCALE if set (a number >= 1, for valgrind, emulation or a
 * machine whose cores are shared with others: SMT siblings and caches slow CPU time too). */
UNUSED static double time_scale(void)
{
    double f = 1;
#if defined(UNIT_SANITIZED) || !defined(__OPTIMIZE__)
    f = 10;
#endif
    const char *env = getenv("VITRINE_TEST_TIME_SCALE");
    if (env && *env) {
        char *end;
        double k = strtod(env, &end);
        if (*end == 0 && k >= 1 && k <= 1000)
            f *= k;
    }
    return f;
}

/* Fails unless `cpu` seconds of CPU time are at most `limit`, a bound for an optimised build
 * that time_scale() widens. Set each limit 20 times or more above the optimised build's time
 * (tests/bench/unit_timing.c), so that only runaway work can reach it. */
UNUSED static void expect_cpu_within(double cpu, double limit, const char *what)
{
    double bound = limit * time_scale();
    if (cpu > bound)
        fail_msg("%s took %.3f s of CPU time, over its bound of %.3g s (%.3g s times %.3g for "
                 "this build; VITRINE_TEST_TIME_SCALE widens it)",
                 what, cpu, bound, limit, time_scale());
}

UNUSED static bool near(double a, double b, double eps)
{
    return fabs(a - b) <= eps;
}

/* ---- looking for geometry in a model ---- */

UNUSED static bool same3(const float *a, const float *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* Does some triangle have corners a, b, c (in this cyclic order)? */
UNUSED static bool has_triangle(const struct vt_model *m, const float a[3], const float b[3],
                                const float c[3])
{
    for (uint32_t pi = 0; pi < m->prim_count; pi++) {
        const struct vt_primitive *p = &m->prims[pi];
        if (p->mode != 4)
            continue;
        for (uint64_t t = 0; t + 2 < p->index_count; t += 3) {
            const float *q[3] = {vert_pos(p, prim_index(p, t)), vert_pos(p, prim_index(p, t + 1)),
                                 vert_pos(p, prim_index(p, t + 2))};
            for (int r = 0; r < 3; r++) {
                if (same3(q[r], a) && same3(q[(r + 1) % 3], b) && same3(q[(r + 2) % 3], c))
                    return true;
            }
        }
    }
    return false;
}

/* The first vertex of primitive p at position xyz, or NULL. */
UNUSED static const float *find_vertex(const struct vt_primitive *p, float x, float y, float z)
{
    const float want[3] = {x, y, z};
    for (uint64_t i = 0; i < p->vertex_count; i++) {
        if (same3(vert_pos(p, i), want))
            return vert_pos(p, i);
    }
    return NULL;
}

UNUSED static const struct vt_primitive *first_prim(const struct vt_model *m, uint8_t mode)
{
    for (uint32_t i = 0; i < m->prim_count; i++) {
        if (m->prims[i].mode == mode)
            return &m->prims[i];
    }
    return NULL;
}

UNUSED static const char *const tri_v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n";

/* ---- a tiny PNG encoder (RGB, 8 bits), for texture tests ---- */

#include <zlib.h>

UNUSED static void png_chunk(struct sbuf *b, const char *type, const uint8_t *data, uint32_t len)
{
    uint8_t be[4] = {(uint8_t)(len >> 24), (uint8_t)(len >> 16), (uint8_t)(len >> 8), (uint8_t)len};
    sb_add(b, (const char *)be, 4);
    size_t at = b->n;
    sb_add(b, type, 4);
    if (len)
        sb_add(b, (const char *)data, len);
    uLong crc = crc32(0L, (const Bytef *)b->p + at, (uInt)(len + 4));
    uint8_t cb[4] = {(uint8_t)(crc >> 24), (uint8_t)(crc >> 16), (uint8_t)(crc >> 8), (uint8_t)crc};
    sb_add(b, (const char *)cb, 4);
}

/* Returns malloc'd PNG bytes of a w x h image; *size gets their length. */
UNUSED static uint8_t *make_png(uint32_t w, uint32_t h, size_t *size)
{
    struct sbuf b = {0};
    sb_add(&b, "\x89PNG\r\n\x1a\n", 8);
    uint8_t ihdr[13] = {(uint8_t)(w >> 24),
                        (uint8_t)(w >> 16),
                        (uint8_t)(w >> 8),
                        (uint8_t)w,
                        (uint8_t)(h >> 24),
                        (uint8_t)(h >> 16),
                        (uint8_t)(h >> 8),
                        (uint8_t)h,
                        8,
                        2,
                        0,
                        0,
                        0};
    png_chunk(&b, "IHDR", ihdr, 13);
    size_t raw_len = (size_t)h * (1 + 3 * (size_t)w);
    uint8_t *raw = calloc(raw_len, 1);
    assert_non_null(raw);
    for (size_t i = 0; i < raw_len; i++)
        raw[i] = i % (1 + 3 * (size_t)w) == 0 ? 0 : (uint8_t)(i * 37);
    uLongf zlen = compressBound((uLong)raw_len);
    uint8_t *z = malloc(zlen);
    assert_non_null(z);
    assert_int_equal(compress(z, &zlen, raw, (uLong)raw_len), Z_OK);
    png_chunk(&b, "IDAT", z, (uint32_t)zlen);
    png_chunk(&b, "IEND", NULL, 0);
    free(raw);
    free(z);
    *size = b.n;
    return (uint8_t *)b.p;
}

UNUSED static void fs_add_png(struct vt_fileset *fs, const char *name, uint32_t w, uint32_t h)
{
    size_t n;
    uint8_t *png = make_png(w, h, &n);
    fs_add_bytes(fs, name, png, n);
    free(png);
}
