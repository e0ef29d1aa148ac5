/* vitrined's answers: JSON bodies and errors (one table from an error to its status), files
 * served from descriptors (ETags, ranges, gzip copies, the map cache), CORS for reads, and the
 * work a handler hands to the pool (offload.h) and answers from when it is done. */
#define _GNU_SOURCE
#include "daemon.h"

#include "mapcache.h"

#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/* ---- Responses ---------------------------------------------------------------------------- */

double vtd_ms_since(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - t0->tv_sec) * 1e3 + (double)(t.tv_nsec - t0->tv_nsec) / 1e6;
}

/* The request carries the token (when the server has one). */
bool vtd_token_ok(struct vtd_server *sv, struct MHD_Connection *c)
{
    if (!sv->cfg.token)
        return true;
    const char *auth = vtd_header(c, MHD_HTTP_HEADER_AUTHORIZATION);
    if (!auth || strncasecmp(auth, "Bearer ", 7) != 0)
        return false;
    const char *given = auth + 7;
    while (*given == ' ')
        given++;
    /* Compared in constant time for the token's length. */
    size_t n = strlen(sv->cfg.token), m = strlen(given);
    unsigned char diff = n != m;
    for (size_t i = 0; i < n; i++)
        diff |= (unsigned char)(sv->cfg.token[i] ^ (i < m ? given[i] : 0));
    return diff == 0;
}

void vtd_common_headers(struct MHD_Response *r, const char *type)
{
    if (type)
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, type);
    MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
}

/* CORS for a read of the API (GET, HEAD under /api/) where cors-origins is set; none
 * otherwise (no CORS headers unless an allow-listed origin). With "*": Access-Control-Allow-
 * Origin: * on every such read, whatever the request (a cached copy serves every site). With a
 * list: the request's Origin echoed when listed, and Vary: Origin on every such read, listed
 * or not, so that no cache hands one site's answer (or a no-CORS one) to another. Writes never
 * carry it: a browser reads their answers cross-origin only after a preflight this server does
 * not answer (it can still send a plain form POST, as to any server: set a token). */
static void cors_headers(struct vtd_request *rq, struct MHD_Response *r)
{
    const char *list = rq->sv ? rq->sv->cfg.cors_origins : NULL;
    if (!list || !*list || (strcmp(rq->method, "GET") && strcmp(rq->method, "HEAD")) ||
        strncmp(rq->uri, "/api/", 5) != 0)
        return;
    const char *origin = MHD_lookup_connection_value(rq->c, MHD_HEADER_KIND, "Origin");
    const char *allow = NULL;
    bool any = false;
    for (const char *p = list; *p;) {
        while (*p == ',' || isspace((unsigned char)*p))
            p++;
        size_t n = strcspn(p, ",");
        size_t m = n;
        while (m && isspace((unsigned char)p[m - 1]))
            m--;
        if (m == 1 && *p == '*')
            any = true;
        else if (origin && m && strlen(origin) == m && !strncmp(origin, p, m))
            allow = origin;
        p += n;
    }
    if (any)
        allow = "*";
    else
        MHD_add_response_header(r, MHD_HTTP_HEADER_VARY, "Origin");
    if (allow) {
        MHD_add_response_header(r, "Access-Control-Allow-Origin", allow);
        MHD_add_response_header(r, "Access-Control-Expose-Headers", "ETag, Content-Range");
    }
}

/* A response body built in memory, counted in sv->held until libmicrohttpd frees it: the
 * daemon refuses new heavy work while response-memory is held (see over_budget). */
struct held_buf {
    struct vtd_server *sv;
    size_t n;
    void *data;
};

static void held_free(void *cls)
{
    struct held_buf *h = cls;
    atomic_fetch_sub(&h->sv->held, h->n);
    free(h->data);
    free(h);
}

/* A response of the n bytes at data (taken, freed whatever happens). */
struct MHD_Response *vtd_held_response(struct vtd_server *sv, void *data, size_t n)
{
    struct held_buf *h = malloc(sizeof *h);
    if (!h) {
        free(data);
        return NULL;
    }
    *h = (struct held_buf){sv, n, data};
    atomic_fetch_add(&sv->held, n);
    struct MHD_Response *r =
        MHD_create_response_from_buffer_with_free_callback_cls(n, data, held_free, h);
    if (!r)
        held_free(h);
    return r;
}

bool vtd_over_budget(struct vtd_server *sv)
{
    return atomic_load(&sv->held) > sv->cfg.response_memory;
}

enum MHD_Result vtd_queue(struct vtd_request *rq, unsigned status, struct MHD_Response *r,
                          uint64_t bytes)
{
    if (rq->sv)
        vtd_conn_phase(rq->sv, rq, VTD_CONN_SENDING);
    cors_headers(rq, r);
    rq->status = status;
    rq->bytes = bytes;
    rq->responded = true;
    enum MHD_Result ok = MHD_queue_response(rq->c, status, r);
    MHD_destroy_response(r);
    return ok;
}

enum MHD_Result vtd_send_text_json(struct vtd_request *rq, unsigned status, char *text,
                                   const char *location, unsigned retry_after)
{
    if (!text)
        return MHD_NO;
    size_t n = strlen(text);
    struct MHD_Response *r = vtd_held_response(rq->sv, text, n);
    if (!r)
        return MHD_NO;
    vtd_common_headers(r, "application/json");
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store");
    if (location && *location)
        MHD_add_response_header(r, MHD_HTTP_HEADER_LOCATION, location);
    if (retry_after) {
        char ra[16];
        snprintf(ra, sizeof ra, "%u", retry_after);
        MHD_add_response_header(r, MHD_HTTP_HEADER_RETRY_AFTER, ra);
    }
    if (status == MHD_HTTP_UNAUTHORIZED)
        MHD_add_response_header(r, MHD_HTTP_HEADER_WWW_AUTHENTICATE, "Bearer realm=\"vitrine\"");
    return vtd_queue(rq, status, r, n);
}

enum MHD_Result vtd_send_json(struct vtd_request *rq, unsigned status, cJSON *body)
{
    char *text = cJSON_PrintUnformatted(body);
    cJSON_Delete(body);
    return vtd_send_text_json(rq, status, text, NULL, 0);
}

cJSON *vtd_error_body(const char *code, const char *message)
{
    cJSON *b = cJSON_CreateObject();
    char *m = vt_utf8_dup(message); /* messages may quote what a client sent */
    cJSON_AddStringToObject(b, "error", code);
    cJSON_AddStringToObject(b, "message", m ? m : "?");
    free(m);
    return b;
}

/* The one table from an error to its answer. The converter's error.json names its error by
 * code (the library's status names and the upload's own), looked up here too. */
static const struct vtd_err_info err_table[VTD_E_COUNT] = {
    [VTD_E_NONE] = {MHD_HTTP_OK, "none", false},
    [VTD_E_BAD_REQUEST] = {MHD_HTTP_BAD_REQUEST, "bad_request", false},
    [VTD_E_BAD_PARAMETER] = {MHD_HTTP_BAD_REQUEST, "bad_parameter", false},
    [VTD_E_BAD_UPLOAD] = {MHD_HTTP_BAD_REQUEST, "bad_upload", false},
    [VTD_E_BAD_FILENAME] = {MHD_HTTP_BAD_REQUEST, "bad_filename", false},
    [VTD_E_BAD_SCENE] = {MHD_HTTP_BAD_REQUEST, "bad_scene", false},
    [VTD_E_BAD_BOARD] = {MHD_HTTP_BAD_REQUEST, "bad_board", false},
    [VTD_E_PARSE] = {MHD_HTTP_BAD_REQUEST, "parse", false},
    [VTD_E_INVALID] = {MHD_HTTP_BAD_REQUEST, "invalid", false},
    [VTD_E_TOKEN] = {MHD_HTTP_UNAUTHORIZED, "token", false},
    [VTD_E_CROSS_SITE] = {MHD_HTTP_FORBIDDEN, "cross_site", false},
    [VTD_E_NOT_FOUND] = {MHD_HTTP_NOT_FOUND, "not_found", false},
    [VTD_E_METHOD] = {MHD_HTTP_METHOD_NOT_ALLOWED, "method", false},
    [VTD_E_SCENE_BROKEN] = {MHD_HTTP_CONFLICT, "scene_broken", false},
    [VTD_E_TOO_LARGE] = {MHD_HTTP_CONTENT_TOO_LARGE, "too_large", false},
    [VTD_E_UNSUPPORTED] = {MHD_HTTP_UNSUPPORTED_MEDIA_TYPE, "unsupported", false},
    [VTD_E_RANGE] = {MHD_HTTP_RANGE_NOT_SATISFIABLE, "range", false},
    [VTD_E_BAD_HOST] = {MHD_HTTP_MISDIRECTED_REQUEST, "bad_host", false},
    [VTD_E_LIMIT] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "limit", false},
    [VTD_E_EMPTY] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "empty", false},
    [VTD_E_NO_OBJ] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "no_obj", false},
    /* The conversion needed more than convert-memory: the upload's, not the server's. */
    [VTD_E_NOMEM] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "nomem", false},
    [VTD_E_CPU_LIMIT] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "cpu_limit", false},
    [VTD_E_CONVERTER_CRASHED] = {MHD_HTTP_UNPROCESSABLE_CONTENT, "converter_crashed", false},
    /* The daemon's own failures (out of memory among them). */
    [VTD_E_INTERNAL] = {MHD_HTTP_INTERNAL_SERVER_ERROR, "internal", true},
    [VTD_E_IO] = {MHD_HTTP_INTERNAL_SERVER_ERROR, "io", true},
    [VTD_E_STORE] = {MHD_HTTP_INTERNAL_SERVER_ERROR, "store", true},
    [VTD_E_CONVERTER] = {MHD_HTTP_INTERNAL_SERVER_ERROR, "converter", true},
    [VTD_E_RENDER_FAILED] = {MHD_HTTP_INTERNAL_SERVER_ERROR, "render_failed", true},
    [VTD_E_NOT_IMPLEMENTED] = {MHD_HTTP_NOT_IMPLEMENTED, "not_implemented", false},
    [VTD_E_BUSY] = {MHD_HTTP_SERVICE_UNAVAILABLE, "busy", true},
    [VTD_E_STOPPING] = {MHD_HTTP_SERVICE_UNAVAILABLE, "stopping", true},
    [VTD_E_TIMEOUT] = {MHD_HTTP_SERVICE_UNAVAILABLE, "timeout", true},
    [VTD_E_RENDER_TIMEOUT] = {MHD_HTTP_SERVICE_UNAVAILABLE, "render_timeout", true},
    [VTD_E_RENDERER_CRASHED] = {MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_crashed", true},
    [VTD_E_RENDERER_UNAVAILABLE] = {MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_unavailable", true},
    [VTD_E_DISK_FULL] = {MHD_HTTP_INSUFFICIENT_STORAGE, "disk_full", true},
};

const struct vtd_err_info *vtd_err_info(enum vtd_err e)
{
    return &err_table[(unsigned)e < VTD_E_COUNT ? e : VTD_E_INTERNAL];
}

enum vtd_err vtd_err_of_code(const char *code)
{
    for (int e = VTD_E_NONE + 1; code && e < VTD_E_COUNT; e++)
        if (!strcmp(err_table[e].code, code))
            return (enum vtd_err)e;
    return VTD_E_INTERNAL;
}

enum MHD_Result vtd_fail(struct vtd_request *rq, enum vtd_err e, const char *message)
{
    const struct vtd_err_info *info = vtd_err_info(e);
    rq->err = e;
    snprintf(rq->note, sizeof rq->note, "error=%s", info->code);
    cJSON *b = vtd_error_body(info->code, message);
    if (info->status != MHD_HTTP_SERVICE_UNAVAILABLE)
        return vtd_send_json(rq, info->status, b);
    char *text = cJSON_PrintUnformatted(b);
    cJSON_Delete(b);
    return vtd_send_text_json(rq, info->status, text, NULL, rq->retry_after ? rq->retry_after : 5);
}

const char *vtd_content_type(const char *name)
{
    static const char *const map[][2] = {
        {".gltf", "model/gltf+json"},
        {".glb", "model/gltf-binary"},
        {".bin", "application/octet-stream"},
        {".png", "image/png"},
        {".jpg", "image/jpeg"},
        {".jpeg", "image/jpeg"},
        {".json", "application/json"},
        {".gz", "application/gzip"},
        {".html", "text/html; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".mjs", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".svg", "image/svg+xml"},
        {".ico", "image/x-icon"},
        {".txt", "text/plain; charset=utf-8"},
        {".glsl", "text/plain; charset=utf-8"},
        {".vert", "text/plain; charset=utf-8"},
        {".frag", "text/plain; charset=utf-8"},
        {".wasm", "application/wasm"},
        {".map", "application/json"},
    };
    const char *dot = strrchr(name, '.');
    for (size_t i = 0; dot && i < sizeof map / sizeof map[0]; i++) {
        if (strcasecmp(dot, map[i][0]) == 0)
            return map[i][1];
    }
    return "application/octet-stream";
}

const char *vtd_header(struct MHD_Connection *c, const char *name)
{
    return MHD_lookup_connection_value(c, MHD_HEADER_KIND, name);
}

/* True when the client accepts gzip (a "gzip" coding whose q is not 0). */
bool vtd_accepts_gzip(struct MHD_Connection *c)
{
    const char *ae = vtd_header(c, MHD_HTTP_HEADER_ACCEPT_ENCODING);
    for (const char *p = ae; p && *p;) {
        while (*p == ' ' || *p == ',')
            p++;
        const char *end = strchr(p, ',');
        size_t n = end ? (size_t)(end - p) : strlen(p);
        if (n >= 4 && strncasecmp(p, "gzip", 4) == 0 && (n == 4 || p[4] == ';' || p[4] == ' ')) {
            const char *q = memchr(p, '=', n);
            return !(q && strtod(q + 1, NULL) == 0);
        }
        p += n;
    }
    return false;
}

/* If-None-Match against our (strong) tag: a list of tags, weak ones compared weakly, or "*". */
bool vtd_etag_matches(const char *inm, const char *etag)
{
    size_t en = strlen(etag);
    for (const char *p = inm; p && *p;) {
        while (*p == ' ' || *p == ',')
            p++;
        if (*p == '*')
            return true;
        if (p[0] == 'W' && p[1] == '/')
            p += 2;
        if (strncmp(p, etag, en) == 0 && (p[en] == 0 || p[en] == ',' || p[en] == ' '))
            return true;
        const char *next = strchr(p, ',');
        if (!next)
            break;
        p = next;
    }
    return false;
}

/* One "bytes=" range: 1 with [*from, *to] filled, 0 to ignore it (absent, several ranges or
 * malformed: the whole file is sent), -1 when it cannot be satisfied. */
static int parse_range(const char *h, uint64_t size, uint64_t *from, uint64_t *to)
{
    if (!h || strncmp(h, "bytes=", 6) != 0 || strchr(h, ','))
        return 0;
    const char *p = h + 6;
    char *end;
    if (*p == '-') {
        if (p[1] < '0' || p[1] > '9')
            return 0;
        errno = 0;
        unsigned long long n = strtoull(p + 1, &end, 10);
        if (*end || errno)
            return 0;
        if (n == 0 || size == 0)
            return -1;
        *from = n >= size ? 0 : size - n;
        *to = size - 1;
        return 1;
    }
    if (*p < '0' || *p > '9')
        return 0;
    errno = 0;
    unsigned long long a = strtoull(p, &end, 10);
    if (errno || *end != '-')
        return 0;
    unsigned long long b = UINT64_MAX;
    if (end[1]) {
        if (end[1] < '0' || end[1] > '9')
            return 0;
        b = strtoull(end + 1, &end, 10);
        if (*end || errno || b < a)
            return 0;
    }
    if (a >= size)
        return -1;
    *from = a;
    *to = b >= size ? size - 1 : b;
    return 1;
}

#define SMALL_FILE (16 * 1024)

/* Serves an open file (fd is taken): ETag/If-None-Match, Range, a gzip copy when accepted. */
enum MHD_Result vtd_serve_fd(struct vtd_request *rq, int fd, const struct stat *st,
                             struct vtd_file_opts *o)
{
    struct MHD_Connection *c = rq->c;
    const char *range = vtd_header(c, MHD_HTTP_HEADER_RANGE);
    const char *if_range = vtd_header(c, MHD_HTTP_HEADER_IF_RANGE);
    bool gz = o->gz_fd >= 0 && vtd_accepts_gzip(c) && !range;
    char etag[96];
    const struct stat *s = gz ? &o->gz_st : st;
    snprintf(etag, sizeof etag, "\"%llx-%llx-%llx%s\"", (unsigned long long)s->st_ino,
             (unsigned long long)s->st_size, (unsigned long long)s->st_mtim.tv_sec,
             gz ? "-gz" : "");
    if (gz) {
        close(fd);
        fd = o->gz_fd;
        st = &o->gz_st;
    } else if (o->gz_fd >= 0) {
        close(o->gz_fd);
    }
    o->gz_fd = -1;
    uint64_t size = (uint64_t)st->st_size, from = 0, to = size ? size - 1 : 0;
    unsigned status = MHD_HTTP_OK;
    struct MHD_Response *r;
    const char *inm = vtd_header(c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    int rg = range && (!if_range || strcmp(if_range, etag) == 0)
                 ? parse_range(range, size, &from, &to)
                 : 0;
    if (inm && vtd_etag_matches(inm, etag)) {
        close(fd);
        r = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
        status = MHD_HTTP_NOT_MODIFIED;
        size = 0;
    } else if (rg < 0) {
        close(fd);
        rq->note[0] = 0;
        char cr[48];
        snprintf(cr, sizeof cr, "bytes */%llu", (unsigned long long)size);
        cJSON *b = vtd_error_body("range", "the range is outside the file");
        char *text = cJSON_PrintUnformatted(b);
        cJSON_Delete(b);
        r = text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE)
                 : NULL;
        if (!r) {
            free(text);
            return MHD_NO;
        }
        vtd_common_headers(r, "application/json");
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_RANGE, cr);
        return vtd_queue(rq, MHD_HTTP_RANGE_NOT_SATISFIABLE, r, strlen(text));
    } else {
        if (rg > 0)
            status = MHD_HTTP_PARTIAL_CONTENT;
        uint64_t len = size ? to - from + 1 : 0;
        r = NULL;
        if (len <= SMALL_FILE) {
            /* Small files (manifests, most pages) are read and sent with their headers in one
             * write; larger ones go from the descriptor with sendfile. */
            char *buf = malloc(len ? len : 1);
            ssize_t got = buf ? pread(fd, buf, len, (off_t)from) : -1;
            if (got == (ssize_t)len) {
                r = MHD_create_response_from_buffer(len, buf, MHD_RESPMEM_MUST_FREE);
                if (r) {
                    buf = NULL;
                    close(fd);
                    fd = -1;
                }
            }
            free(buf);
        }
        void *ref;
        const unsigned char *mapped =
            !r && fd >= 0 ? vtd_mapcache_get(rq->sv->maps, fd, st, &ref) : NULL;
        if (mapped) {
            /* From memory libmicrohttpd writes as much as the socket takes; from a descriptor
             * its polling threads send 128 KiB per call (see mapcache.h). */
            r = MHD_create_response_from_buffer_with_free_callback_cls(
                (size_t)len, (void *)(uintptr_t)(mapped + from), vtd_mapcache_release,
                ref); /* only read */
            if (r) {
                close(fd);
                fd = -1;
            } else {
                vtd_mapcache_release(ref);
            }
        }
        if (!r && fd >= 0)
            r = MHD_create_response_from_fd_at_offset64(len, fd, from);
        if (!r) {
            if (fd >= 0)
                close(fd);
            return MHD_NO;
        }
        if (rg > 0) {
            char cr[80];
            snprintf(cr, sizeof cr, "bytes %llu-%llu/%llu", (unsigned long long)from,
                     (unsigned long long)to, (unsigned long long)size);
            MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_RANGE, cr);
        }
        size = len;
    }
    if (!r)
        return MHD_NO;
    vtd_common_headers(r, status == MHD_HTTP_NOT_MODIFIED ? NULL : o->type);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, o->cache);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ACCEPT_RANGES, "bytes");
    if (gz)
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_ENCODING, "gzip");
    if (gz || o->csp == NULL) /* o->gz_fd is -1 by now: whether a copy was sent says it */
        MHD_add_response_header(r, MHD_HTTP_HEADER_VARY, "Accept-Encoding");
    if (o->csp)
        MHD_add_response_header(r, "Content-Security-Policy", o->csp);
    if (o->link && status != MHD_HTTP_NOT_MODIFIED)
        MHD_add_response_header(r, "Link", o->link);
    return vtd_queue(rq, status, r, size);
}

bool vtd_is_get(const char *m)
{
    return !strcmp(m, "GET") || !strcmp(m, "HEAD");
}

enum MHD_Result vtd_method_not_allowed(struct vtd_request *rq, const char *allow)
{
    char msg[64];
    snprintf(msg, sizeof msg, "use %s", allow);
    cJSON *b = vtd_error_body("method", msg);
    char *text = cJSON_PrintUnformatted(b);
    cJSON_Delete(b);
    struct MHD_Response *r =
        text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE) : NULL;
    if (!r) {
        free(text);
        return MHD_NO;
    }
    vtd_common_headers(r, "application/json");
    MHD_add_response_header(r, MHD_HTTP_HEADER_ALLOW, allow);
    snprintf(rq->note, sizeof rq->note, "error=method");
    return vtd_queue(rq, MHD_HTTP_METHOD_NOT_ALLOWED, r, strlen(text));
}

/* ---- Heavy work, off the polling threads ---------------------------------------------------- */

/* On the pool's thread, after the task: the handler answers on its next call (task_wait). */
static void task_resume(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    atomic_store(&rq->task_done, true);
    MHD_resume_connection(rq->c);
}

static const char over_budget_msg[] =
    "the server holds as many response bytes as it may (response-memory); try again shortly";

/* On the pool, before building a body that may be large (a primitive, a scene document): the
 * check is made again here, where at most http-workers builds are in flight, so that requests
 * queued together cannot all pass it at once. */
bool vtd_task_over_budget(struct vtd_request *rq)
{
    if (!vtd_over_budget(rq->sv))
        return false;
    rq->retry_after = 5;
    vtd_task_fail(rq, VTD_E_BUSY, "%s", over_budget_msg);
    return true;
}

/* The handler's calls while the task is queued or running, then its answer. */
static enum MHD_Result task_wait(struct vtd_request *rq)
{
    if (!atomic_load(&rq->task_done))
        return MHD_YES;
    rq->wait = NULL;
    if (rq->task.stopped) {
        rq->retry_after = 10;
        return vtd_fail(rq, VTD_E_STOPPING, "the server is stopping; try again later");
    }
    return rq->answer(rq->sv, rq);
}

/* A full queue is 503; so is work whose answer may be large (big) while response-memory is all
 * held. */
static enum MHD_Result
run_on_pool(struct vtd_request *rq, void (*run)(struct vtd_task *),
            enum MHD_Result (*answer)(struct vtd_server *, struct vtd_request *), bool big)
{
    struct vtd_server *sv = rq->sv;
    if (big && vtd_over_budget(sv)) {
        rq->retry_after = 5;
        return vtd_fail(rq, VTD_E_BUSY, over_budget_msg);
    }
    rq->task.run = run;
    rq->task.done = task_resume;
    rq->task.user = rq;
    rq->answer = answer;
    atomic_store(&rq->task_done, false);
    rq->wait = task_wait;
    vtd_conn_phase(sv, rq, VTD_CONN_WORKING);
    MHD_suspend_connection(rq->c);
    if (!vtd_offload_submit(sv->pool, &rq->task)) {
        MHD_resume_connection(rq->c);
        rq->wait = NULL;
        rq->retry_after = 5;
        return vtd_fail(rq, VTD_E_BUSY,
                        "too many requests wait for heavy work (http-queue); try again shortly");
    }
    return MHD_YES;
}

enum MHD_Result vtd_run_on_pool(struct vtd_request *rq, void (*run)(struct vtd_task *),
                                enum MHD_Result (*answer)(struct vtd_server *,
                                                          struct vtd_request *))
{
    return run_on_pool(rq, run, answer, false);
}

enum MHD_Result vtd_run_on_pool_big(struct vtd_request *rq, void (*run)(struct vtd_task *),
                                    enum MHD_Result (*answer)(struct vtd_server *,
                                                              struct vtd_request *))
{
    return run_on_pool(rq, run, answer, true);
}

void vtd_task_fail(struct vtd_request *rq, enum vtd_err e, const char *fmt, ...)
{
    rq->t_err = e;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(rq->t_msg, sizeof rq->t_msg, fmt, ap);
    va_end(ap);
}

void vtd_task_json(struct vtd_request *rq, unsigned status, cJSON *body)
{
    rq->t_body = body ? cJSON_PrintUnformatted(body) : NULL;
    cJSON_Delete(body);
    if (!rq->t_body) {
        vtd_task_fail(rq, VTD_E_INTERNAL, "out of memory");
        return;
    }
    rq->t_status = status;
    rq->t_len = strlen(rq->t_body);
}

enum MHD_Result vtd_answer_json(struct vtd_server *sv, struct vtd_request *rq)
{
    (void)sv;
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    char *b = rq->t_body;
    rq->t_body = NULL;
    return vtd_send_text_json(rq, rq->t_status, b, rq->location, 0);
}

static enum MHD_Result copy_arg(void *cls, enum MHD_ValueKind kind, const char *key,
                                const char *value)
{
    struct vtd_request *rq = cls;
    (void)kind;
    if (rq->nargs >= sizeof rq->args / sizeof rq->args[0])
        return MHD_NO;
    char *k = strdup(key ? key : ""), *v = value ? strdup(value) : NULL;
    if (!k || (value && !v)) {
        free(k);
        free(v);
        return MHD_NO;
    }
    rq->args[rq->nargs][0] = k;
    rq->args[rq->nargs][1] = v;
    rq->nargs++;
    return MHD_YES;
}

bool vtd_copy_args(struct vtd_request *rq)
{
    return MHD_get_connection_values(rq->c, MHD_GET_ARGUMENT_KIND, copy_arg, rq) >= 0 &&
           rq->nargs < sizeof rq->args / sizeof rq->args[0];
}

const char *vtd_copied_arg(void *user, const char *name)
{
    struct vtd_request *rq = user;
    for (size_t i = 0; i < rq->nargs; i++)
        if (!strcmp(rq->args[i][0], name))
            return rq->args[i][1]; /* NULL for "?name" without "=": as if absent */
    return NULL;
}
