/* The scenes' part of the store (store.h, Scenes): ROOT/scenes/ID.json documents, replaced
 * all-or-nothing, and each scene's ID.d/ of composed files and thumbnails, published under the
 * scene's lock so that nothing made from a replaced version lands beside the new one. */
#define _GNU_SOURCE
#include "store_internal.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static pthread_mutex_t *scene_lock(struct vtd_store *s, const char *id)
{
    uint32_t h = 2166136261u;
    for (const char *p = id; *p; p++)
        h = (h ^ (unsigned char)*p) * 16777619u;
    return &s->scene_locks[h % SCENE_LOCKS];
}

/* ---- Scenes: ROOT/scenes/ID.json ------------------------------------------------------------ */

/* Moves scenes/ID.d (the old version's renderings) into tmp/ as gone (filled; "" when there
 * was none): unpublished at once, removed afterwards with vtd_fs_remove_tree(s->tmp, gone), or at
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
        vtd_fs_remove_tree(s->scenes, name); /* cannot move it: remove it in place */
    gone[0] = 0;
}

enum vt_status vtd_scene_write(struct vtd_store *s, const char *id, const char *text, size_t n,
                               struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8], tmp[VTD_ID_LEN + 40], gone[2 * VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    /* A temporary of its own: two PUTs of one scene each write a whole file, the last rename
     * wins. */
    int fd = vtd_fs_create_temp(s->scenes, name, tmp, sizeof tmp);
    if (fd < 0)
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(errno));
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
        vtd_fs_remove_tree(s->tmp, gone);
    if (!ok) {
        unlinkat(s->scenes, tmp, 0);
        return vtd_store_fail(err, VT_ERR_IO, name, "cannot write: %s", strerror(e));
    }
    return VT_OK;
}

enum vt_status vtd_scene_stat(struct vtd_store *s, const char *id, struct stat *st,
                              struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    if (fstatat(s->scenes, name, st, AT_SYMLINK_NOFOLLOW) != 0)
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(errno));
    if (!S_ISREG(st->st_mode))
        return vtd_store_fail(err, VT_ERR_IO, name, "not a readable scene");
    return VT_OK;
}

enum vt_status vtd_scene_read(struct vtd_store *s, const char *id, char **text, size_t *n,
                              struct stat *st, struct vt_error *err)
{
    *text = NULL;
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
    char name[VTD_ID_LEN + 8];
    snprintf(name, sizeof name, "%s.json", id);
    int fd = openat(s->scenes, name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0)
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(errno));
    if (fstat(fd, st) != 0 || !S_ISREG(st->st_mode) || st->st_size > (64 << 20)) {
        close(fd);
        return vtd_store_fail(err, VT_ERR_IO, name, "not a readable scene");
    }
    *text = vtd_read_fd(fd, (size_t)st->st_size);
    close(fd);
    if (!*text)
        return vtd_store_fail(err, VT_ERR_NOMEM, name, "cannot read");
    *n = (size_t)st->st_size;
    return VT_OK;
}

enum vt_status vtd_scene_remove(struct vtd_store *s, const char *id, struct vt_error *err)
{
    if (!vtd_id_valid(id))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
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
        vtd_fs_remove_tree(s->tmp, gone);
    if (e)
        return vtd_store_fail(err, VT_ERR_IO, name, "%s", strerror(e));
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
        return vtd_store_fail(err, VT_ERR_IO, "scenes", "%s", strerror(errno));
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
                st = vtd_store_fail(err, VT_ERR_NOMEM, "scenes", "out of memory");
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
            st = vtd_store_fail(err, VT_ERR_NOMEM, "scenes", "out of memory");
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
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
    char sub[64], name[128];
    if (!split_rel(rel, sub, sizeof sub, name, sizeof name))
        return vtd_store_fail(err, VT_ERR_INVALID, rel, "not a plain file name");
    int top = scene_dir(s, id, true);
    int dir = top;
    if (top >= 0 && sub[0])
        dir = vtd_fs_open_subdir(top, sub);
    if (dir < 0) {
        int e = errno;
        if (top >= 0)
            close(top);
        return vtd_store_fail(err, VT_ERR_IO, rel, "%s", strerror(e));
    }
    /* Written whole under a name of its own, then renamed: a reader sees the old file or the
     * new one, and two writers of one file each write their own. Not fsynced: these are a
     * cache (a scene at its primitive cap would fsync 10,000 files); the store forgets every
     * scene's ID.d/version at open, so nothing a crash left unflushed is served. */
    char tmp[200];
    int fd = vtd_fs_create_temp(dir, name, tmp, sizeof tmp);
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
            st = vtd_store_fail(err, VT_ERR_CANCELLED, rel, "the scene was replaced meanwhile");
        else if (renameat(dir, tmp, dir, name) != 0)
            st = vtd_store_fail(err, VT_ERR_IO, rel, "cannot write: %s", strerror(errno));
        pthread_mutex_unlock(lock);
    } else {
        st = vtd_store_fail(err, VT_ERR_IO, rel, "cannot write: %s", strerror(e));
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
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id");
    if (!split_rel(rel, sub, sizeof sub, name, sizeof name))
        return vtd_store_fail(err, VT_ERR_INVALID, rel, "not a plain file name");
    char dirname[VTD_ID_LEN + 4], path[VTD_ID_LEN + 4 + 64 + 128 + 2];
    snprintf(dirname, sizeof dirname, "%s.d", id);
    snprintf(path, sizeof path, "%s/%s%s%s", dirname, sub, sub[0] ? "/" : "", name);
    return vtd_fs_open_beneath(s->scenes, dirname, path, name, fd, st, err);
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
        if (vtd_fs_is_temp_name(e->d_name) &&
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
        vtd_fs_trim_thumbs(t, max_bytes, keep, keep2);
    sweep_temps(openat(top, "primitive", O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC));
    sweep_temps(top);
}

enum vt_status vtd_scene_thumb_paths(struct vtd_store *s, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err)
{
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id or file name");
    char folder[VTD_ID_LEN + 16];
    snprintf(folder, sizeof folder, "scenes/%s.d", id);
    return vtd_fs_thumb_paths(s, scene_dir(s, id, true), id, folder, "scene.gltf", name, gltf,
                              gltf_size, out, out_size, err);
}

enum vt_status vtd_scene_open_thumb(struct vtd_store *s, const char *id, const char *name, int *fd,
                                    struct stat *st, struct vt_error *err)
{
    *fd = -1;
    if (!vtd_id_valid(id) || !vtd_name_valid(name))
        return vtd_store_fail(err, VT_ERR_INVALID, id, "not a scene id or file name");
    char dirname[VTD_ID_LEN + 4], rel[VTD_ID_LEN + 16 + 256];
    snprintf(dirname, sizeof dirname, "%s.d", id);
    snprintf(rel, sizeof rel, "%s/thumbs/%s", dirname, name);
    return vtd_fs_open_beneath(s->scenes, dirname, rel, name, fd, st, err);
}
