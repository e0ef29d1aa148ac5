/* vitrined-worker: converts one staged upload, in a process of its own.
 *
 *     vitrined-worker STAGE [--cpu S] [--memory BYTES] [--fsize BYTES] [--max-files N]
 *                           [--max-inflated BYTES] [--threads N]
 *
 * vitrined receives an upload into STAGE/original/ (files under names it chose, the client's
 * names only in STAGE/original/upload.json) and runs this program on it. The worker first limits
 * itself (CPU time, address space, file size, no core dumps, dies with its parent), then reads
 * the upload: gunzips what is gzip-compressed, unpacks zip archives (entry names checked,
 * inflated sizes counted, not trusted), converts the OBJ with libvitrine and writes, into STAGE:
 * model.gltf + model.bin + textures, model.glb, gzip copies of the manifest and buffer, and
 * meta.json. On a failure it writes STAGE/error.json ({error, message, file, line, column}) and
 * exits 1. Whatever else ends it (a signal, a limit) is reported by vitrined.
 *
 * Where the kernel has Landlock, the worker can then read and write nothing but STAGE.
 * `--probe FILE` checks that: it confines itself, tries to open FILE and exits 0 when it cannot.
 *
 * Exit status: 0 converted, 1 the upload cannot be converted (error.json says why), 2 usage.
 *
 * One file (past the ~800 lines a file keeps to) because it is one confined program: what it
 * reads, unpacks and writes, and how it limits itself, are reviewed together as the trust
 * boundary of an upload, and its parts share the job's state and its one way of failing. */
#define _GNU_SOURCE
#include "confine.h"
#include "store.h"

#include <vitrine/vitrine.h>

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <signal.h>
#include <unistd.h>
#include <zip.h>
#include <zlib.h>

/* One file of the model's set: bytes mapped from the upload or inflated into memory. */
struct item {
    char *name;
    uint8_t *data;
    size_t size;
    bool mapped; /* munmap, else free */
};

struct job {
    const char *stage;
    uint64_t max_inflated, inflated;
    unsigned max_files;
    struct item *items;
    size_t count, cap;
};

/* The failure reported to vitrined; the first one wins. */
static struct {
    bool set;
    char code[32];
    struct vt_error err;
} failure;

static bool fail(const char *code, const char *file, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static pthread_mutex_t failure_lock = PTHREAD_MUTEX_INITIALIZER;

static bool fail(const char *code, const char *file, const char *fmt, ...)
{
    pthread_mutex_lock(&failure_lock);
    bool first = !failure.set;
    failure.set = true;
    pthread_mutex_unlock(&failure_lock);
    if (!first)
        return false;
    snprintf(failure.code, sizeof failure.code, "%s", code);
    snprintf(failure.err.file, sizeof failure.err.file, "%s", file ? file : "");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(failure.err.message, sizeof failure.err.message, fmt, ap);
    va_end(ap);
    return false;
}

static char *path_in(const char *dir, const char *name)
{
    size_t n = strlen(dir) + strlen(name) + 2;
    char *p = malloc(n);
    if (p)
        snprintf(p, n, "%s/%s", dir, name);
    return p;
}

/* Writes text to STAGE/name under a temporary name, then renames it into place. */
static bool write_text(const char *stage, const char *name, const char *text)
{
    char tmpname[64];
    snprintf(tmpname, sizeof tmpname, ".%s.tmp", name);
    char *tmp = path_in(stage, tmpname), *dst = path_in(stage, name);
    bool ok = false;
    FILE *f = tmp && dst ? fopen(tmp, "wxe") : NULL;
    if (f) {
        ok = fputs(text, f) >= 0;
        ok = fclose(f) == 0 && ok;
        ok = ok && rename(tmp, dst) == 0;
        if (!ok)
            unlink(tmp);
    }
    free(tmp);
    free(dst);
    return ok;
}

static bool has_suffix(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && strcasecmp(s + n - m, suffix) == 0;
}

/* Archive clutter that is not part of any model. */
static bool junk(const char *name)
{
    const char *base = strrchr(name, '/');
    base = base ? base + 1 : name;
    return strncmp(name, "__MACOSX/", 9) == 0 || strncmp(base, "._", 2) == 0 ||
           strcmp(base, ".DS_Store") == 0 || strcmp(base, "Thumbs.db") == 0;
}

/* Gives back a file's bytes: mapped from the upload, or inflated into memory. */
static void release(uint8_t *data, size_t size, bool mapped)
{
    if (mapped)
        munmap(data, size ? size : 1);
    else
        free(data);
}

static bool add_item(struct job *j, const char *name, uint8_t *data, size_t size, bool mapped)
{
    if (j->count >= j->max_files) {
        release(data, size, mapped);
        return fail("too_large", name, "more than %u files in the upload (max-files)",
                    j->max_files);
    }
    for (size_t i = 0; i < j->count; i++) {
        if (strcmp(j->items[i].name, name) == 0) {
            release(data, size, mapped);
            return fail("bad_upload", name, "the upload holds two files with this name");
        }
    }
    if (j->count == j->cap) {
        size_t cap = j->cap ? j->cap * 2 : 16;
        struct item *v = realloc(j->items, cap * sizeof *v);
        if (!v)
            return fail("nomem", name, "out of memory");
        j->items = v;
        j->cap = cap;
    }
    char *n = strdup(name);
    if (!n)
        return fail("nomem", name, "out of memory");
    for (char *q = n; *q; q++)
        *q = *q == '\\' ? '/' : *q;
    j->items[j->count++] = (struct item){n, data, size, mapped};
    return true;
}

/* Counts inflated bytes against the upload's budget. */
static bool budget(struct job *j, const char *name, uint64_t more)
{
    if (more > j->max_inflated - j->inflated) {
        return fail("too_large", name, "the upload inflates to more than %llu bytes (max-inflated)",
                    (unsigned long long)j->max_inflated);
    }
    j->inflated += more;
    return true;
}

/* Gunzips data (all members) into a new buffer, within the budget. */
static bool gunzip(struct job *j, const char *name, const uint8_t *in, size_t n, uint8_t **out,
                   size_t *out_n)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK)
        return fail("nomem", name, "out of memory");
    size_t cap = n < (64u << 20) ? n * 4 + 4096 : n, len = 0;
    uint8_t *buf = malloc(cap);
    int rc = Z_OK;
    z.next_in = (Bytef *)in;
    bool ok = buf != NULL;
    size_t left = n;
    while (ok) {
        if (z.avail_in == 0 && left) {
            size_t chunk = left > (1u << 30) ? (1u << 30) : left;
            z.next_in = (Bytef *)in + (n - left);
            z.avail_in = (uInt)chunk;
            left -= chunk;
        }
        if (len == cap) {
            size_t ncap = cap * 2;
            uint8_t *b2 = realloc(buf, ncap);
            if (!b2) {
                ok = fail("nomem", name, "out of memory");
                break;
            }
            buf = b2;
            cap = ncap;
        }
        size_t room = cap - len > (1u << 30) ? (1u << 30) : cap - len;
        z.next_out = buf + len;
        z.avail_out = (uInt)room;
        rc = inflate(&z, Z_NO_FLUSH);
        size_t got = room - z.avail_out;
        if (!budget(j, name, got)) {
            ok = false;
            break;
        }
        len += got;
        if (rc == Z_STREAM_END) {
            /* Concatenated members (gzip a b > ab.gz) are one file. */
            if (z.avail_in == 0 && left == 0)
                break;
            if (inflateReset(&z) != Z_OK) {
                ok = fail("bad_upload", name, "corrupt gzip data");
                break;
            }
        } else if (rc != Z_OK && !(rc == Z_BUF_ERROR && z.avail_out == 0)) {
            ok = fail("bad_upload", name, "corrupt gzip data: %s",
                      z.msg ? z.msg : (rc == Z_BUF_ERROR ? "truncated" : "inflate failed"));
            break;
        }
    }
    inflateEnd(&z);
    if (!ok) {
        free(buf);
        return false;
    }
    *out = buf;
    *out_n = len;
    return true;
}

static bool is_gzip(const uint8_t *d, size_t n)
{
    return n >= 2 && d[0] == 0x1f && d[1] == 0x8b;
}

static bool is_zip(const uint8_t *d, size_t n)
{
    return n >= 4 && d[0] == 'P' && d[1] == 'K' &&
           ((d[2] == 3 && d[3] == 4) || (d[2] == 5 && d[3] == 6));
}

/* Adds a file, gunzipping it (name.gz -> name) when it is gzip data. */
static bool add_file(struct job *j, const char *name, uint8_t *data, size_t size, bool mapped)
{
    if (!is_gzip(data, size))
        return add_item(j, name, data, size, mapped);
    uint8_t *plain = NULL;
    size_t plain_n = 0;
    bool ok = gunzip(j, name, data, size, &plain, &plain_n);
    release(data, size, mapped);
    if (!ok)
        return false;
    char *n = strdup(name);
    if (!n) {
        free(plain);
        return fail("nomem", name, "out of memory");
    }
    if (has_suffix(n, ".gz"))
        n[strlen(n) - 3] = 0;
    ok = add_item(j, n, plain, plain_n, false);
    free(n);
    return ok;
}

/* Unpacks a zip archive: every entry's name checked, sizes counted as they inflate (the
 * directory's sizes are a claim, not a fact), at most max-files entries. */
static bool unzip(struct job *j, const char *zipname, const char *path)
{
    int zerr = 0;
    zip_t *za = zip_open(path, ZIP_RDONLY | ZIP_CHECKCONS, &zerr);
    if (!za) {
        zip_error_t e;
        zip_error_init_with_code(&e, zerr);
        fail("bad_upload", zipname, "not a readable zip archive: %s", zip_error_strerror(&e));
        zip_error_fini(&e);
        return false;
    }
    zip_int64_t n = zip_get_num_entries(za, 0);
    bool ok = true;
    if (n < 0 || (uint64_t)n > (uint64_t)j->max_files * 4 + 64)
        ok = fail("too_large", zipname, "the archive lists %lld entries (max-files is %u)",
                  (long long)n, j->max_files);
    for (zip_int64_t i = 0; ok && i < n; i++) {
        zip_stat_t st;
        if (zip_stat_index(za, (zip_uint64_t)i, 0, &st) != 0 || !(st.valid & ZIP_STAT_NAME)) {
            ok = fail("bad_upload", zipname, "entry %lld is unreadable", (long long)i);
            break;
        }
        const char *name = st.name;
        size_t nl = strlen(name);
        if (nl && (name[nl - 1] == '/' || name[nl - 1] == '\\'))
            continue; /* a directory */
        if (!vtd_upload_name_safe(name)) {
            ok = fail("bad_upload", zipname,
                      "entry '%.200s' has an unsafe path (absolute, '..' or control bytes)", name);
            break;
        }
        if (junk(name))
            continue;
        if ((st.valid & ZIP_STAT_ENCRYPTION_METHOD) && st.encryption_method != ZIP_EM_NONE) {
            ok = fail("unsupported", name, "encrypted zip entries are not supported");
            break;
        }
        uint64_t claim = (st.valid & ZIP_STAT_SIZE) ? st.size : 0;
        uint64_t comp = (st.valid & ZIP_STAT_COMP_SIZE) ? st.comp_size : 0;
        if (claim > j->max_inflated - j->inflated) {
            ok = budget(j, name, claim);
            break;
        }
        if (claim > (16u << 20) && comp && claim / comp > 1000) {
            ok =
                fail("too_large", name, "entry inflates %llu times its size: refused as a zip bomb",
                     (unsigned long long)(claim / comp));
            break;
        }
        zip_file_t *zf = zip_fopen_index(za, (zip_uint64_t)i, 0);
        if (!zf) {
            ok = fail("bad_upload", name, "cannot read the entry: %s", zip_strerror(za));
            break;
        }
        /* Read one byte past the claim to catch an entry that is longer than it says. */
        size_t cap = (size_t)claim + 1;
        uint8_t *buf = malloc(cap);
        size_t len = 0;
        while (ok && buf) {
            zip_int64_t r = zip_fread(zf, buf + len, cap - len);
            if (r < 0) {
                ok = fail("bad_upload", name, "corrupt entry: %s", zip_file_strerror(zf));
                break;
            }
            if (r == 0)
                break;
            len += (size_t)r;
            if (len == cap) {
                ok = fail("bad_upload", name, "the entry is longer than the archive says");
                break;
            }
        }
        if (!buf)
            ok = fail("nomem", name, "out of memory");
        zip_fclose(zf);
        if (ok && !budget(j, name, len))
            ok = false;
        if (ok)
            ok = add_file(j, name, buf, len, false);
        else
            free(buf);
    }
    zip_discard(za);
    return ok;
}

/* Maps one stored upload file read-only. */
static bool map_file(const char *path, const char *name, uint8_t **data, size_t *size)
{
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        if (fd >= 0)
            close(fd);
        return fail("io", name, "the stored upload is missing");
    }
    *size = (size_t)st.st_size;
    void *p = mmap(NULL, *size ? *size : 1, PROT_READ, MAP_PRIVATE, fd, 0);
    close(fd);
    if (p == MAP_FAILED)
        return fail("nomem", name, "cannot map the upload: %s", strerror(errno));
    *data = p;
    return true;
}

/* Drops the longest directory prefix all names share ("chair/chair.obj" -> "chair.obj"): an
 * archive of a folder converts like the folder's files. */
static void strip_common_dir(struct job *j)
{
    if (!j->count)
        return;
    size_t common = 0;
    const char *first = j->items[0].name;
    for (;;) {
        const char *slash = strchr(first + common, '/');
        if (!slash)
            break;
        size_t cand = (size_t)(slash - first) + 1;
        bool all = true;
        for (size_t i = 1; i < j->count && all; i++)
            all = strncmp(j->items[i].name, first, cand) == 0;
        if (!all)
            break;
        common = cand;
    }
    for (size_t i = 0; common && i < j->count; i++)
        memmove(j->items[i].name, j->items[i].name + common, strlen(j->items[i].name + common) + 1);
}

/* The OBJ to convert: the one the client named, else the only one. */
static const char *pick_obj(struct job *j, const char *wanted)
{
    if (wanted) {
        for (size_t i = 0; i < j->count; i++) {
            const char *n = j->items[i].name, *b = strrchr(n, '/');
            if (strcmp(n, wanted) == 0 || (b && strcmp(b + 1, wanted) == 0))
                return n;
        }
        fail("no_obj", wanted, "the upload has no file of this name (the obj parameter)");
        return NULL;
    }
    const char *found = NULL;
    size_t count = 0;
    char list[400] = "";
    for (size_t i = 0; i < j->count; i++) {
        if (!has_suffix(j->items[i].name, ".obj"))
            continue;
        if (count++ == 0)
            found = j->items[i].name;
        size_t l = strlen(list);
        if (l < sizeof list - 8)
            snprintf(list + l, sizeof list - l, "%s%s", l ? ", " : "", j->items[i].name);
    }
    if (count == 1)
        return found;
    if (count == 0)
        fail("no_obj", NULL, "the upload holds no .obj file");
    else
        fail("no_obj", NULL, "the upload holds %zu .obj files (%s): choose one with ?obj=NAME",
             count, list);
    return NULL;
}

/* Writes a gzip copy of STAGE/name as STAGE/name.gz when it saves at least a tenth. */
static bool gzip_copy(const char *stage, const char *name, int level)
{
    char gzname[64], tmpname[80];
    snprintf(gzname, sizeof gzname, "%s.gz", name);
    snprintf(tmpname, sizeof tmpname, ".%s.tmp", gzname);
    char *src = path_in(stage, name), *tmp = path_in(stage, tmpname), *dst = path_in(stage, gzname);
    uint8_t *data = NULL;
    size_t size = 0;
    bool ok = src && tmp && dst && map_file(src, name, &data, &size);
    if (ok && size > 256) {
        char mode[8];
        snprintf(mode, sizeof mode, "wb%d", level);
        gzFile gz = gzopen(tmp, mode);
        ok = gz != NULL;
        if (ok)
            gzbuffer(gz, 1 << 17);
        for (size_t off = 0; ok && off < size;) {
            unsigned chunk = size - off > (1u << 30) ? (1u << 30) : (unsigned)(size - off);
            ok = gzwrite(gz, data + off, chunk) == (int)chunk;
            off += chunk;
        }
        if (gz && gzclose(gz) != Z_OK)
            ok = false;
        struct stat st;
        if (ok && stat(tmp, &st) == 0 && (uint64_t)st.st_size * 10 < (uint64_t)size * 9)
            ok = rename(tmp, dst) == 0;
        unlink(tmp);
        if (!ok)
            fail("io", gzname, "cannot write the gzip copy: %s", strerror(errno));
    }
    if (data)
        munmap(data, size ? size : 1);
    free(src);
    free(tmp);
    free(dst);
    return ok;
}

struct gz_job {
    const char *stage;
    bool ok;
};

static void *gzip_both(void *arg)
{
    struct gz_job *g = arg;
    g->ok = gzip_copy(g->stage, "model.gltf", 9) && gzip_copy(g->stage, "model.bin", 1);
    return NULL;
}

static void add_size(cJSON *obj, const char *stage, const char *name)
{
    char *p = path_in(stage, name);
    struct stat st;
    if (p && stat(p, &st) == 0)
        cJSON_AddNumberToObject(obj, name, (double)st.st_size);
    free(p);
}

/* Client-given names may be in any encoding: JSON gets them as UTF-8 (Latin-1 read as such). */
static void add_utf8(cJSON *obj, const char *key, const char *s)
{
    char *u = vt_utf8_dup(s);
    cJSON_AddStringToObject(obj, key, u ? u : "?");
    free(u);
}

/* Landlock: after this the process may read and write only beneath `stage` (in sanitizer
 * builds also read /proc, /usr and its own directory, for their reports) and make no TCP
 * connections where the kernel can say so (ABI 4; no scopes of ABI 6). Every path must be a
 * directory. Returns the ABI version in force, 0 when the kernel has no Landlock, -1 on failure. */
static int sandbox(const char *stage)
{
    int abi = vtd_confine_abi();
    if (abi == 0)
        return 0;
    uint64_t in_stage = vtd_confine_fs_rights(abi) &
                        ~(uint64_t)(LANDLOCK_ACCESS_FS_EXECUTE | LANDLOCK_ACCESS_FS_MAKE_CHAR |
                                    LANDLOCK_ACCESS_FS_MAKE_SOCK | LANDLOCK_ACCESS_FS_MAKE_FIFO |
                                    LANDLOCK_ACCESS_FS_MAKE_BLOCK | LANDLOCK_ACCESS_FS_MAKE_SYM);
    struct vtd_confine_rules rs = {.n = 0};
    vtd_confine_add(&rs, stage, in_stage);
    vtd_confine_add_sanitizer(&rs);
    return vtd_confine_restrict(&rs, abi, 0) ? abi : -1;
}

static int run(struct job *j, const char *stage, unsigned threads)
{
    char *meta_path = path_in(stage, "original/upload.json");
    uint8_t *text = NULL;
    size_t tn = 0;
    if (!meta_path || !map_file(meta_path, "upload.json", &text, &tn)) {
        free(meta_path);
        return 1;
    }
    cJSON *up = cJSON_ParseWithLength((const char *)text, tn);
    munmap(text, tn ? tn : 1);
    free(meta_path);
    cJSON *files = cJSON_GetObjectItem(up, "files");
    if (!cJSON_IsArray(files)) {
        cJSON_Delete(up);
        fail("io", "upload.json", "the upload's record is unreadable");
        return 1;
    }
    bool ok = true;
    cJSON *f;
    cJSON_ArrayForEach(f, files) {
        const char *stored = cJSON_GetStringValue(cJSON_GetObjectItem(f, "stored"));
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItem(f, "name"));
        if (!stored || !name || strchr(stored, '/')) {
            ok = fail("io", "upload.json", "the upload's record is unreadable");
            break;
        }
        if (!vtd_upload_name_safe(name)) {
            ok = fail("bad_upload", name, "unsafe file name (absolute, '..' or control bytes)");
            break;
        }
        char rel[300];
        snprintf(rel, sizeof rel, "original/%s", stored);
        char *path = path_in(stage, rel);
        uint8_t *data = NULL;
        size_t size = 0;
        ok = path && map_file(path, name, &data, &size);
        if (ok && !is_zip(data, size) && has_suffix(name, ".zip")) {
            munmap(data, size ? size : 1);
            ok = fail("bad_upload", name, "not a zip archive");
        } else if (ok && is_zip(data, size)) {
            munmap(data, size ? size : 1);
            ok = unzip(j, name, path);
        } else if (ok) {
            ok = add_file(j, name, data, size, true);
        }
        free(path);
        if (!ok)
            break;
    }
    if (!ok) {
        cJSON_Delete(up);
        return 1;
    }
    strip_common_dir(j);
    const char *wanted = cJSON_GetStringValue(cJSON_GetObjectItem(up, "obj"));
    const char *obj = pick_obj(j, wanted);
    if (!obj) {
        cJSON_Delete(up);
        return 1;
    }

    struct vt_fileset *set = NULL;
    struct vt_model *model = NULL;
    enum vt_status st = vt_fileset_create(&set);
    for (size_t i = 0; st == VT_OK && i < j->count; i++) {
        st = vt_fileset_add_memory(set, j->items[i].name, j->items[i].data, j->items[i].size, 0);
        if (st != VT_OK)
            fail(st == VT_ERR_NOMEM ? "nomem" : "bad_upload", j->items[i].name,
                 "cannot add the file to the model's set");
    }
    struct vt_convert_options opts;
    memset(&opts, 0, sizeof opts);
    opts.threads = threads;
    struct vt_error err;
    memset(&err, 0, sizeof err);
    bool gz_ok = false;
    if (st == VT_OK) {
        st = vt_model_convert(&model, set, obj, &opts, &err);
        if (st == VT_OK)
            st = vt_gltf_write(model, stage, VT_GLTF_SEPARATE, &err);
        /* The gzip copies are made from model.gltf/.bin while model.glb is written. */
        struct gz_job gz = {stage, false};
        pthread_t gz_thread;
        bool gz_started = st == VT_OK && pthread_create(&gz_thread, NULL, gzip_both, &gz) == 0;
        if (st == VT_OK)
            st = vt_gltf_write(model, stage, VT_GLTF_BINARY, &err);
        if (gz_started)
            pthread_join(gz_thread, NULL);
        else if (st == VT_OK)
            gzip_both(&gz);
        gz_ok = gz.ok;
        if (st != VT_OK) {
            pthread_mutex_lock(&failure_lock);
            if (!failure.set) {
                failure.set = true;
                failure.err = err;
                snprintf(failure.code, sizeof failure.code, "%s", vt_status_name(st));
            }
            pthread_mutex_unlock(&failure_lock);
        }
    }
    ok = st == VT_OK && gz_ok;
    char *summary = ok ? vt_model_summary(model, NULL) : NULL;
    cJSON *meta = summary ? cJSON_Parse(summary) : NULL;
    free(summary);
    if (ok && !meta)
        ok = fail("nomem", NULL, "out of memory");
    if (ok) {
        /* meta.json: what the upload was, what it became. */
        const char *id = cJSON_GetStringValue(cJSON_GetObjectItem(up, "id"));
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItem(up, "name"));
        const char *created = cJSON_GetStringValue(cJSON_GetObjectItem(up, "created"));
        char display[256];
        if (!name || !*name) {
            const char *b = strrchr(obj, '/');
            snprintf(display, sizeof display, "%s", b ? b + 1 : obj);
            if (has_suffix(display, ".obj"))
                display[strlen(display) - 4] = 0;
            name = display;
        }
        cJSON_AddStringToObject(meta, "id", id ? id : "");
        add_utf8(meta, "name", name);
        cJSON_AddStringToObject(meta, "created", created ? created : "");
        add_utf8(meta, "obj", obj);
        cJSON *src = cJSON_AddObjectToObject(meta, "upload");
        cJSON_AddStringToObject(src, "kind", cJSON_GetStringValue(cJSON_GetObjectItem(up, "kind")));
        cJSON *names = cJSON_AddArrayToObject(src, "files");
        for (size_t i = 0; i < j->count; i++) {
            cJSON *e = cJSON_CreateObject();
            add_utf8(e, "name", j->items[i].name);
            cJSON_AddNumberToObject(e, "size", (double)j->items[i].size);
            cJSON_AddItemToArray(names, e);
        }
        cJSON *sizes = cJSON_AddObjectToObject(meta, "sizes");
        static const char *const outs[] = {"model.gltf", "model.bin", "model.glb", "model.gltf.gz",
                                           "model.bin.gz"};
        for (size_t i = 0; i < sizeof outs / sizeof outs[0]; i++)
            add_size(sizes, stage, outs[i]);
        char *text_out = cJSON_Print(meta);
        ok = text_out && write_text(stage, "meta.json", text_out);
        if (!ok)
            fail("io", "meta.json", "cannot write: %s", strerror(errno));
        free(text_out);
    }
    cJSON_Delete(meta);
    cJSON_Delete(up);
    vt_model_destroy(model);
    vt_fileset_destroy(set);
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc < 2 || argv[1][0] == '-') {
        fputs("usage: vitrined-worker STAGE [--cpu S] [--memory BYTES] [--fsize BYTES] "
              "[--max-files N] [--max-inflated BYTES] [--threads N] [--probe FILE]\n",
              stderr);
        return 2;
    }
    const char *stage = argv[1], *probe = NULL;
    uint64_t cpu = 120, memory = 4ull << 30, fsize = 8ull << 30, max_files = 256,
             max_inflated = 1ull << 30, threads = 2;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--probe")) {
            probe = argv[i + 1];
            continue;
        }
        uint64_t *dst = !strcmp(argv[i], "--cpu")            ? &cpu
                        : !strcmp(argv[i], "--memory")       ? &memory
                        : !strcmp(argv[i], "--fsize")        ? &fsize
                        : !strcmp(argv[i], "--max-files")    ? &max_files
                        : !strcmp(argv[i], "--max-inflated") ? &max_inflated
                        : !strcmp(argv[i], "--threads")      ? &threads
                                                             : NULL;
        if (!dst || !vtd_parse_u64(argv[i + 1], dst)) {
            fprintf(stderr, "vitrined-worker: bad option %s\n", argv[i]);
            return 2;
        }
    }
    if (argc % 2) {
        fprintf(stderr, "vitrined-worker: option %s needs a value\n", argv[argc - 1]);
        return 2;
    }
    /* Limits first, before any upload byte is read. The parent's death ends this process too. */
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() == 1)
        return 1;
    prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0);
    /* Batch work: below vitrined's polling threads, which answer every other client meanwhile
     * (this thread's nice value, which the parser threads inherit). */
    setpriority(PRIO_PROCESS, 0, 10);
    bool limited = vtd_confine_limit(RLIMIT_CPU, cpu, cpu + 5) &&
                   vtd_confine_limit(RLIMIT_FSIZE, fsize, fsize) &&
                   vtd_confine_limit(RLIMIT_CORE, 0, 0);
#ifndef VTD_CONFINE_ASAN
    /* AddressSanitizer reserves terabytes of address space: no RLIMIT_AS in such builds. */
    limited = limited && vtd_confine_limit(RLIMIT_AS, memory, memory);
#else
    (void)memory;
#endif
    if (!limited) {
        fprintf(stderr, "vitrined-worker: cannot set resource limits: %s\n", strerror(errno));
        return 2;
    }
    int abi = sandbox(stage);
    if (abi < 0) {
        fprintf(stderr, "vitrined-worker: cannot confine itself (Landlock): %s\n", strerror(errno));
        return 2;
    }
    if (probe) {
        /* --probe FILE: is the sandbox in force? Exit 0 when FILE (outside STAGE) cannot be
         * read, 1 when it can, 3 when this kernel has no Landlock. */
        int fd = open(probe, O_RDONLY | O_CLOEXEC);
        int e = errno;
        if (fd >= 0)
            close(fd);
        printf("landlock %d: reading %s: %s\n", abi, probe, fd >= 0 ? "allowed" : strerror(e));
        return abi == 0 ? 3 : fd >= 0 ? 1 : 0;
    }
    struct job j;
    memset(&j, 0, sizeof j);
    j.stage = stage;
    j.max_files = max_files > 100000 ? 100000 : (unsigned)max_files;
    j.max_inflated = max_inflated;
    int rc = run(&j, stage, threads > 64 ? 64 : (unsigned)threads);
    for (size_t i = 0; i < j.count; i++) {
        release(j.items[i].data, j.items[i].size, j.items[i].mapped);
        free(j.items[i].name);
    }
    free(j.items);
    if (rc != 0) {
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "error", failure.set ? failure.code : "io");
        add_utf8(e, "message", failure.set ? failure.err.message : "conversion failed");
        if (failure.err.file[0])
            add_utf8(e, "file", failure.err.file);
        if (failure.err.line)
            cJSON_AddNumberToObject(e, "line", failure.err.line);
        if (failure.err.column)
            cJSON_AddNumberToObject(e, "column", failure.err.column);
        char *text = cJSON_Print(e);
        if (!text || !write_text(stage, "error.json", text))
            fprintf(stderr, "vitrined-worker: cannot write error.json: %s\n", strerror(errno));
        free(text);
        cJSON_Delete(e);
    }
    return rc;
}
