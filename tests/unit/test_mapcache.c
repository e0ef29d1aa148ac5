/* The served-file mapping cache: one mapping per file while it is hot, a byte budget that is
 * kept, mappings in use never dropped, a replaced file never answered from its old bytes. */
#define _GNU_SOURCE
#include "unit_util.c"

#include "mapcache.h"

#include <fcntl.h>
#include <pthread.h>
#include <sys/stat.h>
#include <unistd.h>

/* Writes dir/name with size bytes, each byte (seed + i) % 251, and opens it. */
static int make_file(const char *dir, const char *name, size_t size, unsigned seed, struct stat *st)
{
    char path[128];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    char tmp[136];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    assert_true(fd >= 0);
    unsigned char *buf = malloc(size ? size : 1);
    assert_non_null(buf);
    for (size_t i = 0; i < size; i++)
        buf[i] = (unsigned char)((seed + i) % 251);
    assert_int_equal(write(fd, buf, size), (ssize_t)size);
    free(buf);
    close(fd);
    assert_int_equal(rename(tmp, path), 0); /* as the store publishes: a new inode */
    fd = open(path, O_RDONLY | O_CLOEXEC);
    assert_true(fd >= 0);
    assert_int_equal(fstat(fd, st), 0);
    return fd;
}

static bool holds(const unsigned char *p, size_t size, unsigned seed)
{
    for (size_t i = 0; i < size; i++)
        if (p[i] != (unsigned char)((seed + i) % 251))
            return false;
    return true;
}

static void cleanup(const char *dir)
{
    char cmd[96];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

static char *temp_dir(char *buf)
{
    strcpy(buf, "/tmp/vitrine-maps-XXXXXX");
    assert_non_null(mkdtemp(buf));
    return buf;
}

static void mapcache_shares_one_mapping_per_file(void **state)
{
    (void)state;
    char dir[32];
    temp_dir(dir);
    struct vtd_mapcache *mc = vtd_mapcache_create(1 << 20, 1 << 20);
    struct stat st;
    int fd = make_file(dir, "a.bin", 100000, 7, &st);
    void *r1, *r2;
    const unsigned char *p1 = vtd_mapcache_get(mc, fd, &st, &r1);
    const unsigned char *p2 = vtd_mapcache_get(mc, fd, &st, &r2);
    assert_non_null(p1);
    assert_ptr_equal(p1, p2);
    assert_true(holds(p1, 100000, 7));
    size_t files;
    assert_int_equal(vtd_mapcache_bytes(mc, &files), 100000);
    assert_int_equal(files, 1);
    vtd_mapcache_release(r1);
    /* Trimming keeps what a request is reading. */
    vtd_mapcache_trim(mc);
    assert_int_equal(vtd_mapcache_bytes(mc, &files), 100000);
    vtd_mapcache_release(r2);
    /* Released, it stays mapped for the next request, until trimmed. */
    assert_int_equal(vtd_mapcache_bytes(mc, &files), 100000);
    vtd_mapcache_trim(mc);
    assert_int_equal(vtd_mapcache_bytes(mc, &files), 0);
    assert_int_equal(files, 0);
    vtd_mapcache_trim(NULL);
    close(fd);
    vtd_mapcache_destroy(mc);
    cleanup(dir);
}

static void mapcache_keeps_its_budget(void **state)
{
    (void)state;
    char dir[32];
    temp_dir(dir);
    struct vtd_mapcache *mc = vtd_mapcache_create(4 * 8192, 1 << 20);
    struct stat st[6];
    int fd[6];
    void *ref[6];
    for (unsigned i = 0; i < 6; i++) {
        char name[16];
        snprintf(name, sizeof name, "f%u", i);
        fd[i] = make_file(dir, name, 8192, i, &st[i]);
    }
    /* One at a time: the least recently used goes when a fifth arrives. */
    for (unsigned i = 0; i < 6; i++) {
        const unsigned char *p = vtd_mapcache_get(mc, fd[i], &st[i], &ref[i]);
        assert_non_null(p);
        assert_true(holds(p, 8192, i));
        vtd_mapcache_release(ref[i]);
        size_t files;
        assert_true(vtd_mapcache_bytes(mc, &files) <= 4 * 8192);
        assert_int_equal(files, i < 4 ? i + 1 : 4);
    }
    /* All held at once: the ones past the budget are one-offs, correct and not cached. */
    const unsigned char *p[6];
    for (unsigned i = 0; i < 6; i++) {
        p[i] = vtd_mapcache_get(mc, fd[i], &st[i], &ref[i]);
        assert_non_null(p[i]);
    }
    for (unsigned i = 0; i < 6; i++)
        assert_true(holds(p[i], 8192, i));
    assert_true(vtd_mapcache_bytes(mc, NULL) <= 4 * 8192);
    for (unsigned i = 0; i < 6; i++) {
        vtd_mapcache_release(ref[i]);
        close(fd[i]);
    }
    vtd_mapcache_destroy(mc);
    cleanup(dir);
}

static void mapcache_never_answers_a_replaced_file_from_old_bytes(void **state)
{
    (void)state;
    char dir[32];
    temp_dir(dir);
    struct vtd_mapcache *mc = vtd_mapcache_create(1 << 20, 1 << 20);
    struct stat st1, st2;
    int fd1 = make_file(dir, "m.bin", 50000, 1, &st1);
    void *r1, *r2;
    const unsigned char *p1 = vtd_mapcache_get(mc, fd1, &st1, &r1);
    assert_non_null(p1);
    int fd2 = make_file(dir, "m.bin", 50000, 2, &st2); /* same name and size, new file */
    const unsigned char *p2 = vtd_mapcache_get(mc, fd2, &st2, &r2);
    assert_non_null(p2);
    assert_true(holds(p2, 50000, 2));
    assert_true(holds(p1, 50000, 1)); /* the reader of the old one still reads it whole */
    vtd_mapcache_release(r1);
    vtd_mapcache_release(r2);
    close(fd1);
    close(fd2);
    vtd_mapcache_destroy(mc);
    cleanup(dir);
}

static void mapcache_leaves_empty_and_huge_files_to_sendfile(void **state)
{
    (void)state;
    char dir[32];
    temp_dir(dir);
    struct vtd_mapcache *mc = vtd_mapcache_create(64 * 1024, 1 << 20);
    struct stat st;
    void *ref;
    int fd = make_file(dir, "empty", 0, 0, &st);
    assert_null(vtd_mapcache_get(mc, fd, &st, &ref));
    close(fd);
    fd = make_file(dir, "big", 16 * 1024 + 1, 0, &st); /* over a quarter of the budget */
    assert_null(vtd_mapcache_get(mc, fd, &st, &ref));
    close(fd);
    struct vtd_mapcache *capped = vtd_mapcache_create(1 << 20, 10000);
    fd = make_file(dir, "cap", 10000, 0, &st); /* at the size limit: mapped */
    assert_non_null(vtd_mapcache_get(capped, fd, &st, &ref));
    vtd_mapcache_release(ref);
    close(fd);
    fd = make_file(dir, "over", 10001, 0, &st); /* past it: sendfile */
    assert_null(vtd_mapcache_get(capped, fd, &st, &ref));
    close(fd);
    vtd_mapcache_destroy(capped);
    assert_null(vtd_mapcache_get(NULL, fd, &st, &ref));
    assert_int_equal(vtd_mapcache_bytes(mc, NULL), 0);
    vtd_mapcache_destroy(mc);
    cleanup(dir);
}

struct hammer {
    struct vtd_mapcache *mc;
    int fd[8];
    struct stat st[8];
    unsigned seed;
    bool ok;
};

static void *hammer_thread(void *arg)
{
    struct hammer *h = arg;
    h->ok = true;
    unsigned x = h->seed;
    for (int n = 0; n < 4000 && h->ok; n++) {
        x = x * 1103515245u + 12345u;
        unsigned i = (x >> 16) % 8;
        void *ref;
        const unsigned char *p = vtd_mapcache_get(h->mc, h->fd[i], &h->st[i], &ref);
        if (!p || !holds(p, (size_t)h->st[i].st_size, i))
            h->ok = false;
        if (p)
            vtd_mapcache_release(ref);
    }
    return NULL;
}

static void mapcache_is_safe_across_threads(void **state)
{
    (void)state;
    char dir[32];
    temp_dir(dir);
    struct hammer h[4];
    struct vtd_mapcache *mc = vtd_mapcache_create(3 * 20000, 1 << 20); /* room for three of eight */
    int fd[8];
    struct stat st[8];
    for (unsigned i = 0; i < 8; i++) {
        char name[16];
        snprintf(name, sizeof name, "t%u", i);
        fd[i] = make_file(dir, name, 8000 + i * 1000, i, &st[i]); /* each under a quarter */
    }
    pthread_t t[4];
    for (unsigned k = 0; k < 4; k++) {
        h[k].mc = mc;
        memcpy(h[k].fd, fd, sizeof fd);
        memcpy(h[k].st, st, sizeof st);
        h[k].seed = k + 1;
        assert_int_equal(pthread_create(&t[k], NULL, hammer_thread, &h[k]), 0);
    }
    for (unsigned k = 0; k < 4; k++) {
        pthread_join(t[k], NULL);
        assert_true(h[k].ok);
    }
    assert_true(vtd_mapcache_bytes(mc, NULL) <= 3 * 20000);
    for (unsigned i = 0; i < 8; i++)
        close(fd[i]);
    vtd_mapcache_destroy(mc);
    cleanup(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(mapcache_shares_one_mapping_per_file),
        cmocka_unit_test(mapcache_keeps_its_budget),
        cmocka_unit_test(mapcache_never_answers_a_replaced_file_from_old_bytes),
        cmocka_unit_test(mapcache_leaves_empty_and_huge_files_to_sendfile),
        cmocka_unit_test(mapcache_is_safe_across_threads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
