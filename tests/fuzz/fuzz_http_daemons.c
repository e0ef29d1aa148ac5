/* fuzz_http's harness: the two daemons it runs in threads (vtd_main with a temporary store, a
 * stub renderer, small limits), the seeds each store gets (the sample model, a scene placing it
 * and primitives, the example board) and their ETags, and the byte buffer every part writes
 * into. fuzz_http.c's opening comment says what the daemons are for. */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <ftw.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "fuzz_http.h"

/* ---- Buffers ------------------------------------------------------------------------------- */

void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fuzz_http: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort();
}

/* d may point into b itself (a part of it repeated). */
void put(struct buf *b, const void *d, size_t n)
{
    if (b->n + n + 1 > b->cap) {
        bool inside = b->p && (const char *)d >= b->p && (const char *)d < b->p + b->n;
        size_t off = inside ? (size_t)((const char *)d - b->p) : 0;
        size_t cap = (b->n + n + 1) * 2;
        char *p = realloc(b->p, cap);
        if (!p)
            die("out of memory");
        b->p = p;
        b->cap = cap;
        if (inside)
            d = p + off;
    }
    if (n)
        memcpy(b->p + b->n, d, n);
    b->n += n;
    b->p[b->n] = 0;
}

void puts_(struct buf *b, const char *s)
{
    put(b, s, strlen(s));
}

void putf(struct buf *b, const char *fmt, ...)
{
    char small[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    if ((size_t)n < sizeof small) {
        put(b, small, (size_t)n);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big)
        die("out of memory");
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    put(b, big, (size_t)n);
    free(big);
}

void buf_free(struct buf *b)
{
    free(b->p);
    b->p = NULL;
    b->n = b->cap = 0;
}

static char *read_file(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        die("cannot read %s: %s", path, strerror(errno));
    struct buf b = {0};
    char chunk[4096];
    size_t got;
    while ((got = fread(chunk, 1, sizeof chunk, f)) > 0)
        put(&b, chunk, got);
    fclose(f);
    put(&b, "", 0);
    *n = b.n;
    return b.p;
}

/* ---- The daemons ----------------------------------------------------------------------------- */

struct daemon daemons[NDAEMONS];
bool started, verbose, timing;
char *skip_list;
static char *fixture_obj, *fixture_mtl, *board_doc;
static size_t fixture_obj_n, fixture_mtl_n, board_doc_n;
char *fixture_png;
size_t fixture_png_n;
const char missing_id[] = "aaaaaaaaaaaaaaaaaaaaaaaaaa";

static void *daemon_thread(void *arg)
{
    struct daemon *d = arg;
    d->rc = vtd_main(d->argc, d->argv);
    /* The daemon returns only when told to stop (or could not start). */
    if (d->running)
        fprintf(stderr, "fuzz_http: daemon %d returned %d\n", d->index, d->rc);
    return NULL;
}

static int free_port(void)
{
    int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    struct sockaddr_in sa = {.sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK)};
    socklen_t len = sizeof sa;
    if (s < 0 || bind(s, (struct sockaddr *)&sa, sizeof sa) != 0 ||
        getsockname(s, (struct sockaddr *)&sa, &len) != 0)
        die("cannot find a free port: %s", strerror(errno));
    close(s);
    return ntohs(sa.sin_port);
}

int connect_to(const struct daemon *d)
{
    int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (s < 0)
        return -1;
    struct sockaddr_in sa = {.sin_family = AF_INET,
                             .sin_port = htons((uint16_t)d->port),
                             .sin_addr.s_addr = htonl(INADDR_LOOPBACK)};
    /* Non-blocking, so that a signal (libFuzzer's, a child's) cannot cut the connect short. */
    if (connect(s, (struct sockaddr *)&sa, sizeof sa) != 0) {
        int e = errno, err = 0;
        socklen_t len = sizeof err;
        struct pollfd pf = {s, POLLOUT, 0};
        int r;
        while (e == EINPROGRESS && (r = poll(&pf, 1, 10000)) < 0 && errno == EINTR)
            ;
        if (e != EINPROGRESS || r <= 0 || getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len) != 0 ||
            err) {
            close(s);
            return -1;
        }
    }
    return s;
}

double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

static const char *type_multipart = "multipart/form-data; boundary=fuzzBOUNDARYfuzz";

static void multipart_file(struct buf *b, const char *field, const char *name, const void *data,
                           size_t n)
{
    putf(b, "--fuzzBOUNDARYfuzz\r\nContent-Disposition: form-data; name=\"%s\"", field);
    if (name)
        putf(b, "; filename=\"%s\"", name);
    puts_(b, "\r\nContent-Type: application/octet-stream\r\n\r\n");
    put(b, data, n);
    puts_(b, "\r\n");
}

void seed_model(struct daemon *d)
{
    struct buf b = {0};
    multipart_file(&b, "name", NULL, "fuzz vase", 9);
    multipart_file(&b, "file", "vase.obj", fixture_obj, fixture_obj_n);
    multipart_file(&b, "file", "vase.mtl", fixture_mtl, fixture_mtl_n);
    multipart_file(&b, "file", "checker.png", fixture_png, fixture_png_n);
    puts_(&b, "--fuzzBOUNDARYfuzz--\r\n");
    char loc[128];
    int st = http(d, "POST", "/api/models", type_multipart, b.p, b.n, 60000, NULL, loc, sizeof loc);
    buf_free(&b);
    if (st != 201 || !id_of(loc, d->model))
        die("daemon %d: the seed model did not upload (status %d)", d->index, st);
}

void seed_scene(struct daemon *d)
{
    free(d->scene_doc);
    struct buf b = {0};
    putf(&b,
         "{\"name\":\"fuzz scene\",\"background\":\"ffffff\",\"ambient\":\"595959\","
         "\"light\":{\"direction\":[0.4,0.7,0.6],\"color\":\"d9d9d9\"},"
         "\"camera\":{\"yaw\":35,\"pitch\":25},\"instances\":["
         "{\"name\":\"a\",\"model\":\"%s\",\"translation\":[0,0,0],\"rotation\":[0,90,0],"
         "\"scale\":1,\"color\":\"ff0000\",\"layer\":\"top\",\"info\":{\"ref\":\"R1\"},"
         "\"overrides\":{\"vase\":{\"color\":\"00ff00\",\"texture\":\"/api/models/%s/"
         "checker.png\"}},"
         "\"texture_filter\":\"nearest\"},"
         "{\"model\":\"%s\",\"translation\":[2,0,0],\"scale\":[1,2,1],\"visible\":false},"
         "{\"primitive\":{\"type\":\"box\",\"params\":{\"w\":6,\"h\":0.1}},\"translation\":[2,-0."
         "05,0]},"
         "{\"primitive\":{\"type\":\"text\",\"params\":{\"text\":\"R12\",\"size\":1.5}},"
         "\"pickable\":false},"
         "{\"primitive\":{\"type\":\"polyline\",\"params\":{\"lines\":\"0,0,10,0;10,0,10,5,0.4\"}}}"
         "]}",
         d->model, d->model, d->model);
    d->scene_doc = b.p;
    char loc[128];
    int st =
        http(d, "POST", "/api/scenes", "application/json", b.p, b.n, 30000, NULL, loc, sizeof loc);
    if (st != 201 || !id_of(loc, d->scene))
        die("daemon %d: the seed scene was refused (status %d)", d->index, st);
}

void seed_board(struct daemon *d)
{
    struct buf b = {0};
    for (const char *p = board_doc; *p;) {
        const char *at = strstr(p, "@RESISTOR@");
        if (!at) {
            puts_(&b, p);
            break;
        }
        put(&b, p, (size_t)(at - p));
        puts_(&b, d->model);
        p = at + 10;
    }
    char loc[128];
    int st =
        http(d, "POST", "/api/boards", "application/json", b.p, b.n, 30000, NULL, loc, sizeof loc);
    buf_free(&b);
    if (st != 201 || !id_of(loc, d->board))
        die("daemon %d: the seed board was refused (status %d)", d->index, st);
}

static void etag_of(struct daemon *d, int slot, const char *path)
{
    struct conn c = {.fd = connect_to(d), .expect = 1};
    if (c.fd < 0)
        return;
    putf(&c.out, "HEAD %s HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n\r\n", path, d->host);
    c.head[0] = true;
    exchange(&c, 1, 10000, 10000);
    if (c.in.n)
        header_value(c.in.p, c.in.n, "ETag", d->etags[slot], sizeof d->etags[slot]);
    conn_finish(&c);
}

static void seed(struct daemon *d)
{
    seed_model(d);
    seed_scene(d);
    seed_board(d);
    char path[160];
    snprintf(path, sizeof path, "/api/models/%s/model.gltf", d->model);
    etag_of(d, 0, path);
    snprintf(path, sizeof path, "/api/models/%s/model.bin", d->model);
    etag_of(d, 1, path);
    snprintf(path, sizeof path, "/api/models/%s/textures/checker.png", d->model);
    etag_of(d, 2, path);
    snprintf(path, sizeof path, "/api/scenes/%s", d->scene);
    etag_of(d, 3, path);
    etag_of(d, 4, "/index.html");
    etag_of(d, 5, "/api/primitives/box.gltf?w=2");
}

static int rm_one(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    remove(path);
    return 0;
}

static void stop_daemons(void)
{
    for (int i = 0; i < NDAEMONS; i++) {
        struct daemon *d = &daemons[i];
        if (!d->running)
            continue;
        d->running = false;
        pthread_kill(d->thread, SIGTERM); /* blocked in that thread: its sigwait takes it */
        pthread_join(d->thread, NULL);
        nftw(d->dir, rm_one, 16, FTW_DEPTH | FTW_PHYS);
        for (int a = 0; a < d->argc; a++)
            free(d->argv[a]);
        free(d->scene_doc);
    }
    free(fixture_obj);
    free(fixture_mtl);
    free(fixture_png);
    free(board_doc);
    free(skip_list);
}

/* vitrined-render's protocol without a GPU: ready, then every job "drawn" as a PNG signature. */
static const char stub_renderer[] =
    "#!/bin/sh\n"
    "printf 'ready\\t00f022a000000000\\tfuzz stub renderer\\n'\n"
    "tab=$(printf '\\t')\n"
    "while IFS=\"$tab\" read -r cmd gltf out rest; do\n"
    "  if [ \"$cmd\" = render ] && printf '\\211PNG\\r\\n\\032\\n' > \"$out\" 2>/dev/null; then\n"
    "    printf 'ok\\t8\\t0.0\\t0.0\\t0.0\\n'\n"
    "  else\n"
    "    printf 'error\\tio\\tcannot write the thumbnail\\n'\n"
    "  fi\n"
    "done\n";

static void arg(struct daemon *d, const char *a)
{
    if (d->argc + 1 >= (int)(sizeof d->argv / sizeof d->argv[0]))
        die("too many arguments");
    d->argv[d->argc++] = strdup(a);
    d->argv[d->argc] = NULL;
}

static void start_daemon(struct daemon *d, int index)
{
    d->index = index;
    d->token = index == 1;
    const char *base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR");
    snprintf(d->dir, sizeof d->dir, "%s/vitrine-fuzz-http-%d-%d-XXXXXX", base ? base : "/tmp",
             (int)getpid(), index);
    if (!mkdtemp(d->dir))
        die("mkdtemp %s: %s", d->dir, strerror(errno));
    char path[PATH_MAX + 32];
    snprintf(path, sizeof path, "%s/render.sh", d->dir);
    FILE *f = fopen(path, "w");
    if (!f || fputs(stub_renderer, f) < 0 || fclose(f) != 0 || chmod(path, 0755) != 0)
        die("cannot write %s", path);
    char data[PATH_MAX + 32];
    snprintf(data, sizeof data, "%s/data", d->dir);
    d->port = free_port();
    snprintf(d->host, sizeof d->host, "127.0.0.1:%d", d->port);
    arg(d, "vitrined");
    arg(d, "--listen");
    arg(d, d->host);
    arg(d, "--data");
    arg(d, data);
    arg(d, "--worker");
    arg(d, FUZZ_WORKER);
    arg(d, "--web");
    arg(d, FUZZ_SOURCE_ROOT "/web");
    arg(d, "--renderer");
    arg(d, path);
    const char *settings[] = {"--quiet",
                              "--workers=1",
                              "--queue=2",
                              "--threads=1",
                              "--max-upload=1M",
                              "--max-files=16",
                              "--max-inflated=4M",
                              "--convert-cpu=10",
                              "--convert-timeout=20",
                              "--idle-timeout=2",
                              "--header-timeout=2",
                              "--http-threads=2",
                              "--page-size=5",

                              "--thumbnail-timeout=5",
                              "--thumbnail-queue=4",
                              "--thumbnail-cache=16K",
                              "--max-per-ip=32",
                              "--max-connections=64"};
    for (size_t i = 0; i < sizeof settings / sizeof settings[0]; i++)
        arg(d, settings[i]);
    /* Daemon 0 serves files bigger than 16 KiB from its map cache, daemon 1 by sendfile. */
    arg(d, d->token ? "--map-cache=0" : "--map-cache=1M");
    if (d->token) {
        arg(d, "--token=" TOKEN);
        arg(d, "--cors-origins=http://a.example,https://b.example:8443");
    }
    if (pthread_create(&d->thread, NULL, daemon_thread, d) != 0)
        die("pthread_create: %s", strerror(errno));
    d->running = true;
    for (int tries = 0;; tries++) {
        int s = connect_to(d);
        if (s >= 0) {
            close(s);
            break;
        }
        if (tries > 600)
            die("daemon %d did not listen on %s in 60 s", index, d->host);
        struct timespec t = {0, 100 * 1000 * 1000};
        nanosleep(&t, NULL);
    }
    seed(d);
}

void start(void)
{
    started = true;
    verbose = getenv("VITRINE_FUZZ_VERBOSE") && *getenv("VITRINE_FUZZ_VERBOSE") == '1';
    timing = getenv("VITRINE_FUZZ_TIMING") && *getenv("VITRINE_FUZZ_TIMING") == '1';
    if (getenv("VITRINE_FUZZ_SKIP") && *getenv("VITRINE_FUZZ_SKIP"))
        skip_list = strdup(getenv("VITRINE_FUZZ_SKIP"));
    /* The daemon blocks SIGPIPE process-wide too; sends here use MSG_NOSIGNAL anyway. */
    signal(SIGPIPE, SIG_IGN);
    const char *fx = FUZZ_SOURCE_ROOT "/tests/fixtures";
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/sample/vase.obj", fx);
    fixture_obj = read_file(path, &fixture_obj_n);
    snprintf(path, sizeof path, "%s/sample/vase.mtl", fx);
    fixture_mtl = read_file(path, &fixture_mtl_n);
    snprintf(path, sizeof path, "%s/sample/checker.png", fx);
    fixture_png = read_file(path, &fixture_png_n);
    snprintf(path, sizeof path, "%s/board/blinky.json", fx);
    board_doc = read_file(path, &board_doc_n);
    for (int i = 0; i < NDAEMONS; i++)
        start_daemon(&daemons[i], i);
    atexit(stop_daemons);
}
