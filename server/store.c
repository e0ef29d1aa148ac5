/* The models' store (store.h): opening the store (and sweeping what a crash left), ids and
 * names, stages published all-or-nothing, and a published model's files and thumbnails. The
 * scenes are in store_scenes.c, the file helpers both use in store_fs.c. */
#define _GNU_SOURCE
#include "store_internal.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

struct vtd_stage {
    struct vtd_store *store;
    int dir;
    char id[VTD_ID_LEN + 1];
    char *path;
};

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

enum vt_status vtd_store_open(struct vtd_store **out, const char *root, struct vt_error *err)
{
    *out = NULL;
    if (mkdir(root, 0755) != 0 && errno != EEXIST)
        return vtd_store_fail(err, VT_ERR_IO, root, "cannot create the data directory: %s",
                              strerror(errno));
    struct vtd_store *s = calloc(1, sizeof *s);
    if (!s)
        return vtd_store_fail(err, VT_ERR_NOMEM, root, "out of memory");
    s->models = s->tmp = s->scenes = -1;
    for (int i = 0; i < SCENE_LOCKS; i++)
        pthread_mutex_init(&s->scene_locks[i], NULL);
    s->root = open(root, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    s->root_path = strdup(root);
    if (s->root < 0 || !s->root_path) {
        enum vt_status st = vtd_store_fail(err, VT_ERR_IO, root,
                                           "cannot open the data directory: %s", strerror(errno));
        vtd_store_destroy(s);
        return st;
    }
    s->models = vtd_fs_open_subdir(s->root, "models");
    s->tmp = vtd_fs_open_subdir(s->root, "tmp");
    s->scenes = vtd_fs_open_subdir(s->root, "scenes");
    if (s->models < 0 || s->tmp < 0 || s->scenes < 0) {
        enum vt_status st = vtd_store_fail(err, VT_ERR_IO, root, "cannot open models/ and tmp/: %s",
                                           strerror(errno));
        vtd_store_destroy(s);
        return st;
    }
    /* What an interrupted upload or delete left behind is never served: remove it. */
    int d2 = vtd_fs_dup_cloexec(s->tmp);
    DIR *d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (d) {
        rewinddir(d); /* a dup shares the offset: start at the beginning */
        struct dirent *e;
        while ((e = readdir(d))) {
            if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
                vtd_fs_remove_tree(s->tmp, e->d_name);
        }
        closedir(d);
    } else if (d2 >= 0) {
        close(d2);
    }
    /* And the scene documents' temporaries (.ID.json.RANDOM.tmp) a crash left. */
    d2 = vtd_fs_dup_cloexec(s->scenes);
    d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (d) {
        rewinddir(d);
        struct dirent *e;
        while ((e = readdir(d))) {
            size_t n = strlen(e->d_name);
            if (vtd_fs_is_temp_name(e->d_name)) {
                unlinkat(s->scenes, e->d_name, 0);
            } else if (n == VTD_ID_LEN + 2 && !strcmp(e->d_name + VTD_ID_LEN, ".d")) {
                /* A scene's composed files are written without fsync (they are a cache of
                 * its document, made again on demand): after a crash any of them may be
                 * empty, so none counts until composed again (ID.d/version says which
                 * version the others are of). */
                int sd =
                    openat(s->scenes, e->d_name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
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

void vtd_store_destroy(struct vtd_store *s)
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
        return vtd_store_fail(err, VT_ERR_NOMEM, NULL, "out of memory");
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
        enum vt_status st = vtd_store_fail(
            err, VT_ERR_IO, "tmp", "cannot create a staging directory: %s", strerror(errno));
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
    return vtd_fs_open_subdir(g->dir, name);
}

enum vt_status vtd_stage_write(struct vtd_stage *g, const char *name, const void *data, size_t n,
                               struct vt_error *err)
{
    if (!vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, name, "not a plain file name");
    int fd = openat(g->dir, name, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0)
        return vtd_store_fail(err, VT_ERR_IO, name, "cannot create: %s", strerror(errno));
    bool ok = vtd_write_all(fd, data, n);
    int e = errno;
    if (close(fd) != 0 && ok) {
        ok = false;
        e = errno;
    }
    if (!ok)
        return vtd_store_fail(err, VT_ERR_IO, name, "write failed: %s", strerror(e));
    return VT_OK;
}

enum vt_status vtd_stage_commit(struct vtd_stage *g, struct vt_error *err)
{
    struct vtd_store *s = g->store;
    enum vt_status st = VT_OK;
    /* A failed fsync is a failed upload: nothing is published that might not be on disk. */
    if (!vtd_fs_sync_dir(g->dir))
        st = vtd_store_fail(err, VT_ERR_IO, g->id, "cannot flush the model to disk: %s",
                            strerror(errno));
    else if (renameat(s->tmp, g->id, s->models, g->id) != 0)
        st = vtd_store_fail(err, VT_ERR_IO, g->id, "cannot publish: %s", strerror(errno));
    else if (fsync(s->models) != 0)
        st = vtd_store_fail(err, VT_ERR_IO, g->id, "cannot flush the models directory: %s",
                            strerror(errno));
    if (st != VT_OK) {
        /* Not published (or not durably): take it back. */
        if (faccessat(s->models, g->id, F_OK, AT_SYMLINK_NOFOLLOW) == 0)
            vtd_fs_remove_tree(s->models, g->id);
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
    vtd_fs_remove_tree(g->store->tmp, g->id);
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
    int d2 = vtd_fs_dup_cloexec(s->models);
    DIR *d = d2 >= 0 ? fdopendir(d2) : NULL;
    if (!d) {
        if (d2 >= 0)
            close(d2);
        return vtd_store_fail(err, VT_ERR_IO, "models", "cannot list: %s", strerror(errno));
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
                st = vtd_store_fail(err, VT_ERR_NOMEM, NULL, "out of memory");
                break;
            }
            v = v2;
        }
        if (!(v[n] = strdup(e->d_name))) {
            st = vtd_store_fail(err, VT_ERR_NOMEM, NULL, "out of memory");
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

enum vt_status vtd_store_open_file(struct vtd_store *s, const char *id, const char *name, int *fd,
                                   struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a model id");
    if (!vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, name, "not a plain file name");
    char rel[VTD_ID_LEN + 2 + 256];
    snprintf(rel, sizeof rel, "%s/%s", id, name);
    return vtd_fs_open_beneath(s->models, id, rel, name, fd, st, err);
}

enum vt_status vtd_store_open_thumb(struct vtd_store *s, const char *id, const char *name, int *fd,
                                    struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a model id");
    if (!vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, name, "not a plain file name");
    char rel[VTD_ID_LEN + 16 + 256];
    snprintf(rel, sizeof rel, "%s/thumbs/%s", id, name);
    return vtd_fs_open_beneath(s->models, id, rel, name, fd, st, err);
}

enum vt_status vtd_store_thumb_paths(struct vtd_store *s, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err)
{
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a model id or file name");
    int dir = openat(s->models, id, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (dir < 0)
        return vtd_store_fail(err, VT_ERR_IO, id, "%s", strerror(errno));
    char folder[VTD_ID_LEN + 8];
    snprintf(folder, sizeof folder, "models/%s", id);
    return vtd_fs_thumb_paths(s, dir, id, folder, "model.gltf", name, gltf, gltf_size, out,
                              out_size, err);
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
        vtd_fs_trim_thumbs(dir, max_bytes, keep, keep2);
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
        return vtd_store_fail(err, VT_ERR_LIMIT, name, "larger than %zu bytes", max);
    }
    size_t n = (size_t)st.st_size;
    errno = 0;
    char *buf = vtd_read_fd(fd, n);
    close(fd);
    if (!buf)
        return vtd_store_fail(err, errno == ENOMEM ? VT_ERR_NOMEM : VT_ERR_IO, name, "cannot read");
    *data = buf;
    *size = n;
    return VT_OK;
}

enum vt_status vtd_store_remove(struct vtd_store *s, const char *id, struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a model id");
    char gone[VTD_ID_LEN + 8];
    snprintf(gone, sizeof gone, "del-%s", id);
    /* One rename unpublishes it; the files go afterwards (or at the next start). */
    if (renameat(s->models, id, s->tmp, gone) != 0)
        return vtd_store_fail(err, VT_ERR_IO, id, "%s", strerror(errno));
    if (fsync(s->models) != 0)
        return vtd_store_fail(err, VT_ERR_IO, id, "cannot flush the models directory: %s",
                              strerror(errno));
    vtd_fs_remove_tree(s->tmp, gone);
    return VT_OK;
}

const char *vtd_store_root(const struct vtd_store *s)
{
    return s->root_path;
}
