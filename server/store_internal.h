/* The store's private parts, shared by store.c (the models), store_scenes.c (scene documents and
 * their composed files) and store_fs.c (the descriptor-relative file helpers both are built on).
 * Nothing outside the store includes this: store.h is its interface. */
#ifndef VITRINE_SERVER_STORE_INTERNAL_H
#define VITRINE_SERVER_STORE_INTERNAL_H

#include "store.h"

#include <pthread.h>
#include <stdarg.h>

#define SCENE_LOCKS 64

struct vtd_store {
    int root, models, tmp, scenes; /* directory fds */
    char *root_path;
    /* Replacing a scene and publishing its composed files take the lock of its id (hashed):
     * a file made from a replaced version never lands in the new version's ID.d. */
    pthread_mutex_t scene_locks[SCENE_LOCKS];
};

/* Fills *err (when not NULL: what is its file) and returns st. */
enum vt_status vtd_store_fail(struct vt_error *err, enum vt_status st, const char *what,
                              const char *fmt, ...) __attribute__((format(printf, 4, 5)));

/* ---- store_fs.c: every path opened relative to a directory fd, no link followed ---------- */

/* A descriptor's duplicate that no child inherits. */
int vtd_fs_dup_cloexec(int fd);
/* A new file of a name no other writer has (".BASE.RANDOM.tmp") in dir, exclusively; its fd
 * (its name in out), or -1. */
int vtd_fs_create_temp(int dir, const char *base, char *out, size_t size);
/* True for the names vtd_fs_create_temp makes. */
bool vtd_fs_is_temp_name(const char *name);
/* Removes parent's entry name and, when it is a directory, everything below it (no link
 * followed). */
void vtd_fs_remove_tree(int parent, const char *name);
/* Makes (if needed) and opens parent's subdirectory name; -1 with errno. */
int vtd_fs_open_subdir(int parent, const char *name);
/* fsyncs every regular file below dir, and dir itself. */
bool vtd_fs_sync_dir(int dir);
/* Opens rel (DIR/NAME or DIR/SUB/NAME, every part checked by the caller) beneath base for
 * reading: a regular file, no link on the way; fills *fd and st. */
enum vt_status vtd_fs_open_beneath(int base, const char *dirname, const char *rel, const char *name,
                                   int *fd, struct stat *st, struct vt_error *err);
/* For a renderer: dir's thumbs/ made (dir is closed here), and the paths ROOT/FOLDER/DOC and
 * ROOT/FOLDER/thumbs/NAME. */
enum vt_status vtd_fs_thumb_paths(struct vtd_store *s, int dir, const char *id, const char *folder,
                                  const char *doc, const char *name, char *gltf, size_t gltf_size,
                                  char *out, size_t out_size, struct vt_error *err);
/* Removes the oldest PNGs of the thumbnail directory dir (closed here) until the others take
 * at most max_bytes (keep and keep2 neither removed nor counted), and old temporaries. */
void vtd_fs_trim_thumbs(int dir, uint64_t max_bytes, const char *keep, const char *keep2);

#endif
