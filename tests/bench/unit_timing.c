/* Timings of the big-polygon unit cases, as a table: a benchmark, not a test.
 *
 *     bench_unit_timing [--runs N] [--max N] [--budget]
 *
 * Built by tests/unit/meson.build (BUILDDIR/tests/unit/bench_unit_timing), never run by
 * `meson test`. The unit tests (test_triangulate.c, test_obj_faces.c) only check these cases with
 * CPU-time bounds scaled for sanitizer builds and for load, wide enough never to fail on a
 * slow machine; the numbers themselves are measured here.
 *
 * For each case and size n it prints the median wall and CPU (this thread) seconds of N runs
 * (default 3) and the growth exponent between one size and the one before, log(t2/t1) /
 * log(n2/n1) on CPU time: 1 for linear work, 2 for quadratic. Cases:
 *   circle  vt_triangulate of a convex regular n-gon (the fan path: linear)
 *   star    vt_triangulate of a star (radii 50 and 40 alternating: n/2 reflex corners, ear
 *           clipping is O(n * reflex), so quadratic in n, bounded by the clipper's budget of
 *           10^8 point-in-triangle tests, past which it fans: "fanned" is then printed)
 *   obj     vt_model_convert of an OBJ with one star face of n corners (test_obj_faces.c's case),
 *           with --limit-face-vertices raised to n
 * Sizes: 2,500, 5,000, 10,000 (the unit tests' size) and 20,000, up to --max.
 * Then the growth test_triangulate.c checks: the least CPU time of 41 triangulations of a
 * 500-gon against 9 of a 10,000-gon (linear: about 20; the test fails above 89).
 * --budget: also the smallest star (to 100 corners) that runs out of the ear clipper's
 * budget, i.e. how much headroom the 10,000-corner star of the unit test has.
 * Exits 0 unless a conversion fails. */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "internal.h"
#include "vitrine/vitrine.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static double clock_s(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

struct sample {
    double wall, cpu;
    bool fanned;
};

static void star_point(uint32_t i, uint32_t n, double r_even, double r_odd, double *x, double *y)
{
    double r = i % 2 ? r_odd : r_even;
    *x = r * cos(2 * M_PI * i / n);
    *y = r * sin(2 * M_PI * i / n);
}

static struct sample run_tri(uint32_t n, bool star)
{
    float *pos = malloc((size_t)n * 3 * sizeof *pos);
    uint32_t *idx = malloc((size_t)n * sizeof *idx);
    uint32_t *tris = malloc(((size_t)n + 1) * 3 * sizeof *tris);
    if (!pos || !idx || !tris) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    for (uint32_t i = 0; i < n; i++) {
        double x, y;
        star_point(i, n, 50, star ? 40 : 50, &x, &y);
        pos[3 * i] = (float)x;
        pos[3 * i + 1] = (float)y;
        pos[3 * i + 2] = 7;
        idx[i] = i;
    }
    struct vt_tri_scratch s;
    memset(&s, 0, sizeof s);
    double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    uint32_t t = vt_triangulate(pos, idx, n, tris, &s);
    struct sample r = {clock_s(CLOCK_MONOTONIC) - w0, clock_s(CLOCK_THREAD_CPUTIME_ID) - c0,
                       s.over_budget};
    if (t == UINT32_MAX) {
        fprintf(stderr, "vt_triangulate: out of memory\n");
        exit(2);
    }
    vt_tri_scratch_destroy(&s);
    free(pos);
    free(idx);
    free(tris);
    return r;
}

static double least_cpu(uint32_t n, int runs)
{
    double best = INFINITY;
    for (int r = 0; r < runs; r++) {
        struct sample s = run_tri(n, false);
        if (s.cpu < best)
            best = s.cpu;
    }
    return best;
}

static struct sample run_obj(uint32_t n)
{
    size_t cap = (size_t)n * 48 + 64, len = 0;
    char *text = malloc(cap);
    if (!text) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    for (uint32_t i = 0; i < n; i++) {
        double x, y;
        star_point(i, n, 10, 9, &x, &y);
        len += (size_t)snprintf(text + len, cap - len, "v %.6f %.6f 0\n", x, y);
    }
    len += (size_t)snprintf(text + len, cap - len, "f");
    for (uint32_t i = 1; i <= n; i++)
        len += (size_t)snprintf(text + len, cap - len, " %u", i);
    len += (size_t)snprintf(text + len, cap - len, "\n");

    struct vt_fileset *fs = NULL;
    struct vt_model *m = NULL;
    struct vt_error err;
    memset(&err, 0, sizeof err);
    struct vt_convert_options opts;
    memset(&opts, 0, sizeof opts);
    opts.threads = 1;
    opts.limits.max_face_vertices = n;
    if (vt_fileset_create(&fs) != VT_OK ||
        vt_fileset_add_memory(fs, "m.obj", text, len, 0) != VT_OK) {
        fprintf(stderr, "file set failed\n");
        exit(2);
    }
    double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    enum vt_status st = vt_model_convert(&m, fs, "m.obj", &opts, &err);
    struct sample r = {clock_s(CLOCK_MONOTONIC) - w0, clock_s(CLOCK_THREAD_CPUTIME_ID) - c0, false};
    if (st != VT_OK) {
        char buf[512];
        fprintf(stderr, "conversion of the %u-corner face failed: %s\n", n,
                vt_error_string(&err, buf, sizeof buf));
        exit(1);
    }
    for (size_t i = 0; i < vt_model_warning_count(m); i++)
        if (vt_model_warning(m, i)->code == VT_WARN_TRIANGULATION)
            r.fanned = true;
    vt_model_destroy(m);
    vt_fileset_destroy(fs);
    free(text);
    return r;
}

int main(int argc, char **argv)
{
    int runs = 3;
    uint32_t max = 20000;
    bool budget = false;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--runs") && i + 1 < argc)
            runs = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--max") && i + 1 < argc)
            max = (uint32_t)strtoul(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--budget"))
            budget = true;
        else {
            fprintf(stderr, "usage: %s [--runs N] [--max N] [--budget]\n", argv[0]);
            return 2;
        }
    }
    if (runs < 1 || runs > 99)
        runs = 3;
#if defined(__SANITIZE_ADDRESS__)
    const char *build = "AddressSanitizer";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
    const char *build = "AddressSanitizer";
#else
    const char *build = "plain";
#endif
#else
    const char *build = "plain";
#endif
#ifdef __OPTIMIZE__
    const char *opt = "optimised";
#else
    const char *opt = "-O0";
#endif
    printf("# %s build, %s; median of %d runs; CPU = this thread's CPU time\n", build, opt, runs);
    printf("%-7s %7s %9s %9s %6s %s\n", "case", "n", "wall s", "CPU s", "exp", "note");
    const char *cases[] = {"circle", "star", "obj"};
    const uint32_t sizes[] = {2500, 5000, 10000, 20000};
    for (int k = 0; k < 3; k++) {
        double prev_cpu = 0;
        uint32_t prev_n = 0;
        for (size_t z = 0; z < sizeof sizes / sizeof *sizes && sizes[z] <= max; z++) {
            uint32_t n = sizes[z];
            double wall[99], cpu[99];
            bool fanned = false;
            for (int r = 0; r < runs; r++) {
                struct sample s = k == 2 ? run_obj(n) : run_tri(n, k == 1);
                wall[r] = s.wall;
                cpu[r] = s.cpu;
                fanned |= s.fanned;
            }
            qsort(wall, (size_t)runs, sizeof *wall, cmp_double);
            qsort(cpu, (size_t)runs, sizeof *cpu, cmp_double);
            double w = wall[runs / 2], c = cpu[runs / 2];
            char ex[16] = "";
            if (prev_n && prev_cpu > 1e-4 && c > 1e-4)
                snprintf(ex, sizeof ex, "%.2f", log(c / prev_cpu) / log((double)n / prev_n));
            printf("%-7s %7u %9.4f %9.4f %6s %s\n", cases[k], n, w, c, ex,
                   fanned ? "fanned (over the ear-clipping budget)" : "");
            fflush(stdout);
            prev_cpu = c;
            prev_n = n;
        }
    }
    double small = least_cpu(500, 41), big = least_cpu(10000, 9);
    printf("\ncircle growth 500 -> 10,000 corners (least CPU of 41 / 9 runs): %.6f s -> %.6f s, "
           "%.1f times (linear 20, test bound 89)\n",
           small, big, big / fmax(small, 1e-7));
    if (budget) {
        uint32_t lo = 10000, hi = 40000; /* lo within budget, hi past it (checked) */
        if (run_tri(lo, true).fanned) {
            printf("the 10,000-corner star is already over the ear clipper's budget\n");
            return 0;
        }
        while (!run_tri(hi, true).fanned && hi < 1000000)
            hi *= 2;
        while (hi - lo > 100) {
            uint32_t mid = (lo + hi) / 2 & ~1u;
            if (run_tri(mid, true).fanned)
                hi = mid;
            else
                lo = mid;
        }
        printf("smallest star over the ear clipper's budget: %u-%u corners (work ~ n^2, so the "
               "10,000-corner star uses about %.0f%% of it)\n",
               lo, hi, 100.0 * (10000.0 * 10000.0) / ((double)lo * lo));
    }
    return 0;
}
