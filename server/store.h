/* The model store: one directory per model under a data root, published all-or-nothing.
 *
 * Layout: ROOT/models/ID/... (published; ID/thumbs/ a cache of rendered PNGs), ROOT/scenes/
 * ID.json (scene documents) and ID.d/ (a scene's thumbnails and composed files), ROOT/tmp/...
 * (staging, and what a removal has unpublished; emptied at open), ROOT/cache/mesa (Mesa's
 * shader cache, vitrined's renderers). Every descriptor the store holds or makes is
 * close-on-exec (other threads spawn children). A model is
 * written into a stage (ROOT/tmp/ID), every file fsynced, then renamed into ROOT/models and the
 * parent fsynced: a reader sees a whole model or none. Every path is opened relative to the root
 * with openat and O_NOFOLLOW; ids and file names are checked before they are used, and names a
 * client sent are never used as paths. */
#ifndef VITRINE_SERVER_STORE_H
#define VITRINE_SERVER_STORE_H

#include <vitrine/vitrine.h>

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/stat.h>
#include <time.h>

#define VTD_ID_LEN 26 /* base32 of 128 random bits */

struct vtd_store;
struct vtd_stage;

/* Opens (creating) the store at root and removes what interrupted stages left in ROOT/tmp.
 * Caller owns *out (vtd_store_destroy). */
enum vt_status vtd_store_open(struct vtd_store **out, const char *root, struct vt_error *err);
void vtd_store_destroy(struct vtd_store *store); /* accepts NULL */

/* True for ids this store makes: VTD_ID_LEN characters of [a-z2-7]. */
bool vtd_id_valid(const char *id);
/* True for a plain file name: 1-200 bytes, no '/', '\\', NUL or control bytes, not "." or "..",
 * not starting with '.'. */
bool vtd_name_valid(const char *name);

/* True for a name a client may give a file of its upload (a multipart filename, a zip entry):
 * relative, '/' or '\\'-separated, at most 1024 bytes, no ".." segment, no drive letter, no
 * control bytes, no %XX escapes. Such names live only in the model's file set; they are never paths
 * here. */
bool vtd_upload_name_safe(const char *name);

/* A new stage with a fresh id. Caller owns *out: commit or abort it. */
enum vt_status vtd_stage_begin(struct vtd_store *store, struct vtd_stage **out,
                               struct vt_error *err);
const char *vtd_stage_id(const struct vtd_stage *stage);
/* The stage's directory as a path, for writers that take one (vt_gltf_write). */
const char *vtd_stage_path(const struct vtd_stage *stage);
/* Creates (if needed) and opens the stage's subdirectory `name` (vtd_name_valid); the caller
 * closes the returned fd. -1 on failure, with errno set. */
int vtd_stage_subdir(struct vtd_stage *stage, const char *name);
/* Writes name (vtd_name_valid) with n bytes into the stage. */
enum vt_status vtd_stage_write(struct vtd_stage *stage, const char *name, const void *data,
                               size_t n, struct vt_error *err);
/* fsyncs every file and the stage, renames it into place, fsyncs the models directory; then
 * frees the stage. Only after this returns VT_OK is the model published. */
enum vt_status vtd_stage_commit(struct vtd_stage *stage, struct vt_error *err);
/* Removes the stage and everything in it; frees it. Accepts NULL. */
void vtd_stage_abort(struct vtd_stage *stage);

/* Ids of the published models, sorted. Caller frees the array and each id with free(). */
enum vt_status vtd_store_list(struct vtd_store *store, char ***ids, size_t *count,
                              struct vt_error *err);
/* Opens a published model's file for reading (no links followed); fills st. VT_ERR_IO with
 * errno ENOENT in err->message when it does not exist. */
enum vt_status vtd_store_open_file(struct vtd_store *store, const char *id, const char *name,
                                   int *fd, struct stat *st, struct vt_error *err);
/* Thumbnails live in ROOT/models/ID/thumbs/, a cache beside the model (removed with it).
 * Opens thumbs/name as vtd_store_open_file opens a model's file. */
enum vt_status vtd_store_open_thumb(struct vtd_store *store, const char *id, const char *name,
                                    int *fd, struct stat *st, struct vt_error *err);
/* Makes thumbs/ if needed; fills the paths of the model's manifest and of thumbs/name, for the
 * renderer (a separate process). */
enum vt_status vtd_store_thumb_paths(struct vtd_store *store, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err);
/* Removes the oldest thumbnails until the others left take at most max_bytes (keep and keep2,
 * either may be NULL, are never removed nor counted), and temporaries a killed renderer left. */
void vtd_store_trim_thumbs(struct vtd_store *store, const char *id, uint64_t max_bytes,
                           const char *keep, const char *keep2);
/* Reads a published model's whole file (at most max bytes) into a NUL-terminated buffer the
 * caller frees. */
enum vt_status vtd_store_read_file(struct vtd_store *store, const char *id, const char *name,
                                   char **data, size_t *size, size_t max, struct vt_error *err);
/* The first n bytes of fd (read with pread, from offset 0) and a NUL after them, in a buffer
 * the caller frees; NULL when they cannot be read or memory runs out (errno ENOMEM). */
char *vtd_read_fd(int fd, size_t n);
/* A fresh id (VTD_ID_LEN characters of base32 from 128 random bits). */
bool vtd_new_id(char out[VTD_ID_LEN + 1]);

/* Scenes: one JSON document each, ROOT/scenes/ID.json, replaced all-or-nothing (a temporary of
 * the writer's own, fsync, rename, fsync of the directory: of two concurrent writes of one scene
 * the last rename wins whole). Replacing or removing a scene removes its ID.d/ (thumbnails and
 * composed files) in the same step, under the scene's lock (see vtd_scene_file_write_for).
 * Read fills st (for ETags, and the version vtd_scene_file_write_for and vtd_scene_unchanged
 * take). */
enum vt_status vtd_scene_write(struct vtd_store *store, const char *id, const char *text, size_t n,
                               struct vt_error *err);
enum vt_status vtd_scene_read(struct vtd_store *store, const char *id, char **text, size_t *n,
                              struct stat *st, struct vt_error *err);
/* The document's stat alone (its version, as vtd_scene_read fills it), without reading it. */
enum vt_status vtd_scene_stat(struct vtd_store *store, const char *id, struct stat *st,
                              struct vt_error *err);
enum vt_status vtd_scene_remove(struct vtd_store *store, const char *id, struct vt_error *err);
/* The stored scenes, newest first: ids and modification times (seconds), malloc'd arrays of
 * *count (the caller frees both). */
enum vt_status vtd_scene_list(struct vtd_store *store, char (**ids)[VTD_ID_LEN + 1],
                              time_t **mtimes, size_t *count, struct vt_error *err);

/* A scene's rendering and composed files, ROOT/scenes/ID.d/ (removed with the scene and when it
 * is replaced): rel is NAME or SUBDIR/NAME, plain names each (vtd_name_valid): "scene.gltf",
 * "instances.bin", "primitive/3.bin", "primitive/3.gltf", "models". Each is written whole
 * under a temporary name of its own and renamed: a reader sees the old file or the new one,
 * never part of one, and concurrent writers of one file each publish a whole one. They are not
 * fsynced (a cache of the document: a scene at its primitive cap would fsync 10,000 files);
 * vtd_store_open removes every scene's ID.d/version, so that nothing a crash left unflushed
 * counts as composed.
 *
 * vtd_scene_file_write_for publishes only while the scene is still the version it was made
 * from (version: the stat vtd_scene_read filled; NULL for no check), in the same lock as a
 * replacement's removal of ID.d/: VT_ERR_CANCELLED, "the scene was replaced meanwhile",
 * otherwise. So every file in ID.d/ written this way belongs to the current document.
 * vtd_scene_file_write is the same without the version check. */
enum vt_status vtd_scene_file_write_for(struct vtd_store *store, const char *id,
                                        const struct stat *version, const char *rel,
                                        const void *data, size_t n, struct vt_error *err);
enum vt_status vtd_scene_file_write(struct vtd_store *store, const char *id, const char *rel,
                                    const void *data, size_t n, struct vt_error *err);
/* Opens ID.d/rel (rel as above) for reading, as vtd_store_open_file opens a model's file
 * (beneath the store, no link followed, a regular file; fills st), for serving with sendfile.
 * VT_ERR_IO with "No such file or directory" when it is not there. To know the file belongs to
 * the document read before (version), open it, then check vtd_scene_unchanged: true means it
 * was made from that version. */
enum vt_status vtd_scene_open_file(struct vtd_store *store, const char *id, const char *rel,
                                   int *fd, struct stat *st, struct vt_error *err);
/* True while ROOT/scenes/ID.json is still the file version describes (device, inode, size and
 * modification time as vtd_scene_read filled them). */
bool vtd_scene_unchanged(struct vtd_store *store, const char *id, const struct stat *version);
/* Paths of ID.d/scene.gltf and ID.d/thumbs/name (made if needed), for the renderer. */
enum vt_status vtd_scene_thumb_paths(struct vtd_store *store, const char *id, const char *name,
                                     char *gltf, size_t gltf_size, char *out, size_t out_size,
                                     struct vt_error *err);
enum vt_status vtd_scene_open_thumb(struct vtd_store *store, const char *id, const char *name,
                                    int *fd, struct stat *st, struct vt_error *err);
/* vtd_store_trim_thumbs for a scene's ID.d/thumbs/: removes the oldest PNGs until the others
 * take at most max_bytes (keep and keep2, either may be NULL, never removed nor counted), and
 * temporaries a killed renderer or writer left (older than a minute) in thumbs/, ID.d/ and
 * ID.d/primitive/. */
void vtd_scene_trim_thumbs(struct vtd_store *store, const char *id, uint64_t max_bytes,
                           const char *keep, const char *keep2);
/* The data directory as given. */
const char *vtd_store_root(const struct vtd_store *store);

/* Writes all n bytes to fd (a pipe or file), retrying short writes and EINTR. */
bool vtd_write_all(int fd, const void *data, size_t n);
/* Unpublishes a model at once (rename out of models/), then removes its files. */
enum vt_status vtd_store_remove(struct vtd_store *store, const char *id, struct vt_error *err);

#endif
