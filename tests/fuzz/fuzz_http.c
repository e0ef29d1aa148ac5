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
 * input's exchange, clean-up and health check took.
 *
 * This file is the target and its input driver: the input read byte by byte, one input sent and
 * answered, the store put back, the health check. The rest: fuzz_http_daemons.c (the daemons,
 * their seeds, the byte buffer), fuzz_http_answers.c (connections and reading answers),
 * fuzz_http_request.c (request line, headers, framing), fuzz_http_bodies.c (the bodies);
 * fuzz_http.h is what they share. */
#define _GNU_SOURCE
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "fuzz_http.h"

/* ---- Reading the input -------------------------------------------------------------------- */

unsigned u8(struct in *in)
{
    if (!in->n)
        return 0;
    in->n--;
    return *in->p++;
}

unsigned u16(struct in *in)
{
    unsigned a = u8(in);
    return a | u8(in) << 8;
}

/* A string of the input: a length byte (at most max), then that many bytes. */
size_t bytes(struct in *in, size_t max, const uint8_t **out)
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
