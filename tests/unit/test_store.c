/* The model store: publishing is all-or-nothing, leftovers are cleaned, names and ids are
 * checked, links are not followed. */
#define _GNU_SOURCE
#include "unit_util.c"

#include "store.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <pthread.h>
#include <stdatomic.h>
#include <sys/stat.h>
#include <unistd.h>

static int rm_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    return remove(path);
}

static char *temp_root(void)
{
    char tmpl[] = "/tmp/vitrine-store-XXXXXX";
    char *d = mkdtemp(tmpl);
    assert_non_null(d);
    char *root = malloc(strlen(d) + 8);
    assert_non_null(root);
    sprintf(root, "%s/data", d);
    return root;
}

static void drop_root(char *root)
{
    char *slash = strrchr(root, '/');
    *slash = 0;
    nftw(root, rm_entry, 16, FTW_DEPTH | FTW_PHYS);
    free(root);
}

static size_t count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    size_t n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        n += e->d_name[0] != '.';
    closedir(d);
    return n;
}

static char *read_fd(int fd, size_t *n)
{
    char *buf = malloc(4096);
    assert_non_null(buf);
    ssize_t r = read(fd, buf, 4095);
    assert_true(r >= 0);
    buf[r] = 0;
    *n = (size_t)r;
    return buf;
}

static void store_ids_and_names_are_checked(void **state)
{
    (void)state;
    assert_true(vtd_id_valid("abcdefghijklmnopqrstuvwxyz"));
    assert_false(vtd_id_valid("abcdefghijklmnopqrstuvwxy"));   /* too short */
    assert_false(vtd_id_valid("abcdefghijklmnopqrstuvwxyz2")); /* too long */
    assert_false(vtd_id_valid("abcdefghijklmnopqrstuvwxy1"));  /* not base32 */
    assert_false(vtd_id_valid("../../../../etc/passwd/xxxxx"));
    assert_false(vtd_id_valid(NULL));
    assert_true(vtd_name_valid("model.gltf"));
    assert_true(vtd_name_valid("wood grain.png"));
    const char *bad[] = {"", ".", "..", ".hidden", "a/b", "..\\x", "a\\b", "tab\there", "/etc"};
    for (size_t i = 0; i < VT_ARRAY_LEN(bad); i++)
        assert_false(vtd_name_valid(bad[i]));
    char longname[260];
    memset(longname, 'a', sizeof longname - 1);
    longname[sizeof longname - 1] = 0;
    assert_false(vtd_name_valid(longname));
}

static void store_publishes_whole_models_only(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);

    struct vtd_stage *g;
    assert_int_equal(vtd_stage_begin(s, &g, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    strcpy(id, vtd_stage_id(g));
    assert_true(vtd_id_valid(id));
    assert_int_equal(vtd_stage_write(g, "model.gltf", "{}", 2, &err), VT_OK);
    /* Staged but not committed: not listed, not readable. */
    char **ids;
    size_t n;
    assert_int_equal(vtd_store_list(s, &ids, &n, &err), VT_OK);
    assert_int_equal(n, 0);
    free(ids);
    int fd;
    struct stat st;
    assert_int_equal(vtd_store_open_file(s, id, "model.gltf", &fd, &st, &err), VT_ERR_IO);
    assert_int_equal(vtd_stage_commit(g, &err), VT_OK);

    assert_int_equal(vtd_store_list(s, &ids, &n, &err), VT_OK);
    assert_int_equal(n, 1);
    assert_string_equal(ids[0], id);
    free(ids[0]);
    free(ids);
    assert_int_equal(vtd_store_open_file(s, id, "model.gltf", &fd, &st, &err), VT_OK);
    size_t len;
    char *text = read_fd(fd, &len);
    close(fd);
    assert_string_equal(text, "{}");
    assert_int_equal(st.st_size, 2);
    free(text);

    /* Two stages get different ids; an aborted one leaves nothing. */
    struct vtd_stage *g2;
    assert_int_equal(vtd_stage_begin(s, &g2, &err), VT_OK);
    assert_string_not_equal(vtd_stage_id(g2), id);
    assert_int_equal(vtd_stage_write(g2, "a.bin", "xyz", 3, &err), VT_OK);
    vtd_stage_abort(g2);
    char tmpdir[512];
    snprintf(tmpdir, sizeof tmpdir, "%s/tmp", root);
    assert_int_equal(count_entries(tmpdir), 0);

    /* Delete: gone from the list at once, and its files too. */
    assert_int_equal(vtd_store_remove(s, id, &err), VT_OK);
    assert_int_equal(vtd_store_list(s, &ids, &n, &err), VT_OK);
    assert_int_equal(n, 0);
    free(ids);
    assert_int_equal(count_entries(tmpdir), 0);
    assert_int_equal(vtd_store_remove(s, id, &err), VT_ERR_IO);
    vtd_store_destroy(s);
    drop_root(root);
}

static void store_removes_leftovers_of_interrupted_uploads(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    struct vtd_stage *g;
    assert_int_equal(vtd_stage_begin(s, &g, &err), VT_OK);
    assert_int_equal(vtd_stage_write(g, "model.bin", "half", 4, &err), VT_OK);
    /* The daemon dies here: the stage is neither committed nor aborted. */
    char path[512];
    snprintf(path, sizeof path, "%s/tmp/%s", root, vtd_stage_id(g));
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    vtd_store_destroy(s);
    free((void *)vtd_stage_path(g)); /* what abort would free */
    free(g);

    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    assert_int_not_equal(stat(path, &st), 0);
    char **ids;
    size_t n;
    assert_int_equal(vtd_store_list(s, &ids, &n, &err), VT_OK);
    assert_int_equal(n, 0);
    free(ids);
    vtd_store_destroy(s);
    drop_root(root);
}

static void store_never_follows_links_or_odd_names(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    struct vtd_stage *g;
    assert_int_equal(vtd_stage_begin(s, &g, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    strcpy(id, vtd_stage_id(g));
    assert_int_equal(vtd_stage_write(g, "../escape", "x", 1, &err), VT_ERR_INVALID);
    assert_int_equal(vtd_stage_write(g, "a\\b", "x", 1, &err), VT_ERR_INVALID);
    assert_int_equal(vtd_stage_write(g, "ok.txt", "x", 1, &err), VT_OK);
    assert_int_equal(vtd_stage_write(g, "ok.txt", "y", 1, &err), VT_ERR_IO); /* no overwrite */
    /* A link planted in a model (by anyone) is not followed when serving. */
    char link[600];
    snprintf(link, sizeof link, "%s/passwd", vtd_stage_path(g));
    assert_int_equal(symlink("/etc/passwd", link), 0);
    assert_int_equal(vtd_stage_commit(g, &err), VT_OK);
    int fd;
    struct stat st;
    assert_int_equal(vtd_store_open_file(s, id, "passwd", &fd, &st, &err), VT_ERR_IO);
    assert_int_equal(vtd_store_open_file(s, id, "../models", &fd, &st, &err), VT_ERR_INVALID);
    assert_int_equal(vtd_store_open_file(s, "../../../../../../etc/xx", "passwd", &fd, &st, &err),
                     VT_ERR_INVALID);
    /* The model directory itself swapped for a link is not followed either. */
    char mdir[600], moved[600];
    snprintf(mdir, sizeof mdir, "%s/models/%s", root, id);
    snprintf(moved, sizeof moved, "%s/elsewhere", root);
    assert_int_equal(rename(mdir, moved), 0);
    assert_int_equal(symlink(moved, mdir), 0);
    assert_int_equal(vtd_store_open_file(s, id, "ok.txt", &fd, &st, &err), VT_ERR_IO);
    vtd_store_destroy(s);
    drop_root(root);
}

static void store_stage_path_is_where_writers_write(void **state)
{
    (void)state;
    /* vt_gltf_write takes a directory path: what it writes there is what commit publishes. */
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    struct vt_fileset *files;
    assert_int_equal(vt_fileset_create(&files), VT_OK);
    const char *obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    assert_int_equal(vt_fileset_add_memory(files, "t.obj", obj, strlen(obj), 0), VT_OK);
    struct vt_model *m;
    assert_int_equal(vt_model_convert(&m, files, "t.obj", NULL, &err), VT_OK);
    struct vtd_stage *g;
    assert_int_equal(vtd_stage_begin(s, &g, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    strcpy(id, vtd_stage_id(g));
    assert_int_equal(vt_gltf_write(m, vtd_stage_path(g), VT_GLTF_SEPARATE, &err), VT_OK);
    assert_int_equal(vtd_stage_commit(g, &err), VT_OK);
    int fd;
    struct stat st;
    assert_int_equal(vtd_store_open_file(s, id, "model.bin", &fd, &st, &err), VT_OK);
    assert_true(st.st_size > 0);
    close(fd);
    assert_int_equal(vtd_store_open_file(s, id, "model.gltf", &fd, &st, &err), VT_OK);
    close(fd);
    vt_model_destroy(m);
    vt_fileset_destroy(files);
    vtd_store_destroy(s);
    drop_root(root);
}

/* ---- Scenes: concurrent writers, versions, composed files, thumbnails --------------------- */

/* Two documents of different sizes: a torn or mixed read is neither. */
static char *filled(char c, size_t n)
{
    char *t = malloc(n + 1);
    assert_non_null(t);
    memset(t, c, n);
    t[0] = '[';
    t[n - 1] = ']';
    t[n] = 0;
    return t;
}

struct scene_race {
    struct vtd_store *store;
    const char *id;
    const char *docs[2];
    size_t sizes[2];
    int rounds;
    int which;           /* the writer's document */
    atomic_int writers;  /* writers still writing */
    atomic_int failures; /* a write that failed, a read that was neither document */
    atomic_int reads;
};

static void *race_writer(void *arg)
{
    struct scene_race *r = ((struct scene_race **)arg)[0];
    int which = (int)(intptr_t)((void **)arg)[1];
    for (int i = 0; i < r->rounds; i++) {
        struct vt_error err;
        if (vtd_scene_write(r->store, r->id, r->docs[which], r->sizes[which], &err) != VT_OK)
            atomic_fetch_add(&r->failures, 1);
    }
    atomic_fetch_sub(&r->writers, 1);
    return NULL;
}

static void *race_reader(void *arg)
{
    struct scene_race *r = arg;
    while (atomic_load(&r->writers) > 0) {
        char *text;
        size_t n;
        struct stat st;
        if (vtd_scene_read(r->store, r->id, &text, &n, &st, NULL) != VT_OK) {
            atomic_fetch_add(&r->failures, 1); /* a reader never finds it missing */
            continue;
        }
        bool whole = (n == r->sizes[0] && !memcmp(text, r->docs[0], n)) ||
                     (n == r->sizes[1] && !memcmp(text, r->docs[1], n));
        if (!whole)
            atomic_fetch_add(&r->failures, 1);
        atomic_fetch_add(&r->reads, 1);
        free(text);
    }
    return NULL;
}

static void scene_concurrent_puts_each_store_a_whole_document(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    assert_true(vtd_new_id(id));
    char *a = filled('a', 300000), *b = filled('b', 170000);
    struct scene_race r = {s, id, {a, b}, {300000, 170000}, 150, 0, 2, 0, 0};
    assert_int_equal(vtd_scene_write(s, id, a, r.sizes[0], &err), VT_OK);
    pthread_t w[2], rd;
    struct scene_race *rp = &r;
    void *args[2][2] = {{rp, (void *)(intptr_t)0}, {rp, (void *)(intptr_t)1}};
    assert_int_equal(pthread_create(&rd, NULL, race_reader, &r), 0);
    for (int i = 0; i < 2; i++)
        assert_int_equal(pthread_create(&w[i], NULL, race_writer, args[i]), 0);
    for (int i = 0; i < 2; i++)
        pthread_join(w[i], NULL);
    pthread_join(rd, NULL);
    assert_int_equal(atomic_load(&r.failures), 0);
    assert_true(atomic_load(&r.reads) > 0);
    /* What is left: the document, one of the two, and no temporary beside it. */
    char dir[512];
    snprintf(dir, sizeof dir, "%s/scenes", root);
    DIR *d = opendir(dir);
    assert_non_null(d);
    int entries = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        entries += strcmp(e->d_name, ".") && strcmp(e->d_name, "..");
    closedir(d);
    assert_int_equal(entries, 1);
    free(a);
    free(b);
    vtd_store_destroy(s);
    drop_root(root);
}

static char *scene_file(struct vtd_store *s, const char *id, const char *rel, enum vt_status *st)
{
    int fd;
    struct stat sb;
    struct vt_error err;
    *st = vtd_scene_open_file(s, id, rel, &fd, &sb, &err);
    if (*st != VT_OK)
        return NULL;
    char *text = vtd_read_fd(fd, (size_t)sb.st_size);
    close(fd);
    return text;
}

static void scene_files_belong_to_the_version_they_were_made_from(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    assert_true(vtd_new_id(id));
    assert_int_equal(vtd_scene_write(s, id, "{\"v\":1}", 7, &err), VT_OK);
    char *text;
    size_t n;
    struct stat v1, v2;
    assert_int_equal(vtd_scene_read(s, id, &text, &n, &v1, &err), VT_OK);
    free(text);
    assert_true(vtd_scene_unchanged(s, id, &v1));
    assert_int_equal(vtd_scene_file_write_for(s, id, &v1, "scene.gltf", "g1", 2, &err), VT_OK);
    assert_int_equal(vtd_scene_file_write_for(s, id, &v1, "primitive/3.bin", "p3", 2, &err), VT_OK);
    enum vt_status st;
    char *got = scene_file(s, id, "scene.gltf", &st);
    assert_non_null(got);
    assert_string_equal(got, "g1");
    free(got);
    got = scene_file(s, id, "primitive/3.bin", &st);
    assert_non_null(got);
    assert_string_equal(got, "p3");
    free(got);

    /* Replaced: the old files go with the old version, and one composed from it arriving late
     * is not published. */
    assert_int_equal(vtd_scene_write(s, id, "{\"v\":2}", 7, &err), VT_OK);
    assert_false(vtd_scene_unchanged(s, id, &v1));
    assert_null(scene_file(s, id, "scene.gltf", &st));
    assert_int_equal(st, VT_ERR_IO);
    assert_int_equal(vtd_scene_file_write_for(s, id, &v1, "scene.gltf", "g1", 2, &err),
                     VT_ERR_CANCELLED);
    assert_null(scene_file(s, id, "scene.gltf", &st));
    assert_int_equal(vtd_scene_read(s, id, &text, &n, &v2, &err), VT_OK);
    free(text);
    assert_int_equal(vtd_scene_file_write_for(s, id, &v2, "scene.gltf", "g2", 2, &err), VT_OK);
    got = scene_file(s, id, "scene.gltf", &st);
    assert_non_null(got);
    assert_string_equal(got, "g2");
    free(got);
    /* Replaced in place by the unchecked writer, as the thumbnail path writes. */
    assert_int_equal(vtd_scene_file_write(s, id, "scene.gltf", "g2b", 3, &err), VT_OK);
    got = scene_file(s, id, "scene.gltf", &st);
    assert_string_equal(got, "g2b");
    free(got);

    /* Not fsynced, so a restart forgets which version they are of (version goes), keeping
     * the rest to be written over. */
    assert_int_equal(vtd_scene_file_write_for(s, id, &v2, "version", "v2", 2, &err), VT_OK);
    vtd_store_destroy(s);
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    assert_null(scene_file(s, id, "version", &st));
    got = scene_file(s, id, "scene.gltf", &st);
    assert_non_null(got);
    free(got);

    /* Names: plain, one level, nothing hidden, no link followed. */
    const char *bad[] = {"../x", "a/b/c",      ".scene.gltf.0.tmp", "/etc/passwd",
                         "",     "primitive/", "primitive/..",      "a\\b"};
    for (size_t i = 0; i < VT_ARRAY_LEN(bad); i++) {
        assert_null(scene_file(s, id, bad[i], &st));
        assert_int_equal(st, VT_ERR_INVALID);
        assert_int_equal(vtd_scene_file_write(s, id, bad[i], "x", 1, &err), VT_ERR_INVALID);
    }
    char link[600];
    snprintf(link, sizeof link, "%s/scenes/%s.d/passwd", root, id);
    assert_int_equal(symlink("/etc/passwd", link), 0);
    assert_null(scene_file(s, id, "passwd", &st));
    assert_int_equal(st, VT_ERR_IO);
    /* Deleted: its files with it. */
    assert_int_equal(vtd_scene_remove(s, id, &err), VT_OK);
    assert_null(scene_file(s, id, "primitive/3.bin", &st));
    assert_int_equal(vtd_scene_remove(s, id, &err), VT_ERR_IO);
    char tmpdir[512];
    snprintf(tmpdir, sizeof tmpdir, "%s/tmp", root);
    assert_int_equal(count_entries(tmpdir), 0);
    vtd_store_destroy(s);
    drop_root(root);
}

struct file_race {
    struct vtd_store *store;
    const char *id;
    const char *data[2];
    size_t sizes[2];
    atomic_int writers, failures, reads;
};

struct file_writer {
    struct file_race *r;
    int which;
};

static void *file_writer(void *arg)
{
    struct file_writer *w = arg;
    for (int i = 0; i < 150; i++) {
        struct vt_error err;
        if (vtd_scene_file_write(w->r->store, w->r->id, "scene.gltf", w->r->data[w->which],
                                 w->r->sizes[w->which], &err) != VT_OK)
            atomic_fetch_add(&w->r->failures, 1);
    }
    atomic_fetch_sub(&w->r->writers, 1);
    return NULL;
}

static void *file_reader(void *arg)
{
    struct file_race *r = arg;
    while (atomic_load(&r->writers) > 0) {
        enum vt_status st;
        int fd;
        struct stat sb;
        struct vt_error err;
        if ((st = vtd_scene_open_file(r->store, r->id, "scene.gltf", &fd, &sb, &err)) != VT_OK) {
            atomic_fetch_add(&r->failures, 1);
            continue;
        }
        size_t n = (size_t)sb.st_size;
        char *text = vtd_read_fd(fd, n);
        close(fd);
        bool whole = text && ((n == r->sizes[0] && !memcmp(text, r->data[0], n)) ||
                              (n == r->sizes[1] && !memcmp(text, r->data[1], n)));
        if (!whole)
            atomic_fetch_add(&r->failures, 1);
        atomic_fetch_add(&r->reads, 1);
        free(text);
    }
    return NULL;
}

static void scene_file_writers_each_publish_a_whole_file(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    assert_true(vtd_new_id(id));
    assert_int_equal(vtd_scene_write(s, id, "{}", 2, &err), VT_OK);
    char *a = filled('x', 250000), *b = filled('y', 90000);
    struct file_race r = {s, id, {a, b}, {250000, 90000}, 2, 0, 0};
    assert_int_equal(vtd_scene_file_write(s, id, "scene.gltf", a, r.sizes[0], &err), VT_OK);
    struct file_writer fw[2] = {{&r, 0}, {&r, 1}};
    pthread_t w[2], rd;
    assert_int_equal(pthread_create(&rd, NULL, file_reader, &r), 0);
    for (int i = 0; i < 2; i++)
        assert_int_equal(pthread_create(&w[i], NULL, file_writer, &fw[i]), 0);
    for (int i = 0; i < 2; i++)
        pthread_join(w[i], NULL);
    pthread_join(rd, NULL);
    assert_int_equal(atomic_load(&r.failures), 0);
    assert_true(atomic_load(&r.reads) > 0);
    char dir[512];
    snprintf(dir, sizeof dir, "%s/scenes/%s.d", root, id);
    assert_int_equal(count_entries(dir), 1); /* scene.gltf; no temporary left */
    free(a);
    free(b);
    vtd_store_destroy(s);
    drop_root(root);
}

static void touch_aged(const char *dir, const char *name, size_t size, time_t age)
{
    char path[700];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    for (size_t i = 0; i < size; i++)
        fputc('p', f);
    fclose(f);
    struct timespec t[2] = {{time(NULL) - age, 0}, {time(NULL) - age, 0}};
    assert_int_equal(utimensat(AT_FDCWD, path, t, 0), 0);
}

static bool exists(const char *dir, const char *name)
{
    char path[700];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    struct stat st;
    return lstat(path, &st) == 0;
}

static void scene_thumbnails_are_trimmed_as_models_are(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    char id[VTD_ID_LEN + 1];
    assert_true(vtd_new_id(id));
    assert_int_equal(vtd_scene_write(s, id, "{}", 2, &err), VT_OK);
    char gltf[600], out[600];
    assert_int_equal(
        vtd_scene_thumb_paths(s, id, "a.png", gltf, sizeof gltf, out, sizeof out, &err), VT_OK);
    char thumbs[600], top[600];
    snprintf(thumbs, sizeof thumbs, "%s/scenes/%s.d/thumbs", root, id);
    snprintf(top, sizeof top, "%s/scenes/%s.d", root, id);
    /* Ten variants of 1000 bytes, oldest first; the default and the one just drawn kept. */
    for (int i = 0; i < 10; i++) {
        char name[32];
        snprintf(name, sizeof name, "v%d.png", i);
        touch_aged(thumbs, name, 1000, 1000 - i * 10);
    }
    touch_aged(thumbs, "v3.png.Ab12Cd", 10, 120);     /* a killed renderer's */
    touch_aged(thumbs, "v4.png.Xy34Zw", 10, 0);       /* a renderer's, still writing */
    touch_aged(top, ".scene.gltf.00ab.tmp", 10, 120); /* a killed writer's */
    touch_aged(top, ".scene.gltf.00cd.tmp", 10, 0);   /* a writer's, still writing */
    vtd_scene_trim_thumbs(s, id, 3500, "v0.png", "v1.png");
    /* Left: v0, v1 (kept, not counted) and the newest three (3000 bytes). */
    for (int i = 0; i < 10; i++) {
        char name[32];
        snprintf(name, sizeof name, "v%d.png", i);
        assert_int_equal(exists(thumbs, name), i < 2 || i >= 7);
    }
    assert_false(exists(thumbs, "v3.png.Ab12Cd"));
    assert_true(exists(thumbs, "v4.png.Xy34Zw"));
    assert_false(exists(top, ".scene.gltf.00ab.tmp"));
    assert_true(exists(top, ".scene.gltf.00cd.tmp"));
    vtd_scene_trim_thumbs(s, id, 0, NULL, NULL);
    assert_int_equal(count_entries(thumbs), 1);           /* the temporary still being written */
    vtd_scene_trim_thumbs(s, "../../etc", 0, NULL, NULL); /* not an id: nothing */
    /* A scene replaced: its thumbnails go with the old version. */
    touch_aged(thumbs, "w.png", 10, 0);
    assert_int_equal(vtd_scene_write(s, id, "{\"x\":1}", 7, &err), VT_OK);
    assert_false(exists(top, "thumbs"));
    vtd_store_destroy(s);
    drop_root(root);
}

/* Every descriptor the store keeps is close-on-exec: children spawned by other threads
 * (workers, the renderer) inherit none. */
static void store_descriptors_are_close_on_exec(void **state)
{
    (void)state;
    char *root = temp_root();
    struct vtd_store *s;
    struct vt_error err;
    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    DIR *d = opendir("/proc/self/fd");
    assert_non_null(d);
    struct dirent *e;
    int checked = 0;
    while ((e = readdir(d))) {
        int fd = atoi(e->d_name);
        if (e->d_name[0] == '.' || fd <= 2 || fd == dirfd(d))
            continue;
        char target[600], path[64];
        snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
        ssize_t n = readlink(path, target, sizeof target - 1);
        if (n <= 0)
            continue;
        target[n] = 0;
        if (strncmp(target, root, strlen(root)) != 0)
            continue; /* not the store's */
        int flags = fcntl(fd, F_GETFD);
        assert_true(flags >= 0 && (flags & FD_CLOEXEC));
        checked++;
    }
    closedir(d);
    assert_true(checked >= 4); /* root, models, tmp, scenes */
    vtd_store_destroy(s);
    drop_root(root);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(store_ids_and_names_are_checked),
        cmocka_unit_test(store_publishes_whole_models_only),
        cmocka_unit_test(store_removes_leftovers_of_interrupted_uploads),
        cmocka_unit_test(store_never_follows_links_or_odd_names),
        cmocka_unit_test(store_stage_path_is_where_writers_write),
        cmocka_unit_test(scene_concurrent_puts_each_store_a_whole_document),
        cmocka_unit_test(scene_files_belong_to_the_version_they_were_made_from),
        cmocka_unit_test(scene_file_writers_each_publish_a_whole_file),
        cmocka_unit_test(scene_thumbnails_are_trimmed_as_models_are),
        cmocka_unit_test(store_descriptors_are_close_on_exec),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
