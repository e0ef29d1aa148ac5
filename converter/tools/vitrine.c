/* vitrine: convert OBJ/MTL models to glTF 2.0 from the command line. */
#define _GNU_SOURCE
#include <vitrine/vitrine.h>

#include <errno.h>
#include <getopt.h>
#include <stdbool.h>
#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#ifdef VT_HAVE_THUMBNAILS
#include <vitrine/render.h>
#endif

static const char usage[] =
    "usage: vitrine convert IN.obj [-o DIR] [--glb] [options]\n"
    "       vitrine info IN.obj [--json] [options]\n"
    "\n"
    "convert writes DIR/model.gltf + DIR/model.bin and the textures (or DIR/model.glb with\n"
    "--glb); DIR defaults to the input's name without .obj, in the current directory.\n"
    "info prints the same summary without writing anything.\n"
    "thumbnail renders a PNG as the server does (EGL, no display needed): 512x512 by default,\n"
    "the camera 35 degrees round from the front (yaw) and 25 above (pitch).\n"
    "\n"
    "options:\n"
    "  -o, --output DIR            output directory\n"
    "      --glb                   write one binary .glb with the textures embedded\n"
    "      --crease-angle DEG      for files without 's': smooth across edges under DEG\n"
    "                              degrees (default 60; 0 makes every face flat)\n"
    "      --threads N             parser threads (default: one per CPU)\n"
    "      --json                  print the summary as JSON\n"
    "  -q, --quiet                 print errors only\n"
    "      --limit-input-bytes N   (default 4G)      --limit-vertices N    (default 100M)\n"
    "      --limit-triangles N     (default 100M)    --limit-face-vertices N (default 10000)\n"
    "      --limit-materials N     (default 10000)   --limit-line-length N (default 1M)\n"
    "      --limit-texture-pixels N (default 64M, i.e. 8192x8192)\n"
    "      --limit-groups N        distinct objects/groups (default 65536)\n"
    "  numbers take K, M and G suffixes (powers of 1024 for bytes, of 1000 for counts).\n";

enum {
    OPT_GLB = 256,
    OPT_CREASE,
    OPT_THREADS,
    OPT_JSON,
    OPT_L_INPUT,
    OPT_L_VERTS,
    OPT_L_TRIS,
    OPT_L_FACEV,
    OPT_L_MATS,
    OPT_L_LINE,
    OPT_L_TEXPX,
    OPT_L_GROUPS,
};

static bool parse_count(const char *s, bool bytes, uint64_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || end == s || s[0] == '-')
        return false;
    uint64_t mul = 1, k = bytes ? 1024 : 1000;
    if (*end == 'k' || *end == 'K')
        mul = k;
    else if (*end == 'm' || *end == 'M')
        mul = k * k;
    else if (*end == 'g' || *end == 'G')
        mul = k * k * k;
    else if (*end)
        return false;
    if (mul > 1 && end[1])
        return false;
    if (v > UINT64_MAX / mul)
        return false;
    *out = v * mul;
    return *out > 0;
}

/* The library names its limits (max_vertices); say which flag raises one. */
static const char *limit_hint(const struct vt_error *err)
{
    static const char *const map[][2] = {
        {"max_input_bytes", " (--limit-input-bytes)"},
        {"max_vertices", " (--limit-vertices)"},
        {"max_triangles", " (--limit-triangles)"},
        {"max_face_vertices", " (--limit-face-vertices)"},
        {"max_materials", " (--limit-materials)"},
        {"max_line_length", " (--limit-line-length)"},
        {"max_texture_pixels", " (--limit-texture-pixels)"},
        {"max_groups", " (--limit-groups)"},
    };
    if (err->status != VT_ERR_LIMIT)
        return "";
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++) {
        const char *p = strstr(err->message, map[i][0]);
        size_t n = strlen(map[i][0]);
        if (p && (p[n] < 'a' || p[n] > 'z') && p[n] != '_')
            return map[i][1];
    }
    return "";
}

struct progress {
    bool on;
    double start;
    int last;
};

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int on_progress(void *user, uint64_t done, uint64_t total)
{
    struct progress *p = user;
    if (!p->on || total == 0)
        return 0;
    int pct = (int)(done * 100 / total);
    if (pct == p->last)
        return 0;
    p->last = pct;
    int bar = pct * 30 / 100;
    fprintf(stderr, "\rconverting [%.*s%*s] %3d%%  %.1f s", bar, "##############################",
            30 - bar, "", pct, now() - p->start);
    if (done >= total)
        fputs("\r\033[K", stderr);
    return 0;
}

static void print_group(uint64_t v, char *buf, size_t n)
{
    char tmp[32];
    snprintf(tmp, sizeof tmp, "%llu", (unsigned long long)v);
    size_t len = strlen(tmp), o = 0;
    for (size_t i = 0; i < len && o + 2 < n; i++) {
        if (i && (len - i) % 3 == 0)
            buf[o++] = ',';
        buf[o++] = tmp[i];
    }
    buf[o] = 0;
}

static void print_summary(const char *name, const struct vt_model *m)
{
    struct vt_model_stats s;
    vt_model_stats(m, &s);
    char a[32], b[32], c[32], d[32];
    print_group(s.vertices, a, sizeof a);
    print_group(s.triangles, b, sizeof b);
    print_group(s.lines, c, sizeof c);
    print_group(s.points, d, sizeof d);
    printf("%s: %s vertices, %s triangles, %s line segments, %s points\n", name, a, b, c, d);
    printf("  %u nodes, %u primitives, %u materials, %u textures\n", s.nodes, s.primitives,
           s.materials, s.textures);
    printf("  bounding box [%g %g %g] .. [%g %g %g]\n", s.bbox_min[0], s.bbox_min[1], s.bbox_min[2],
           s.bbox_max[0], s.bbox_max[1], s.bbox_max[2]);
    size_t nm = vt_model_material_count(m);
    if (nm > 1) {
        printf("  materials:");
        for (size_t i = 0; i + 1 < nm && i < 20; i++)
            printf("%s %s", i ? "," : "", vt_model_material_name(m, i));
        printf("%s\n", nm > 21 ? ", ..." : "");
    }
    size_t nt = vt_model_texture_count(m);
    if (nt) {
        printf("  textures:");
        for (size_t i = 0; i < nt && i < 20; i++)
            printf("%s %s", i ? "," : "", vt_model_texture_name(m, i));
        printf("%s\n", nt > 20 ? ", ..." : "");
    }
    if (s.degenerate_faces)
        printf("  %llu degenerate faces dropped\n", (unsigned long long)s.degenerate_faces);
    size_t nw = vt_model_warning_count(m);
    if (s.warnings) {
        printf("  %llu warning%s%s\n", (unsigned long long)s.warnings, s.warnings == 1 ? "" : "s",
               s.warnings > nw ? " (first ones below)" : ":");
        for (size_t i = 0; i < nw && i < 50; i++) {
            const struct vt_warning *w = vt_model_warning(m, i);
            if (w->line && w->column)
                printf("    %s:%u:%u: %s\n", w->file, w->line, w->column, w->message);
            else if (w->line)
                printf("    %s:%u: %s\n", w->file, w->line, w->message);
            else
                printf("    %s: %s\n", w->file, w->message);
        }
        if (nw > 50)
            printf("    ... %zu more in the manifest's extras\n", nw - 50);
    }
}

static void print_json(const struct vt_model *m)
{
    char *s = vt_model_summary(m, NULL);
    printf("%s\n", s ? s : "{}");
    free(s);
}

/* vitrine thumbnail: the server's renderer, in this process. */
static int thumbnail(int argc, char **argv)
{
#ifndef VT_HAVE_THUMBNAILS
    (void)argc;
    (void)argv;
    fprintf(stderr, "vitrine: this build has no thumbnails (EGL and OpenGL ES were not found "
                    "when it was built: install libegl-dev and libgles-dev)\n");
    return 2;
#else
    static const struct option longopts[] = {
        {"output", required_argument, NULL, 'o'},
        {"size", required_argument, NULL, 's'},
        {"yaw", required_argument, NULL, 'y'},
        {"pitch", required_argument, NULL, 'p'},
        {"background", required_argument, NULL, 'b'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    struct vtr_view v = vtr_view_default();
    const char *out = NULL;
    int c;
    optind = 2;
    while ((c = getopt_long(argc, argv, "o:h", longopts, NULL)) != -1) {
        char *end = NULL, tail;
        switch (c) {
        case 'o': out = optarg; break;
        case 's':
            if (sscanf(optarg, "%dx%d%c", &v.width, &v.height, &tail) != 2 ||
                v.width < VTR_MIN_SIDE || v.width > VTR_MAX_SIDE || v.height < VTR_MIN_SIDE ||
                v.height > VTR_MAX_SIDE) {
                fprintf(stderr, "vitrine: --size takes WxH, each from %d to %d\n", VTR_MIN_SIDE,
                        VTR_MAX_SIDE);
                return 2;
            }
            break;
        case 'y':
        case 'p': {
            double d = strtod(optarg, &end);
            if (*end || end == optarg || !isfinite(d)) {
                fprintf(stderr, "vitrine: --%s takes degrees\n", c == 'y' ? "yaw" : "pitch");
                return 2;
            }
            *(c == 'y' ? &v.yaw : &v.pitch) = d;
            break;
        }
        case 'b': {
            unsigned long rgb = strtoul(optarg + (optarg[0] == '#'), &end, 16);
            if (*end || strlen(optarg + (optarg[0] == '#')) != 6) {
                fprintf(stderr, "vitrine: --background takes RRGGBB\n");
                return 2;
            }
            for (int i = 0; i < 3; i++)
                v.background[i] = (float)((rgb >> (16 - 8 * i)) & 0xff) / 255.0f;
            break;
        }
        case 'h': fputs(usage, stdout); return 0;
        default: fputs(usage, stderr); return 2;
        }
    }
    if (optind + 1 != argc || !out) {
        fprintf(stderr, "vitrine: thumbnail takes one MODEL.gltf and -o OUT.png\n%s", usage);
        return 2;
    }
    const char *input = argv[optind];
    struct vt_error err = {0};
    char msg[1024];
    struct vtr_renderer *r = NULL;
    struct vtr_scene *scene = NULL;
    uint8_t *png = NULL;
    size_t size = 0;
    int rc = 1;
    FILE *f = NULL;
    if (vtr_open(&r, &err) != VT_OK || vtr_load(r, input, &scene, &err) != VT_OK ||
        vtr_render_png(r, scene, &v, &png, &size, NULL, &err) != VT_OK) {
        fprintf(stderr, "vitrine: %s\n", vt_error_string(&err, msg, sizeof msg));
    } else if (!(f = fopen(out, "wb")) || fwrite(png, 1, size, f) != size || fclose(f) != 0) {
        fprintf(stderr, "vitrine: cannot write %s: %s\n", out, strerror(errno));
        f = NULL;
    } else {
        f = NULL;
        rc = 0;
    }
    if (f)
        fclose(f);
    free(png);
    vtr_scene_destroy(r, scene);
    /* No vtr_destroy: Mesa leaks at eglTerminate (see PLATFORM.md); the process ends here. */
    return rc;
#endif
}

int main(int argc, char **argv)
{
    if (argc < 2 || strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0) {
        fputs(usage, argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("vitrine %s\n", VT_VERSION_STRING);
        return 0;
    }
    const char *cmd = argv[1];
    if (strcmp(cmd, "thumbnail") == 0)
        return thumbnail(argc, argv);
    bool convert = strcmp(cmd, "convert") == 0;
    if (!convert && strcmp(cmd, "info") != 0) {
        fprintf(stderr, "vitrine: unknown command '%s'\n%s", cmd, usage);
        return 2;
    }
    static const struct option longopts[] = {
        {"output", required_argument, NULL, 'o'},
        {"quiet", no_argument, NULL, 'q'},
        {"glb", no_argument, NULL, OPT_GLB},
        {"crease-angle", required_argument, NULL, OPT_CREASE},
        {"threads", required_argument, NULL, OPT_THREADS},
        {"json", no_argument, NULL, OPT_JSON},
        {"limit-input-bytes", required_argument, NULL, OPT_L_INPUT},
        {"limit-vertices", required_argument, NULL, OPT_L_VERTS},
        {"limit-triangles", required_argument, NULL, OPT_L_TRIS},
        {"limit-face-vertices", required_argument, NULL, OPT_L_FACEV},
        {"limit-materials", required_argument, NULL, OPT_L_MATS},
        {"limit-line-length", required_argument, NULL, OPT_L_LINE},
        {"limit-texture-pixels", required_argument, NULL, OPT_L_TEXPX},
        {"limit-groups", required_argument, NULL, OPT_L_GROUPS},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    struct vt_convert_options opts;
    memset(&opts, 0, sizeof opts);
    const char *outdir = NULL;
    bool glb = false, json = false, quiet = false;
    int c;
    optind = 2;
    while ((c = getopt_long(argc, argv, "o:qh", longopts, NULL)) != -1) {
        uint64_t v = 0;
        bool bytes = c == OPT_L_INPUT || c == OPT_L_LINE;
        if (c >= OPT_L_INPUT && c <= OPT_L_GROUPS) {
            if (!parse_count(optarg, bytes, &v) ||
                ((c == OPT_L_FACEV || c == OPT_L_MATS || c == OPT_L_LINE || c == OPT_L_GROUPS) &&
                 v > UINT32_MAX)) {
                fprintf(stderr, "vitrine: bad number '%s' for --%s\n", optarg,
                        longopts[c - OPT_GLB + 2].name);
                return 2;
            }
        }
        switch (c) {
        case 'o': outdir = optarg; break;
        case 'q': quiet = true; break;
        case 'h': fputs(usage, stdout); return 0;
        case OPT_GLB: glb = true; break;
        case OPT_JSON: json = true; break;
        case OPT_CREASE: {
            char *end;
            double d = strtod(optarg, &end);
            if (*end || !(d >= 0 && d <= 180)) {
                fprintf(stderr, "vitrine: --crease-angle takes degrees from 0 to 180\n");
                return 2;
            }
            opts.crease_angle_deg = d == 0 ? -1 : d;
            break;
        }
        case OPT_THREADS: {
            char *end;
            long t = strtol(optarg, &end, 10);
            if (*end || t < 1 || t > 64) {
                fprintf(stderr, "vitrine: --threads takes 1 to 64\n");
                return 2;
            }
            opts.threads = (unsigned)t;
            break;
        }
        case OPT_L_INPUT: opts.limits.max_input_bytes = v; break;
        case OPT_L_VERTS: opts.limits.max_vertices = v; break;
        case OPT_L_TRIS: opts.limits.max_triangles = v; break;
        case OPT_L_FACEV: opts.limits.max_face_vertices = (uint32_t)v; break;
        case OPT_L_MATS: opts.limits.max_materials = (uint32_t)v; break;
        case OPT_L_LINE: opts.limits.max_line_length = (uint32_t)v; break;
        case OPT_L_TEXPX: opts.limits.max_texture_pixels = v; break;
        case OPT_L_GROUPS: opts.limits.max_groups = (uint32_t)v; break;
        default: fputs(usage, stderr); return 2;
        }
    }
    if (optind + 1 != argc) {
        fprintf(stderr, "vitrine: %s takes one input file\n%s", cmd, usage);
        return 2;
    }
    const char *input = argv[optind];
    char *d1 = strdup(input), *b1 = strdup(input);
    if (!d1 || !b1)
        return 3;
    const char *dir = dirname(d1), *base = basename(b1);
    char *defout = NULL;
    if (convert && !outdir) {
        size_t n = strlen(base);
        defout = malloc(n + 8);
        if (!defout)
            return 3;
        memcpy(defout, base, n + 1);
        if (n > 4 && strcasecmp(defout + n - 4, ".obj") == 0)
            defout[n - 4] = 0;
        else
            strcat(defout, ".gltf");
        outdir = defout;
    }

    struct vt_error err;
    memset(&err, 0, sizeof err);
    char msg[1024];
    struct vt_fileset *files = NULL;
    struct vt_model *model = NULL;
    int rc = 0;
    struct stat sb;
    if (stat(input, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        fprintf(stderr, "%s: %s\n", input, errno ? strerror(errno) : "not a regular file");
        rc = 1;
        goto out;
    }
    struct progress prog = {isatty(2) && !quiet && !json && sb.st_size > (16 << 20), now(), -1};
    opts.progress = on_progress;
    opts.progress_user = &prog;
    double t0 = now();
    if (vt_fileset_open_dir(&files, dir, &err) != VT_OK ||
        vt_model_convert(&model, files, base, &opts, &err) != VT_OK) {
        if (prog.on)
            fputs("\r\033[K", stderr);
        /* Errors name the file as the user gave it. */
        if (strcmp(err.file, base) == 0)
            snprintf(err.file, sizeof err.file, "%s", input);
        fprintf(stderr, "%s%s\n", vt_error_string(&err, msg, sizeof msg), limit_hint(&err));
        rc = err.status == VT_ERR_NOMEM ? 3 : 1;
        goto out;
    }
    if (convert) {
        if (vt_gltf_write(model, outdir, glb ? VT_GLTF_BINARY : VT_GLTF_SEPARATE, &err) != VT_OK) {
            fprintf(stderr, "%s\n", vt_error_string(&err, msg, sizeof msg));
            rc = 1;
            goto out;
        }
    }
    if (json)
        print_json(model);
    else if (!quiet)
        print_summary(input, model);
    if (convert && !quiet && !json)
        printf("wrote %s/%s in %.2f s\n", outdir, glb ? "model.glb" : "model.gltf", now() - t0);
out:
    vt_model_destroy(model);
    vt_fileset_destroy(files);
    free(d1);
    free(b1);
    free(defout);
    return rc;
}
