/* fuzz_http's connections: sending every connection's bytes and reading its answers back as
 * HTTP (status, headers, body framing, Location of 201s), and the harness's own one-shot
 * requests (seeding, cleaning up, the health check). */
#define _GNU_SOURCE
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <unistd.h>

#include "fuzz_http.h"

/* ---- Reading answers ------------------------------------------------------------------------ */

/* A header's value in the header block [p, p+n) (case-insensitive name), copied to out. */
bool header_value(const char *p, size_t n, const char *name, char *out, size_t size)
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
void exchange(struct conn *cs, int nc, int idle_ms, int limit_ms)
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

void conn_finish(struct conn *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    buf_free(&c->out);
    buf_free(&c->in);
}

/* One request from the harness itself (seeding, cleaning up, the health check): the status,
 * or 0 when no answer came in limit_ms. body_out (may be NULL) gets the answer's body. */
int http(struct daemon *d, const char *method, const char *path, const char *type, const void *body,
         size_t n, int limit_ms, struct buf *answer, char *location, size_t location_size)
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
bool id_of(const char *location, char id[ID_LEN + 1])
{
    const char *slash = strrchr(location, '/');
    if (!slash || strlen(slash + 1) != ID_LEN)
        return false;
    memcpy(id, slash + 1, ID_LEN + 1);
    return true;
}
