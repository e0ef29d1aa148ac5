/* The model store: see store.h. */
#define _GNU_SOURCE
#include "store.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/openat2.h>
#include <pthread.h>
#include <sys/random.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#define SCENE_LOCKS 64

struct vtd_store {
    int root, models, tmp, scenes; /* directory fds */
    char *root_path;
    /* Replacing a scene and publishing its composed files take the lock of its id (hashed):
     * a file made from a replaced version never lands in the new version's ID.d. */
    pthread_mutex_t scene_locks[SCENE_LOCKS];
};

/* A descriptor's duplicate that no child inherits: other threads posix_spawn workers. */
static int dup_cloexec(int fd)
{
    return fcntl(fd, F_DUPFD_CLOEXEC, 0);
}

/* Creates a file of a name no other writer has (base, '.', 16 random hex digits, ".tmp", behind
 * a '.': never served, never listed) in dir, exclusively. Its fd (name in out), or -1. */
static int create_temp(int dir, const char *base, char *out, size_t size)
{
    for (int tries = 0; tries < 8; tries++) {
        uint64_t r;
        if (getrandom(&r, sizeof r, 0) != (ssize_t)sizeof r)
            r = (uint64_t)getpid() << 32 ^ (uint64_t)gettid() << 16 ^ (uint64_t)tries ^
                (uint64_t)time(NULL) << 40;
        if ((size_t)snprintf(out, size, ".%s.%016llx.tmp", base, (unsigned long long)r) >= size) {
            errno = ENAMETOOLONG;
            return -1;
        }
        int fd = openat(dir, out, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0640);
        if (fd >= 0 || errno != EEXIST)
            return fd;
    }
    return -1;
}

static bool is_temp_name(const char *name)
{
    size_t n = strlen(name);
    return name[0] == '.' && n > 5 && !strcmp(name + n - 4, ".tmp");
}

static pthread_mutex_t *scene_lock(struct vtd_store *s, const char *id)
{
    uint32_t h = 2166136261u;
    for (const char *p = id; *p; p++)
        h = (h ^ (unsigned char)*p) * 16777619u;
    return &s->scene_locks[h % SCENE_LOCKS];
}

struct vtd_stage {
    struct vtd_store *store;
    int dir;
    char id[VTD_ID_LEN + 1];
    char *path;
};

static enum vt_status fail(struct vt_error *err, enum vt_status st, const char *what,
                           const char *fmt, ...) __attribute__((format(printf, 4, 5)));

static enum vt_status fail(struct vt_error *err, enum vt_status st, const char *what,
                           const char *fmt, ...)
{
    if (!err)
        return st;
    memset(err, 0, sizeof *err);
    err->status = st;
    snprintf(err->file, sizeof err->file, "%s", what ? what : "");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->message, sizeof err->message, fmt, ap);
    va_end(ap);
    return st;
}

bool vtd_id_valid(const char *id)
{
    if (!id)
        return false;
    size_t n = 0;
    for (; id[n]; n++) {
        char c = id[n];
        if (!((c >= 'a' && c <= 'z') || (c >= '2' && c <= '7')) || n >= VTD_ID_LEN)
            return false;
    }
    return n == VTD_ID_LEN;
}

bool vtd_name_valid(const char *name)
{
    if (!name || !name[0] || name[0] == '.')
        return false;
    size_t n = 0;
    for (; name[n]; n++) {
        unsigned char c = (unsigned char)name[n];
        if (c == '/' || c == '\\' || c < 0x20 || c == 0x7f || n >= 200)
            return false;
    }
    return true;
}

bool vtd_upload_name_safe(const char *name)
{
    size_t n = name ? strlen(name) : 0;
    if (n == 0 || n > 1024 || name[0] == '/' || name[0] == '\\')
        return false;
    if (n >= 2 && name[1] == ':')
        return false; /* C:\... */
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)name[i];
        if (c < 0x20 || c == 0x7f)
            return false;
        if (c == '%' && isxdigit((unsigned char)name[i + 1]) &&
            isxdigit((unsigned char)name[i + 2]))
            return false; /* percent-encoded: what it decodes to is not checked, so refuse it */
        bool seg = i == 0 || name[i - 1] == '/' || name[i - 1] == '\\';
        if (seg && c == '.' && name[i + 1] == '.' &&
            (!name[i + 2] || name[i + 2] == '/' || name[i + 2] == '\\'))
            return false;
    }
    return true;
}

/* Removes everything below directory fd dir (not following links), then nothing else. */
static void remove_tree_at(int parent, const char *name)
{
    int dir = openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (dir >= 0) {
        DIR *d = fdopendir(dir);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d))) {
                if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
                    continue;
                if (unlinkat(dirfd(d), e->d_name, 0) != 0 && errno == EISDIR)
                    remove_tree_at(dirfd(d), e->d_name);
            }
            closedir(d);
        } else {
            close(dir);
        }
    }
    unlinkat(parent, name, AT_REMOVEDIR);
}

static int open_subdir(int parent, const char *name)
{
    if (mkdirat(parent, name, 0755) != 0 && errno != EEXIST)
        return -1;
    return openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
}

enum vt_status vtd_store_open(struct vtd_store **out, const char *root, struct vt_error *err)
{
    *out = NULL;
    if (mkdir(root, 0755) != 0 && errno != EEXIST)
        return fail(err, VT_ERR_IO, root, "cannot create the data directory: %s", strerror(errno));
    struct vtd_store *s = calloc(1, sizeof *s);
    if (!s)
        return fail(err, VT_ERR_NOMEM, root, "out of memory");
    s->models = s->tmp = s->scenes = -1;
    for (int i = 0; i < SCENE_LOCKS; i++)
        pthread_mutex_init(&s->scene_locks[i], NULL);
    s->root = open(root, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    s->root_path = strdup(root);
    if (s->root < 0 || !s->root_path) {
        enum vt_status st =
            fail(err, VT_ERR_IO, root, "cannot open the data directory: %s", strerror(errno));
        vtd_store_close(s);
        return st;
    }
    s->models = open_subdir(s->root, "models");
    s->tmp = open_subdir(s->root, "tmp");
    s->scenes = open_subdir(s->root, "scenes");
    if (s->models < 0 || s->tmp < 0 || s->scenes < 0) {
        enum vt_status st =
            fail(err, VT_ERR_IO, root, "cannot open models/ and tmp/: %s", strerror(errno));
        vtd_store_close(s);
        return st;
    }
    /* What an interrupted upload or delete left behind is never served: remove it. */
    int d2 = dup_cloexec(s->tmp);
    DIR *d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (d) {
        rewinddir(d); /* a dup shares the offset: start at the beginning */
        struct dirent *e;
        while ((e = readdir(d))) {
            if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
                remove_tree_at(s->tmp, e->d_name);
        }
        closedir(d);
    } else if (d2 >= 0) {
        close(d2);
    }
    /* And the scene documents' temporaries (.ID.json.RANDOM.tmp) a crash left. */
    d2 = dup_cloexec(s->scenes);
    d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (d) {
        rewinddir(d);
        struct dirent *e;
        while ((e = readdir(d))) {
            size_t n = strlen(e->d_name);
            if (is_temp_name(e->d_name)) {
                unlinkat(s->scenes, e->d_name, 0);
            } else if (n == VTD_ID_LEN + 2 && !strcmp(e->d_name + VTD_ID_LEN, ".d")) {
                /* A scene's composed files are written without fsync (they are a cache of
                 * its document, made again on demand): after a crash any of them may be
                 * empty, so none counts until composed again (ID.d/version says which
                 * version the others are of). */
                int sd = openat(s->scenes, e->d_name,
                                O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
                if (sd >= 0) {
                    unlinkat(sd, "version", 0);
                    close(sd);
                }
            }
        }
        closedir(d);
    } else if (d2 >= 0) {
        close(d2);
    }
    *out = s;
    return VT_OK;
}

void vtd_store_close(struct vtd_store *s)
{
    if (!s)
        return;
    if (s->root >= 0)
        close(s->root);
    if (s->models >= 0)
        close(s->models);
    if (s->tmp >= 0)
        close(s->tmp);
    if (s->scenes >= 0)
        close(s->scenes);
    for (int i = 0; i < SCENE_LOCKS; i++)
        pthread_mutex_destroy(&s->scene_locks[i]);
    free(s->root_path);
    free(s);
}

bool vtd_new_id(char out[VTD_ID_LEN + 1])
{
    unsigned char r[16];
    size_t got = 0;
    while (got < sizeof r) {
        ssize_t n = getrandom(r + got, sizeof r - got, 0);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            return false;
        }
        got += (size_t)n;
    }
    static const char b32[] = "abcdefghijklmnopqrstuvwxyz234567";
    for (int i = 0; i < VTD_ID_LEN; i++) {
        int bit = i * 5;
        unsigned v = (unsigned)r[bit / 8] << 8 | (bit / 8 + 1 < 16 ? r[bit / 8 + 1] : 0);
        out[i] = b32[(v >> (11 - bit % 8)) & 31];
    }
    out[VTD_ID_LEN] = 0;
    return true;
}

enum vt_status vtd_stage_begin(struct vtd_store *s, struct vtd_stage **out, struct vt_error *err)
{
    *out = NULL;
    struct vtd_stage *g = calloc(1, sizeof *g);
    if (!g)
        return fail(err, VT_ERR_NOMEM, NULL, "out of memory");
    g->store = s;
    g->dir = -1;
    for (int tries = 0; tries < 8 && g->dir < 0; tries++) {
        if (!vtd_new_id(g->id))
            break;
        if (mkdirat(s->tmp, g->id, 0755) == 0)
            g->dir = openat(s->tmp, g->id, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
        else if (errno != EEXIST)
            break;
    }
    size_t n = strlen(s->root_path) + VTD_ID_LEN + 8;
    g->path = malloc(n);
    if (g->dir < 0 || !g->path) {
        enum vt_status st =
            fail(err, VT_ERR_IO, "tmp", "cannot create a staging directory: %s", strerror(errno));
        free(g->path);
        if (g->dir >= 0)
            close(g->dir);
        free(g);
        return st;
    }
    snprintf(g->path, n, "%s/tmp/%s", s->root_path, g->id);
    *out = g;
    return VT_OK;
}

const char *vtd_stage_id(const struct vtd_stage *g)
{
    return g->id;
}

const char *vtd_stage_path(const struct vtd_stage *g)
{
    return g->path;
}

int vtd_stage_subdir(struct vtd_stage *g, const char *name)
{
    if (!vtd_name_valid(name)) {
        errno = EINVAL;
        return -1;
    }
    return open_subdir(g->dir, name);
}

bool vtd_write_all(int fd, const void *data, size_t n)
{
    const char *p = data;
    while (n) {
        ssize_t w = write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return false;
        }
        if (w == 0)
            return false;
        p += w;
        n -= (size_t)w;
    }
    return true;
}

enum vt_status vtd_stage_write(struct vtd_stage *g, const char *name, const void *data, size_t n,
                               struct vt_error *err)
{
    if (!vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, name, "not a plain file name");
    int fd = openat(g->dir, name, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0)
        return fail(err, VT_ERR_IO, name, "cannot create: %s", strerror(errno));
    bool ok = vtd_write_all(fd, data, n);
    int e = errno;
    if (close(fd) != 0 && ok) {
        ok = false;
        e = errno;
    }
    if (!ok)
        return fail(err, VT_ERR_IO, name, "write failed: %s", strerror(e));
    return VT_OK;
}

/* fsyncs every regular file in dir, and dir itself. */
static bool sync_dir(int dir)
{
    int d2 = dup_cloexec(dir);
    DIR *d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (!d) {
        if (d2 >= 0)
            close(d2);
        return false;
    }
    rewinddir(d); /* a dup shares the offset: start at the beginning */
    bool ok = true;
    struct dirent *e;
    while (ok && (e = readdir(d))) {
        if (e->d_name[0] == '.' && (!e->d_name[1] || (e->d_name[1] == '.' && !e->d_name[2])))
            continue;
        struct stat lst;
        if (fstatat(dir, e->d_name, &lst, AT_SYMLINK_NOFOLLOW) != 0) {
            ok = false;
            break;
        }
        if (!S_ISREG(lst.st_mode) && !S_ISDIR(lst.st_mode))
            continue; /* links and others hold no data of ours; they are never served */
        int fd = openat(dir, e->d_name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
        if (fd < 0) {
            ok = false;
            break;
        }
        struct stat st;
        if (fstat(fd, &st) != 0)
            ok = false;
        else if (S_ISDIR(st.st_mode))
            ok = sync_dir(fd);
        else if (fsync(fd) != 0)
            ok = false;
        close(fd);
    }
    closedir(d);
    return ok && fsync(dir) == 0;
}

enum vt_status vtd_stage_commit(struct vtd_stage *g, struct vt_error *err)
{
    struct vtd_store *s = g->store;
    enum vt_status st = VT_OK;
    /* A failed fsync is a failed upload: nothing is published that might not be on disk. */
    if (!sync_dir(g->dir))
        st = fail(err, VT_ERR_IO, g->id, "cannot flush the model to disk: %s", strerror(errno));
    else if (renameat(s->tmp, g->id, s->models, g->id) != 0)
        st = fail(err, VT_ERR_IO, g->id, "cannot publish: %s", strerror(errno));
    else if (fsync(s->models) != 0)
        st = fail(err, VT_ERR_IO, g->id, "cannot flush the models directory: %s", strerror(errno));
    if (st != VT_OK) {
        /* Not published (or not durably): take it back. */
        if (faccessat(s->models, g->id, F_OK, AT_SYMLINK_NOFOLLOW) == 0)
            remove_tree_at(s->models, g->id);
        vtd_stage_abort(g);
        return st;
    }
    close(g->dir);
    free(g->path);
    free(g);
    return VT_OK;
}

void vtd_stage_abort(struct vtd_stage *g)
{
    if (!g)
        return;
    close(g->dir);
    remove_tree_at(g->store->tmp, g->id);
    free(g->path);
    free(g);
}

static int id_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

enum vt_status vtd_store_list(struct vtd_store *s, char ***ids, size_t *count, struct vt_error *err)
{
    *ids = NULL;
    *count = 0;
    int d2 = dup_cloexec(s->models);
    DIR *d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (!d) {
        if (d2 >= 0)
            close(d2);
        return fail(err, VT_ERR_IO, "models", "cannot list: %s", strerror(errno));
    }
    rewinddir(d); /* a dup shares the offset: start at the beginning */
    size_t n = 0, cap = 0;
    char **v = NULL;
    struct dirent *e;
    enum vt_status st = VT_OK;
    while ((e = readdir(d))) {
        if (!vtd_id_valid(e->d_name))
            continue;
        if (n == cap) {
            cap = cap ? cap * 2 : 16;
            char **v2 = realloc(v, cap * sizeof *v2);
            if (!v2) {
                st = fail(err, VT_ERR_NOMEM, NULL, "out of memory");
                break;
            }
            v = v2;
        }
        if (!(v[n] = strdup(e->d_name))) {
            st = fail(err, VT_ERR_NOMEM, NULL, "out of memory");
            break;
        }
        n++;
    }
    closedir(d);
    if (st != VT_OK) {
        for (size_t i = 0; i < n; i++)
            free(v[i]);
        free(v);
        return st;
    }
    if (n)
        qsort(v, n, sizeof *v, id_cmp);
    *ids = v;
    *count = n;
    return VT_OK;
}

/* Opens rel = DIR/NAME or DIR/SUB/NAME (thumbs/, a scene's primitive/) beneath the directory
 * base (models/: DIR is a model's id; scenes/: ID.d) for reading: a regular file, no symbolic
 * link on the way. The callers check every part of rel. */
static enum vt_status open_beneath(int base, const char *dirname, const char *rel,
                                   const char *name, int *fd, struct stat *st,
                                   struct vt_error *err)
{
    /* One openat2 resolves REL beneath base with no symbolic link anywhere on the way;
     * kernels without it (before 5.6) take the step-by-step path. */
    struct open_how how = {.flags = O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC,
                           .resolve = RESOLVE_NO_SYMLINKS | RESOLVE_BENEATH};
    int f = (int)syscall(SYS_openat2, base, rel, &how, sizeof how);
    int e = errno;
    if (f < 0 && (e == ENOSYS || e == EPERM)) {
        int dir = openat(base, dirname, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
        if (dir < 0)
            return fail(err, VT_ERR_IO, dirname, "%s", strerror(errno));
        const char *sub = rel + strlen(dirname) + 1, *slash = strchr(sub, '/');
        if (slash) {
            char part[256];
            snprintf(part, sizeof part, "%.*s", (int)(slash - sub), sub);
            int t = openat(dir, part, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
            close(dir);
            if (t < 0)
                return fail(err, VT_ERR_IO, name, "%s", strerror(errno));
            dir = t;
        }
        f = openat(dir, name, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        e = errno;
        close(dir);
    } else if (f < 0 && e == ELOOP) {
        e = ENOENT; /* a link: as if it were not there */
    }
    if (f < 0)
        return fail(err, VT_ERR_IO, name, "%s", strerror(e));
    if (fstat(f, st) != 0 || !S_ISREG(st->st_mode)) {
        close(f);
        return fail(err, VT_ERR_IO, name, "%s", strerror(ENOENT));
    }
    *fd = f;
    return VT_OK;
}

enum vt_status vtd_store_open_file(struct vtd_store *s, const char *id, const char *name, int *fd,
                                   struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a model id");
    if (!vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, name, "not a plain file name");
    char rel[VTD_ID_LEN + 2 + 256];
    snprintf(rel, sizeof rel, "%s/%s", id, name);
    return open_beneath(s->models, id, rel, name, fd, st, err);
}

enum vt_status vtd_store_open_thumb(struct vtd_store *s, const char *id, const char *name,
                                    int *fd, struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a model id");
    if (!vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, name, "not a plain file name");
    char rel[VTD_ID_LEN + 16 + 256];
    snprintf(rel, sizeof rel, "%s/thumbs/%s", id, name);
    return open_beneath(s->models, id, rel, name, fd, st, err);
}

/* For a renderer: dir's thumbs/ made (dir, ROOT/FOLDER, is closed), and the paths of its
 * document ROOT/FOLDER/DOC and of thumbs/NAME. */
static enum vt_status thumb_paths(struct vtd_store *s, int dir, const char *id,
                                  const char *folder, const char *doc, const char *name,
                                  char *gltf, size_t gltf_size, char *out, size_t out_size,
                                  struct vt_error *err)
{
    int t = dir >= 0 ? open_subdir(dir, "thumbs") : -1;
    int e = errno;
    if (dir >= 0)
        close(dir);
    if (t < 0)
        return fail(err, VT_ERR_IO, id, "cannot make %s/thumbs/: %s", folder, strerror(e));
    close(t);
    if ((size_t)snprintf(gltf, gltf_size, "%s/%s/%s", s->root_path, folder, doc) >= gltf_size ||
        (size_t)snprintf(out, out_size, "%s/%s/thumbs/%s", s->root_path, folder, name) >= out_size)
        return fail(err, VT_ERR_INVALID, id, "the data directory's path is too long");
    return VT_OK;
}

enum vt_status vtd_store_thumb_paths(struct vtd_store *s, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err)
{
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, id, "not a model id or file name");
    int dir = openat(s->models, id, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (dir < 0)
        return fail(err, VT_ERR_IO, id, "%s", strerror(errno));
    char folder[VTD_ID_LEN + 8];
    snprintf(folder, sizeof folder, "models/%s", id);
    return thumb_paths(s, dir, id, folder, "model.gltf", name, gltf, gltf_size, out, out_size, err);
}

struct thumb_file {
    char name[256];
    off_t size;
    struct timespec mtime;
};

static int older_first(const void *a, const void *b)
{
    const struct timespec *x = &((const struct thumb_file *)a)->mtime,
                          *y = &((const struct thumb_file *)b)->mtime;
    if (x->tv_sec != y->tv_sec)
        return x->tv_sec < y->tv_sec ? -1 : 1;
    return (x->tv_nsec > y->tv_nsec) - (x->tv_nsec < y->tv_nsec);
}

/* Removes the oldest PNGs of the thumbnail directory dir (closed here) until the others take
 * at most max_bytes (keep and keep2 never removed nor counted), and temporaries older than a
 * minute. */
static void trim_dir(int dir, uint64_t max_bytes, const char *keep, const char *keep2)
{
    DIR *d = fdopendir(dir);
    if (!d) {
        close(dir);
        return;
    }
    struct thumb_file *files = NULL;
    size_t n = 0, cap = 0;
    uint64_t total = 0;
    time_t now = time(NULL);
    struct dirent *e;
    while ((e = readdir(d))) {
        struct stat st;
        if (e->d_name[0] == '.' || fstatat(dirfd(d), e->d_name, &st, AT_SYMLINK_NOFOLLOW) != 0 ||
            !S_ISREG(st.st_mode))
            continue;
        /* A renderer killed mid-write leaves NAME.png.XXXXXX: gone after a minute. */
        size_t len = strlen(e->d_name);
        if (len < 4 || strcmp(e->d_name + len - 4, ".png") != 0) {
            if (now - st.st_mtime > 60)
                unlinkat(dirfd(d), e->d_name, 0);
            continue;
        }
        if ((keep && !strcmp(e->d_name, keep)) || (keep2 && !strcmp(e->d_name, keep2)))
            continue;
        if (n == cap) {
            size_t c = cap ? cap * 2 : 32;
            struct thumb_file *g = realloc(files, c * sizeof *g);
            if (!g)
                break;
            files = g;
            cap = c;
        }
        snprintf(files[n].name, sizeof files[n].name, "%s", e->d_name);
        files[n].size = st.st_size;
        files[n].mtime = st.st_mtim;
        total += (uint64_t)st.st_size;
        n++;
    }
    if (n)
        qsort(files, n, sizeof *files, older_first);
    for (size_t i = 0; i < n && total > max_bytes; i++) {
        if (unlinkat(dirfd(d), files[i].name, 0) == 0)
            total -= (uint64_t)files[i].size;
    }
    free(files);
    closedir(d);
}

void vtd_store_trim_thumbs(struct vtd_store *s, const char *id, uint64_t max_bytes,
                           const char *keep, const char *keep2)
{
    if (!vtd_id_valid(id))
        return;
    char rel[VTD_ID_LEN + 8];
    snprintf(rel, sizeof rel, "%s/thumbs", id);
    int dir = openat(s->models, rel, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (dir >= 0)
        trim_dir(dir, max_bytes, keep, keep2);
}

enum vt_status vtd_store_read_file(struct vtd_store *s, const char *id, const char *name,
                                   char **data, size_t *size, size_t max, struct vt_error *err)
{
    *data = NULL;
    *size = 0;
    int fd;
    struct stat st;
    enum vt_status rc = vtd_store_open_file(s, id, name, &fd, &st, err);
    if (rc != VT_OK)
        return rc;
    if ((uint64_t)st.st_size > max) {
        close(fd);
        return fail(err, VT_ERR_LIMIT, name, "larger than %zu bytes", max);
    }
    size_t n = (size_t)st.st_size;
    errno = 0;
    char *buf = vtd_read_fd(fd, n);
    close(fd);
    if (!buf)
        return fail(err, errno == ENOMEM ? VT_ERR_NOMEM : VT_ERR_IO, name, "cannot read");
    *data = buf;
    *size = n;
    return VT_OK;
}

char *vtd_read_fd(int fd, size_t n)
{
    char *buf = malloc(n + 1);
    size_t got = 0;
    while (buf && got < n) {
        ssize_t r = pread(fd, buf + got, n - got, (off_t)got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            break;
        got += (size_t)r;
    }
    if (buf && got != n) {
        free(buf);
        return NULL;
    }
    if (buf)
        buf[n] = 0;
    return buf;
}

enum vt_status vtd_store_remove(struct vtd_store *s, const char *id, struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a model id");
    char gone[VTD_ID_LEN + 8];
    snprintf(gone, sizeof gone, "del-%s", id);
    /* One rename unpublishes it; the files go afterwards (or at the next start). */
    if (renameat(s->models, id, s->tmp, gone) != 0)
        return fail(err, VT_ERR_IO, id, "%s", strerror(errno));
    if (fsync(s->models) != 0)
        return fail(err, VT_ERR_IO, id, "cannot flush the models directory: %s", strerror(errno));
    remove_tree_at(s->tmp, gone);
    return VT_OK;
}

/* ---- Scenes: ROOT/scenes/ID.json ------------------------------------------------------------ */

/* Moves scenes/ID.d (the old version's renderings) into tmp/ as gone (filled; "" when there
 * was none): unpublished at once, removed afterwards with remove_tree_at(s->tmp, gone), or at
 * the next start. Under the scene's lock. */
static void scene_dir_away(struct vtd_store *s, const char *id, char *gone, size_t size)
{
    char name[VTD_ID_LEN + 4], r[VTD_ID_LEN + 1];
    snprintf(name, sizeof name, "%s.d", id);
    if (!vtd_new_id(r))
        snprintf(r, sizeof r, "%lx", (unsigned long)gettid());
    snprintf(gone, size, "sdel-%s-%s", id, r);
    if (renameat(s->scenes, name, s->tmp, gone) == 0)
        return;
    if (errno != ENOENT)
        remove_tree_at(s->scenes, name); /* cannot move it: remove it in place */
    gone[0] = 0;
}

enum vt_status vtd_scene_write(struct vtd_store *s, const char *id, const char *text, size_t n,
                               struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8], tmp[VTD_ID_LEN + 40], gone[2 * VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    /* A temporary of its own: two PUTs of one scene each write a whole file, the last rename
     * wins. */
    int fd = create_temp(s->scenes, name, tmp, sizeof tmp);
    if (fd < 0)
        return fail(err, VT_ERR_IO, name, "%s", strerror(errno));
    bool ok = vtd_write_all(fd, text, n) && fsync(fd) == 0;
    int e = errno;
    if (close(fd) != 0 && ok) {
        ok = false;
        e = errno;
    }
    gone[0] = 0;
    if (ok) {
        /* The old version's renderings go first, in the same lock as the rename: a file
         * composed from the old version is never found beside the new one. */
        pthread_mutex_t *lock = scene_lock(s, id);
        pthread_mutex_lock(lock);
        scene_dir_away(s, id, gone, sizeof gone);
        if (renameat(s->scenes, tmp, s->scenes, name) != 0 || fsync(s->scenes) != 0) {
            ok = false;
            e = errno;
        }
        pthread_mutex_unlock(lock);
    }
    if (gone[0])
        remove_tree_at(s->tmp, gone);
    if (!ok) {
        unlinkat(s->scenes, tmp, 0);
        return fail(err, VT_ERR_IO, name, "cannot write: %s", strerror(e));
    }
    return VT_OK;
}

enum vt_status vtd_scene_stat(struct vtd_store *s, const char *id, struct stat *st,
                              struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    if (fstatat(s->scenes, name, st, AT_SYMLINK_NOFOLLOW) != 0)
        return fail(err, VT_ERR_IO, name, "%s", strerror(errno));
    if (!S_ISREG(st->st_mode))
        return fail(err, VT_ERR_IO, name, "not a readable scene");
    return VT_OK;
}

enum vt_status vtd_scene_read(struct vtd_store *s, const char *id, char **text, size_t *n,
                              struct stat *st, struct vt_error *err)
{
    *text = NULL;
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    int fd = openat(s->scenes, name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0)
        return fail(err, VT_ERR_IO, name, "%s", strerror(errno));
    if (fstat(fd, st) != 0 || !S_ISREG(st->st_mode) || st->st_size > (64 << 20)) {
        close(fd);
        return fail(err, VT_ERR_IO, name, "not a readable scene");
    }
    *text = vtd_read_fd(fd, (size_t)st->st_size);
    close(fd);
    if (!*text)
        return fail(err, VT_ERR_NOMEM, name, "cannot read");
    *n = (size_t)st->st_size;
    return VT_OK;
}

enum vt_status vtd_scene_remove(struct vtd_store *s, const char *id, struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8], gone[2 * VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    pthread_mutex_t *lock = scene_lock(s, id);
    pthread_mutex_lock(lock);
    int e = 0;
    if (faccessat(s->scenes, name, F_OK, AT_SYMLINK_NOFOLLOW) != 0) {
        e = errno;
        gone[0] = 0;
    } else {
        scene_dir_away(s, id, gone, sizeof gone);
        if (unlinkat(s->scenes, name, 0) != 0)
            e = errno;
    }
    pthread_mutex_unlock(lock);
    if (gone[0])
        remove_tree_at(s->tmp, gone);
    if (e)
        return fail(err, VT_ERR_IO, name, "%s", strerror(e));
    fsync(s->scenes);
    return VT_OK;
}

struct scene_entry {
    char id[VTD_ID_LEN + 1];
    struct timespec mtime;
};

static int newest_first(const void *a, const void *b)
{
    const struct scene_entry *x = a, *y = b;
    if (x->mtime.tv_sec != y->mtime.tv_sec)
        return x->mtime.tv_sec < y->mtime.tv_sec ? 1 : -1;
    if (x->mtime.tv_nsec != y->mtime.tv_nsec)
        return x->mtime.tv_nsec < y->mtime.tv_nsec ? 1 : -1;
    return strcmp(x->id, y->id);
}

enum vt_status vtd_scene_list(struct vtd_store *s, char (**ids)[VTD_ID_LEN + 1], time_t **mtimes,
                              size_t *count, struct vt_error *err)
{
    *ids = NULL;
    *mtimes = NULL;
    *count = 0;
    int fd = openat(s->scenes, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
    if (!d) {
        if (fd >= 0)
            close(fd);
        return fail(err, VT_ERR_IO, "scenes", "%s", strerror(errno));
    }
    struct scene_entry *e = NULL;
    size_t n = 0, cap = 0;
    enum vt_status st = VT_OK;
    struct dirent *de;
    while ((de = readdir(d))) {
        size_t len = strlen(de->d_name);
        if (len != VTD_ID_LEN + 5 || strcmp(de->d_name + VTD_ID_LEN, ".json") != 0)
            continue;
        char id[VTD_ID_LEN + 1];
        memcpy(id, de->d_name, VTD_ID_LEN);
        id[VTD_ID_LEN] = 0;
        struct stat sb;
        if (!vtd_id_valid(id) || fstatat(s->scenes, de->d_name, &sb, AT_SYMLINK_NOFOLLOW) != 0 ||
            !S_ISREG(sb.st_mode))
            continue; /* removed meanwhile, or not ours */
        if (n == cap) {
            cap = cap ? cap * 2 : 64;
            struct scene_entry *g = realloc(e, cap * sizeof *e);
            if (!g) {
                st = fail(err, VT_ERR_NOMEM, "scenes", "out of memory");
                break;
            }
            e = g;
        }
        memcpy(e[n].id, id, sizeof id);
        e[n].mtime = sb.st_mtim;
        n++;
    }
    closedir(d);
    if (st == VT_OK && n) {
        qsort(e, n, sizeof *e, newest_first);
        *ids = malloc(n * sizeof **ids);
        *mtimes = malloc(n * sizeof **mtimes);
        if (!*ids || !*mtimes) {
            free(*ids);
            free(*mtimes);
            *ids = NULL;
            *mtimes = NULL;
            st = fail(err, VT_ERR_NOMEM, "scenes", "out of memory");
        } else {
            for (size_t i = 0; i < n; i++) {
                memcpy((*ids)[i], e[i].id, sizeof e[i].id);
                (*mtimes)[i] = e[i].mtime.tv_sec;
            }
            *count = n;
        }
    }
    free(e);
    return st;
}

/* ---- A scene's rendering files: ROOT/scenes/ID.d/ ----------------------------------------- */

static int scene_dir(struct vtd_store *s, const char *id, bool create)
{
    char name[VTD_ID_LEN + 4];
    snprintf(name, sizeof name, "%s.d", id);
    if (create && mkdirat(s->scenes, name, 0750) != 0 && errno != EEXIST)
        return -1;
    return openat(s->scenes, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
}

/* rel as NAME or SUBDIR/NAME, plain names each (vtd_name_valid; sub "" for none). */
static bool split_rel(const char *rel, char *sub, size_t sub_size, char *name, size_t name_size)
{
    const char *slash = rel ? strchr(rel, '/') : NULL;
    sub[0] = 0;
    if (!rel)
        return false;
    if (slash) {
        if ((size_t)(slash - rel) >= sub_size)
            return false;
        snprintf(sub, sub_size, "%.*s", (int)(slash - rel), rel);
        rel = slash + 1;
    }
    if (strlen(rel) >= name_size)
        return false;
    snprintf(name, name_size, "%s", rel);
    return (!slash || vtd_name_valid(sub)) && vtd_name_valid(name);
}

/* True while scenes/ID.json is the file version was read from (vtd_scene_read's stat). */
static bool same_version(struct vtd_store *s, const char *id, const struct stat *v)
{
    char name[VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    struct stat st;
    return fstatat(s->scenes, name, &st, AT_SYMLINK_NOFOLLOW) == 0 && st.st_dev == v->st_dev &&
           st.st_ino == v->st_ino && st.st_size == v->st_size &&
           st.st_mtim.tv_sec == v->st_mtim.tv_sec && st.st_mtim.tv_nsec == v->st_mtim.tv_nsec;
}

bool vtd_scene_unchanged(struct vtd_store *s, const char *id, const struct stat *version)
{
    return vtd_id_valid(id) && version && same_version(s, id, version);
}

enum vt_status vtd_scene_file_write_for(struct vtd_store *s, const char *id,
                                        const struct stat *version, const char *rel,
                                        const void *data, size_t n, struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    char sub[64], name[128];
    if (!split_rel(rel, sub, sizeof sub, name, sizeof name))
        return fail(err, VT_ERR_INVALID, rel, "not a plain file name");
    int top = scene_dir(s, id, true);
    int dir = top;
    if (top >= 0 && sub[0])
        dir = open_subdir(top, sub);
    if (dir < 0) {
        int e = errno;
        if (top >= 0)
            close(top);
        return fail(err, VT_ERR_IO, rel, "%s", strerror(e));
    }
    /* Written whole under a name of its own, then renamed: a reader sees the old file or the
     * new one, and two writers of one file each write their own. Not fsynced: these are a
     * cache (a scene at its primitive cap would fsync 10,000 files); the store forgets every
     * scene's ID.d/version at open, so nothing a crash left unflushed is served. */
    char tmp[200];
    int fd = create_temp(dir, name, tmp, sizeof tmp);
    bool ok = fd >= 0 && vtd_write_all(fd, data, n);
    int e = errno;
    if (fd >= 0 && close(fd) != 0 && ok) {
        ok = false;
        e = errno;
    }
    enum vt_status st = VT_OK;
    if (ok) {
        pthread_mutex_t *lock = scene_lock(s, id);
        pthread_mutex_lock(lock);
        /* Published only into the ID.d of the version it was made from. */
        char dname[VTD_ID_LEN + 4];
        snprintf(dname, sizeof dname, "%s.d", id);
        struct stat a, b;
        bool here = fstat(top, &a) == 0 &&
                    fstatat(s->scenes, dname, &b, AT_SYMLINK_NOFOLLOW) == 0 &&
                    a.st_dev == b.st_dev && a.st_ino == b.st_ino;
        if (!here || (version && !same_version(s, id, version)))
            st = fail(err, VT_ERR_CANCELLED, rel, "the scene was replaced meanwhile");
        else if (renameat(dir, tmp, dir, name) != 0)
            st = fail(err, VT_ERR_IO, rel, "cannot write: %s", strerror(errno));
        pthread_mutex_unlock(lock);
    } else {
        st = fail(err, VT_ERR_IO, rel, "cannot write: %s", strerror(e));
    }
    if (st != VT_OK && fd >= 0)
        unlinkat(dir, tmp, 0);
    if (dir != top)
        close(dir);
    close(top);
    return st;
}

enum vt_status vtd_scene_file_write(struct vtd_store *s, const char *id, const char *rel,
                                    const void *data, size_t n, struct vt_error *err)
{
    return vtd_scene_file_write_for(s, id, NULL, rel, data, n, err);
}

enum vt_status vtd_scene_open_file(struct vtd_store *s, const char *id, const char *rel, int *fd,
                                   struct stat *st, struct vt_error *err)
{
    *fd = -1;
    char sub[64], name[128];
    if (!vtd_id_valid(id))
        return fail(err, VT_ERR_INVALID, id, "not a scene id");
    if (!split_rel(rel, sub, sizeof sub, name, sizeof name))
        return fail(err, VT_ERR_INVALID, rel, "not a plain file name");
    char dirname[VTD_ID_LEN + 4], path[VTD_ID_LEN + 4 + 64 + 128 + 2];
    snprintf(dirname, sizeof dirname, "%s.d", id);
    snprintf(path, sizeof path, "%s/%s%s%s", dirname, sub, sub[0] ? "/" : "", name);
    return open_beneath(s->scenes, dirname, path, name, fd, st, err);
}

/* Removes what a killed writer left in dir (closed here): temporaries older than a minute. */
static void sweep_temps(int dir)
{
    DIR *d = dir >= 0 ? fdopendir(dir) : NULL;
    if (!d) {
        if (dir >= 0)
            close(dir);
        return;
    }
    time_t now = time(NULL);
    struct dirent *e;
    struct stat st;
    while ((e = readdir(d)))
        if (is_temp_name(e->d_name) &&
            fstatat(dirfd(d), e->d_name, &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(st.st_mode) &&
            now - st.st_mtime > 60)
            unlinkat(dirfd(d), e->d_name, 0);
    closedir(d);
}

void vtd_scene_trim_thumbs(struct vtd_store *s, const char *id, uint64_t max_bytes,
                           const char *keep, const char *keep2)
{
    if (!vtd_id_valid(id))
        return;
    int top = scene_dir(s, id, false);
    if (top < 0)
        return;
    int t = openat(top, "thumbs", O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (t >= 0)
        trim_dir(t, max_bytes, keep, keep2);
    sweep_temps(openat(top, "primitive", O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC));
    sweep_temps(top);
}

enum vt_status vtd_scene_thumb_paths(struct vtd_store *s, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err)
{
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, id, "not a scene id or file name");
    char folder[VTD_ID_LEN + 16];
    snprintf(folder, sizeof folder, "scenes/%s.d", id);
    return thumb_paths(s, scene_dir(s, id, true), id, folder, "scene.gltf", name, gltf, gltf_size,
                       out, out_size, err);
}

enum vt_status vtd_scene_open_thumb(struct vtd_store *s, const char *id, const char *name, int *fd,
                                    struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return fail(err, VT_ERR_INVALID, id, "not a scene id or file name");
    char dirname[VTD_ID_LEN + 4], rel[VTD_ID_LEN + 16 + 256];
    snprintf(dirname, sizeof dirname, "%s.d", id);
    snprintf(rel, sizeof rel, "%s/thumbs/%s", dirname, name);
    return open_beneath(s->scenes, dirname, rel, name, fd, st, err);
}

const char *vtd_store_root(const struct vtd_store *s)
{
    return s->root_path;
}
