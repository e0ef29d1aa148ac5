/* The store's file helpers (store_internal.h): every path opened relative to a directory
 * descriptor with openat/openat2 and O_NOFOLLOW, temporaries of a writer's own, publishing by
 * fsync of every file and of the directory, removal of whole trees, the thumbnail caches'
 * trimming; and the reading and writing loops store.h exports (vtd_write_all, vtd_read_fd). */
#define _GNU_SOURCE
#include "store_internal.h"

#include <vitrine/error.h>

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/openat2.h>
#include <sys/random.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

/* A descriptor's duplicate that no child inherits: other threads posix_spawn workers. */
int vtd_fs_dup_cloexec(int fd)
{
    return fcntl(fd, F_DUPFD_CLOEXEC, 0);
}

enum vt_status vtd_store_fail(struct vt_error *err, enum vt_status st, const char *what,
                              const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vt_failv(err, st, what, 0, 0, fmt, ap);
    va_end(ap);
    return st;
}

/* Creates a file of a name no other writer has (base, '.', 16 random hex digits, ".tmp", behind
 * a '.': never served, never listed) in dir, exclusively. Its fd (name in out), or -1. */
int vtd_fs_create_temp(int dir, const char *base, char *out, size_t size)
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

bool vtd_fs_is_temp_name(const char *name)
{
    size_t n = strlen(name);
    return name[0] == '.' && n > 5 && !strcmp(name + n - 4, ".tmp");
}

/* Removes everything below directory fd dir (not following links), then nothing else. */
void vtd_fs_remove_tree(int parent, const char *name)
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
                    vtd_fs_remove_tree(dirfd(d), e->d_name);
            }
            closedir(d);
        } else {
            close(dir);
        }
    }
    unlinkat(parent, name, AT_REMOVEDIR);
}

int vtd_fs_open_subdir(int parent, const char *name)
{
    if (mkdirat(parent, name, 0755) != 0 && errno != EEXIST)
        return -1;
    return openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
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

/* fsyncs every regular file in dir, and dir itself. */
bool vtd_fs_sync_dir(int dir)
{
    int d2 = vtd_fs_dup_cloexec(dir);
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
            ok = vtd_fs_sync_dir(fd);
        else if (fsync(fd) != 0)
            ok = false;
        close(fd);
    }
    closedir(d);
    return ok && fsync(dir) == 0;
}

/* Opens rel = DIR/NAME or DIR/SUB/NAME (thumbs/, a scene's primitive/) beneath the directory
 * base (models/: DIR is a model's id; scenes/: ID.d) for reading: a regular file, no symbolic
 * link on the way. The callers check every part of rel. */
enum vt_status vtd_fs_open_beneath(int base, const char *dirname, const char *rel, const char *name,
                                   int *fd, struct stat *st, struct vt_error *err)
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
            return vtd_store_fail(err, VT_ERR_IO, dirname, "%s", strerror(errno));
        const char *sub = rel + strlen(dirname) + 1, *slash = strchr(sub, '/');
        if (slash) {
            char part[256];
            snprintf(part, sizeof part, "%.*s", (int)(slash - sub), sub);
            int t = openat(dir, part, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
            close(dir);
            if (t < 0)
                return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(errno));
            dir = t;
        }
        f = openat(dir, name, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        e = errno;
        close(dir);
    } else if (f < 0 && e == ELOOP) {
        e = ENOENT; /* a link: as if it were not there */
    }
    if (f < 0)
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(e));
    if (fstat(f, st) != 0 || !S_ISREG(st->st_mode)) {
        close(f);
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(ENOENT));
    }
    *fd = f;
    return VT_OK;
}

/* For a renderer: dir's thumbs/ made (dir, ROOT/FOLDER, is closed), and the paths of its
 * document ROOT/FOLDER/DOC and of thumbs/NAME. */
enum vt_status vtd_fs_thumb_paths(struct vtd_store *s, int dir, const char *id, const char *folder,
                                  const char *doc, const char *name, char *gltf, size_t gltf_size,
                                  char *out, size_t out_size, struct vt_error *err)
{
    int t = dir >= 0 ? vtd_fs_open_subdir(dir, "thumbs") : -1;
    int e = errno;
    if (dir >= 0)
        close(dir);
    if (t < 0)
        return vtd_store_fail(err, VT_ERR_IO, id, "cannot make %s/thumbs/: %s", folder,
                              strerror(e));
    close(t);
    if ((size_t)snprintf(gltf, gltf_size, "%s/%s/%s", s->root_path, folder, doc) >= gltf_size ||
        (size_t)snprintf(out, out_size, "%s/%s/thumbs/%s", s->root_path, folder, name) >= out_size)
        return vtd_store_fail(err, VT_ERR_INVALID, id, "the data directory's path is too long");
    return VT_OK;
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
void vtd_fs_trim_thumbs(int dir, uint64_t max_bytes, const char *keep, const char *keep2)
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
