/* The model store: publishing is all-or-nothing, leftovers are cleaned, names and ids are
 * checked, links are not followed. */
#define _GNU_SOURCE
#include "unit_util.c"

#include "store.h"

#include <dirent.h>
#include <fcntl.h>
#include <ftw.h>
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
    vtd_store_close(s);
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
    vtd_store_close(s);
    free((void *)vtd_stage_path(g)); /* what abort would free */
    free(g);

    assert_int_equal(vtd_store_open(&s, root, &err), VT_OK);
    assert_int_not_equal(stat(path, &st), 0);
    char **ids;
    size_t n;
    assert_int_equal(vtd_store_list(s, &ids, &n, &err), VT_OK);
    assert_int_equal(n, 0);
    free(ids);
    vtd_store_close(s);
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
    vtd_store_close(s);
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
    vtd_store_close(s);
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
