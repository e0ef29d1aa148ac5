/* vitrined-render: the thumbnail renderer, a long-lived child of vitrined.
 *
 *     vitrined-render [--memory BYTES] [--cache-bytes BYTES] [--read DIR]... [--write DIR]
 *
 * It opens one EGL context and compiles the shaders once, confines itself (below), says so on
 * stdout, then takes jobs on stdin, one line each, and answers each with one line on stdout:
 *
 *     render <TAB> GLTF <TAB> OUT.png <TAB> W <TAB> H <TAB> YAW <TAB> PITCH <TAB> RRGGBB
 *            [<TAB> ROOT]   (a scene: its URIs may go up the tree, within ROOT)
 *     -> ok <TAB> BYTES <TAB> LOAD_MS <TAB> DRAW_MS <TAB> ENCODE_MS
 *     -> error <TAB> CODE <TAB> MESSAGE          (the model cannot be drawn: CODE is a vt status)
 *
 *     at start: ready <TAB> FINGERPRINT (16 hex digits) <TAB> DESCRIPTION <TAB> CONFINEMENT
 *           or: fatal <TAB> MESSAGE, and exit status 3
 *
 * CONFINEMENT is "landlock N" (the ABI in force), or "none: WHY" where the kernel has no
 * Landlock or no --write was given. Before EGL starts, the process sets no_new_privs and its
 * limits (no core files, --memory of address space, FSIZE_LIMIT bytes a file) and confines
 * itself with Landlock (two stages: see "Confinement" below). When it reads its first job it
 * may only read (files and directories) beneath each --read DIR and MESA_SHADER_CACHE_DIR, and
 * read, create, write and remove regular files in --write DIR (no directories, links, devices,
 * sockets or FIFOs there); no other file, no execve, no TCP connection or port (ABI 4), no
 * signal or abstract socket outside itself (ABI 6). A kernel without Landlock leaves it held
 * by its limits only; Landlock failing where the kernel has it is fatal.
 *
 * OUT.png is written beside itself under a temporary name, fsynced and renamed into place: a
 * reader sees the whole file or none. (vitrined names an OUT inside --write DIR and moves the
 * file from there to where thumbnails live.) Loaded models stay in GL memory (most recently used
 * first, at most --cache-bytes, default 1 GiB) so that more views of one model skip the load;
 * a model is reloaded when its .gltf changes (inode or mtime). The process dies with vitrined
 * (PR_SET_PDEATHSIG); vitrined kills it when a job takes too long and starts another. */
#define _GNU_SOURCE
#include <vitrine/render.h>

#include "confine.h"
#include "store.h" /* vtd_write_all */

#include <vitrine/error.h> /* vt_fail */

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define MAX_SCENES    16
#define MAX_READ_DIRS 8
#define FSIZE_LIMIT   ((uint64_t)64 << 20) /* a 2048x2048 PNG is at most ~13 MB */

struct cached {
    char *path;
    dev_t dev;
    ino_t ino;
    struct timespec mtime;
    struct vtr_scene *scene;
    size_t bytes;
};

static struct cached cache[MAX_SCENES]; /* [0] most recently used */
static size_t ncached, cache_bytes, cache_limit = (size_t)1 << 30;

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

static void drop(struct vtr_renderer *r, size_t i)
{
    vtr_scene_destroy(r, cache[i].scene);
    cache_bytes -= cache[i].bytes;
    free(cache[i].path);
    memmove(&cache[i], &cache[i + 1], (ncached - i - 1) * sizeof *cache);
    ncached--;
}

/* The scene of path, from the cache or loaded (and cached). */
static enum vt_status scene_of(struct vtr_renderer *r, const char *path, const char *root,
                               struct vtr_scene **out, double *load_ms, struct vt_error *err)
{
    struct stat st;
    *load_ms = 0;
    if (stat(path, &st) != 0)
        return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "%s: %s", path, strerror(errno));
    for (size_t i = 0; i < ncached; i++) {
        if (strcmp(cache[i].path, path) != 0)
            continue;
        if (cache[i].dev == st.st_dev && cache[i].ino == st.st_ino &&
            cache[i].mtime.tv_sec == st.st_mtim.tv_sec &&
            cache[i].mtime.tv_nsec == st.st_mtim.tv_nsec) {
            struct cached hit = cache[i];
            memmove(&cache[1], &cache[0], i * sizeof *cache);
            cache[0] = hit;
            *out = hit.scene;
            return VT_OK;
        }
        drop(r, i); /* changed on disk */
        break;
    }
    double t0 = now_ms();
    struct vtr_scene *s;
    enum vt_status status = vtr_load_within(r, path, root, &s, err);
    *load_ms = now_ms() - t0;
    if (status != VT_OK)
        return status;
    size_t bytes = vtr_scene_bytes(s);
    while (ncached && (ncached == MAX_SCENES || cache_bytes + bytes > cache_limit))
        drop(r, ncached - 1);
    char *copy = strdup(path);
    if (!copy) {
        vtr_scene_destroy(r, s);
        return vt_fail_nomem(err);
    }
    memmove(&cache[1], &cache[0], ncached * sizeof *cache);
    cache[0] = (struct cached){copy, st.st_dev, st.st_ino, st.st_mtim, s, bytes};
    ncached++;
    cache_bytes += bytes;
    *out = s;
    return VT_OK;
}

/* out, all or nothing: a temporary beside it, fsynced, renamed. */
static enum vt_status publish(const char *out, const uint8_t *png, size_t n, struct vt_error *err)
{
    char tmp[4200];
    if (snprintf(tmp, sizeof tmp, "%s.XXXXXX", out) >= (int)sizeof tmp)
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "output path too long");
    int fd = mkostemp(tmp, O_CLOEXEC);
    if (fd < 0)
        return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "cannot create %s: %s", tmp, strerror(errno));
    bool ok = fchmod(fd, 0644) == 0 && vtd_write_all(fd, png, n) && fdatasync(fd) == 0;
    int e = errno;
    close(fd);
    if (ok && rename(tmp, out) == 0)
        return VT_OK;
    if (ok)
        e = errno;
    unlink(tmp);
    return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "cannot write %s: %s", out, strerror(e));
}

/* Splits line in place at tabs into at most max fields; returns how many. */
static int split(char *line, char **fields, int max)
{
    int n = 0;
    for (char *p = line; n < max;) {
        fields[n++] = p;
        char *tab = strchr(p, '\t');
        if (!tab)
            break;
        *tab = 0;
        p = tab + 1;
    }
    return n;
}

static bool parse_int(const char *s, int lo, int hi, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return false;
    *out = (int)v;
    return true;
}

static bool parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !isfinite(v))
        return false;
    *out = v;
    return true;
}

static bool parse_rgb(const char *s, float *rgb)
{
    if (strlen(s) != 6 || strspn(s, "0123456789abcdefABCDEF") != 6)
        return false;
    unsigned long v = strtoul(s, NULL, 16);
    rgb[0] = (float)((v >> 16) & 0xff) / 255.0f;
    rgb[1] = (float)((v >> 8) & 0xff) / 255.0f;
    rgb[2] = (float)(v & 0xff) / 255.0f;
    return true;
}

/* One line of the answer; the message's tabs and newlines become spaces. */
static void answer_error(const struct vt_error *err)
{
    char buf[900];
    vt_error_string(err, buf, sizeof buf);
    for (char *p = buf; *p; p++)
        if (*p == '\t' || *p == '\n' || *p == '\r')
            *p = ' ';
    printf("error\t%s\t%s\n", vt_status_name(err->status), buf);
}

static void job(struct vtr_renderer *r, char *line)
{
    char *f[10] = {0};
    struct vtr_view v;
    struct vt_error err = {0};
    int nf = split(line, f, 10);
    if ((nf != 8 && nf != 9) || strcmp(f[0], "render") != 0 ||
        !parse_int(f[3], VTR_MIN_SIDE, VTR_MAX_SIDE, &v.width) ||
        !parse_int(f[4], VTR_MIN_SIDE, VTR_MAX_SIDE, &v.height) || !parse_double(f[5], &v.yaw) ||
        !parse_double(f[6], &v.pitch) || !parse_rgb(f[7], v.background)) {
        vt_fail(&err, VT_ERR_INVALID, NULL, 0, 0, "malformed job line");
        answer_error(&err);
        return;
    }
    struct vtr_scene *s = NULL;
    double load_ms;
    enum vt_status st = scene_of(r, f[1], nf == 9 ? f[8] : NULL, &s, &load_ms, &err);
    uint8_t *png = NULL;
    size_t n = 0;
    struct vtr_timing t = {0};
    if (st == VT_OK)
        st = vtr_render_png(r, s, &v, &png, &n, &t, &err);
    if (st == VT_OK)
        st = publish(f[2], png, n, &err);
    free(png);
    if (st != VT_OK)
        answer_error(&err);
    else
        printf("ok\t%zu\t%.1f\t%.1f\t%.1f\n", n, load_ms, t.draw + t.read, t.encode);
}

/* ---- Confinement ---------------------------------------------------------------------------
 *
 * Landlock, as vitrined-worker's sandbox() but in two stages, because Landlock binds the thread
 * that asks and the threads it makes afterwards, not threads that already run, and EGL starts
 * Mesa's threads (llvmpipe's rasterisers, the shader cache's writer). Stage one, before EGL
 * starts: what a driver reads (the system's libraries and data, /proc, /sys, /dev; a few files
 * of /etc), the store's --read directories; writes only to --write, Mesa's shader cache and
 * /dev/dri. Every thread is bound by it. Stage two, once EGL runs and before any job is read,
 * on the thread that reads the jobs (and every thread it makes): read --read and the shader
 * cache, write --write, nothing else. The jobs' bytes (JSON, buffers, images) are only ever
 * handled by that thread; Mesa's own threads see GL's commands and data. */

/* Every rule of both stages names a directory or a file that may be missing (skipped), and
 * both handle ABI 6's scopes. */
#define CONFINE_FLAGS (VTD_CONFINE_SCOPED | VTD_CONFINE_ANY_PATH)

#define MAX_NV_NODES 16 /* with the rest, within VTD_CONFINE_MAX_RULES */

#define FS_OUT                                                                                     \
    (VTD_FS_READ | LANDLOCK_ACCESS_FS_WRITE_FILE | LANDLOCK_ACCESS_FS_MAKE_REG |                   \
     LANDLOCK_ACCESS_FS_REMOVE_FILE | VTD_FS_TRUNCATE)

/* A path that is not set (NULL) or empty names nothing to allow. */
static void add(struct vtd_confine_rules *rs, const char *path, uint64_t access)
{
    if (path && *path)
        vtd_confine_add(rs, path, access);
}

/* Stage one (see above). */
static bool confine_process(const char *const *reads, int nreads, const char *write, int abi)
{
    struct vtd_confine_rules rs = {.n = 0};
    static const char *const system[] = {"/usr",
                                         "/lib",
                                         "/lib64",
                                         "/lib32",
                                         "/proc",
                                         "/sys",
                                         "/dev",
                                         "/etc/ld.so.cache",
                                         "/etc/drirc",
                                         "/etc/glvnd",
                                         "/etc/nsswitch.conf",
                                         "/etc/passwd",
                                         "/etc/group",
                                         "/etc/localtime"};
    for (size_t i = 0; i < sizeof system / sizeof system[0]; i++)
        add(&rs, system[i], VTD_FS_READ);
    for (int i = 0; i < nreads; i++)
        add(&rs, reads[i], VTD_FS_READ);
    add(&rs, write, FS_OUT);
    add(&rs, getenv("MESA_SHADER_CACHE_DIR"),
        FS_OUT | LANDLOCK_ACCESS_FS_MAKE_DIR | LANDLOCK_ACCESS_FS_REMOVE_DIR);
    add(&rs, "/dev/dri", VTD_FS_READ | LANDLOCK_ACCESS_FS_WRITE_FILE);
    add(&rs, "/dev/null", LANDLOCK_ACCESS_FS_READ_FILE | LANDLOCK_ACCESS_FS_WRITE_FILE);
    /* NVIDIA's driver opens its device nodes read-write, straight under /dev. */
    static char nv[MAX_NV_NODES][64];
    DIR *dev = opendir("/dev");
    struct dirent *e;
    for (int k = 0; dev && k < MAX_NV_NODES && (e = readdir(dev));) {
        if (strncmp(e->d_name, "nvidia", 6) != 0 || strlen(e->d_name) > 40)
            continue;
        snprintf(nv[k], sizeof nv[k], "/dev/%.40s", e->d_name);
        add(&rs, nv[k++], LANDLOCK_ACCESS_FS_READ_FILE | LANDLOCK_ACCESS_FS_WRITE_FILE);
    }
    if (dev)
        closedir(dev);
    vtd_confine_add_sanitizer(&rs);
    return vtd_confine_restrict(&rs, abi, CONFINE_FLAGS);
}

/* Stage two (see above). The shader cache is only read from this thread: Mesa's cache writer,
 * a thread of stage one, still stores the shaders compiled for jobs. */
static bool confine_jobs(const char *const *reads, int nreads, const char *write, int abi)
{
    struct vtd_confine_rules rs = {.n = 0};
    for (int i = 0; i < nreads; i++)
        add(&rs, reads[i], VTD_FS_READ);
    add(&rs, write, FS_OUT);
    add(&rs, getenv("MESA_SHADER_CACHE_DIR"), VTD_FS_READ);
    vtd_confine_add_sanitizer(&rs);
    return vtd_confine_restrict(&rs, abi, CONFINE_FLAGS);
}

int main(int argc, char **argv)
{
    uint64_t memory = 0, limit = cache_limit;
    const char *reads[MAX_READ_DIRS], *write = NULL;
    int nreads = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--memory") && i + 1 < argc && vtd_parse_u64(argv[i + 1], &memory)) {
            i++;
        } else if (!strcmp(argv[i], "--cache-bytes") && i + 1 < argc &&
                   vtd_parse_u64(argv[i + 1], &limit)) {
            i++;
        } else if (!strcmp(argv[i], "--read") && i + 1 < argc && nreads < MAX_READ_DIRS) {
            reads[nreads++] = argv[++i];
        } else if (!strcmp(argv[i], "--write") && i + 1 < argc && !write) {
            write = argv[++i];
        } else {
            fprintf(stderr, "usage: vitrined-render [--memory BYTES] [--cache-bytes BYTES] "
                            "[--read DIR]... [--write DIR]\n");
            return 2;
        }
    }
    cache_limit = (size_t)limit;
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() == 1)
        return 1; /* the parent is gone already */
    signal(SIGPIPE, SIG_IGN);
    setvbuf(stdout, NULL, _IOLBF, 0);
    /* Batch work: below vitrined's polling threads (this thread's nice value, which Mesa's
     * threads inherit). */
    setpriority(PRIO_PROCESS, 0, 10);
    /* Limits and no_new_privs before EGL loads anything. */
#ifdef VTD_CONFINE_ASAN
    memory = 0; /* ASan reserves terabytes of shadow: no address-space limit under it */
#endif
    if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0 || !vtd_confine_limit(RLIMIT_CORE, 0, 0) ||
        !vtd_confine_limit(RLIMIT_FSIZE, FSIZE_LIMIT, FSIZE_LIMIT) ||
        (memory && !vtd_confine_limit(RLIMIT_AS, memory, memory))) {
        printf("fatal\tcannot set its limits: %s\n", strerror(errno));
        return 3;
    }
    int abi = write ? vtd_confine_abi() : 0;
    const char *mesa = getenv("MESA_SHADER_CACHE_DIR");
    if (abi && mesa && *mesa)
        mkdir(mesa, 0700); /* Mesa would make it later, when stage one no longer lets it */
    if (abi && !confine_process(reads, nreads, write, abi)) {
        printf("fatal\tcannot confine itself (Landlock): %s\n", strerror(errno));
        return 3;
    }
    struct vtr_renderer *r;
    struct vt_error err = {0};
    if (vtr_open(&r, &err) != VT_OK) {
        char buf[900];
        vt_error_string(&err, buf, sizeof buf);
        printf("fatal\t%s\n", buf);
        return 3;
    }
    /* Every byte of a job is read under these rules. */
    if (abi && !confine_jobs(reads, nreads, write, abi)) {
        printf("fatal\tcannot confine itself (Landlock): %s\n", strerror(errno));
        return 3;
    }
    char confinement[64];
    if (abi)
        snprintf(confinement, sizeof confinement, "landlock %d", abi);
    else
        snprintf(confinement, sizeof confinement, "none: %s",
                 write ? "this kernel has no Landlock"
                       : "vitrined named no directory to write (--write)");
    printf("ready\t%016llx\t%s\t%s\n", (unsigned long long)vtr_fingerprint(r), vtr_description(r),
           confinement);
    char *line = NULL;
    size_t cap = 0;
    ssize_t n;
    while ((n = getline(&line, &cap, stdin)) > 0) {
        if (line[n - 1] == '\n')
            line[n - 1] = 0;
        job(r, line);
    }
    free(line);
    while (ncached)
        drop(r, ncached - 1);
    /* No vtr_destroy: Mesa leaks at eglTerminate (PLATFORM.md), and the process ends here. */
    return 0;
}
