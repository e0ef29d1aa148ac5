/* fuzz_http's structured requests: the tables of what the handlers read (methods, routes,
 * segments, query parameters, versions, header values) and the request built from the input's
 * bytes: method, path, query, version, headers and the body's framing (right, wrong or missing
 * Content-Length, chunked). The bodies themselves are fuzz_http_bodies.c's. */
#define _GNU_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_http.h"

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

const char *const param_values[] = {"0",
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

/* ---- Building requests ----------------------------------------------------------------------- */

const struct daemon *cur; /* the daemon of the input being built */

/* Copies s into b, placeholders replaced. */
void put_subst(struct buf *b, const char *s, size_t n)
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

void put_input(struct buf *b, struct in *in, size_t max)
{
    const uint8_t *s;
    size_t n = bytes(in, max, &s);
    put_subst(b, (const char *)s, n);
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

enum body_kind { B_NONE, B_RAW, B_SCENE, B_BOARD, B_MULTIPART, B_OBJ, B_GZIP, B_ZIP };

void gen_request(struct request *rq, struct in *in)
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
