/* libFuzzer target: the whole HTTP API of vitrined, in process, under the sanitizers.
 *
 * vitrined.c is built with VTD_MAIN=vtd_main, and two daemons run in threads of this process,
 * each with a temporary store (under /dev/shm where there is one: fsync costs nothing there):
 * daemon 0 as a loopback install runs it (no token, no CORS), daemon 1 with a token and a
 * CORS list. Both take small limits so that an input stays cheap. Thumbnails go to a stub
 * renderer (a shell script speaking vitrined-render's line protocol, writing a PNG signature),
 * so that the daemon's own thumbnail paths run without a GPU. At start each store gets a model
 * (tests/fixtures/sample: OBJ, MTL, texture), a scene placing it and primitives, and a board.
 *
 * An input is, by its first byte:
 *   - raw (byte % 8 == 0): the rest is sent verbatim on one connection, after placeholders are
 *     replaced: @M the model's id, @S the scene's, @B the board scene's, @X a well-formed id of
 *     nothing, @H host:port, @T the token. Each id token grows by exactly 24 bytes, so a seed's
 *     Content-Length can be written for it.
 *   - structured: 1 to 3 requests, on one connection (pipelined) or one each, every part drawn
 *     from the bytes that follow: method, a path from the route table (ids substituted, then
 *     trailing slashes, extra or dot segments, percent-encoding), a query from the parameters
 *     the handlers read, the version, headers (Host, Range, If-None-Match with real ETags,
 *     If-Range, Accept-Encoding, Content-Type, Content-Encoding, Origin, Authorization,
 *     Connection, Expect, one named by the input), a body (scene or board JSON built from the
 *     bytes, multipart, raw or gzipped OBJ, a stored zip, raw bytes) sent with a right, wrong
 *     or missing Content-Length, or chunked.
 * Each connection's sending side is shut once its bytes are out, so the daemon answers what is
 * whole and closes: no input waits on a timeout (8 s at most, then it is only slow). Then the
 * daemon must answer GET /api/models within 10 s or the harness aborts (a hang is a finding),
 * and a converter that died ("converter_crashed": a sanitizer's report in the worker, a
 * signal) aborts too.
 * What an input created is deleted after it and the seeds are put back when it wrote, so
 * every input meets the same store.
 *
 * VITRINE_FUZZ_SKIP="a,b": inputs whose bytes sent hold one of these strings are not sent
 * (matched after percent-decoding: to fuzz on past a known crash until it is fixed).
 * VITRINE_FUZZ_VERBOSE=1 prints what is sent and received, VITRINE_FUZZ_TIMING=1 how long each
 * input's exchange, clean-up and health check took. */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <limits.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

#ifndef FUZZ_WORKER
#error "FUZZ_WORKER (the path of vitrined-worker) is set by meson"
#endif
#ifndef FUZZ_SOURCE_ROOT
#error "FUZZ_SOURCE_ROOT is set by meson"
#endif

int vtd_main(int argc, char **argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define NDAEMONS 2
#define TOKEN    "fuzz-token-0123456789"
#define MAXREQ   3
#define ID_LEN   26

/* ---- Buffers ------------------------------------------------------------------------------- */

struct buf {
    char *p;
    size_t n, cap;
};

static void die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));
static void die(const char *fmt, ...)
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
static void put(struct buf *b, const void *d, size_t n)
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

static void puts_(struct buf *b, const char *s)
{
    put(b, s, strlen(s));
}

static void putf(struct buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void putf(struct buf *b, const char *fmt, ...)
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

static void buf_free(struct buf *b)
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

struct daemon {
    int index;
    pthread_t thread;
    bool running;
    int port;
    char dir[PATH_MAX];
    char host[32]; /* 127.0.0.1:PORT */
    char *argv[64];
    int argc;
    int rc;
    bool token;
    char model[ID_LEN + 1], scene[ID_LEN + 1], board[ID_LEN + 1];
    char *scene_doc; /* the seed scene, as stored: put back after an input that wrote */
    char etags[6][128];
};

static struct daemon daemons[NDAEMONS];
static bool started, verbose, timing;
static char *skip_list;
static char *fixture_obj, *fixture_mtl, *fixture_png, *board_doc;
static size_t fixture_obj_n, fixture_mtl_n, fixture_png_n, board_doc_n;
static const char missing_id[] = "aaaaaaaaaaaaaaaaaaaaaaaaaa";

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

static int connect_to(const struct daemon *d)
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

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

/* ---- Reading answers ------------------------------------------------------------------------ */

/* One connection: what is to be sent, what came back, and the answers parsed so far. */
struct conn {
    int fd;
    struct buf out, in;
    size_t sent, parsed;
    int expect;          /* answers due (-1: unknown, raw bytes) */
    int got;             /* final answers parsed */
    bool head[MAXREQ];   /* request i was HEAD: its answer has no body */
    bool eof, read_done; /* the server closed / we stop reading */
    double last;         /* time of the last progress */
    int status[8];
    char location[4][128]; /* of 201 answers */
    int nlocations;
};

/* A header's value in the header block [p, p+n) (case-insensitive name), copied to out. */
static bool header_value(const char *p, size_t n, const char *name, char *out, size_t size)
{
    size_t k = strlen(name);
    for (const char *line = p; line < p + n;) {
        const char *eol = memchr(line, '\n', (size_t)(p + n - line));
        size_t len = eol ? (size_t)(eol - line) : (size_t)(p + n - line);
        if (len > k && !strncasecmp(line, name, k) && line[k] == ':') {
            const char *v = line + k + 1;
            size_t vn = len - k - 1;
            while (vn && (*v == ' ' || *v == '\t'))
                v++, vn--;
            while (vn && (v[vn - 1] == '\r' || v[vn - 1] == ' '))
                vn--;
            if (vn >= size)
                vn = size - 1;
            memcpy(out, v, vn);
            out[vn] = 0;
            return true;
        }
        if (!eol)
            break;
        line = eol + 1;
    }
    return false;
}

/* Parses whole answers from c->in after c->parsed; false when the bytes make no sense as HTTP
 * (then the rest is read until the server closes). */
static bool parse_answers(struct conn *c)
{
    while (c->in.p) {
        const char *p = c->in.p + c->parsed;
        size_t n = c->in.n - c->parsed;
        if (!n)
            return true;
        if (n >= 5 && strncmp(p, "HTTP/", 5) != 0)
            return false;
        const char *end = n >= 4 ? memmem(p, n, "\r\n\r\n", 4) : NULL;
        if (!end)
            return true;
        size_t hlen = (size_t)(end - p) + 4;
        const char *sp = memchr(p, ' ', hlen);
        int status = sp ? atoi(sp + 1) : 0;
        char v[128];
        bool interim = status >= 100 && status < 200;
        bool nobody = interim || status == 204 || status == 304 ||
                      (c->got < MAXREQ && c->head[c->got] && c->expect > 0);
        size_t body = 0;
        if (!nobody && header_value(p, hlen, "Transfer-Encoding", v, sizeof v) &&
            strcasestr(v, "chunked")) {
            size_t at = hlen;
            for (;;) {
                const char *eol = memmem(p + at, n - at, "\r\n", 2);
                if (!eol)
                    return true;
                unsigned long long sz = strtoull(p + at, NULL, 16);
                at = (size_t)(eol - p) + 2;
                if (sz == 0) {
                    const char *fin = memmem(p + at - 2, n - at + 2, "\r\n\r\n", 4);
                    if (!fin)
                        return true;
                    at = (size_t)(fin - p) + 4;
                    break;
                }
                if (sz > n || at + sz + 2 > n)
                    return true;
                at += (size_t)sz + 2;
            }
            body = at - hlen;
        } else if (!nobody && header_value(p, hlen, "Content-Length", v, sizeof v)) {
            body = (size_t)strtoull(v, NULL, 10);
        } else if (!nobody) {
            if (!c->eof)
                return true; /* the body runs to the close */
            body = n - hlen;
        }
        if (hlen + body > n)
            return true;
        if (!interim) {
            if (c->got < (int)(sizeof c->status / sizeof c->status[0]))
                c->status[c->got] = status;
            if (status == 201 && c->nlocations < 4 &&
                header_value(p, hlen, "Location", v, sizeof v))
                snprintf(c->location[c->nlocations++], sizeof c->location[0], "%s", v);
            static const char crashed[] = "{\"error\":\"converter_crashed\"";
            if (body >= sizeof crashed - 1 && !memcmp(p + hlen, crashed, sizeof crashed - 1))
                die("a converter crashed (see its report above); the answer:\n%.*s",
                    (int)(hlen + (body < 2000 ? body : 2000)), p);
            c->got++;
        }
        c->parsed += hlen + body;
    }
    return true;
}

/* Sends every connection's bytes, then shuts its sending side: libmicrohttpd answers each
 * whole request (suspended ones included) and then closes, and closes at once on a request
 * cut short, so that no input waits for a timeout. Reads until the answers due are in, the
 * server closes, idle_ms pass with nothing, or limit_ms in all. */
static void exchange(struct conn *cs, int nc, int idle_ms, int limit_ms)
{
    double t0 = now_ms();
    bool shut[MAXREQ] = {false};
    for (int i = 0; i < nc; i++)
        cs[i].last = t0;
    for (;;) {
        struct pollfd pf[MAXREQ];
        int live = 0;
        double now = now_ms();
        for (int i = 0; i < nc; i++) {
            struct conn *c = &cs[i];
            pf[i].fd = -1;
            pf[i].events = 0;
            pf[i].revents = 0;
            if (c->fd < 0 || c->read_done)
                continue;
            if (c->expect >= 0 && c->got >= c->expect) {
                c->read_done = true;
                continue;
            }
            bool sending = c->sent < c->out.n;
            if (!sending && !shut[i]) {
                shutdown(c->fd, SHUT_WR);
                shut[i] = true;
            }
            if (now - c->last > idle_ms || now - t0 > limit_ms) {
                c->read_done = true;
                continue;
            }
            pf[i].fd = c->fd;
            pf[i].events = POLLIN | (sending ? POLLOUT : 0);
            live++;
        }
        if (!live)
            return;
        if (poll(pf, (nfds_t)nc, 50) < 0 && errno != EINTR)
            die("poll: %s", strerror(errno));
        for (int i = 0; i < nc; i++) {
            struct conn *c = &cs[i];
            if (pf[i].fd < 0)
                continue;
            if ((pf[i].revents & POLLOUT) && c->sent < c->out.n) {
                ssize_t w = send(c->fd, c->out.p + c->sent, c->out.n - c->sent, MSG_NOSIGNAL);
                if (w > 0) {
                    c->sent += (size_t)w;
                    c->last = now_ms();
                } else if (w < 0 && errno != EAGAIN && errno != EINTR) {
                    c->sent = c->out.n; /* the server closed: read what it said */
                }
            }
            if (pf[i].revents & (POLLIN | POLLHUP | POLLERR)) {
                char chunk[65536];
                ssize_t r = recv(c->fd, chunk, sizeof chunk, 0);
                if (r > 0) {
                    put(&c->in, chunk, (size_t)r);
                    c->last = now_ms();
                } else if (r == 0 || (errno != EAGAIN && errno != EINTR)) {
                    c->eof = true;
                    c->read_done = true;
                }
                if (!parse_answers(c) && !c->eof)
                    c->expect = -1; /* not HTTP: read to the close (or the timeout) */
            }
        }
    }
}

static void conn_finish(struct conn *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    buf_free(&c->out);
    buf_free(&c->in);
}

/* One request from the harness itself (seeding, cleaning up, the health check): the status,
 * or 0 when no answer came in limit_ms. body_out (may be NULL) gets the answer's body. */
static int http(struct daemon *d, const char *method, const char *path, const char *type,
                const void *body, size_t n, int limit_ms, struct buf *answer, char *location,
                size_t location_size)
{
    struct conn c = {.fd = connect_to(d), .expect = 1};
    if (c.fd < 0)
        return 0;
    c.head[0] = !strcmp(method, "HEAD");
    putf(&c.out, "%s %s HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n", method, path, d->host);
    if (d->token)
        puts_(&c.out, "Authorization: Bearer " TOKEN "\r\n");
    if (type)
        putf(&c.out, "Content-Type: %s\r\n", type);
    if (body || !strcmp(method, "POST") || !strcmp(method, "PUT"))
        putf(&c.out, "Content-Length: %zu\r\n", n);
    puts_(&c.out, "\r\n");
    if (body)
        put(&c.out, body, n);
    exchange(&c, 1, limit_ms, limit_ms);
    int status = c.got ? c.status[0] : 0;
    if (c.got && answer) {
        const char *hend = memmem(c.in.p, c.in.n, "\r\n\r\n", 4);
        if (hend)
            put(answer, hend + 4, c.parsed - (size_t)(hend + 4 - c.in.p));
    }
    if (location && location_size) {
        location[0] = 0;
        if (c.nlocations)
            snprintf(location, location_size, "%s", c.location[0]);
    }
    conn_finish(&c);
    return status;
}

/* The id at the end of a Location "/api/models/ID" or "/api/scenes/ID". */
static bool id_of(const char *location, char id[ID_LEN + 1])
{
    const char *slash = strrchr(location, '/');
    if (!slash || strlen(slash + 1) != ID_LEN)
        return false;
    memcpy(id, slash + 1, ID_LEN + 1);
    return true;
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

static void seed_model(struct daemon *d)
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

static void seed_scene(struct daemon *d)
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

static void seed_board(struct daemon *d)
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

static void start(void)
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

/* ---- Reading the input -------------------------------------------------------------------- */

struct in {
    const uint8_t *p;
    size_t n;
};

static unsigned u8(struct in *in)
{
    if (!in->n)
        return 0;
    in->n--;
    return *in->p++;
}

static unsigned u16(struct in *in)
{
    unsigned a = u8(in);
    return a | u8(in) << 8;
}

/* A string of the input: a length byte (at most max), then that many bytes. */
static size_t bytes(struct in *in, size_t max, const uint8_t **out)
{
    size_t n = u8(in);
    if (n > max)
        n = max;
    if (n > in->n)
        n = in->n;
    *out = in->p;
    in->p += n;
    in->n -= n;
    return n;
}

#define PICK(in, table) ((table)[u8(in) % (sizeof(table) / sizeof((table)[0]))])

/* ---- Tables: what the handlers read ---------------------------------------------------------- */

static const char *const methods[] = {"GET",     "GET",   "GET",   "GET",      "HEAD",
                                      "HEAD",    "POST",  "POST",  "PUT",      "DELETE",
                                      "OPTIONS", "PATCH", "TRACE", "CONNECT",  "get",
                                      "GETX",    "POST ", "PRI",   "M-SEARCH", "PROPFIND"};

/* @M model, @S scene, @B board scene, @X no such id, @F a file of the model. */
static const char *const paths[] = {
    "/",
    "/index.html",
    "/viewer.html",
    "/viewer.js",
    "/index.js",
    "/vitrine.js",
    "/style.css",
    "/favicon.svg",
    "/example.html",
    "/gallery-cards.js",
    "/view/@M",
    "/view/@X",
    "/view/",
    "/view",
    "/embed/@M",
    "/embed/",
    "/view/scene/@S",
    "/view/scene/@B",
    "/embed/scene/@S",
    "/shaders/mesh.vert",
    "/shaders/mesh.frag",
    "/shaders/",
    "/shaders/../web/index.html",
    "/api",
    "/api/",
    "/api/models",
    "/api/models/",
    "/api/models/@M",
    "/api/models/@M/",
    "/api/models/@X",
    "/api/models/@M/model.gltf",
    "/api/models/@M/model.bin",
    "/api/models/@M/model.glb",
    "/api/models/@M/model.gltf.gz",
    "/api/models/@M/meta.json",
    "/api/models/@M/checker.png",
    "/api/models/@M/textures/checker.png",
    "/api/models/@M/textures/",
    "/api/models/@M/original/vase.obj",
    "/api/models/@M/thumbnail.png",
    "/api/models/@M/thumbs/x.png",
    "/api/models/@M/../@M/model.gltf",
    "/api/models/@M/.hidden",
    "/api/models/@M/%2e%2e",
    "/api/scenes",
    "/api/scenes/",
    "/api/scenes/@S",
    "/api/scenes/@S/",
    "/api/scenes/@B",
    "/api/scenes/@X",
    "/api/scenes/@S/scene.gltf",
    "/api/scenes/@B/scene.gltf",
    "/api/scenes/@S/instances.bin",
    "/api/scenes/@B/instances.bin",
    "/api/scenes/@S/thumbnail.png",
    "/api/scenes/@B/thumbnail.png",
    "/api/scenes/@S/primitive/2.gltf",
    "/api/scenes/@S/primitive/3.bin",
    "/api/scenes/@S/primitive/0.gltf",
    "/api/scenes/@B/primitive/1.gltf",
    "/api/scenes/@S/primitive/-1.gltf",
    "/api/scenes/@S/primitive/99999999999.bin",
    "/api/boards",
    "/api/boards/",
    "/api/primitives/box.gltf",
    "/api/primitives/box.bin",
    "/api/primitives/rectangle.gltf",
    "/api/primitives/quad.gltf",
    "/api/primitives/triangle.bin",
    "/api/primitives/circle.gltf",
    "/api/primitives/cylinder.bin",
    "/api/primitives/sphere.gltf",
    "/api/primitives/line.gltf",
    "/api/primitives/polyline.bin",
    "/api/primitives/slab.gltf",
    "/api/primitives/text.gltf",
    "/api/primitives/text.bin",
    "/api/primitives/.gltf",
    "/api/primitives/box",
    "/api/primitives/",
};

static const char *const segments[] = {"",
                                       "/",
                                       "//",
                                       "/.",
                                       "/..",
                                       "/x",
                                       "/%2e%2e",
                                       "/%00",
                                       "/model.gltf",
                                       "/a/b/c",
                                       "/thumbnail.png",
                                       "/scene.gltf",
                                       "/@M",
                                       "/@S",
                                       "/index.html",
                                       "\\..\\",
                                       "/%5c..",
                                       "/viewer.html",
                                       ";a=b",
                                       "/primitive/1.gltf",
                                       "/textures/checker.png",
                                       "/%20"};

static const char *const param_names[] = {
    "w",      "h",     "d",    "color", "r",        "segments", "capped", "p",   "a",     "b",
    "width",  "z",     "side", "lines", "points",   "text",     "size",   "yaw", "pitch", "bg",
    "offset", "limit", "name", "obj",   "filename", "x",        "",       "w[]", "W"};

static const char *const param_values[] = {"0",
                                           "1",
                                           "-1",
                                           "2",
                                           "0.5",
                                           "16",
                                           "2048",
                                           "2049",
                                           "15",
                                           "32",
                                           "3",
                                           "2800",
                                           "4096",
                                           "4097",
                                           "1e308",
                                           "-1e308",
                                           "1e-320",
                                           "nan",
                                           "inf",
                                           "-inf",
                                           "1e999",
                                           "0x10",
                                           "1,5",
                                           "",
                                           "+",
                                           "top",
                                           "bottom",
                                           "left",
                                           "ffffff",
                                           "#ff8800",
                                           "%23ff8800",
                                           "ff88",
                                           "zzzzzz",
                                           "0,0",
                                           "1,0",
                                           "0,0,10,0",
                                           "0,0,10,0;10,0,10,5,0.4",
                                           "0,0;1,0;1,1;0,1",
                                           "0,0;1,0",
                                           "0,0,1,0,0,1,1,1,0,0,1,0",
                                           "0,0,0,1,0,0,0,1,0",
                                           "R12",
                                           "HELLO-WORLD",
                                           "%00",
                                           "%ff%fe",
                                           "18446744073709551616",
                                           "4294967296",
                                           "9223372036854775807",
                                           "-0",
                                           "1.0abc",
                                           "vase.obj",
                                           "../x.obj",
                                           "a%20b"};

static const char *const versions[] = {"HTTP/1.1", "HTTP/1.1",   "HTTP/1.1", "HTTP/1.1",
                                       "HTTP/1.0", "HTTP/1.2",   "HTTP/2.0", "HTTP/0.9",
                                       "http/1.1", "HTTP/1.1 x", "HTTP/11",  ""};

static const char *const ranges[] = {"bytes=0-0",        "bytes=0-",
                                     "bytes=-1",         "bytes=-0",
                                     "bytes=1-2",        "bytes=5-1",
                                     "bytes=0-99999999", "bytes=99999999-",
                                     "bytes=0-1,3-4",    "bytes=",
                                     "bytes=-",          "bytes=18446744073709551615-",
                                     "items=0-1",        "bytes=0-18446744073709551616",
                                     "bytes = 0-1"};

static const char *const encodings[] = {
    "gzip", "gzip, deflate",       "*", "identity", "gzip;q=0", "br", "x-gzip",
    "GZIP", "deflate, gzip;q=1.0", ""};

static const char *const ctypes[] = {"application/json",
                                     "text/plain",
                                     "text/plain; charset=utf-8",
                                     "model/obj",
                                     "application/gzip",
                                     "application/x-gzip",
                                     "application/zip",
                                     "application/x-zip-compressed",
                                     "multipart/form-data",
                                     "multipart/form-data; boundary=",
                                     "multipart/form-data; boundary=\"q\"",
                                     "application/x-www-form-urlencoded",
                                     "application/json; charset=utf-8",
                                     "",
                                     "MODEL/OBJ",
                                     "multipart/form-data; boundary=fuzzBOUNDARYfuzz; charset=x"};

static const char *const origins[] = {"http://a.example",
                                      "https://b.example:8443",
                                      "http://evil.example",
                                      "null",
                                      "",
                                      "http://127.0.0.1",
                                      "https://b.example",
                                      "*"};

static const char *const auths[] = {
    "Bearer " TOKEN, "Bearer " TOKEN "x",  "Bearer ", "Bearer",
    "bearer " TOKEN, "Basic Zm9vOmJhcg==", "",        "Bearer  " TOKEN};

static const char *const header_names[] = {"X-Forwarded-For",
                                           "Cookie",
                                           "Content-Range",
                                           "Accept",
                                           "Referer",
                                           "User-Agent",
                                           "Transfer-Encoding",
                                           "Content-Length",
                                           "Host",
                                           "Upgrade",
                                           "Sec-Fetch-Site",
                                           "Trailer",
                                           "If-Modified-Since",
                                           "If-Match",
                                           "Forwarded",
                                           "X-Real-IP"};

static const char *const prim_types[] = {"box",      "rectangle", "quad", "triangle", "circle",
                                         "cylinder", "sphere",    "line", "polyline", "slab",
                                         "text",     "cone",      "",     "BOX"};

static const char *const json_numbers[] = {
    "0",     "1",      "-1",     "0.5",   "2",  "90",      "-90",    "360",
    "1e308", "-1e308", "1e-320", "1e999", "-0", "3.14159", "100000", "4294967296",
    "2800",  "4096",   "0.0001", "1.6",   "45", "1e3"};

static const char *const json_strings[] = {"@M",
                                           "@S",
                                           "@X",
                                           "",
                                           "ff0000",
                                           "#00ff00",
                                           "00FF00",
                                           "fff",
                                           "zzzzzz",
                                           "top",
                                           "bottom",
                                           "F.Cu",
                                           "B.Cu",
                                           "F.Silkscreen",
                                           "nearest",
                                           "bilinear",
                                           "trilinear",
                                           "anisotropic",
                                           "/api/models/@M/checker.png",
                                           "/api/models/@M/textures/checker.png",
                                           "//elsewhere.example/t.png",
                                           "http://elsewhere.example/t.png",
                                           "../../etc/passwd",
                                           "/api/models/@X/a.png",
                                           "javascript:x",
                                           "vase",
                                           "R_0603_1608Metric",
                                           "SOT-23",
                                           "\\u0000",
                                           "\\ud800",
                                           "box",
                                           "text",
                                           "R12"};

static const char *const scene_keys[] = {"name",      "background", "ambient", "light", "camera",
                                         "instances", "extras",     "version", ""};

static const char *const instance_keys[] = {
    "name",      "model",          "translation", "rotation", "scale",    "visible",   "color",
    "overrides", "texture_filter", "layer",       "info",     "pickable", "primitive", "colour"};

static const char *const prim_params[] = {"w",      "h",     "d",      "color", "r",     "segments",
                                          "capped", "p",     "a",      "b",     "width", "z",
                                          "side",   "lines", "points", "text",  "size",  "x"};

static const char *const packages[] = {"R_0603_1608Metric",
                                       "C_0805_2012Metric",
                                       "0201",
                                       "2512",
                                       "SOT-23",
                                       "SOT-223",
                                       "TO-220",
                                       "QFN-16_3x3mm",
                                       "SOIC-8_3.9x4.9mm_P1.27mm",
                                       "X_1.5x2.5mm",
                                       "",
                                       "LED"};

/* ---- Building requests ----------------------------------------------------------------------- */

static const struct daemon *cur; /* the daemon of the input being built */

/* Copies s into b, placeholders replaced. */
static void put_subst(struct buf *b, const char *s, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '@' && i + 1 < n) {
            const char *v = NULL;
            switch (s[i + 1]) {
            case 'M': v = cur->model; break;
            case 'S': v = cur->scene; break;
            case 'B': v = cur->board; break;
            case 'X': v = missing_id; break;
            case 'H': v = cur->host; break;
            case 'T': v = TOKEN; break;
            default: break;
            }
            if (v) {
                puts_(b, v);
                i++;
                continue;
            }
        }
        put(b, s + i, 1);
    }
}

static void put_input(struct buf *b, struct in *in, size_t max)
{
    const uint8_t *s;
    size_t n = bytes(in, max, &s);
    put_subst(b, (const char *)s, n);
}

/* A string of the input made safe to stand inside a JSON string. */
static void put_json_chars(struct buf *b, struct in *in, size_t max)
{
    const uint8_t *s;
    size_t n = bytes(in, max, &s);
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '"' || s[i] == '\\')
            putf(b, "\\%c", s[i]);
        else if (s[i] < 0x20)
            putf(b, "\\u%04x", s[i]);
        else
            put(b, s + i, 1);
    }
}

static void put_pct(struct buf *b, const char *s)
{
    for (; *s; s++)
        putf(b, "%%%02X", (unsigned char)*s);
}

/* The path, from the route table, then changed by the input. */
static void gen_path(struct buf *b, struct in *in)
{
    unsigned how = u8(in);
    if (how % 16 == 15) { /* the input's own path */
        puts_(b, "/");
        put_input(b, in, 200);
        return;
    }
    struct buf p = {0};
    const char *t = PICK(in, paths);
    if (how & 0x10) { /* an absolute-form target */
        puts_(b, "http://");
        puts_(b, cur->host);
    }
    put_subst(&p, t, strlen(t));
    if (how & 0x20) {
        const char *seg = PICK(in, segments);
        put_subst(&p, seg, strlen(seg));
    }
    if (how & 0x40) {
        /* An id cut short or stretched, or the path's tail from the input. */
        unsigned k = u8(in);
        if (k % 3 == 0 && p.n > 2)
            p.n -= 1 + k % (p.n - 1 < 8 ? p.n - 1 : 8), p.p[p.n] = 0;
        else if (k % 3 == 1)
            put_input(&p, in, 64);
        else
            puts_(&p, "/");
    }
    if (how & 0x80) { /* a character percent-encoded */
        unsigned at = u8(in);
        if (p.n > 1) {
            size_t i = 1 + at % (p.n - 1);
            put(b, p.p, i);
            putf(b, "%%%02x", (unsigned char)p.p[i]);
            put(b, p.p + i + 1, p.n - i - 1);
            buf_free(&p);
            return;
        }
    }
    put(b, p.p, p.n);
    buf_free(&p);
}

static void gen_query(struct buf *b, struct in *in)
{
    unsigned k = u8(in) % 8;
    if (k > 5)
        return;
    for (unsigned i = 0; i < k; i++) {
        puts_(b, i ? (u8(in) % 16 == 0 ? ";" : "&") : "?");
        unsigned how = u8(in);
        if (how % 8 == 7)
            put_input(b, in, 32);
        else if (how % 8 == 6)
            put_pct(b, PICK(in, param_names));
        else
            puts_(b, PICK(in, param_names));
        if (how & 0x80)
            continue; /* a name alone */
        puts_(b, "=");
        switch ((how >> 3) % 8) {
        case 0: put_input(b, in, 200); break;
        case 1: putf(b, "%d", (int16_t)u16(in)); break;
        case 2: {
            double v = (double)(int16_t)u16(in);
            putf(b, "%g", v / (double)(1 + u8(in)));
            break;
        }
        case 3: put_pct(b, PICK(in, param_values)); break;
        default: puts_(b, PICK(in, param_values)); break;
        }
    }
}

static void gen_json(struct buf *b, struct in *in, int depth);

static void gen_color(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 4 == 0)
        gen_json(b, in, 2);
    else {
        unsigned r = u8(in), g = u8(in), bl = u8(in);
        putf(b, "\"%s%02x%02x%02x\"", k & 4 ? "#" : "", r, g, bl);
    }
}

static void gen_number(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 2)
        puts_(b, PICK(in, json_numbers));
    else
        putf(b, "%g", (double)(int16_t)u16(in) / (double)(1 + k % 64));
}

static void gen_vec(struct buf *b, struct in *in, unsigned n)
{
    puts_(b, "[");
    for (unsigned i = 0; i < n; i++) {
        if (i)
            puts_(b, ",");
        gen_number(b, in);
    }
    puts_(b, "]");
}

/* Any JSON value (and now and then not JSON). */
static void gen_json(struct buf *b, struct in *in, int depth)
{
    unsigned k = u8(in) % 12;
    if (depth > 4 && k >= 7)
        k = 0;
    switch (k) {
    case 0:
    case 1: gen_number(b, in); break;
    case 2: {
        const char *s = PICK(in, json_strings);
        puts_(b, "\"");
        put_subst(b, s, strlen(s));
        puts_(b, "\"");
        break;
    }
    case 3:
        puts_(b, "\"");
        put_json_chars(b, in, 64);
        puts_(b, "\"");
        break;
    case 4: puts_(b, u8(in) % 2 ? "true" : "false"); break;
    case 5: puts_(b, "null"); break;
    case 6: put_input(b, in, 16); break; /* raw bytes: not always JSON */
    case 7:
    case 8: gen_vec(b, in, u8(in) % 5); break;
    case 9:
    case 10: {
        puts_(b, "{");
        unsigned n = u8(in) % 5;
        for (unsigned i = 0; i < n; i++) {
            if (i)
                puts_(b, ",");
            puts_(b, "\"");
            if (u8(in) % 4 == 0)
                put_json_chars(b, in, 24);
            else
                puts_(b, PICK(in, instance_keys));
            puts_(b, "\":");
            gen_json(b, in, depth + 1);
        }
        puts_(b, "}");
        break;
    }
    default: {
        puts_(b, "[");
        unsigned n = u8(in) % 5;
        for (unsigned i = 0; i < n; i++) {
            if (i)
                puts_(b, ",");
            gen_json(b, in, depth + 1);
        }
        puts_(b, "]");
        break;
    }
    }
}

static void gen_primitive(struct buf *b, struct in *in)
{
    puts_(b, "{\"type\":\"");
    puts_(b, PICK(in, prim_types));
    puts_(b, "\",\"params\":{");
    unsigned n = u8(in) % 5;
    for (unsigned i = 0; i < n; i++) {
        if (i)
            puts_(b, ",");
        putf(b, "\"%s\":", PICK(in, prim_params));
        unsigned k = u8(in) % 4;
        if (k == 0)
            gen_json(b, in, 3);
        else if (k == 1)
            gen_number(b, in);
        else
            putf(b, "\"%s\"", PICK(in, param_values));
    }
    puts_(b, "}}");
}

static void gen_instance(struct buf *b, struct in *in)
{
    unsigned mask = u16(in);
    if (!(mask & 0x3000))
        mask |= u8(in) % 2 ? 0x0002 : 0x1000; /* mostly a model or a primitive */
    puts_(b, "{");
    bool first = true;
    for (unsigned i = 0; i < sizeof instance_keys / sizeof instance_keys[0]; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", instance_keys[i]);
        first = false;
        bool fuzz = u8(in) % 8 == 0; /* a value of any kind */
        if (fuzz) {
            gen_json(b, in, 2);
            continue;
        }
        switch (i) {
        case 1: putf(b, "\"%s\"", u8(in) % 8 ? cur->model : missing_id); break;
        case 2:
        case 3: gen_vec(b, in, 3); break;
        case 4:
            if (u8(in) % 2)
                gen_vec(b, in, 3);
            else
                gen_number(b, in);
            break;
        case 5:
        case 11: puts_(b, u8(in) % 2 ? "true" : "false"); break;
        case 6: gen_color(b, in); break;
        case 7: {
            putf(b, "{\"%s\":{\"color\":", u8(in) % 2 ? "vase" : "");
            gen_color(b, in);
            puts_(b, ",\"texture\":\"");
            const char *s = PICK(in, json_strings);
            put_subst(b, s, strlen(s));
            puts_(b, "\"}}");
            break;
        }
        case 12: gen_primitive(b, in); break;
        default: gen_json(b, in, 2); break;
        }
    }
    puts_(b, "}");
}

static void gen_scene(struct buf *b, struct in *in)
{
    unsigned mask = u8(in) | 0x20; /* instances, nearly always */
    if (u8(in) % 16 == 0)
        mask &= ~0x20u;
    puts_(b, "{");
    bool first = true;
    for (unsigned i = 0; i < sizeof scene_keys / sizeof scene_keys[0]; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", scene_keys[i]);
        first = false;
        switch (i) {
        case 1:
        case 2: gen_color(b, in); break;
        case 3:
            puts_(b, "{\"direction\":");
            gen_vec(b, in, u8(in) % 2 ? 3 : u8(in) % 5);
            puts_(b, ",\"color\":");
            gen_color(b, in);
            puts_(b, "}");
            break;
        case 4:
            puts_(b, "{\"yaw\":");
            gen_number(b, in);
            puts_(b, ",\"pitch\":");
            gen_number(b, in);
            puts_(b, "}");
            break;
        case 5: {
            puts_(b, "[");
            unsigned n = u8(in) % 8;
            /* Now and then many copies of one instance: a scene's size is work for compose. */
            unsigned copies = u8(in) % 32 == 0 ? 1 + u8(in) * 2 : 1;
            for (unsigned j = 0; j < n; j++) {
                size_t at = b->n;
                if (j)
                    puts_(b, ",");
                gen_instance(b, in);
                size_t from = at + (j ? 1 : 0), len = b->n - from;
                for (unsigned c = 1; c < copies; c++) {
                    puts_(b, ",");
                    put(b, b->p + from, len);
                }
            }
            puts_(b, "]");
            break;
        }
        default: gen_json(b, in, 1); break;
        }
    }
    puts_(b, "}");
}

/* A KiCad .pos file: ASCII (blanks) or CSV, with parts from the tables and the input. */
static void gen_positions(struct buf *b, struct in *in)
{
    bool csv = u8(in) % 3 == 0;
    unsigned n = u8(in) % 10;
    if (csv)
        puts_(b, "Ref,Val,Package,PosX,PosY,Rot,Side\\n");
    else
        puts_(b, "## Unit = mm, Angle = deg.\\n# Ref     Val       Package     PosX   PosY   Rot  "
                 "Side\\n");
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        const char *sep = csv ? "," : "  ";
        if (k % 16 == 15) {
            put_json_chars(b, in, 80);
        } else {
            putf(b, "%s%u%s", k & 1 ? "R" : "U", i, sep);
            if (csv && k & 2)
                puts_(b, "\\\"10k, 1%\\\"");
            else
                puts_(b, "10k");
            putf(b, "%s%s%s", sep, PICK(in, packages), sep);
            gen_number(b, in);
            puts_(b, sep);
            gen_number(b, in);
            puts_(b, sep);
            gen_number(b, in);
            putf(b, "%s%s", sep, k & 4 ? "bottom" : k & 8 ? "top" : "left");
        }
        puts_(b, "\\n");
    }
    if (u8(in) % 2)
        puts_(b, "## End\\n");
}

static void gen_board(struct buf *b, struct in *in)
{
    unsigned mask = u8(in) | 0x06;
    puts_(b, "{");
    bool first = true;
    const char *keys[] = {"name", "board", "positions", "packages", "traces", "extra"};
    for (unsigned i = 0; i < 6; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", keys[i]);
        first = false;
        bool fuzz = u8(in) % 16 == 0;
        if (fuzz) {
            gen_json(b, in, 2);
            continue;
        }
        switch (i) {
        case 1: {
            unsigned bm = u8(in);
            puts_(b, "{\"thickness\":");
            gen_number(b, in);
            if (bm & 1) {
                puts_(b, ",\"outline\":[");
                unsigned n = u8(in) % 8;
                for (unsigned j = 0; j < n; j++) {
                    puts_(b, j ? "," : "");
                    gen_vec(b, in, u8(in) % 8 ? 2 : 3);
                }
                puts_(b, "]");
            } else {
                puts_(b, ",\"width\":");
                gen_number(b, in);
                puts_(b, ",\"height\":");
                gen_number(b, in);
            }
            if (bm & 2) {
                puts_(b, ",\"origin\":");
                gen_vec(b, in, 2);
            }
            if (bm & 4) {
                puts_(b, ",\"color\":");
                gen_color(b, in);
            }
            puts_(b, "}");
            break;
        }
        case 2:
            puts_(b, "\"");
            gen_positions(b, in);
            puts_(b, "\"");
            break;
        case 3: {
            puts_(b, "{");
            unsigned n = u8(in) % 3;
            for (unsigned j = 0; j < n; j++) {
                const char *pkg = PICK(in, packages);
                putf(b, "%s\"%s\":{\"model\":\"%s\",\"offset\":", j ? "," : "", pkg,
                     u8(in) % 8 ? cur->model : missing_id);
                gen_vec(b, in, 3);
                puts_(b, ",\"rotation\":");
                gen_vec(b, in, 3);
                puts_(b, ",\"scale\":");
                gen_number(b, in);
                puts_(b, "}");
            }
            puts_(b, "}");
            break;
        }
        case 4: {
            puts_(b, "[");
            unsigned n = u8(in) % 6;
            for (unsigned j = 0; j < n; j++) {
                puts_(b, j ? "," : "");
                if (u8(in) % 2) {
                    puts_(b, "{\"x1\":");
                    gen_number(b, in);
                    puts_(b, ",\"y1\":");
                    gen_number(b, in);
                    puts_(b, ",\"x2\":");
                    gen_number(b, in);
                    puts_(b, ",\"y2\":");
                    gen_number(b, in);
                } else {
                    puts_(b, "{\"points\":[");
                    unsigned m = u8(in) % 6;
                    for (unsigned q = 0; q < m; q++) {
                        puts_(b, q ? "," : "");
                        gen_vec(b, in, 2);
                    }
                    puts_(b, "]");
                }
                puts_(b, ",\"width\":");
                gen_number(b, in);
                putf(b, ",\"layer\":\"%s\"}", u8(in) % 2 ? "F.Cu" : "B.Cu");
            }
            puts_(b, "]");
            break;
        }
        default: gen_json(b, in, 2); break;
        }
    }
    puts_(b, "}");
}

/* A small OBJ (and now and then an MTL reference), with the input's lines mixed in. */
static void gen_obj(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 4 == 0)
        puts_(b, "mtllib m.mtl\nusemtl red\n");
    unsigned nv = 3 + u8(in) % 6;
    for (unsigned i = 0; i < nv; i++)
        putf(b, "v %d %d %d\n", (int)(i % 3), (int)(i / 3), (int)(i % 2));
    if (k & 4)
        puts_(b, "vt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n");
    else
        puts_(b, "f 1 2 3\n");
    if (k & 8)
        putf(b, "f %d %d %d\n", -1, (int)nv, 2);
    if (k & 16)
        put_input(b, in, 200);
}

static void gen_mtl(struct buf *b, struct in *in)
{
    puts_(b, "newmtl red\nKd 1 0 0\n");
    if (u8(in) % 2)
        puts_(b, "map_Kd t.png\n");
    if (u8(in) % 2)
        put_input(b, in, 100);
}

static void gen_gzip(struct buf *b, const char *data, size_t n, bool corrupt)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    if (deflateInit2(&z, 6, Z_DEFLATED, 31, 8, Z_DEFAULT_STRATEGY) != Z_OK)
        die("deflateInit2");
    uLong bound = deflateBound(&z, (uLong)n) + 32;
    unsigned char *out = malloc(bound);
    if (!out)
        die("out of memory");
    z.next_in = (Bytef *)data;
    z.avail_in = (uInt)n;
    z.next_out = out;
    z.avail_out = (uInt)bound;
    deflate(&z, Z_FINISH);
    size_t len = bound - z.avail_out;
    deflateEnd(&z);
    if (corrupt && len > 12)
        out[len / 2] ^= 0x55, len -= len / 4;
    put(b, out, len);
    free(out);
}

static void le16(struct buf *b, unsigned v)
{
    unsigned char c[2] = {(unsigned char)v, (unsigned char)(v >> 8)};
    put(b, c, 2);
}

static void le32(struct buf *b, uint32_t v)
{
    unsigned char c[4] = {(unsigned char)v, (unsigned char)(v >> 8), (unsigned char)(v >> 16),
                          (unsigned char)(v >> 24)};
    put(b, c, 4);
}

/* A zip of stored entries (names from the input now and then), maybe with a lying size. */
static void gen_zip(struct buf *b, struct in *in)
{
    struct buf files[3] = {{0}}, names[3] = {{0}};
    unsigned n = 1 + u8(in) % 3, lie = u8(in);
    static const char *const znames[] = {
        "m.obj",    "chair/m.obj", "m.mtl",    "t.png",    "__MACOSX/._m.obj",
        "../m.obj", "/abs.obj",    "a\\b.obj", "m.obj.gz", "C:/x.obj"};
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        if (k % 8 == 7)
            put_input(&names[i], in, 40);
        else
            puts_(&names[i], i == 0 ? znames[k % 2] : PICK(in, znames));
        if (i == 0)
            gen_obj(&files[i], in);
        else if (strstr(names[i].p ? names[i].p : "", ".mtl"))
            gen_mtl(&files[i], in);
        else
            put_input(&files[i], in, 100);
    }
    struct buf central = {0};
    for (unsigned i = 0; i < n; i++) {
        uint32_t offset = (uint32_t)b->n;
        uint32_t crc = (uint32_t)crc32(0, (const Bytef *)files[i].p, (uInt)files[i].n);
        uint32_t size = (uint32_t)files[i].n;
        uint32_t claimed = lie % 4 == 1 && i == 0 ? 0x7fffffffu : size;
        le32(b, 0x04034b50);
        le16(b, 20), le16(b, lie % 4 == 2 ? 1 : 0), le16(b, 0), le16(b, 0), le16(b, 0);
        le32(b, crc), le32(b, size), le32(b, claimed);
        le16(b, (unsigned)names[i].n), le16(b, 0);
        put(b, names[i].p, names[i].n);
        put(b, files[i].p, files[i].n);
        le32(&central, 0x02014b50);
        le16(&central, 20), le16(&central, 20), le16(&central, lie % 4 == 2 ? 1 : 0);
        le16(&central, 0), le16(&central, 0), le16(&central, 0);
        le32(&central, crc), le32(&central, size), le32(&central, claimed);
        le16(&central, (unsigned)names[i].n), le16(&central, 0), le16(&central, 0);
        le16(&central, 0), le16(&central, 0), le32(&central, 0), le32(&central, offset);
        put(&central, names[i].p, names[i].n);
    }
    uint32_t cd_at = (uint32_t)b->n;
    put(b, central.p, central.n);
    le32(b, 0x06054b50);
    le16(b, 0), le16(b, 0), le16(b, n), le16(b, lie % 4 == 3 ? 60000 : n);
    le32(b, (uint32_t)central.n), le32(b, cd_at), le16(b, 0);
    buf_free(&central);
    for (unsigned i = 0; i < n; i++) {
        buf_free(&files[i]);
        buf_free(&names[i]);
    }
}

static void gen_multipart(struct buf *b, struct in *in, const char *boundary)
{
    unsigned n = 1 + u8(in) % 4;
    static const char *const fields[] = {"file", "file", "file", "name", "obj", "files", ""};
    static const char *const fnames[] = {"m.obj",    "m.mtl",        "t.png",     "m.obj.gz",
                                         "../m.obj", "tex/t.png",    "a\\b.obj",  "m.zip",
                                         "",         "%2e%2e/m.obj", "C:\\m.obj", "m.obj\"; x=\"y"};
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        putf(b, "--%s\r\n", boundary);
        const char *field = i == 0 ? "file" : PICK(in, fields);
        const char *fname = i == 0 ? "m.obj" : PICK(in, fnames);
        putf(b, "Content-Disposition: form-data; name=\"%s\"", field);
        if (strcmp(field, "name") && strcmp(field, "obj"))
            putf(b, "; filename=\"%s\"", fname);
        puts_(b, "\r\n");
        if (k & 1)
            puts_(b, "Content-Type: application/octet-stream\r\n");
        if (k & 2)
            put_input(b, in, 40); /* a header of the input's */
        puts_(b, "\r\n");
        if (!strcmp(field, "name") || !strcmp(field, "obj"))
            put_input(b, in, 64);
        else if (strstr(fname, ".mtl"))
            gen_mtl(b, in);
        else if (strstr(fname, ".png"))
            put(b, fixture_png, k & 4 ? fixture_png_n : fixture_png_n / 2);
        else if (strstr(fname, ".gz")) {
            struct buf o = {0};
            gen_obj(&o, in);
            gen_gzip(b, o.p, o.n, k & 8);
            buf_free(&o);
        } else if (strstr(fname, ".zip"))
            gen_zip(b, in);
        else
            gen_obj(b, in);
        puts_(b, "\r\n");
    }
    if (u8(in) % 8)
        putf(b, "--%s--\r\n", boundary);
}

enum body_kind { B_NONE, B_RAW, B_SCENE, B_BOARD, B_MULTIPART, B_OBJ, B_GZIP, B_ZIP };

struct request {
    struct buf wire;
    bool head, write;
};

static void gen_request(struct request *rq, struct in *in)
{
    struct buf *w = &rq->wire;
    const char *method = PICK(in, methods);
    unsigned mk = u8(in);
    if (mk % 32 == 31) {
        put_input(w, in, 16);
        method = "";
    } else {
        puts_(w, method);
    }
    rq->head = !strcmp(method, "HEAD");
    rq->write = strcmp(method, "GET") && !rq->head;
    puts_(w, " ");
    size_t path_at = w->n;
    gen_path(w, in);
    bool upload_path = strstr(w->p + path_at, "/api/models") != NULL;
    bool board_path = strstr(w->p + path_at, "/api/boards") != NULL;
    gen_query(w, in);
    const char *version = PICK(in, versions);
    if (*version)
        putf(w, " %s", version);
    puts_(w, "\r\n");

    /* The body first: the headers describe it. */
    struct buf body = {0};
    unsigned bk = u8(in) % 10;
    enum body_kind kind = bk == 0  ? (upload_path  ? B_MULTIPART
                                      : board_path ? B_BOARD
                                                   : B_SCENE)
                          : bk < 8 ? (enum body_kind)bk
                                   : B_NONE;
    if (!strcmp(method, "GET") || rq->head || !strcmp(method, "DELETE"))
        kind = u8(in) % 8 == 0 ? kind : B_NONE;
    char boundary[80] = "fuzzBOUNDARYfuzz";
    if (u8(in) % 8 == 0) {
        const uint8_t *s;
        size_t n = bytes(in, 70, &s);
        for (size_t i = 0; i < n; i++)
            boundary[i] = s[i] >= 0x21 && s[i] < 0x7f && s[i] != '"' ? (char)s[i] : 'x';
        boundary[n] = 0;
    }
    const char *type = NULL;
    switch (kind) {
    case B_NONE: break;
    case B_RAW: put_input(&body, in, 255); break;
    case B_SCENE:
        gen_scene(&body, in);
        type = "application/json";
        break;
    case B_BOARD:
        gen_board(&body, in);
        type = "application/json";
        break;
    case B_MULTIPART: gen_multipart(&body, in, boundary); break;
    case B_OBJ:
        gen_obj(&body, in);
        type = "model/obj";
        break;
    case B_GZIP: {
        struct buf o = {0};
        gen_obj(&o, in);
        gen_gzip(&body, o.p, o.n, u8(in) % 8 == 0);
        buf_free(&o);
        type = "application/gzip";
        break;
    }
    case B_ZIP:
        gen_zip(&body, in);
        type = "application/zip";
        break;
    }

    unsigned hosts = u8(in) % 10;
    if (hosts < 6)
        putf(w, "Host: %s\r\n", cur->host);
    else if (hosts == 6)
        putf(w, "Host: localhost:%d\r\n", cur->port);
    else if (hosts == 7)
        puts_(w, "Host: evil.example\r\n");
    else if (hosts == 8) {
        puts_(w, "Host: ");
        put_input(w, in, 40);
        puts_(w, "\r\n");
    }
    unsigned flags = u16(in);
    char multipart_type[128];
    snprintf(multipart_type, sizeof multipart_type, "multipart/form-data; boundary=%s", boundary);
    if (kind == B_MULTIPART)
        type = multipart_type;
    if (flags & 0x0001) /* Content-Type from the table instead */
        type = PICK(in, ctypes);
    if (type)
        putf(w, "Content-Type: %s\r\n", type);
    if (flags & 0x0002)
        putf(w, "Range: %s\r\n", PICK(in, ranges));
    if (flags & 0x0004) {
        unsigned k = u8(in);
        putf(w, "If-None-Match: %s%s\r\n",
             k % 4 == 0   ? "W/"
             : k % 4 == 1 ? "\"x\", "
                          : "",
             k & 0x80 ? "*" : cur->etags[(k >> 2) % 6]);
    }
    if (flags & 0x0008) {
        unsigned k = u8(in);
        putf(w, "If-Range: %s\r\n",
             k % 3   ? cur->etags[k % 6]
             : k % 2 ? "Wed, 21 Oct 2015 07:28:00 GMT"
                     : "\"nope\"");
    }
    if (flags & 0x0010)
        putf(w, "Accept-Encoding: %s\r\n", PICK(in, encodings));
    if (flags & 0x0020)
        putf(w, "Content-Encoding: %s\r\n",
             kind == B_GZIP && u8(in) % 2 ? "gzip" : PICK(in, encodings));
    if (flags & 0x0040)
        putf(w, "Origin: %s\r\n", PICK(in, origins));
    if (cur->token ? !(flags & 0x0080) : (flags & 0x0080) != 0)
        putf(w, "Authorization: %s\r\n", cur->token && u8(in) % 4 ? auths[0] : PICK(in, auths));
    if (flags & 0x0100)
        puts_(w, u8(in) % 2 ? "Connection: close\r\n" : "Connection: keep-alive\r\n");
    if (flags & 0x0200)
        puts_(w, "Expect: 100-continue\r\n");
    if (flags & 0x0400) { /* a header of the input's */
        puts_(w, PICK(in, header_names));
        puts_(w, ": ");
        put_input(w, in, 100);
        puts_(w, "\r\n");
    }
    if (flags & 0x0800) { /* a long header */
        unsigned n = 100u * (1 + u8(in));
        puts_(w, "X-Long: ");
        for (unsigned i = 0; i < n; i++)
            puts_(w, "a");
        puts_(w, "\r\n");
    }
    /* How the body is framed: Content-Length right (mostly), missing, wrong; or chunked. */
    bool chunked = flags & 0x1000;
    unsigned cl = u8(in) % 16;
    if (chunked) {
        puts_(w, "Transfer-Encoding: chunked\r\n");
        if (cl == 15)
            putf(w, "Content-Length: %zu\r\n", body.n);
    } else if (cl < 11) {
        if (body.n || kind != B_NONE || rq->write)
            putf(w, "Content-Length: %zu\r\n", body.n);
    } else if (cl == 11) {
        ; /* none */
    } else if (cl == 12) {
        putf(w, "Content-Length: %zu\r\n", body.n + 1 + u8(in));
    } else if (cl == 13) {
        putf(w, "Content-Length: %zu\r\n", body.n > 0 ? body.n - 1 - u8(in) % body.n : 0);
    } else if (cl == 14) {
        static const char *const odd[] = {
            "-1",  "18446744073709551616",    " 5",         "5, 5", "0x10", "",
            "1e3", "99999999999999999999999", "4294967297", "+0"};
        putf(w, "Content-Length: %s\r\n", PICK(in, odd));
    } else {
        putf(w, "Content-Length: %zu\r\nContent-Length: %zu\r\n", body.n, body.n + 1);
    }
    puts_(w, "\r\n");
    if (!chunked) {
        put(w, body.p, body.n);
    } else {
        size_t at = 0;
        unsigned style = u8(in);
        while (at < body.n) {
            size_t piece = 1 + u8(in) % 200;
            if (piece > body.n - at)
                piece = body.n - at;
            switch (style % 8) {
            case 1: putf(w, "%zX\r\n", piece); break;
            case 2: putf(w, "%08zx;ext=1\r\n", piece); break;
            case 3: putf(w, "%zx \r\n", piece); break;
            case 4:
                putf(w, "%zx\r\n", piece + (at == 0 ? 1 : 0)); /* one chunk longer than sent */
                break;
            default: putf(w, "%zx\r\n", piece); break;
            }
            put(w, body.p + at, piece);
            puts_(w, "\r\n");
            at += piece;
        }
        switch ((style >> 3) % 8) {
        case 0: break; /* no last chunk */
        case 1: puts_(w, "0\r\nX-Trailer: 1\r\n\r\n"); break;
        case 2: puts_(w, "ffffffffffffffff\r\n"); break;
        case 3: puts_(w, "zz\r\n\r\n"); break;
        default: puts_(w, "0\r\n\r\n"); break;
        }
    }
    buf_free(&body);
}

/* ---- After an input: the store as it was --------------------------------------------------- */

static void cleanup(struct daemon *d, struct conn *cs, int nc, bool wrote)
{
    for (int i = 0; i < nc; i++) {
        for (int j = 0; j < cs[i].nlocations; j++) {
            const char *loc = cs[i].location[j];
            char id[ID_LEN + 1];
            if (!id_of(loc, id) || !strcmp(id, d->model) || !strcmp(id, d->scene) ||
                !strcmp(id, d->board))
                continue;
            char path[128];
            snprintf(path, sizeof path, "/api/%s/%s", strstr(loc, "/scenes/") ? "scenes" : "models",
                     id);
            http(d, "DELETE", path, NULL, NULL, 0, 10000, NULL, NULL, 0);
        }
    }
    if (!wrote)
        return;
    char path[128];
    snprintf(path, sizeof path, "/api/models/%s", d->model);
    int st = http(d, "HEAD", path, NULL, NULL, 0, 10000, NULL, NULL, 0);
    if (st == 404) {
        seed_model(d);
        seed_scene(d);
        seed_board(d);
        return;
    }
    snprintf(path, sizeof path, "/api/scenes/%s", d->scene);
    struct buf now = {0};
    st = http(d, "GET", path, NULL, NULL, 0, 10000, &now, NULL, 0);
    if (st == 404)
        seed_scene(d);
    else if (st == 200 && (now.n != strlen(d->scene_doc) || memcmp(now.p, d->scene_doc, now.n)))
        http(d, "PUT", path, "application/json", d->scene_doc, strlen(d->scene_doc), 10000, NULL,
             NULL, 0);
    buf_free(&now);
    snprintf(path, sizeof path, "/api/scenes/%s", d->board);
    if (http(d, "HEAD", path, NULL, NULL, 0, 10000, NULL, NULL, 0) == 404)
        seed_board(d);
}

/* Whether the bytes, percent-decoded as the server decodes a URL, hold a string of
 * VITRINE_FUZZ_SKIP. */
static bool skipped(const struct buf *w)
{
    if (!skip_list || !w->n)
        return false;
    char *dec = malloc(w->n + 1);
    if (!dec)
        die("out of memory");
    size_t n = 0;
    for (size_t i = 0; i < w->n; i++) {
        unsigned v;
        if (w->p[i] == '%' && i + 2 < w->n && sscanf(w->p + i + 1, "%2x", &v) == 1) {
            dec[n++] = (char)v;
            i += 2;
        } else {
            dec[n++] = w->p[i];
        }
    }
    bool found = false;
    for (const char *p = skip_list; *p && !found;) {
        size_t k = strcspn(p, ",");
        found = k && memmem(dec, n, p, k);
        p += k;
        if (*p)
            p++;
    }
    free(dec);
    return found;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!started)
        start();
    if (!size)
        return 0;
    struct in in = {data + 1, size - 1};
    unsigned mode = data[0];
    struct daemon *d = &daemons[(mode >> 3) % NDAEMONS];
    cur = d;
    struct conn cs[MAXREQ];
    memset(cs, 0, sizeof cs);
    for (int i = 0; i < MAXREQ; i++)
        cs[i].fd = -1;
    int nc = 0;
    bool wrote = false;
    if (mode % 8 == 0) {
        /* Raw: the bytes as they are, placeholders replaced. */
        put_subst(&cs[0].out, (const char *)in.p, in.n);
        nc = 1;
        /* As many answers as request lines (HEAD ones without a body), so that the wait
         * ends when they are in. */
        struct buf *o = &cs[0].out;
        for (const char *at = o->p;
             at && (at = memmem(at, (size_t)(o->p + o->n - at), " HTTP/1.", 8)); at += 8) {
            const char *line = at;
            while (line > o->p && line[-1] != '\n')
                line--;
            if (cs[0].expect < MAXREQ)
                cs[0].head[cs[0].expect] = !strncmp(line, "HEAD ", 5);
            cs[0].expect++;
        }
        if (!cs[0].expect)
            cs[0].expect = -1;
        wrote = memmem(in.p, in.n, "PUT", 3) || memmem(in.p, in.n, "DELETE", 6) ||
                memmem(in.p, in.n, "POST", 4);
    } else {
        unsigned nreq = 1 + (mode % 8 - 1) % MAXREQ;
        bool separate = mode & 0x40;
        for (unsigned i = 0; i < nreq; i++) {
            struct request rq;
            memset(&rq, 0, sizeof rq);
            gen_request(&rq, &in);
            struct conn *c = &cs[separate ? i : 0];
            if (separate || !i)
                nc++;
            c->head[c->expect] = rq.head;
            c->expect++;
            put(&c->out, rq.wire.p, rq.wire.n);
            wrote = wrote || rq.write;
            buf_free(&rq.wire);
        }
    }
    bool skip = false;
    for (int i = 0; i < nc; i++)
        skip = skip || skipped(&cs[i].out);
    for (int i = 0; i < nc && !skip; i++) {
        cs[i].fd = connect_to(d);
        if (cs[i].fd < 0)
            die("cannot connect to daemon %d: %s", d->index, strerror(errno));
        if (verbose)
            fprintf(stderr, "---- send %d (%zu bytes):\n%.*s\n", i, cs[i].out.n,
                    (int)(cs[i].out.n < 4000 ? cs[i].out.n : 4000), cs[i].out.p);
    }
    double tx = now_ms();
    if (!skip)
        exchange(cs, nc, 300, 8000);
    double te = now_ms();
    for (int i = 0; i < nc; i++) {
        if (verbose && !skip)
            fprintf(stderr, "---- answer %d (%zu bytes, %d answers):\n%.*s\n", i, cs[i].in.n,
                    cs[i].got, (int)(cs[i].in.n < 4000 ? cs[i].in.n : 4000),
                    cs[i].in.p ? cs[i].in.p : "");
        if (cs[i].fd >= 0 && !cs[i].eof) {
            /* The server still holds it: a reset, which it sees whatever state it is in. */
            struct linger lg = {1, 0};
            setsockopt(cs[i].fd, SOL_SOCKET, SO_LINGER, &lg, sizeof lg);
        }
        if (cs[i].fd >= 0)
            close(cs[i].fd);
        cs[i].fd = -1;
    }
    if (!skip) {
        cleanup(d, cs, nc, wrote);
        /* Still serving? A daemon that does not answer a plain list is hung: a finding. */
        double t0 = now_ms();
        int st = 0;
        /* Retried: connections just closed may still count against the per-address limit. */
        while (now_ms() - t0 < 10000) {
            st = http(d, "GET", "/api/models?limit=1", NULL, NULL, 0,
                      (int)(10000 - (now_ms() - t0)), NULL, NULL, 0);
            if (st == 200)
                break;
            struct timespec pause = {0, 20 * 1000 * 1000};
            nanosleep(&pause, NULL);
        }
        if (st != 200)
            die("daemon %d did not answer GET /api/models in %.0f ms after this input (status %d)",
                d->index, now_ms() - t0, st);
        if (timing)
            fprintf(stderr, "fuzz_http: mode=%u exchange_ms=%.1f cleanup_ms=%.1f health_ms=%.1f\n",
                    mode % 8, te - tx, t0 - te, now_ms() - t0);
    }
    for (int i = 0; i < nc; i++)
        conn_finish(&cs[i]);
    return 0;
}
