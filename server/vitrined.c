/* vitrined: the Vitrine model server (libmicrohttpd).
 *
 * One polling thread (epoll) answers every request; anything slow happens elsewhere. An upload
 * is streamed into a stage of the store, then the connection is suspended while a worker thread
 * runs vitrined-worker on it in a resource-limited child process; the stage is published (or
 * removed) and the connection resumed with the answer. Files are served from descriptors, with
 * ETags, ranges and precompressed gzip copies. See README.md and docs/api.md. */
#define _GNU_SOURCE
#include "board.h"
#include "catalog.h"
#include "config.h"
#include "jobs.h"
#include "mapcache.h"
#include "offload.h"
#include "primcache.h"
#include "store.h"
#include "scene.h"
#include "thumbs.h"

#include <arpa/inet.h>
#include <cjson/cJSON.h>
#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <limits.h>
#include <linux/tcp.h>
#include <math.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <time.h>
#include <unistd.h>

#ifndef VTD_WEB_INSTALLED
#define VTD_WEB_INSTALLED "/usr/local/share/vitrine/web"
#endif
#ifndef VTD_WEB_SOURCE
#define VTD_WEB_SOURCE ""
#endif
#ifndef VTD_LIBEXECDIR
#define VTD_LIBEXECDIR "/usr/local/libexec"
#endif

/* Where a connection is, for the sweeper's deadlines: the headers of its next request are due
 * within header-timeout; a body arriving or a response leaving must move min-rate bytes a
 * second (measured by the kernel: TCP_INFO's bytes received and bytes acknowledged); while the
 * server works for it (conversion, render, compose) nothing is due. */
enum conn_phase { CONN_HEADERS, CONN_BODY, CONN_WORKING, CONN_SENDING };

/* A connection, tracked to enforce those deadlines (see sweeper). */
struct conn {
    int fd;
    enum conn_phase phase;
    struct timespec since; /* when the phase (or the rate's window) began */
    uint64_t base;         /* the kernel's byte count then; UINT64_MAX: not read yet */
    struct conn *prev, *next;
};

struct server {
    struct vtd_config cfg;
    struct vtd_store *store;
    struct vtd_catalog *catalog;
    struct vtd_jobs *jobs;
    struct vtd_mapcache *maps; /* NULL: every file goes by sendfile */
    struct vtd_thumbs *thumbs; /* NULL: this build (or start) has no thumbnails */
    struct vtd_offload *pool;  /* heavy work of requests, off the polling threads */
    struct vtd_primcache *prims;
    atomic_ullong held; /* bytes of response bodies built in memory and not yet sent */
    atomic_ullong bodies;    /* bytes of request bodies (scenes, boards) held in memory */
    atomic_uint receiving;   /* uploads whose bodies are arriving */
    bool check_host;    /* Host must name this server (no token, or server-name set) */
    struct MHD_Daemon *daemon;
    int web;     /* directory fd of the viewer's files, or -1 */
    int shaders; /* directory fd of the GLSL shaders (beside web/), or -1 */
    atomic_ulong next_request;
    pthread_mutex_t conns_lock;
    struct conn *conns;
    atomic_bool stopping;
};

enum upload_kind { UP_NONE, UP_RAW, UP_ZIP, UP_MULTIPART };

/* A thumbnail's view: size, angles, background (RRGGBB). */
struct thumb_view {
    int w, h;
    double yaw, pitch;
    char bg[7];
};


struct upload_file {
    char stored[16]; /* our name under original/ */
    char *name;      /* the client's */
    uint64_t size;
};

struct request {
    unsigned long id;
    struct timespec start;
    struct server *sv;
    struct MHD_Connection *c;
    struct conn *conn;
    bool seen;      /* the handler has had its first call */
    bool bad_uri;   /* the raw URI holds an encoded NUL, which decoding would cut it at */
    bool responded; /* a response is queued */
    unsigned status;
    uint64_t bytes;
    char method[16];
    char uri[256]; /* as sent, shortened, for the log */
    char from[64]; /* client address */
    char note[96]; /* for the log: what happened */

    /* An upload (POST /api/models). */
    enum upload_kind kind;
    struct vtd_stage *stage;
    int original; /* fd of STAGE/original */
    int out;      /* file being written */
    uint64_t body_bytes;
    struct MHD_PostProcessor *pp;
    struct upload_file *files;
    size_t nfiles;
    char field_name[256], field_obj[256]; /* multipart form fields */
    char *part_name;                      /* the client's name of the part being written */
    unsigned status_err;                  /* an error found while reading the body */
    char err_code[32], err_msg[512];
    bool counted_receiving; /* counted in sv->receiving */
    struct vtd_job job;
    atomic_bool job_done;
    bool job_queued;
    unsigned reply_status;
    char *reply; /* JSON */
    char location[96];
    unsigned retry_after;

    /* A thumbnail being rendered for this request (GET .../thumbnail.png). */
    struct thumb *thumb;

    /* Heavy work done off the polling thread (offload.h): run there, then answer here. */
    struct vtd_task task;
    enum MHD_Result (*answer)(struct server *sv, struct request *rq);
    atomic_bool task_done;
    bool task_queued;
    /* What the task left for its answer. */
    unsigned t_status;
    char t_code[32];
    char t_msg[600];
    char *t_body; /* JSON, or the bytes of t_type */
    size_t t_len;
    const char *t_type;
    const struct vtd_prim *t_prim; /* a built primitive (referenced) */
    bool t_gltf;                   /* its manifest, not its buffer */
    bool t_own_bg;                 /* a scene thumbnail's request names its background */
    bool t_from_file;              /* a scene's primitive: composed into t_file, serve that */
    char t_file[48];               /* a scene's composed file to serve (ID.d/...) */
    struct stat t_st;              /* the scene document's, for ETags */
    struct thumb_view t_view;      /* a scene thumbnail's view */
    char t_name[112];              /* ... and its cache file's name */
    size_t t_offset, t_limit;      /* a list's page */
    char *args[16][2];             /* the query's arguments, copied for the task */
    size_t nargs;

    /* A scene document being received (POST /api/scenes, PUT /api/scenes/ID). */
    bool scene_body;
    bool board;                    /* POST /api/boards: the body describes a board */
    char scene_id[VTD_ID_LEN + 1]; /* the model or scene a task works on (PUT: the one replaced) */
    char *body;
    size_t body_len, body_cap;
};

static void queue_default_thumb(struct server *sv, const char *id);

/* A render job and what it is for. */
struct thumb {
    struct vtd_thumb_job job;
    struct server *sv;
    struct request *rq; /* NULL: a default thumbnail nobody waits for */
    char id[VTD_ID_LEN + 1], name[112];
    bool scene; /* a scene's thumbnail (scenes/ID.d/thumbs/), not a model's */
    atomic_bool done;
};

static double ms_since(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - t0->tv_sec) * 1e3 + (double)(t.tv_nsec - t0->tv_nsec) / 1e6;
}

/* ---- Responses ---------------------------------------------------------------------------- */

static void common_headers(struct MHD_Response *r, const char *type)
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
static void cors_headers(struct request *rq, struct MHD_Response *r)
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
    struct server *sv;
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
static struct MHD_Response *held_response(struct server *sv, void *data, size_t n)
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

static bool over_budget(struct server *sv)
{
    return atomic_load(&sv->held) > sv->cfg.response_memory;
}

static void conn_phase(struct server *sv, struct request *rq, enum conn_phase phase);

static enum MHD_Result queue(struct request *rq, unsigned status, struct MHD_Response *r,
                             uint64_t bytes)
{
    if (rq->sv)
        conn_phase(rq->sv, rq, CONN_SENDING);
    cors_headers(rq, r);
    rq->status = status;
    rq->bytes = bytes;
    rq->responded = true;
    enum MHD_Result ok = MHD_queue_response(rq->c, status, r);
    MHD_destroy_response(r);
    return ok;
}

static enum MHD_Result send_text_json(struct request *rq, unsigned status, char *text,
                                      const char *location, unsigned retry_after)
{
    if (!text)
        return MHD_NO;
    size_t n = strlen(text);
    struct MHD_Response *r = held_response(rq->sv, text, n);
    if (!r)
        return MHD_NO;
    common_headers(r, "application/json");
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
    return queue(rq, status, r, n);
}

static enum MHD_Result send_json(struct request *rq, unsigned status, cJSON *body)
{
    char *text = cJSON_PrintUnformatted(body);
    cJSON_Delete(body);
    return send_text_json(rq, status, text, NULL, 0);
}

static cJSON *error_body(const char *code, const char *message)
{
    cJSON *b = cJSON_CreateObject();
    char *m = vt_utf8_dup(message); /* messages may quote what a client sent */
    cJSON_AddStringToObject(b, "error", code);
    cJSON_AddStringToObject(b, "message", m ? m : "?");
    free(m);
    return b;
}

static enum MHD_Result send_error(struct request *rq, unsigned status, const char *code,
                                  const char *message)
{
    snprintf(rq->note, sizeof rq->note, "error=%s", code);
    cJSON *b = error_body(code, message);
    if (status != MHD_HTTP_SERVICE_UNAVAILABLE)
        return send_json(rq, status, b);
    char *text = cJSON_PrintUnformatted(b);
    cJSON_Delete(b);
    return send_text_json(rq, status, text, NULL, rq->retry_after ? rq->retry_after : 5);
}

/* The one mapping from a failure's code (library status names and the upload's own) to HTTP. */
static unsigned http_status_for(const char *code)
{
    static const struct {
        const char *code;
        unsigned status;
    } map[] = {
        {"parse", MHD_HTTP_BAD_REQUEST},
        {"invalid", MHD_HTTP_BAD_REQUEST},
        {"bad_upload", MHD_HTTP_BAD_REQUEST},
        {"too_large", MHD_HTTP_CONTENT_TOO_LARGE},
        {"unsupported", MHD_HTTP_UNSUPPORTED_MEDIA_TYPE},
        {"limit", MHD_HTTP_UNPROCESSABLE_CONTENT},
        {"empty", MHD_HTTP_UNPROCESSABLE_CONTENT},
        {"no_obj", MHD_HTTP_UNPROCESSABLE_CONTENT},
        {"nomem", MHD_HTTP_UNPROCESSABLE_CONTENT},
        {"io", MHD_HTTP_INTERNAL_SERVER_ERROR},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++) {
        if (strcmp(map[i].code, code) == 0)
            return map[i].status;
    }
    return MHD_HTTP_INTERNAL_SERVER_ERROR;
}

static const char *content_type(const char *name)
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

static const char *header(struct MHD_Connection *c, const char *name)
{
    return MHD_lookup_connection_value(c, MHD_HEADER_KIND, name);
}

/* True when the client accepts gzip (a "gzip" coding whose q is not 0). */
static bool accepts_gzip(struct MHD_Connection *c)
{
    const char *ae = header(c, MHD_HTTP_HEADER_ACCEPT_ENCODING);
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
static bool etag_matches(const char *inm, const char *etag)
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
#define MAP_MAX_FILE (2u << 20) /* larger files go by sendfile (see mapcache.h) */

struct file_opts {
    const char *type;
    const char *cache; /* Cache-Control */
    const char *csp;   /* Content-Security-Policy, for HTML */
    int gz_fd;         /* a gzip copy, or -1 */
    struct stat gz_st;
    const char *link;  /* a Link header, or NULL */
};

/* Serves an open file (fd is taken): ETag/If-None-Match, Range, a gzip copy when accepted. */
static enum MHD_Result serve_fd(struct request *rq, int fd, const struct stat *st,
                                struct file_opts *o)
{
    struct MHD_Connection *c = rq->c;
    const char *range = header(c, MHD_HTTP_HEADER_RANGE);
    const char *if_range = header(c, MHD_HTTP_HEADER_IF_RANGE);
    bool gz = o->gz_fd >= 0 && accepts_gzip(c) && !range;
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
    const char *inm = header(c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    int rg = range && (!if_range || strcmp(if_range, etag) == 0)
                 ? parse_range(range, size, &from, &to)
                 : 0;
    if (inm && etag_matches(inm, etag)) {
        close(fd);
        r = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
        status = MHD_HTTP_NOT_MODIFIED;
        size = 0;
    } else if (rg < 0) {
        close(fd);
        rq->note[0] = 0;
        char cr[48];
        snprintf(cr, sizeof cr, "bytes */%llu", (unsigned long long)size);
        cJSON *b = error_body("range", "the range is outside the file");
        char *text = cJSON_PrintUnformatted(b);
        cJSON_Delete(b);
        r = text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE)
                 : NULL;
        if (!r) {
            free(text);
            return MHD_NO;
        }
        common_headers(r, "application/json");
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_RANGE, cr);
        return queue(rq, MHD_HTTP_RANGE_NOT_SATISFIABLE, r, strlen(text));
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
        const unsigned char *mapped = !r && fd >= 0 ? vtd_mapcache_get(rq->sv->maps, fd, st, &ref) : NULL;
        if (mapped) {
            /* From memory libmicrohttpd writes as much as the socket takes; from a descriptor
             * its polling threads send 128 KiB per call (see mapcache.h). */
            r = MHD_create_response_from_buffer_with_free_callback_cls(
                (size_t)len, (void *)(uintptr_t)(mapped + from), vtd_mapcache_release, ref); /* only read */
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
    common_headers(r, status == MHD_HTTP_NOT_MODIFIED ? NULL : o->type);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, o->cache);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ACCEPT_RANGES, "bytes");
    if (gz)
        MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_ENCODING, "gzip");
    if (o->gz_fd >= 0 || gz || o->csp == NULL)
        MHD_add_response_header(r, MHD_HTTP_HEADER_VARY, "Accept-Encoding");
    if (o->csp)
        MHD_add_response_header(r, "Content-Security-Policy", o->csp);
    if (o->link && status != MHD_HTTP_NOT_MODIFIED)
        MHD_add_response_header(r, "Link", o->link);
    return queue(rq, status, r, size);
}

/* ---- Heavy work, off the polling threads ---------------------------------------------------- */

/* On the pool's thread, after the task: the handler answers on its next call (on_request). */
static void task_resume(struct vtd_task *t)
{
    struct request *rq = t->user;
    atomic_store(&rq->task_done, true);
    MHD_resume_connection(rq->c);
}

static void task_error(struct request *rq, unsigned status, const char *code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static const char over_budget_msg[] =
    "the server holds as many response bytes as it may (response-memory); try again shortly";

/* On the pool, before building a body that may be large (a primitive, a scene document): the
 * check is made again here, where at most http-workers builds are in flight, so that requests
 * queued together cannot all pass it at once. */
static bool task_over_budget(struct request *rq)
{
    if (!over_budget(rq->sv))
        return false;
    rq->retry_after = 5;
    task_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy", "%s", over_budget_msg);
    return true;
}

/* Suspends the request and has run do its work on the pool; answer then replies on the polling
 * thread from what run left in rq->t_*. A full queue is 503; so is work whose answer may be
 * large (big) while response-memory is all held. */
static enum MHD_Result offload_work(struct server *sv, struct request *rq,
                                    void (*run)(struct vtd_task *),
                                    enum MHD_Result (*answer)(struct server *, struct request *),
                                    bool big)
{
    if (big && over_budget(sv)) {
        rq->retry_after = 5;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy", over_budget_msg);
    }
    rq->task.run = run;
    rq->task.done = task_resume;
    rq->task.user = rq;
    rq->answer = answer;
    atomic_store(&rq->task_done, false);
    rq->task_queued = true;
    conn_phase(sv, rq, CONN_WORKING);
    MHD_suspend_connection(rq->c);
    if (!vtd_offload_submit(sv->pool, &rq->task)) {
        MHD_resume_connection(rq->c);
        rq->task_queued = false;
        rq->retry_after = 5;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "too many requests wait for heavy work (http-queue); try again shortly");
    }
    return MHD_YES;
}

/* Work whose answer is small (a list page, a model's JSON, a deletion). */
static enum MHD_Result offload(struct server *sv, struct request *rq, void (*run)(struct vtd_task *),
                               enum MHD_Result (*answer)(struct server *, struct request *))
{
    return offload_work(sv, rq, run, answer, false);
}

static enum MHD_Result offload_big(struct server *sv, struct request *rq,
                                   void (*run)(struct vtd_task *),
                                   enum MHD_Result (*answer)(struct server *, struct request *))
{
    return offload_work(sv, rq, run, answer, true);
}

/* The handler's call once the task is done. */
static enum MHD_Result task_answer(struct server *sv, struct request *rq)
{
    rq->task_queued = false;
    if (rq->task.stopped) {
        rq->retry_after = 10;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "stopping",
                          "the server is stopping; try again later");
    }
    return rq->answer(sv, rq);
}

/* What a task leaves: an error (status, code, message) ... */
static void task_error(struct request *rq, unsigned status, const char *code, const char *fmt, ...)
{
    rq->t_status = status;
    snprintf(rq->t_code, sizeof rq->t_code, "%s", code);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(rq->t_msg, sizeof rq->t_msg, fmt, ap);
    va_end(ap);
}

/* ... or a JSON body (taken). */
static void task_json(struct request *rq, unsigned status, cJSON *body)
{
    rq->t_body = body ? cJSON_PrintUnformatted(body) : NULL;
    cJSON_Delete(body);
    if (!rq->t_body) {
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
        return;
    }
    rq->t_status = status;
    rq->t_len = strlen(rq->t_body);
    rq->t_type = "application/json";
}

/* The usual answer: the task's error or its JSON. */
static enum MHD_Result answer_json(struct server *sv, struct request *rq)
{
    (void)sv;
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    char *b = rq->t_body;
    rq->t_body = NULL;
    return send_text_json(rq, rq->t_status, b, rq->location, 0);
}

/* The query's arguments copied into the request (a task must not read the connection). */
static enum MHD_Result copy_arg(void *cls, enum MHD_ValueKind kind, const char *key,
                                const char *value)
{
    struct request *rq = cls;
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

static const char *copied_arg(void *user, const char *name)
{
    struct request *rq = user;
    for (size_t i = 0; i < rq->nargs; i++)
        if (!strcmp(rq->args[i][0], name))
            return rq->args[i][1]; /* NULL for "?name" without "=": as if absent */
    return NULL;
}

/* ---- The API ------------------------------------------------------------------------------ */

/* What the API shows of a model: its meta.json with urls and stats. */
static cJSON *model_json(const cJSON *meta)
{
    cJSON *e = vtd_model_entry(meta);
    if (!e)
        return NULL;
    cJSON *stats = cJSON_AddObjectToObject(e, "stats");
    cJSON_AddItemToObject(stats, "counts", cJSON_DetachItemFromObject(e, "counts"));
    cJSON_AddItemToObject(stats, "bbox", cJSON_DetachItemFromObject(e, "bbox"));
    static const char *const keep[] = {"warnings", "materials", "textures",
                                       "obj",      "upload",    "sizes"};
    for (size_t i = 0; i < sizeof keep / sizeof keep[0]; i++) {
        const cJSON *it = cJSON_GetObjectItem(meta, keep[i]);
        if (it)
            cJSON_AddItemToObject(e, keep[i], cJSON_Duplicate(it, 1));
    }
    return e;
}

static cJSON *read_meta(struct server *sv, const char *id)
{
    char *text = NULL;
    size_t n = 0;
    struct vt_error err;
    if (vtd_store_read_file(sv->store, id, "meta.json", &text, &n, 1 << 24, &err) != VT_OK)
        return NULL;
    cJSON *m = cJSON_ParseWithLength(text, n);
    free(text);
    return m;
}

static bool parse_uint_arg(struct MHD_Connection *c, const char *key, size_t *out, size_t max)
{
    const char *v = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, key);
    if (!v)
        return true;
    char *end;
    errno = 0;
    unsigned long long n = strtoull(v, &end, 10);
    if (!*v || *end || errno || v[0] == '-' || n > max)
        return false;
    *out = (size_t)n;
    return true;
}

/* A list's offset and limit (50 by default; more than page-size is served as page-size, which
 * the answer's "limit" says). false: a 400 is due. */
static bool page_args(struct server *sv, struct request *rq, size_t *offset, size_t *limit)
{
    *offset = 0;
    *limit = sv->cfg.page_size < 50 ? sv->cfg.page_size : 50;
    if (!parse_uint_arg(rq->c, "offset", offset, SIZE_MAX / 2) ||
        !parse_uint_arg(rq->c, "limit", limit, SIZE_MAX / 2) || *limit == 0)
        return false;
    if (*limit > sv->cfg.page_size)
        *limit = sv->cfg.page_size;
    return true;
}

/* A page's total, offset, limit and next link (null on the last page). */
static void page_links(cJSON *b, const char *path, size_t total, size_t offset, size_t limit)
{
    cJSON_AddNumberToObject(b, "total", (double)total);
    cJSON_AddNumberToObject(b, "offset", (double)offset);
    cJSON_AddNumberToObject(b, "limit", (double)limit);
    if (offset + limit < total) {
        char next[96];
        snprintf(next, sizeof next, "%s?offset=%zu&limit=%zu", path, offset + limit, limit);
        cJSON_AddStringToObject(b, "next", next);
    } else {
        cJSON_AddNullToObject(b, "next");
    }
}

/* A page of up to page-size entries: its JSON is made on the pool. */
static void run_list_models(struct vtd_task *t)
{
    struct request *rq = t->user;
    cJSON *b = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(b, "models");
    size_t total = vtd_catalog_page(rq->sv->catalog, rq->t_offset, rq->t_limit, arr);
    page_links(b, "/api/models", total, rq->t_offset, rq->t_limit);
    task_json(rq, MHD_HTTP_OK, b);
}

/* A list's page (?offset=&limit=, read here) made by run on the pool. */
static enum MHD_Result list_page(struct server *sv, struct request *rq,
                                 void (*run)(struct vtd_task *))
{
    if (!page_args(sv, rq, &rq->t_offset, &rq->t_limit))
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_request",
                          "offset takes a number, limit a number from 1");
    return offload(sv, rq, run, answer_json);
}

/* The model's meta.json (up to 16 MiB) read and parsed on the pool. */
static void run_get_model(struct vtd_task *t)
{
    struct request *rq = t->user;
    if (task_over_budget(rq))
        return;
    cJSON *meta = read_meta(rq->sv, rq->scene_id);
    cJSON *m = meta ? model_json(meta) : NULL;
    cJSON_Delete(meta);
    if (!m)
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
    else
        task_json(rq, MHD_HTTP_OK, m);
}

static enum MHD_Result get_model(struct server *sv, struct request *rq, const char *id)
{
    snprintf(rq->scene_id, sizeof rq->scene_id, "%s", id);
    return offload_big(sv, rq, run_get_model, answer_json); /* meta.json may be MBs */
}

static enum MHD_Result serve_model_file(struct server *sv, struct request *rq, const char *id,
                                        const char *name)
{
    int fd;
    struct stat st;
    struct vt_error err;
    if (strcmp(name, "meta.json") == 0 ||
        vtd_store_open_file(sv->store, id, name, &fd, &st, &err) != VT_OK)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model or file");
    struct file_opts o = {content_type(name), "public, max-age=31536000, immutable", NULL, -1, {0},
                          NULL};
    if ((strcmp(name, "model.gltf") == 0 || strcmp(name, "model.bin") == 0) &&
        accepts_gzip(rq->c) && !header(rq->c, MHD_HTTP_HEADER_RANGE)) {
        char gzname[32];
        snprintf(gzname, sizeof gzname, "%s.gz", name);
        if (vtd_store_open_file(sv->store, id, gzname, &o.gz_fd, &o.gz_st, &err) != VT_OK)
            o.gz_fd = -1;
    }
    return serve_fd(rq, fd, &st, &o);
}

static bool token_ok(struct server *sv, struct MHD_Connection *c)
{
    if (!sv->cfg.token)
        return true;
    const char *auth = header(c, MHD_HTTP_HEADER_AUTHORIZATION);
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

/* Removing a model's files (thousands of thumbnails and textures, perhaps) runs on the pool. */
static void run_delete_model(struct vtd_task *t)
{
    struct request *rq = t->user;
    struct server *sv = rq->sv;
    const char *id = rq->scene_id;
    struct vt_error err;
    if (vtd_store_remove(sv->store, id, &err) != VT_OK) {
        if (strstr(err.message, strerror(ENOENT))) {
            task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
            return;
        }
        fprintf(stderr, "vitrined: req=%lu delete %s: %s\n", rq->id, id, err.message);
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "store", "%s", err.message);
        return;
    }
    vtd_catalog_remove(sv->catalog, id);
    /* A mapping keeps its file's blocks allocated: let the deleted model's go now (unless a
     * download is still reading them); hot files are mapped again on their next request. */
    vtd_mapcache_trim(sv->maps);
    snprintf(rq->note, sizeof rq->note, "deleted=%s", id);
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "deleted", id);
    task_json(rq, MHD_HTTP_OK, b);
}

static enum MHD_Result delete_model(struct server *sv, struct request *rq, const char *id)
{
    snprintf(rq->scene_id, sizeof rq->scene_id, "%s", id);
    return offload(sv, rq, run_delete_model, answer_json);
}

/* ---- Uploads ------------------------------------------------------------------------------ */

static void upload_fail(struct request *rq, unsigned status, const char *code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void upload_fail(struct request *rq, unsigned status, const char *code, const char *fmt, ...)
{
    if (rq->status_err)
        return;
    rq->status_err = status;
    snprintf(rq->err_code, sizeof rq->err_code, "%s", code);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(rq->err_msg, sizeof rq->err_msg, fmt, ap);
    va_end(ap);
}

/* Starts the next stored file of the upload (client name `name`). */
static bool upload_open(struct request *rq, const char *name)
{
    struct server *sv = rq->sv;
    if (rq->out >= 0) {
        close(rq->out);
        rq->out = -1;
    }
    if (rq->nfiles >= sv->cfg.max_files) {
        upload_fail(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large",
                    "more than %u files in one upload (max-files)", sv->cfg.max_files);
        return false;
    }
    if (!vtd_upload_name_safe(name)) {
        upload_fail(rq, MHD_HTTP_BAD_REQUEST, "bad_filename",
                    "refused file name '%.200s': names must be relative, without '..', "
                    "drive letters, %%XX escapes or control characters",
                    name);
        return false;
    }
    struct upload_file *v = realloc(rq->files, (rq->nfiles + 1) * sizeof *v);
    if (!v) {
        upload_fail(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
        return false;
    }
    rq->files = v;
    struct upload_file *f = &rq->files[rq->nfiles];
    memset(f, 0, sizeof *f);
    snprintf(f->stored, sizeof f->stored, "f%04zu", rq->nfiles + 1);
    f->name = strdup(name);
    rq->out =
        openat(rq->original, f->stored, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (!f->name || rq->out < 0) {
        free(f->name);
        upload_fail(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io", "cannot store the upload: %s",
                    strerror(errno));
        return false;
    }
    rq->nfiles++;
    return true;
}

static bool upload_write(struct request *rq, const char *data, size_t n)
{
    if (rq->out < 0 || !rq->nfiles)
        return false;
    if (!vtd_write_all(rq->out, data, n)) {
        upload_fail(rq,
                    errno == EFBIG || errno == ENOSPC ? MHD_HTTP_INSUFFICIENT_STORAGE
                                                      : MHD_HTTP_INTERNAL_SERVER_ERROR,
                    "io", "cannot store the upload: %s", strerror(errno));
        return false;
    }
    rq->files[rq->nfiles - 1].size += n;
    return true;
}

static enum MHD_Result on_part(void *cls, enum MHD_ValueKind kind, const char *key,
                               const char *filename, const char *ctype, const char *encoding,
                               const char *data, uint64_t off, size_t size)
{
    struct request *rq = cls;
    (void)kind;
    (void)ctype;
    (void)encoding;
    if (!filename) {
        /* A form field: name (display name) or obj (which OBJ to convert); others ignored. */
        char *dst = key && !strcmp(key, "name")  ? rq->field_name
                    : key && !strcmp(key, "obj") ? rq->field_obj
                                                 : NULL;
        if (!dst)
            return MHD_YES;
        if (off + size >= sizeof rq->field_name) {
            upload_fail(rq, MHD_HTTP_BAD_REQUEST, "bad_upload", "form field '%s' is too long", key);
            return MHD_NO;
        }
        memcpy(dst + off, data, size);
        dst[off + size] = 0;
        return MHD_YES;
    }
    bool new_part = off == 0 && (!rq->part_name || strcmp(rq->part_name, filename) != 0 ||
                                 (rq->nfiles && rq->files[rq->nfiles - 1].size > 0));
    if (new_part) {
        if (!*filename && size == 0)
            return MHD_YES; /* an empty file input */
        free(rq->part_name);
        rq->part_name = strdup(filename);
        if (!rq->part_name || !upload_open(rq, filename))
            return MHD_NO;
    }
    return size == 0 || upload_write(rq, data, size) ? MHD_YES : MHD_NO;
}

static bool type_is(const char *ct, const char *want)
{
    size_t n = strlen(want);
    return ct && strncasecmp(ct, want, n) == 0 && (ct[n] == 0 || ct[n] == ';' || ct[n] == ' ');
}

/* Room on the store's disk for `need` more bytes, disk-reserve kept free. */
static bool disk_room(struct server *sv, uint64_t need)
{
    struct statvfs f;
    if (!sv->cfg.disk_reserve || statvfs(vtd_store_root(sv->store), &f) != 0)
        return true;
    uint64_t free_bytes = (uint64_t)f.f_bavail * f.f_frsize;
    return free_bytes > need && free_bytes - need >= sv->cfg.disk_reserve;
}

static void stop_receiving(struct server *sv, struct request *rq)
{
    if (rq->counted_receiving) {
        atomic_fetch_sub(&sv->receiving, 1);
        rq->counted_receiving = false;
    }
}

/* The first call of POST /api/models: headers only. Answers at once what needs no body. */
static enum MHD_Result upload_begin(struct server *sv, struct request *rq)
{
    struct MHD_Connection *c = rq->c;
    if (!token_ok(sv, c))
        return send_error(rq, MHD_HTTP_UNAUTHORIZED, "token",
                          "this server needs 'Authorization: Bearer TOKEN' to upload");
    const char *cl = header(c, MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (cl) {
        char *end;
        errno = 0;
        unsigned long long n = strtoull(cl, &end, 10);
        if (!errno && *end == 0 && n > sv->cfg.max_upload) {
            char msg[160];
            snprintf(msg, sizeof msg, "the upload is %llu bytes; this server takes at most %llu", n,
                     (unsigned long long)sv->cfg.max_upload);
            return send_error(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large", msg);
        }
    }
    const char *ct = header(c, MHD_HTTP_HEADER_CONTENT_TYPE);
    const char *ce = header(c, MHD_HTTP_HEADER_CONTENT_ENCODING);
    const char *fname = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "filename");
    const char *deflt = NULL;
    if (ce && strcasecmp(ce, "gzip") != 0 && strcasecmp(ce, "identity") != 0)
        return send_error(rq, MHD_HTTP_UNSUPPORTED_MEDIA_TYPE, "unsupported",
                          "Content-Encoding must be gzip or identity");
    if (type_is(ct, "multipart/form-data")) {
        rq->kind = UP_MULTIPART;
    } else if (type_is(ct, "model/obj") || type_is(ct, "text/plain")) {
        rq->kind = UP_RAW;
        deflt = ce && !strcasecmp(ce, "gzip") ? "model.obj.gz" : "model.obj";
    } else if (type_is(ct, "application/gzip") || type_is(ct, "application/x-gzip")) {
        rq->kind = UP_RAW;
        deflt = "model.obj.gz";
    } else if (type_is(ct, "application/zip") || type_is(ct, "application/x-zip-compressed")) {
        rq->kind = UP_ZIP;
        deflt = "upload.zip";
    } else {
        char msg[300];
        snprintf(msg, sizeof msg,
                 "unsupported Content-Type '%.100s': send multipart/form-data, model/obj, "
                 "application/gzip or application/zip",
                 ct ? ct : "(none)");
        return send_error(rq, MHD_HTTP_UNSUPPORTED_MEDIA_TYPE, "unsupported", msg);
    }
    if (vtd_jobs_full(sv->jobs)) {
        rq->retry_after = 10;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "every converter is busy and the queue is full; try again shortly");
    }
    /* Bodies being written to the disk at once: no more than can be converted soon. */
    unsigned most = sv->cfg.max_receiving ? sv->cfg.max_receiving : sv->cfg.workers + sv->cfg.queue;
    if (atomic_fetch_add(&sv->receiving, 1) >= most) {
        atomic_fetch_sub(&sv->receiving, 1);
        rq->retry_after = 10;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "as many uploads as this server takes at once are arriving "
                          "(max-receiving); try again shortly");
    }
    rq->counted_receiving = true;
    /* An upload may inflate to max-inflated beside its body: room for both, or 507. */
    if (!disk_room(sv, sv->cfg.max_upload + sv->cfg.max_inflated))
        return send_error(rq, MHD_HTTP_INSUFFICIENT_STORAGE, "disk_full",
                          "the store's disk is nearly full (disk-reserve); the upload was not "
                          "taken");
    struct vt_error err;
    if (vtd_stage_begin(sv->store, &rq->stage, &err) != VT_OK ||
        (rq->original = vtd_stage_subdir(rq->stage, "original")) < 0) {
        fprintf(stderr, "vitrined: req=%lu: %s\n", rq->id, err.message);
        return send_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "store", "cannot stage the upload");
    }
    if (rq->kind == UP_MULTIPART) {
        rq->pp = MHD_create_post_processor(c, 64 * 1024, on_part, rq);
        if (!rq->pp)
            return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_upload",
                              "malformed multipart/form-data (no boundary?)");
    } else {
        if (!upload_open(rq, fname ? fname : deflt))
            return send_error(rq, rq->status_err, rq->err_code, rq->err_msg);
    }
    return MHD_YES;
}

/* Body bytes of an upload: counted against max-upload whatever Content-Length said. A response
 * cannot be queued while a body is arriving (libmicrohttpd 0.9.75): after an error the rest is
 * dropped unread-into-anything and the error answered at its end; a client that keeps sending
 * 64 MiB past the limit is disconnected. */
static enum MHD_Result upload_body(struct server *sv, struct request *rq, const char *data,
                                   size_t n)
{
    rq->body_bytes += n;
    if (!rq->status_err) {
        if (rq->body_bytes > sv->cfg.max_upload)
            upload_fail(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large",
                        "the upload is larger than %llu bytes (max-upload)",
                        (unsigned long long)sv->cfg.max_upload);
        else if (rq->pp && MHD_post_process(rq->pp, data, n) != MHD_YES)
            upload_fail(rq, MHD_HTTP_BAD_REQUEST, "bad_upload",
                        "malformed multipart/form-data body");
        else if (!rq->pp)
            upload_write(rq, data, n);
        if (rq->status_err) {
            /* Nothing of this upload is kept from here on. */
            if (rq->out >= 0)
                close(rq->out);
            rq->out = -1;
            vtd_stage_abort(rq->stage);
            rq->stage = NULL;
        }
    }
    if (rq->status_err && rq->body_bytes > sv->cfg.max_upload + (64u << 20)) {
        snprintf(rq->note, sizeof rq->note, "error=%s disconnected=1", rq->err_code);
        rq->status = rq->status_err;
        return MHD_NO;
    }
    return MHD_YES;
}

static void utc_now(char *out, size_t size)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    struct tm tm;
    gmtime_r(&t.tv_sec, &tm);
    char base[24];
    strftime(base, sizeof base, "%Y-%m-%dT%H:%M:%S", &tm);
    snprintf(out, size, "%.19s.%03dZ", base, (int)(t.tv_nsec / 1000000) % 1000);
}

/* Writes STAGE/original/upload.json: what the client sent, under which stored names. */
static bool write_upload_record(struct request *rq, const char *kind, const char *name,
                                const char *obj)
{
    cJSON *u = cJSON_CreateObject();
    char created[40];
    utc_now(created, sizeof created);
    cJSON_AddStringToObject(u, "id", vtd_stage_id(rq->stage));
    cJSON_AddStringToObject(u, "created", created);
    cJSON_AddStringToObject(u, "kind", kind);
    if (name && *name)
        cJSON_AddStringToObject(u, "name", name);
    if (obj && *obj)
        cJSON_AddStringToObject(u, "obj", obj);
    cJSON *files = cJSON_AddArrayToObject(u, "files");
    for (size_t i = 0; i < rq->nfiles; i++) {
        cJSON *f = cJSON_CreateObject();
        cJSON_AddStringToObject(f, "stored", rq->files[i].stored);
        cJSON_AddStringToObject(f, "name", rq->files[i].name);
        cJSON_AddNumberToObject(f, "size", (double)rq->files[i].size);
        cJSON_AddItemToArray(files, f);
    }
    char *text = cJSON_Print(u);
    cJSON_Delete(u);
    bool ok = false;
    int fd = text ? openat(rq->original, "upload.json",
                           O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644)
                  : -1;
    if (fd >= 0) {
        ok = vtd_write_all(fd, text, strlen(text));
        ok = close(fd) == 0 && ok;
    }
    free(text);
    return ok;
}

static const char *signal_text(int sig)
{
    const char *s = sigdescr_np(sig);
    return s ? s : "unknown signal";
}

/* STAGE/name parsed as JSON (at most max bytes); NULL when missing, too large or not JSON. */
static cJSON *read_stage_json(const char *stage_path, const char *name, size_t max)
{
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s", stage_path, name);
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    struct stat st;
    cJSON *doc = NULL;
    if (fd >= 0 && fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && (uint64_t)st.st_size <= max) {
        char *text = vtd_read_fd(fd, (size_t)st.st_size);
        if (text)
            doc = cJSON_ParseWithLength(text, (size_t)st.st_size);
        free(text);
    }
    if (fd >= 0)
        close(fd);
    return doc;
}

enum publish { PUBLISHED, NO_META, NOT_STORED };

/* Publishes a converted stage and frees it, whatever happens: its meta.json is read, the stage
 * committed and the model listed. On PUBLISHED *meta is the model's metadata (caller deletes). */
static enum publish publish_stage(struct server *sv, struct vtd_stage *stage, cJSON **meta,
                                  unsigned long req)
{
    *meta = read_stage_json(vtd_stage_path(stage), "meta.json", 1 << 24);
    if (!*meta) {
        vtd_stage_abort(stage);
        return NO_META;
    }
    char id[VTD_ID_LEN + 1];
    snprintf(id, sizeof id, "%s", vtd_stage_id(stage));
    struct vt_error err;
    if (vtd_stage_commit(stage, &err) != VT_OK) {
        fprintf(stderr, "vitrined: req=%lu publish %s: %s\n", req, id, err.message);
        cJSON_Delete(*meta);
        *meta = NULL;
        return NOT_STORED;
    }
    vtd_catalog_add(sv->catalog, *meta);
    return PUBLISHED;
}

/* On a worker thread when the conversion is over: publish or discard, compose the answer,
 * resume the connection. */
static void job_done(struct vtd_job *job)
{
    struct request *rq = job->user;
    struct server *sv = rq->sv;
    char msg[600];
    cJSON *body = NULL;
    unsigned status = MHD_HTTP_INTERNAL_SERVER_ERROR;
    const char *stage_path = vtd_stage_path(rq->stage);
    switch (job->outcome) {
    case VTD_JOB_CONVERTED: {
        char id[VTD_ID_LEN + 1];
        snprintf(id, sizeof id, "%s", vtd_stage_id(rq->stage));
        cJSON *meta;
        enum publish how = publish_stage(sv, rq->stage, &meta, rq->id);
        rq->stage = NULL;
        if (how == NO_META) {
            body = error_body("io", "the converter wrote no readable metadata");
        } else if (how == NOT_STORED) {
            body = error_body("store", "cannot store the model");
        } else {
            body = model_json(meta);
            status = MHD_HTTP_CREATED;
            snprintf(rq->location, sizeof rq->location, "/api/models/%s", id);
            snprintf(rq->note, sizeof rq->note, "model=%s convert_s=%.2f", id, job->seconds);
            queue_default_thumb(sv, id); /* the gallery should not have to wait for it */
        }
        cJSON_Delete(meta);
        break;
    }
    case VTD_JOB_REFUSED: {
        body = read_stage_json(stage_path, "error.json", 65536);
        const char *code = cJSON_GetStringValue(cJSON_GetObjectItem(body, "error"));
        if (code) {
            status = http_status_for(code);
        } else {
            cJSON_Delete(body);
            body = error_body("converter_crashed",
                              "the converter failed without saying why; the upload was not stored");
            status = MHD_HTTP_UNPROCESSABLE_CONTENT;
        }
        break;
    }
    case VTD_JOB_CPU:
        snprintf(msg, sizeof msg,
                 "the conversion used more than %u CPU seconds (convert-cpu) and was stopped",
                 sv->cfg.convert_cpu);
        body = error_body("cpu_limit", msg);
        status = MHD_HTTP_UNPROCESSABLE_CONTENT;
        break;
    case VTD_JOB_TIMEOUT:
        snprintf(msg, sizeof msg,
                 "the conversion did not finish in %u seconds (convert-timeout) and was stopped",
                 sv->cfg.convert_timeout);
        body = error_body("timeout", msg);
        status = MHD_HTTP_SERVICE_UNAVAILABLE;
        rq->retry_after = 60;
        break;
    case VTD_JOB_CRASHED:
        if (job->detail > 0)
            snprintf(msg, sizeof msg,
                     "the converter died (signal %d, %s); the upload was not stored", job->detail,
                     signal_text(job->detail));
        else
            snprintf(msg, sizeof msg, "the converter exited with status %d; not stored",
                     -job->detail);
        body = error_body("converter_crashed", msg);
        status = MHD_HTTP_UNPROCESSABLE_CONTENT;
        break;
    case VTD_JOB_STOPPED:
        body = error_body("stopping", "the server is stopping; try again later");
        status = MHD_HTTP_SERVICE_UNAVAILABLE;
        break;
    case VTD_JOB_SPAWN:
        snprintf(msg, sizeof msg, "cannot start the converter %s: %s", sv->cfg.worker,
                 strerror(job->detail));
        fprintf(stderr, "vitrined: req=%lu: %s\n", rq->id, msg);
        body = error_body("converter", "cannot start the converter");
        break;
    }
    if (status != MHD_HTTP_CREATED) {
        const char *code = cJSON_GetStringValue(cJSON_GetObjectItem(body, "error"));
        const char *m = cJSON_GetStringValue(cJSON_GetObjectItem(body, "message"));
        snprintf(rq->note, sizeof rq->note, "error=%s", code ? code : "?");
        fprintf(stderr, "vitrined: req=%lu upload refused (%u %s): %s\n", rq->id, status,
                code ? code : "?", m ? m : "");
        vtd_stage_abort(rq->stage);
        rq->stage = NULL;
        if (status == MHD_HTTP_SERVICE_UNAVAILABLE && !rq->retry_after)
            rq->retry_after = 10;
    }
    rq->reply = body ? cJSON_PrintUnformatted(body) : NULL;
    cJSON_Delete(body);
    rq->reply_status = status;
    if (job->outcome == VTD_JOB_STOPPED || !rq->c) {
        atomic_store(&rq->job_done, true);
        if (rq->c)
            MHD_resume_connection(rq->c);
        return;
    }
    atomic_store(&rq->job_done, true);
    MHD_resume_connection(rq->c);
}

/* The body is complete: record it, queue the conversion and suspend the connection. */
static enum MHD_Result upload_finish(struct server *sv, struct request *rq)
{
    if (rq->status_err)
        return send_error(rq, rq->status_err, rq->err_code, rq->err_msg);
    if (rq->pp) {
        enum MHD_Result done = MHD_destroy_post_processor(rq->pp);
        rq->pp = NULL;
        if (done != MHD_YES)
            upload_fail(rq, MHD_HTTP_BAD_REQUEST, "bad_upload",
                        "malformed or truncated multipart/form-data body");
    }
    if (rq->out >= 0) {
        close(rq->out);
        rq->out = -1;
    }
    if (!rq->status_err && rq->nfiles == 0)
        upload_fail(rq, MHD_HTTP_BAD_REQUEST, "bad_upload",
                    "the upload holds no file (send the .obj as a form field with a filename)");
    if (rq->status_err)
        return send_error(rq, rq->status_err, rq->err_code, rq->err_msg);
    struct MHD_Connection *c = rq->c;
    const char *name = rq->field_name[0]
                           ? rq->field_name
                           : MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "name");
    const char *obj = rq->field_obj[0]
                          ? rq->field_obj
                          : MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "obj");
    const char *kind = rq->kind == UP_MULTIPART ? "multipart" : rq->kind == UP_ZIP ? "zip" : "raw";
    if (!write_upload_record(rq, kind, name, obj))
        return send_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io", "cannot store the upload");
    rq->job.stage = vtd_stage_path(rq->stage);
    rq->job.req = rq->id;
    rq->job.done = job_done;
    rq->job.user = rq;
    MHD_suspend_connection(c);
    if (!vtd_jobs_submit(sv->jobs, &rq->job)) {
        MHD_resume_connection(c);
        rq->retry_after = 10;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "every converter is busy and the queue is full; try again shortly");
    }
    rq->job_queued = true;
    return MHD_YES;
}

/* ---- Static files of the viewer ----------------------------------------------------------- */

static const char csp_page[] =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'self'";
static const char csp_embed[] =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors *";

/* Opens PATH under the directory root (web/ or shaders/) segment by segment, each a plain name,
 * no links followed. */
static int open_web(int root, const char *path, struct stat *st)
{
    if (root < 0)
        return -1;
    char buf[512];
    if (strlen(path) >= sizeof buf)
        return -1;
    snprintf(buf, sizeof buf, "%s", path);
    int dir = root, fd = -1;
    char *save = NULL;
    int depth = 0;
    for (char *seg = strtok_r(buf, "/", &save); seg; seg = strtok_r(NULL, "/", &save)) {
        if (!vtd_name_valid(seg) || ++depth > 4) {
            fd = -1;
            break;
        }
        fd = openat(dir, seg, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        if (dir != root)
            close(dir);
        dir = -1;
        if (fd < 0)
            break;
        if (fstat(fd, st) != 0) {
            close(fd);
            fd = -1;
            break;
        }
        if (S_ISDIR(st->st_mode)) {
            dir = fd;
            fd = -1;
        } else if (!S_ISREG(st->st_mode)) {
            close(fd);
            fd = -1;
            break;
        }
    }
    if (dir >= 0 && dir != root)
        close(dir);
    return fd;
}

/* The viewer page of a stored model names what the page will fetch, so that the browser asks
 * for the modules, shaders, metadata, manifest and buffer at once with the page instead of one
 * after another (viewer.js imports vitrine.js, which imports math.js; the model's requests
 * wait for those modules, and the buffer for the manifest). The
 * requests match viewer.js's fetch() calls (same URL, CORS mode, same-origin credentials), so
 * the preloaded responses are the ones it reads. False when id is not a stored model's. */
static bool model_link(struct server *sv, const char *id, char *out, size_t size)
{
    if (strlen(id) != VTD_ID_LEN || !vtd_id_valid(id))
        return false;
    int fd;
    struct stat st;
    struct vt_error err;
    if (vtd_store_open_file(sv->store, id, "model.bin", &fd, &st, &err) != VT_OK)
        return false;
    close(fd);
    int n = snprintf(out, size,
                     "</vitrine.js>; rel=modulepreload, </math.js>; rel=modulepreload, "
                     "</shaders/mesh.vert>; rel=preload; as=fetch; crossorigin, "
                     "</shaders/mesh.frag>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s/model.gltf>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s/model.bin>; rel=preload; as=fetch; crossorigin",
                     id, id, id);
    return n > 0 && (size_t)n < size;
}

static enum MHD_Result serve_web(struct server *sv, struct request *rq, const char *url)
{
    const char *file = url + 1, *csp = csp_page;
    int root = sv->web;
    if (!strncmp(url, "/shaders/", 9)) {
        root = sv->shaders;
        file = url + 9;
    } else if (!*file)
        file = "index.html";
    else if (!strncmp(url, "/view/", 6))
        file = "viewer.html";
    else if (!strncmp(url, "/embed/", 7)) {
        file = "viewer.html";
        csp = csp_embed;
    }
    /* Only /view/ID and /embed/ID preload a model: /viewer.html, /view/scene/ID, /view/ and
     * the like are the page alone. */
    char link[1024];
    const char *id = !strncmp(url, "/view/", 6) ? url + 6 : !strncmp(url, "/embed/", 7) ? url + 7
                                                                                   : NULL;
    bool preload = id && model_link(sv, id, link, sizeof link);
    struct stat st;
    int fd = open_web(root, file, &st);
    if (fd < 0)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such page");
    const char *type = content_type(file);
    struct file_opts o = {type, "no-cache", strncmp(type, "text/html", 9) == 0 ? csp : NULL, -1,
                          {0},  preload ? link : NULL};
    return serve_fd(rq, fd, &st, &o);
}

/* ---- Routing ------------------------------------------------------------------------------ */

static bool is_get(const char *m)
{
    return !strcmp(m, "GET") || !strcmp(m, "HEAD");
}

static enum MHD_Result method_not_allowed(struct request *rq, const char *allow)
{
    char msg[64];
    snprintf(msg, sizeof msg, "use %s", allow);
    cJSON *b = error_body("method", msg);
    char *text = cJSON_PrintUnformatted(b);
    cJSON_Delete(b);
    struct MHD_Response *r =
        text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE) : NULL;
    if (!r) {
        free(text);
        return MHD_NO;
    }
    common_headers(r, "application/json");
    MHD_add_response_header(r, MHD_HTTP_HEADER_ALLOW, allow);
    snprintf(rq->note, sizeof rq->note, "error=method");
    return queue(rq, MHD_HTTP_METHOD_NOT_ALLOWED, r, strlen(text));
}

/* The first call of a request: headers are in. Returns MHD_YES to read a body. */
/* ---- Primitives: GET /api/primitives/{type}.gltf|.bin ----------------------------------------- */

struct arg_names {
    const char *const *allowed;
    const char *bad;
};

static enum MHD_Result check_arg_name(void *cls, enum MHD_ValueKind kind, const char *key,
                                      const char *value)
{
    struct arg_names *a = cls;
    (void)kind;
    (void)value;
    for (const char *const *n = a->allowed; *n; n++)
        if (key && !strcmp(key, *n))
            return MHD_YES;
    a->bad = key ? key : "";
    return MHD_NO;
}

/* A built primitive's manifest or buffer (rq->t_prim, whose reference the response takes),
 * or 304 for its ETag. cache: its Cache-Control. */
static enum MHD_Result send_prim(struct request *rq, const struct vtd_prim *p, bool gltf,
                                 const char *cache)
{
    char etag[48];
    snprintf(etag, sizeof etag, "%s%s\"", p->etag, gltf ? "g" : "b");
    const char *inm = header(rq->c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    struct MHD_Response *r;
    unsigned status = MHD_HTTP_OK;
    uint64_t bytes = 0;
    if (inm && etag_matches(inm, etag)) {
        vtd_primcache_release((void *)p);
        r = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
        status = MHD_HTTP_NOT_MODIFIED;
    } else {
        /* Sent from the cache's copy, which the response references until it is sent. */
        bytes = gltf ? p->json_n : p->bin_n;
        r = MHD_create_response_from_buffer_with_free_callback_cls(
            (size_t)bytes, gltf ? (void *)p->json : (void *)p->bin, vtd_primcache_release,
            (void *)p);
        if (!r) {
            vtd_primcache_release((void *)p);
            return MHD_NO;
        }
        common_headers(r, gltf ? "model/gltf+json" : "application/octet-stream");
    }
    if (!r)
        return MHD_NO;
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, cache);
    return queue(rq, status, r, bytes);
}

/* The cache key of a primitive whose buffer's URI is uri (the manifest names it): with this
 * version, so that a new build never serves an old mesh's ETag. */
static char *prim_key(const char *uri)
{
    size_t n = strlen(VT_VERSION_STRING) + strlen(uri) + 2;
    char *k = malloc(n);
    if (k)
        snprintf(k, n, "%s|%s", VT_VERSION_STRING, uri);
    return k;
}

/* Builds p's glTF with buffer URI uri into the cache under keytext (alias: another key for it,
 * or NULL) and leaves it in rq->t_prim; on failure a task error. p is destroyed. */
static void cache_prim_as(struct request *rq, struct vt_primitive_mesh *p, const char *uri,
                          const char *keytext, const char *alias)
{
    char *key = prim_key(keytext);
    const struct vtd_prim *had = key ? vtd_primcache_get(rq->sv->prims, key) : NULL;
    if (had) {
        vt_primitive_destroy(p);
        free(key);
        rq->t_prim = had;
        return;
    }
    char *json = NULL;
    uint8_t *buf = NULL;
    size_t size = 0;
    struct vt_error err = {0};
    enum vt_status st = key ? vt_primitive_gltf(p, uri, &json, &buf, &size, &err) : VT_ERR_NOMEM;
    vt_primitive_destroy(p);
    if (st == VT_OK)
        rq->t_prim = vtd_primcache_put(rq->sv->prims, key, alias, json, buf, size);
    else {
        free(json);
        free(buf);
    }
    free(key);
    if (!rq->t_prim)
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
}

/* The query as the client spelled it, as a cache alias: TYPE.bin?K=V&... */
static char *spelled_uri(struct request *rq, const char *type)
{
    size_t n = strlen(type) + 8;
    for (size_t i = 0; i < rq->nargs; i++)
        n += strlen(rq->args[i][0]) + (rq->args[i][1] ? strlen(rq->args[i][1]) : 0) + 2;
    char *u = malloc(n);
    if (!u)
        return NULL;
    size_t used = (size_t)snprintf(u, n, "%s.bin?", type);
    for (size_t i = 0; i < rq->nargs; i++)
        used += (size_t)snprintf(u + used, n - used, "%s%s%s%s", i ? "&" : "", rq->args[i][0],
                                 rq->args[i][1] ? "=" : "", rq->args[i][1] ? rq->args[i][1] : "");
    return u;
}

/* On the pool: the primitive built (at most primitive-vertices) and cached. */
static void run_primitive(struct vtd_task *t)
{
    struct request *rq = t->user;
    struct server *sv = rq->sv;
    const char *type = rq->t_file;
    struct vt_primitive_mesh *p;
    struct vt_error err = {0};
    if (task_over_budget(rq))
        return;
    enum vt_status st =
        vt_primitive_create_limited(&p, type, copied_arg, rq, sv->cfg.primitive_vertices, &err);
    if (st == VT_ERR_LIMIT) {
        task_error(rq, MHD_HTTP_UNPROCESSABLE_CONTENT, "limit",
                   "%s (a GET builds at most %u: primitive-vertices; a scene's primitives may be "
                   "larger)",
                   err.message, sv->cfg.primitive_vertices);
        return;
    }
    if (st != VT_OK) {
        task_error(rq, MHD_HTTP_BAD_REQUEST, "bad_parameter", "%s", err.message);
        return;
    }
    const char *q = vt_primitive_query(p);
    size_t urin = strlen(type) + strlen(q) + 8;
    char *spelled = spelled_uri(rq, type);
    char *uri = malloc(urin), *alias = spelled ? prim_key(spelled) : NULL;
    free(spelled);
    if (!uri) {
        vt_primitive_destroy(p);
        free(alias);
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
        return;
    }
    snprintf(uri, urin, "%s.bin?%s", type, q);
    cache_prim_as(rq, p, uri, uri, alias);
    free(uri);
    free(alias);
}

static enum MHD_Result answer_primitive(struct server *sv, struct request *rq)
{
    (void)sv;
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    const struct vtd_prim *p = rq->t_prim;
    rq->t_prim = NULL;
    return send_prim(rq, p, rq->t_gltf, "public, max-age=86400");
}

/* A primitive built from the query: the manifest, whose buffer is {type}.bin with the same
 * (canonical) query, or that buffer. Both are a function of the canonical query and this
 * version: an ETag from them, cached for a day. Built on the pool (at most primitive-vertices
 * vertices) and kept in the primitive cache, found again by its canonical query or the query as
 * this client spelled it; a repeat is answered here without building anything. */
static enum MHD_Result get_primitive(struct server *sv, struct request *rq, const char *name)
{
    char type[24];
    const char *dot = strrchr(name, '.');
    size_t n = dot ? (size_t)(dot - name) : 0;
    bool gltf = dot && !strcmp(dot, ".gltf"), bin = dot && !strcmp(dot, ".bin");
    if (!n || n >= sizeof type || (!gltf && !bin))
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found",
                          "no such primitive: ask for /api/primitives/TYPE.gltf");
    memcpy(type, name, n);
    type[n] = 0;
    const char *const *allowed = vt_primitive_params(type);
    if (!allowed)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found",
                          "no such primitive: box, rectangle, quad, triangle, circle, cylinder, "
                          "sphere, line, polyline, slab or text");
    struct arg_names a = {allowed, NULL};
    MHD_get_connection_values(rq->c, MHD_GET_ARGUMENT_KIND, check_arg_name, &a);
    if (a.bad) {
        char msg[400];
        size_t used = (size_t)snprintf(msg, sizeof msg, "%s takes no parameter '%.40s'; it takes",
                                       type, a.bad);
        for (const char *const *p = allowed; *p && used < sizeof msg; p++)
            used += (size_t)snprintf(msg + used, sizeof msg - used, " %s", *p);
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_parameter", msg);
    }
    if (MHD_get_connection_values(rq->c, MHD_GET_ARGUMENT_KIND, copy_arg, rq) < 0 ||
        rq->nargs >= sizeof rq->args / sizeof rq->args[0])
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_parameter",
                          "a primitive takes at most 15 parameters");
    snprintf(rq->t_file, sizeof rq->t_file, "%s", type);
    rq->t_gltf = gltf;
    char *alias = spelled_uri(rq, type), *key = alias ? prim_key(alias) : NULL;
    const struct vtd_prim *p = key ? vtd_primcache_get(sv->prims, key) : NULL;
    free(alias);
    free(key);
    if (p) {
        snprintf(rq->note, sizeof rq->note, "primitive=cached");
        return send_prim(rq, p, gltf, "public, max-age=86400");
    }
    return offload_big(sv, rq, run_primitive, answer_primitive);
}

/* "ID" or "ID/REST" of a URL into id (a valid store id): what follows it ("" or "/REST"), or
 * NULL when it is no id. */
static const char *split_id(const char *rest, char id[VTD_ID_LEN + 1])
{
    size_t n = strcspn(rest, "/");
    if (n != VTD_ID_LEN)
        return NULL;
    memcpy(id, rest, n);
    id[n] = 0;
    return vtd_id_valid(id) ? rest + n : NULL;
}

/* ---- Scenes --------------------------------------------------------------------------------- */

#define SCENE_MAX_BODY (16u << 20)

static cJSON *scene_urls(const char *id)
{
    char u[128];
    cJSON *urls = cJSON_CreateObject();
    snprintf(u, sizeof u, "/api/scenes/%s", id);
    cJSON_AddStringToObject(urls, "scene", u);
    snprintf(u, sizeof u, "/api/scenes/%s/scene.gltf", id);
    cJSON_AddStringToObject(urls, "gltf", u);
    snprintf(u, sizeof u, "/view/scene/%s", id);
    cJSON_AddStringToObject(urls, "viewer", u);
    return urls;
}

/* A stored document's version: the composed files in scenes/ID.d/ say which they were made
 * from (ID.d/version, written last). */
static void scene_stamp(const struct stat *st, char out[64])
{
    snprintf(out, 64, "%llx-%llx-%llx", (unsigned long long)st->st_ino,
             (unsigned long long)st->st_mtim.tv_sec, (unsigned long long)st->st_mtim.tv_nsec);
}

/* ID.d/rel, at most size - 1 bytes, NUL-terminated into buf (malloc'd when *buf is NULL). */
static bool scene_small_file(struct server *sv, const char *id, const char *rel, char **buf,
                             size_t *n, size_t max)
{
    int fd;
    struct stat st;
    if (vtd_scene_open_file(sv->store, id, rel, &fd, &st, NULL) != VT_OK)
        return false;
    char *text = (uint64_t)st.st_size <= max ? vtd_read_fd(fd, (size_t)st.st_size) : NULL;
    close(fd);
    if (!text)
        return false;
    *buf = text;
    if (n)
        *n = (size_t)st.st_size;
    return true;
}

/* True when ID.d holds the files of the document version st. */
static bool scene_fresh(struct server *sv, const char *id, const struct stat *st)
{
    char stamp[64], *had = NULL;
    scene_stamp(st, stamp);
    bool fresh = scene_small_file(sv, id, "version", &had, NULL, 64) && !strcmp(had, stamp);
    free(had);
    return fresh;
}

/* Every model that ID.d/models names (one id a line) is still stored. */
static bool scene_models_stored(struct server *sv, const char *id)
{
    char *list = NULL;
    size_t n = 0;
    if (!scene_small_file(sv, id, "models", &list, &n, 64u << 20))
        return false;
    bool ok = true;
    for (char *p = list, *nl; ok && *p; p = nl + 1) {
        nl = strchr(p, '\n');
        if (!nl)
            break;
        *nl = 0;
        int fd;
        struct stat st;
        ok = vtd_store_open_file(sv->store, p, "model.gltf", &fd, &st, NULL) == VT_OK;
        if (ok)
            close(fd);
    }
    free(list);
    return ok;
}

static int cmp_id(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The models a scene places, each once, one a line (for scene_models_stored). */
static char *scene_models(const cJSON *doc)
{
    const cJSON *insts = cJSON_GetObjectItemCaseSensitive(doc, "instances"), *in;
    size_t n = 0, k = 0;
    cJSON_ArrayForEach(in, insts) n++;
    const char **ids = calloc(n ? n : 1, sizeof *ids);
    if (!ids)
        return NULL;
    cJSON_ArrayForEach(in, insts) {
        const char *m = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(in, "model"));
        if (m)
            ids[k++] = m;
    }
    qsort(ids, k, sizeof *ids, cmp_id);
    char *out = malloc(k * (VTD_ID_LEN + 1) + 1);
    size_t used = 0;
    for (size_t i = 0; out && i < k; i++) {
        if ((i && !strcmp(ids[i], ids[i - 1])) || strlen(ids[i]) != VTD_ID_LEN)
            continue;
        memcpy(out + used, ids[i], VTD_ID_LEN);
        used += VTD_ID_LEN;
        out[used++] = '\n';
    }
    if (out)
        out[used] = 0;
    free(ids);
    return out;
}

/* Where compose's primitives go: ID.d/primitive/INDEX.bin (what scene.gltf names) and
 * INDEX.gltf, the primitive's own manifest (buffer INDEX.bin beside it), which the viewer
 * fetches: a GET of either then serves a file. Only into the version they were made from. */
struct scene_files {
    struct vtd_store *store;
    const char *id;
    const struct stat *version;
    bool ok;
};

static void keep_scene_file(void *user, int index, const struct vt_primitive_mesh *mesh,
                            const uint8_t *data, size_t n)
{
    struct scene_files *f = user;
    char rel[48], uri[32];
    struct vt_error err;
    if (!f->ok)
        return;
    snprintf(rel, sizeof rel, "primitive/%d.bin", index);
    f->ok = vtd_scene_file_write_for(f->store, f->id, f->version, rel, data, n, &err) == VT_OK;
    char *json = NULL;
    uint8_t *bin = NULL;
    size_t size;
    snprintf(uri, sizeof uri, "%d.bin", index);
    snprintf(rel, sizeof rel, "primitive/%d.gltf", index);
    f->ok = f->ok && vt_primitive_gltf(mesh, uri, &json, &bin, &size, &err) == VT_OK &&
            vtd_scene_file_write_for(f->store, f->id, f->version, rel, json, strlen(json),
                                     &err) == VT_OK;
    free(json);
    free(bin);
}

/* What the list shows of a scene: {"name", "instances"}. */
static char *scene_summary(const cJSON *doc)
{
    cJSON *s = cJSON_CreateObject();
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(doc, "name"));
    if (name)
        cJSON_AddStringToObject(s, "name", name);
    else
        cJSON_AddNullToObject(s, "name");
    cJSON_AddNumberToObject(s, "instances",
                            cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(doc, "instances")));
    char *text = cJSON_PrintUnformatted(s);
    cJSON_Delete(s);
    return text;
}

/* On the pool: makes sure scenes/ID.d/ holds what the stored document's current version
 * composes to (scene.gltf, instances.bin, primitive/INDEX.bin, summary.json, models; version
 * last), composing once per version, and again only when a model it places has been deleted
 * since (compose then says which). *st is the document's; *doc_out (when not NULL) the parsed
 * document, for the caller to delete. false with the task's error set. */
static bool scene_composed(struct request *rq, const char *id, struct stat *st, cJSON **doc_out)
{
    struct server *sv = rq->sv;
    /* Composed already: nothing to read (the document may be 16 MiB) unless it is wanted. */
    if (!doc_out && vtd_scene_stat(sv->store, id, st, NULL) == VT_OK && scene_fresh(sv, id, st) &&
        scene_models_stored(sv, id))
        return true;
    char *text;
    size_t n;
    if (vtd_scene_read(sv->store, id, &text, &n, st, NULL) != VT_OK) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
        return false;
    }
    bool fresh = doc_out && scene_fresh(sv, id, st) && scene_models_stored(sv, id);
    cJSON *doc = cJSON_ParseWithLength(text, n); /* checked when it was stored */
    free(text);
    if (!doc) {
        task_error(rq, MHD_HTTP_CONFLICT, "scene_broken", "the stored scene is not JSON");
        return false;
    }
    if (!fresh) {
        char msg[600] = "";
        char *json = NULL, *models = NULL, *summary = NULL, stamp[64];
        uint8_t *data = NULL;
        size_t size = 0;
        struct scene_files files = {sv->store, id, st, true};
        if (!vtd_scene_compose(sv->store, doc, &json, &data, &size, keep_scene_file, &files, msg,
                               sizeof msg)) {
            cJSON_Delete(doc);
            task_error(rq, MHD_HTTP_CONFLICT, "scene_broken", "%s", msg);
            return false;
        }
        models = scene_models(doc);
        summary = scene_summary(doc);
        scene_stamp(st, stamp);
        struct vt_error err;
        /* Each only into this version's ID.d (a PUT meanwhile moves it away), version last. */
        struct {
            const char *rel;
            const void *data;
            size_t n;
        } out[] = {{"instances.bin", data, size},
                   {"scene.gltf", json, strlen(json)},
                   {"summary.json", summary, summary ? strlen(summary) : 0},
                   {"models", models, models ? strlen(models) : 0},
                   {"version", stamp, strlen(stamp)}};
        bool ok = files.ok && models && summary;
        for (size_t i = 0; ok && i < sizeof out / sizeof out[0]; i++)
            ok = vtd_scene_file_write_for(sv->store, id, st, out[i].rel, out[i].data, out[i].n,
                                          &err) == VT_OK;
        free(json);
        free(data);
        free(models);
        free(summary);
        if (!ok) {
            cJSON_Delete(doc);
            task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io",
                       "cannot write the scene's composed files");
            return false;
        }
        snprintf(rq->note, sizeof rq->note, "scene=%s composed=1", id);
    }
    if (doc_out)
        *doc_out = doc;
    else
        cJSON_Delete(doc);
    return true;
}

/* GET /api/scenes: the stored scenes, newest first, paged as the models are: each its id,
 * name, instance count, modification time and urls (from each one's summary.json, made when
 * it was composed; a scene without one is composed first). On the pool. */
static void run_list_scenes(struct vtd_task *t)
{
    struct request *rq = t->user;
    struct server *sv = rq->sv;
    char(*ids)[VTD_ID_LEN + 1];
    time_t *mtimes;
    size_t total;
    struct vt_error err = {0};
    if (vtd_scene_list(sv->store, &ids, &mtimes, &total, &err) != VT_OK) {
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "store", "%s", err.message);
        return;
    }
    cJSON *b = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(b, "scenes");
    for (size_t i = rq->t_offset; i < total && i < rq->t_offset + rq->t_limit; i++) {
        char *text = NULL;
        struct stat st;
        cJSON *sum = NULL;
        if (scene_small_file(sv, ids[i], "summary.json", &text, NULL, 1 << 16))
            sum = cJSON_Parse(text);
        free(text);
        if (!sum) {
            cJSON *doc = NULL;
            if (!scene_composed(rq, ids[i], &st, &doc)) {
                rq->t_code[0] = 0; /* deleted since the listing, or broken: not listed */
                continue;
            }
            char *s = scene_summary(doc);
            cJSON_Delete(doc);
            sum = s ? cJSON_Parse(s) : NULL;
            free(s);
            if (!sum)
                continue;
        }
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "id", ids[i]);
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(sum, "name"));
        if (name)
            cJSON_AddStringToObject(e, "name", name);
        else
            cJSON_AddNullToObject(e, "name");
        const cJSON *count = cJSON_GetObjectItemCaseSensitive(sum, "instances");
        cJSON_AddNumberToObject(e, "instances", cJSON_IsNumber(count) ? count->valuedouble : 0);
        cJSON_Delete(sum);
        char when[32];
        struct tm tm;
        gmtime_r(&mtimes[i], &tm);
        strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
        cJSON_AddStringToObject(e, "modified", when);
        cJSON *urls = scene_urls(ids[i]);
        char u[128];
        snprintf(u, sizeof u, "/api/scenes/%s/thumbnail.png", ids[i]);
        cJSON_AddStringToObject(urls, "thumbnail", u);
        cJSON_AddItemToObject(e, "urls", urls);
        cJSON_AddItemToArray(arr, e);
    }
    free(ids);
    free(mtimes);
    page_links(b, "/api/scenes", total, rq->t_offset, rq->t_limit);
    rq->note[0] = 0;
    task_json(rq, MHD_HTTP_OK, b);
}

/* POST /api/scenes, PUT /api/scenes/ID or POST /api/boards: the body is collected (at most 16
 * MiB), then checked, stored and composed on the pool. */
static enum MHD_Result scene_begin(struct server *sv, struct request *rq, const char *id)
{
    if (!token_ok(sv, rq->c))
        return send_error(rq, MHD_HTTP_UNAUTHORIZED, "token",
                          "this server needs 'Authorization: Bearer TOKEN' to change scenes");
    const char *len = header(rq->c, MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (len && strtoull(len, NULL, 10) > SCENE_MAX_BODY)
        return send_error(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large",
                          "a scene document is at most 16 MiB");
    if (atomic_load(&sv->bodies) > sv->cfg.body_memory) {
        rq->retry_after = 5;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "the server holds as many request bodies as it may (body-memory); try "
                          "again shortly");
    }
    /* A scene stores its document and composes beside it (instances, primitives' buffers). */
    if (!disk_room(sv, 8 * (uint64_t)SCENE_MAX_BODY))
        return send_error(rq, MHD_HTTP_INSUFFICIENT_STORAGE, "disk_full",
                          "the store's disk is nearly full (disk-reserve)");
    if (id)
        snprintf(rq->scene_id, sizeof rq->scene_id, "%s", id);
    rq->scene_body = true;
    conn_phase(sv, rq, CONN_BODY);
    return MHD_YES;
}

static enum MHD_Result scene_chunk(struct request *rq, const char *data, size_t n)
{
    if (rq->body_len + n > SCENE_MAX_BODY) {
        rq->scene_body = false;
        return send_error(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large",
                          "a scene document is at most 16 MiB");
    }
    if (rq->body_len + n + 1 > rq->body_cap) {
        size_t cap = (rq->body_len + n + 1) * 2;
        if (cap > SCENE_MAX_BODY + 1)
            cap = SCENE_MAX_BODY + 1;
        /* Counted while held: past body-memory, the body is refused (its rest dropped). */
        if (atomic_fetch_add(&rq->sv->bodies, cap - rq->body_cap) + (cap - rq->body_cap) >
            rq->sv->cfg.body_memory) {
            atomic_fetch_sub(&rq->sv->bodies, cap - rq->body_cap);
            rq->scene_body = false;
            rq->retry_after = 5;
            return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                              "the server holds as many request bodies as it may (body-memory); "
                              "try again shortly");
        }
        char *b = realloc(rq->body, cap);
        if (!b) {
            atomic_fetch_sub(&rq->sv->bodies, cap - rq->body_cap);
            return MHD_NO;
        }
        rq->body = b;
        rq->body_cap = cap;
    }
    memcpy(rq->body + rq->body_len, data, n);
    rq->body_len += n;
    rq->body[rq->body_len] = 0;
    return MHD_YES;
}

/* The check's verdict as HTTP: a document too large 413, too much work 422, else 400. */
static void scene_refused(struct request *rq, enum vtd_scene_verdict v, const char *msg)
{
    if (v == VTD_SCENE_TOO_LARGE)
        task_error(rq, MHD_HTTP_CONTENT_TOO_LARGE, "too_large", "%s", msg);
    else if (v == VTD_SCENE_TOO_MUCH_WORK)
        task_error(rq, MHD_HTTP_UNPROCESSABLE_CONTENT, "limit", "%s", msg);
    else
        task_error(rq, MHD_HTTP_BAD_REQUEST, rq->board ? "bad_board" : "bad_scene", "%s", msg);
}

static void run_scene_store(struct vtd_task *t)
{
    struct request *rq = t->user;
    struct server *sv = rq->sv;
    char msg[600];
    cJSON *report = NULL;
    struct stat st;
    if (rq->scene_id[0] && vtd_scene_stat(sv->store, rq->scene_id, &st, NULL) != VT_OK) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
        return;
    }
    if (rq->board) {
        /* The board's scene replaces the body: checked and stored like any scene. */
        cJSON *scene = vtd_board_scene(rq->body ? rq->body : "", rq->body_len, sv->store, &report,
                                       msg, sizeof msg);
        if (!scene) {
            task_error(rq, MHD_HTTP_BAD_REQUEST, "bad_board", "%s", msg);
            return;
        }
        char *text = cJSON_PrintUnformatted(scene);
        cJSON_Delete(scene);
        if (!text) {
            cJSON_Delete(report);
            task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
            return;
        }
        free(rq->body);
        rq->body = text;
        rq->body_len = strlen(text);
    }
    enum vtd_scene_verdict verdict;
    cJSON *doc = vtd_scene_check_ex(rq->body ? rq->body : "", rq->body_len, sv->store, &verdict,
                                    msg, sizeof msg);
    if (!doc) {
        cJSON_Delete(report);
        scene_refused(rq, verdict, msg);
        return;
    }
    cJSON_Delete(doc);
    bool created = !rq->scene_id[0];
    char id[VTD_ID_LEN + 1];
    if (created && !vtd_new_id(id)) {
        cJSON_Delete(report);
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io", "no random id");
        return;
    }
    if (!created)
        snprintf(id, sizeof id, "%s", rq->scene_id);
    struct vt_error err;
    if (vtd_scene_write(sv->store, id, rq->body, rq->body_len, &err) != VT_OK) {
        cJSON_Delete(report);
        fprintf(stderr, "vitrined: req=%lu scene %s: %s\n", rq->id, id, err.message);
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "store", "cannot store the scene");
        return;
    }
    /* Composed now, once: its GETs then serve files. (A failure here is not the upload's: the
     * first GET composes again and says what is wrong.) */
    if (!scene_composed(rq, id, &st, NULL)) {
        fprintf(stderr, "vitrined: req=%lu scene %s stored, not composed: %s\n", rq->id, id,
                rq->t_msg);
        rq->t_code[0] = 0;
    }
    snprintf(rq->note, sizeof rq->note, "scene=%s", id);
    snprintf(rq->location, sizeof rq->location, "/api/scenes/%s", id);
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "id", id);
    cJSON_AddItemToObject(b, "urls", scene_urls(id));
    if (report)
        cJSON_AddItemToObject(b, "counts", report);
    task_json(rq, created ? MHD_HTTP_CREATED : MHD_HTTP_OK, b);
}

static enum MHD_Result scene_finish(struct server *sv, struct request *rq)
{
    rq->scene_body = false;
    return offload(sv, rq, run_scene_store, answer_json);
}

/* Sends bytes (taken) with an ETag from the scene file's identity and what they are. */
static enum MHD_Result send_scene_bytes(struct request *rq, const struct stat *st, const char *kind,
                                        void *data, size_t n, const char *type)
{
    char etag[96];
    snprintf(etag, sizeof etag, "\"s%llx-%llx-%llx%.24s\"", (unsigned long long)st->st_ino,
             (unsigned long long)st->st_mtim.tv_sec, (unsigned long long)st->st_mtim.tv_nsec, kind);
    const char *inm = header(rq->c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    struct MHD_Response *r;
    unsigned status = MHD_HTTP_OK;
    if (inm && etag_matches(inm, etag)) {
        free(data);
        n = 0;
        r = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
        status = MHD_HTTP_NOT_MODIFIED;
    } else {
        r = held_response(rq->sv, data, n);
    }
    if (!r)
        return MHD_NO;
    common_headers(r, status == MHD_HTTP_OK ? type : NULL);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    /* A scene can be replaced (PUT): revalidate every time. */
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-cache");
    return queue(rq, status, r, n);
}

/* GET /api/scenes/ID: the document, read on the pool. */
static void run_scene_doc(struct vtd_task *t)
{
    struct request *rq = t->user;
    size_t n;
    if (task_over_budget(rq))
        return;
    if (vtd_scene_read(rq->sv->store, rq->scene_id, &rq->t_body, &n, &rq->t_st, NULL) != VT_OK) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
        return;
    }
    rq->t_len = n;
}

static enum MHD_Result answer_scene_doc(struct server *sv, struct request *rq)
{
    (void)sv;
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    char *text = rq->t_body;
    rq->t_body = NULL;
    return send_scene_bytes(rq, &rq->t_st, "j", text, rq->t_len, "application/json");
}

/* GET .../scene.gltf or instances.bin: composed on the pool when this version has not been,
 * then served from ID.d/ as any stored file (ETag, ranges). */
static void run_scene_file(struct vtd_task *t)
{
    struct request *rq = t->user;
    scene_composed(rq, rq->scene_id, &rq->t_st, NULL);
}

static enum MHD_Result serve_scene_file(struct request *rq, int fd, const struct stat *st)
{
    const char *dot = strrchr(rq->t_file, '.');
    const char *type = dot && !strcmp(dot, ".gltf") ? "model/gltf+json" : "application/octet-stream";
    struct file_opts o = {type, "no-cache", NULL, -1, {0}, NULL};
    return serve_fd(rq, fd, st, &o);
}

static enum MHD_Result answer_scene_file(struct server *sv, struct request *rq)
{
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    int fd;
    struct stat st;
    if (vtd_scene_open_file(sv->store, rq->scene_id, rq->t_file, &fd, &st, NULL) != VT_OK) {
        rq->retry_after = 1; /* replaced (or deleted) while it was composed */
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "the scene changed while it was composed; try again");
    }
    return serve_scene_file(rq, fd, &st);
}

/* GET .../primitive/INDEX.gltf|.bin: one instance's primitive (its manifest names INDEX.bin
 * beside it), built on the pool from the stored document and kept in the primitive cache. */
static void run_scene_primitive(struct vtd_task *t)
{
    struct request *rq = t->user;
    char *text;
    size_t n;
    struct stat st;
    /* Not composed yet (or not since a start): composing writes it, if it is the first
     * instance of its primitive; the answer then serves the file. */
    if (!scene_composed(rq, rq->scene_id, &st, NULL))
        return;
    int fd;
    struct stat fst;
    if (vtd_scene_open_file(rq->sv->store, rq->scene_id, rq->t_file, &fd, &fst, NULL) == VT_OK) {
        close(fd);
        rq->t_from_file = true;
        return;
    }
    if (task_over_budget(rq))
        return;
    if (vtd_scene_read(rq->sv->store, rq->scene_id, &text, &n, &st, NULL) != VT_OK) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
        return;
    }
    cJSON *doc = cJSON_ParseWithLength(text, n);
    free(text);
    char msg[600] = "the stored scene is not JSON";
    int index = (int)rq->t_offset;
    struct vt_primitive_mesh *p = doc ? vtd_scene_primitive(doc, index, msg, sizeof msg) : NULL;
    cJSON_Delete(doc);
    if (!p) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "%s", msg);
        return;
    }
    char uri[32];
    snprintf(uri, sizeof uri, "%d.bin", index);
    const char *q = vt_primitive_query(p);
    size_t kn = strlen(q) + 64;
    char *key = malloc(kn);
    if (!key) {
        vt_primitive_destroy(p);
        task_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "nomem", "out of memory");
        return;
    }
    /* Its manifest names INDEX.bin: keyed by that and the mesh's own parameters. */
    snprintf(key, kn, "scene %s %s", uri, q);
    cache_prim_as(rq, p, uri, key, NULL);
    free(key);
}

static enum MHD_Result answer_scene_primitive(struct server *sv, struct request *rq)
{
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    if (rq->t_from_file)
        return answer_scene_file(sv, rq);
    const struct vtd_prim *p = rq->t_prim;
    rq->t_prim = NULL;
    return send_prim(rq, p, rq->t_gltf, "no-cache");
}

static void run_scene_delete(struct vtd_task *t)
{
    struct request *rq = t->user;
    if (vtd_scene_remove(rq->sv->store, rq->scene_id, NULL) != VT_OK) {
        task_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
        return;
    }
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "deleted", rq->scene_id);
    task_json(rq, MHD_HTTP_OK, b);
}

static enum MHD_Result scene_thumbnail(struct server *sv, struct request *rq);

static enum MHD_Result scene_route(struct server *sv, struct request *rq, const char *method,
                                   const char *rest)
{
    char id[VTD_ID_LEN + 1];
    const char *after = split_id(rest, id);
    if (!after)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such scene");
    const char *file = *after ? after + 1 : "";
    if (!*file) {
        if (!strcmp(method, "PUT"))
            return scene_begin(sv, rq, id);
        if (!strcmp(method, "DELETE")) {
            if (!token_ok(sv, rq->c))
                return send_error(rq, MHD_HTTP_UNAUTHORIZED, "token",
                                  "this server needs 'Authorization: Bearer TOKEN' to delete");
            snprintf(rq->scene_id, sizeof rq->scene_id, "%s", id);
            return offload(sv, rq, run_scene_delete, answer_json);
        }
        if (!is_get(method))
            return method_not_allowed(rq, "GET, HEAD, PUT, DELETE");
    } else if (!is_get(method)) {
        return method_not_allowed(rq, "GET, HEAD");
    }
    snprintf(rq->scene_id, sizeof rq->scene_id, "%s", id);
    if (!*file)
        return offload_big(sv, rq, run_scene_doc, answer_scene_doc);
    if (!strcmp(file, "thumbnail.png"))
        return scene_thumbnail(sv, rq);
    int index;
    char ext[8], tail;
    if (sscanf(file, "primitive/%d.%7[a-z]%c", &index, ext, &tail) == 2 && index >= 0 &&
        (!strcmp(ext, "gltf") || !strcmp(ext, "bin"))) {
        rq->t_offset = (size_t)index;
        rq->t_gltf = ext[0] == 'g';
        snprintf(rq->t_file, sizeof rq->t_file, "primitive/%d.%s", index, ext);
        /* Composed already (the first instance of each distinct primitive): a file. */
        int fd;
        struct stat st;
        if (vtd_scene_open_file(sv->store, id, rq->t_file, &fd, &st, NULL) == VT_OK)
            return serve_scene_file(rq, fd, &st);
        return offload_big(sv, rq, run_scene_primitive, answer_scene_primitive);
    }
    if (strcmp(file, "scene.gltf") != 0 && strcmp(file, "instances.bin") != 0)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found",
                          "a scene has scene.gltf and instances.bin");
    snprintf(rq->t_file, sizeof rq->t_file, "%s", file);
    return offload(sv, rq, run_scene_file, answer_scene_file);
}

/* ---- Thumbnails ---------------------------------------------------------------------------- */

static const char *const thumb_params[] = {"w", "h", "yaw", "pitch", "bg"};


/* The viewer's start: 35 degrees round, 25 above, its background (0.93, 0.94, 0.95). */
static const struct thumb_view thumb_default = {512, 512, 35, 25, "edf0f2"};

struct arg_check {
    const char *bad; /* the first parameter that is not one of thumb_params */
};

static enum MHD_Result check_arg(void *cls, enum MHD_ValueKind kind, const char *key,
                                 const char *value)
{
    struct arg_check *a = cls;
    (void)kind;
    (void)value;
    for (size_t i = 0; i < sizeof thumb_params / sizeof *thumb_params; i++)
        if (key && !strcmp(key, thumb_params[i]))
            return MHD_YES;
    a->bad = key ? key : "";
    return MHD_NO;
}

static bool parse_side(const char *s, int *out)
{
    if (!s)
        return true;
    if (!s[0] || strspn(s, "0123456789") != strlen(s) || strlen(s) > 5)
        return false;
    int v = atoi(s);
    if (v < 16 || v > 2048)
        return false;
    *out = v;
    return true;
}

/* Degrees: a finite decimal number, wrapped into [-180, 180) and rounded to 0.01. */
static bool parse_angle(const char *s, double *out)
{
    if (!s)
        return true;
    if (!s[0] || strlen(s) > 32 || strspn(s, "+-.0123456789eE") != strlen(s))
        return false;
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || *end || !isfinite(v) || fabs(v) > 1e9)
        return false;
    v = fmod(v + 180, 360);
    if (v < 0)
        v += 360;
    v = round((v - 180) * 100) / 100;
    *out = v >= 180 ? v - 360 : v;
    return true;
}

/* Parses ?w=&h=&yaw=&pitch=&bg=; on a bad one fills msg and returns false. */
static bool parse_thumb_view(struct MHD_Connection *c, struct thumb_view *v, char *msg,
                             size_t size)
{
    *v = thumb_default;
    struct arg_check a = {NULL};
    MHD_get_connection_values(c, MHD_GET_ARGUMENT_KIND, check_arg, &a);
    if (a.bad) {
        snprintf(msg, size, "unknown parameter '%.40s': a thumbnail takes w, h, yaw, pitch and bg",
                 a.bad);
        return false;
    }
    const char *w = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "w");
    const char *h = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "h");
    if (!parse_side(w, &v->w) || !parse_side(h, &v->h)) {
        snprintf(msg, size, "w and h are whole numbers of pixels from 16 to 2048");
        return false;
    }
    if (w && !h)
        v->h = v->w; /* one side given: a square */
    if (h && !w)
        v->w = v->h;
    if (!parse_angle(MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "yaw"), &v->yaw) ||
        !parse_angle(MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "pitch"), &v->pitch)) {
        snprintf(msg, size, "yaw and pitch are finite numbers of degrees");
        return false;
    }
    const char *bg = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "bg");
    if (bg) {
        if (bg[0] == '#')
            bg++;
        if (strlen(bg) != 6 || strspn(bg, "0123456789abcdefABCDEF") != 6) {
            snprintf(msg, size, "bg is a colour as 6 hex digits, RRGGBB");
            return false;
        }
        for (int i = 0; i < 6; i++)
            v->bg[i] = (char)tolower((unsigned char)bg[i]);
        v->bg[6] = 0;
    }
    return true;
}

/* The cache file's name for a view: WxH-HASH.png, HASH over the renderer's fingerprint and the
 * view, so a new renderer (other shaders, other code) never serves an old image. false when no
 * renderer has started yet. */
static bool thumb_file_name(struct server *sv, const struct thumb_view *v, char *out, size_t size)
{
    char fp[17];
    vtd_thumbs_identity(sv->thumbs, fp, NULL, 0);
    if (!fp[0])
        return false;
    char key[128];
    snprintf(key, sizeof key, "%s|%.2f|%.2f|%s", fp, v->yaw, v->pitch, v->bg);
    uint64_t h = 0xcbf29ce484222325ull;
    for (const char *p = key; *p; p++)
        h = (h ^ (unsigned char)*p) * 0x100000001b3ull;
    snprintf(out, size, "%dx%d-%016llx.png", v->w, v->h, (unsigned long long)h);
    return true;
}

static enum MHD_Result serve_thumb(struct server *sv, struct request *rq, const char *id,
                                   const char *name, bool scene)
{
    int fd;
    struct stat st;
    struct vt_error err;
    if ((scene ? vtd_scene_open_thumb : vtd_store_open_thumb)(sv->store, id, name, &fd, &st,
                                                              &err) != VT_OK)
        return send_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io",
                          "the thumbnail was rendered but cannot be read");
    /* A day: the same URL may be drawn anew by a newer renderer (a new ETag then). A scene's
     * can change with the scene (PUT): revalidated every time, as on a cached hit. */
    struct file_opts o = {"image/png", scene ? "no-cache" : "public, max-age=86400", NULL, -1,
                          {0}, NULL};
    return serve_fd(rq, fd, &st, &o);
}

static void thumb_done(struct vtd_thumb_job *job)
{
    struct thumb *t = job->user;
    if (job->outcome == VTD_THUMB_DONE && !t->scene) {
        char def[64];
        bool have_def = thumb_file_name(t->sv, &thumb_default, def, sizeof def);
        vtd_store_trim_thumbs(t->sv->store, t->id, t->sv->cfg.thumbnail_cache,
                              have_def ? def : NULL, t->name);
    } else if (job->outcome == VTD_THUMB_DONE) {
        /* A scene's go with the scene when it is replaced or deleted; meanwhile each view
         * adds one, so they are trimmed as a model's are (the one just made kept). */
        vtd_scene_trim_thumbs(t->sv->store, t->id, t->sv->cfg.thumbnail_cache, NULL, t->name);
    } else if (job->outcome != VTD_THUMB_DONE && job->outcome != VTD_THUMB_STOPPED) {
        fprintf(stderr, "vitrined: %s=%s thumbnail %s failed: %s\n", t->scene ? "scene" : "model",
                t->id, t->name, job->message);
    }
    if (!t->rq) {
        free(t);
        return;
    }
    struct request *rq = t->rq;
    atomic_store(&t->done, true);
    MHD_resume_connection(rq->c);
}

/* A job for model id's view v into thumbs/name. NULL with errno set when it cannot be made. */
static struct thumb *thumb_job(struct server *sv, const char *id, const char *name,
                               const struct thumb_view *v, struct request *rq, bool scene)
{
    struct thumb *t = calloc(1, sizeof *t);
    if (!t)
        return NULL;
    struct vt_error err;
    if ((scene ? vtd_scene_thumb_paths : vtd_store_thumb_paths)(
            sv->store, id, name, t->job.gltf, sizeof t->job.gltf, t->job.out, sizeof t->job.out,
            &err) != VT_OK) {
        free(t);
        errno = ENOENT;
        return NULL;
    }
    if (scene) /* its URIs go up to the models: within the data directory */
        snprintf(t->job.root, sizeof t->job.root, "%s", vtd_store_root(sv->store));
    t->sv = sv;
    t->rq = rq;
    t->scene = scene;
    snprintf(t->id, sizeof t->id, "%s", id);
    snprintf(t->name, sizeof t->name, "%s", name);
    t->job.width = v->w;
    t->job.height = v->h;
    t->job.yaw = v->yaw;
    t->job.pitch = v->pitch;
    memcpy(t->job.background, v->bg, sizeof t->job.background);
    t->job.background_job = rq == NULL;
    t->job.done = thumb_done;
    t->job.user = t;
    return t;
}

/* Queues the default thumbnail of a model that has none (after an upload, at start). */
static void queue_default_thumb(struct server *sv, const char *id)
{
    char name[64];
    int fd;
    struct stat st;
    if (!sv->thumbs || !thumb_file_name(sv, &thumb_default, name, sizeof name))
        return;
    if (vtd_store_open_thumb(sv->store, id, name, &fd, &st, NULL) == VT_OK) {
        close(fd);
        return;
    }
    struct thumb *t = thumb_job(sv, id, name, &thumb_default, NULL, false);
    if (t && !vtd_thumbs_submit(sv->thumbs, &t->job))
        free(t); /* the queue is full: the first request renders it */
}

/* Queues a request's render and suspends its connection until it is done (thumb_done
 * resumes it); a full queue is 503. */
static enum MHD_Result submit_thumb(struct server *sv, struct request *rq, struct thumb *t)
{
    rq->thumb = t;
    conn_phase(sv, rq, CONN_WORKING);
    MHD_suspend_connection(rq->c);
    if (!vtd_thumbs_submit(sv->thumbs, &t->job)) {
        MHD_resume_connection(rq->c);
        rq->thumb = NULL;
        free(t);
        rq->retry_after = 5;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "busy",
                          "every thumbnail renderer is busy and the queue is full; try again "
                          "shortly");
    }
    return MHD_YES;
}

static enum MHD_Result get_thumbnail(struct server *sv, struct request *rq, const char *id)
{
    struct thumb_view v;
    char msg[160];
    if (!parse_thumb_view(rq->c, &v, msg, sizeof msg))
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_parameter", msg);
    int fd;
    struct stat st;
    char why[512], name[64];
    /* Cached: one open (a model's thumbs/ goes with it when it is deleted). */
    if (sv->thumbs && thumb_file_name(sv, &v, name, sizeof name) &&
        vtd_store_open_thumb(sv->store, id, name, &fd, &st, NULL) == VT_OK) {
        snprintf(rq->note, sizeof rq->note, "thumb=cached");
        struct file_opts o = {"image/png", "public, max-age=86400", NULL, -1, {0}, NULL};
        return serve_fd(rq, fd, &st, &o);
    }
    if (vtd_store_open_file(sv->store, id, "model.gltf", &fd, &st, NULL) != VT_OK)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
    close(fd);
    if (!sv->thumbs)
        return send_error(rq, MHD_HTTP_NOT_IMPLEMENTED, "not_implemented",
                          "this server was built without thumbnails (EGL and OpenGL ES were not "
                          "found when it was built)");
    if (!thumb_file_name(sv, &v, name, sizeof name)) {
        if (!vtd_thumbs_unavailable(sv->thumbs, why, sizeof why))
            snprintf(why, sizeof why, "the thumbnail renderer has not started yet");
        rq->retry_after = 10;
        return send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_unavailable", why);
    }
    struct thumb *t = thumb_job(sv, id, name, &v, rq, false);
    if (!t)
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
    return submit_thumb(sv, rq, t);
}

/* The handler's call after the render: the file, or why there is none. */
static enum MHD_Result thumbnail_answer(struct server *sv, struct request *rq)
{
    struct thumb *t = rq->thumb;
    if (!atomic_load(&t->done))
        return MHD_YES;
    rq->thumb = NULL;
    struct vtd_thumb_job *j = &t->job;
    enum MHD_Result r;
    if (j->outcome == VTD_THUMB_DONE)
        snprintf(rq->note, sizeof rq->note,
                 "thumb=rendered job_ms=%.1f load_ms=%.1f draw_ms=%.1f png_ms=%.1f", j->ms,
                 j->load_ms, j->draw_ms, j->encode_ms);
    else
        snprintf(rq->note, sizeof rq->note, "thumb=failed job_ms=%.0f", j->ms);
    switch (j->outcome) {
    case VTD_THUMB_DONE: r = serve_thumb(sv, rq, t->id, t->name, t->scene); break;
    case VTD_THUMB_FAILED:
        r = send_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "render_failed", j->message);
        break;
    case VTD_THUMB_CRASHED:
        rq->retry_after = 2;
        r = send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_crashed", j->message);
        break;
    case VTD_THUMB_TIMEOUT:
        rq->retry_after = 10;
        r = send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "render_timeout", j->message);
        break;
    case VTD_THUMB_UNAVAILABLE:
        rq->retry_after = 10;
        r = send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_unavailable", j->message);
        break;
    default:
        rq->retry_after = 10;
        r = send_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "stopping",
                       "the server is stopping; try again later");
        break;
    }
    free(t);
    return r;
}

/* GET /api/scenes/ID/thumbnail.png: the scene composed into scenes/ID.d/ (scene.gltf, its
 * instances and primitives, once per version), rendered like a model (its URIs go up to the
 * models, within the data directory), cached in ID.d/thumbs/ until the scene changes and
 * trimmed to thumbnail-cache bytes as a model's are. The scene's background is the default
 * background. The view is read here; the document and its composition on the pool. */
static void run_scene_thumb(struct vtd_task *t)
{
    struct request *rq = t->user;
    struct server *sv = rq->sv;
    cJSON *doc = NULL;
    struct thumb_view *v = &rq->t_view;
    if (!scene_composed(rq, rq->scene_id, &rq->t_st, &doc))
        return;
    const char *bg = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(doc, "background"));
    if (bg && !rq->t_own_bg) {
        if (bg[0] == '#')
            bg++;
        for (int i = 0; i < 6; i++)
            v->bg[i] = (char)tolower((unsigned char)bg[i]);
        v->bg[6] = 0;
    }
    cJSON_Delete(doc);
    char base[64], why[512];
    if (!thumb_file_name(sv, v, base, sizeof base)) {
        if (!vtd_thumbs_unavailable(sv->thumbs, why, sizeof why))
            snprintf(why, sizeof why, "the thumbnail renderer has not started yet");
        rq->retry_after = 10;
        task_error(rq, MHD_HTTP_SERVICE_UNAVAILABLE, "renderer_unavailable", "%s", why);
        return;
    }
    /* The name also carries the scene document's identity: a changed scene, a new image. */
    const struct stat *sst = &rq->t_st;
    snprintf(rq->t_name, sizeof rq->t_name, "%llx-%llx-%.63s", (unsigned long long)sst->st_ino,
             (unsigned long long)sst->st_mtim.tv_nsec ^ (unsigned long long)sst->st_mtim.tv_sec,
             base);
}

static enum MHD_Result answer_scene_thumb(struct server *sv, struct request *rq)
{
    if (rq->t_code[0])
        return send_error(rq, rq->t_status, rq->t_code, rq->t_msg);
    int fd;
    struct stat st;
    if (vtd_scene_open_thumb(sv->store, rq->scene_id, rq->t_name, &fd, &st, NULL) == VT_OK) {
        snprintf(rq->note, sizeof rq->note, "thumb=cached");
        struct file_opts o = {"image/png", "no-cache", NULL, -1, {0}, NULL};
        return serve_fd(rq, fd, &st, &o);
    }
    struct thumb *t = thumb_job(sv, rq->scene_id, rq->t_name, &rq->t_view, rq, true);
    if (!t)
        return send_error(rq, MHD_HTTP_INTERNAL_SERVER_ERROR, "io", "cannot prepare the render");
    return submit_thumb(sv, rq, t);
}

static enum MHD_Result scene_thumbnail(struct server *sv, struct request *rq)
{
    char msg[160];
    if (!parse_thumb_view(rq->c, &rq->t_view, msg, sizeof msg))
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_parameter", msg);
    if (!sv->thumbs)
        return send_error(rq, MHD_HTTP_NOT_IMPLEMENTED, "not_implemented",
                          "this server was built without thumbnails");
    rq->t_own_bg = MHD_lookup_connection_value(rq->c, MHD_GET_ARGUMENT_KIND, "bg") != NULL;
    return offload(sv, rq, run_scene_thumb, answer_scene_thumb);
}

/* name (without a port) is one of server-name's (each may carry a port, ignored). */
static bool server_named(struct server *sv, const char *name, size_t n)
{
    for (const char *p = sv->cfg.server_name; p && *p;) {
        while (*p == ',' || isspace((unsigned char)*p))
            p++;
        size_t m = strcspn(p, ",: \t");
        if (m && m == n && !strncasecmp(p, name, n))
            return true;
        p += strcspn(p, ",");
    }
    return false;
}

/* DNS rebinding: a page of another site whose name now resolves to this server's address sends
 * its own name in Host. Without a token (or with server-name set) Host must be an IP address,
 * localhost or one of server-name, whatever port it names. Requests without Host (HTTP/1.0)
 * come from no browser and pass. */
static bool host_ok(struct server *sv, const char *host)
{
    if (!sv->check_host || !host)
        return true;
    char name[256];
    if (host[0] == '[') {
        const char *end = strchr(host, ']');
        size_t n = end ? (size_t)(end - host - 1) : 0;
        struct in6_addr a6;
        if (!n || n >= sizeof name || (end[1] && end[1] != ':'))
            return false;
        memcpy(name, host + 1, n);
        name[n] = 0;
        return inet_pton(AF_INET6, name, &a6) == 1;
    }
    size_t n = strcspn(host, ":");
    if (!n || n >= sizeof name)
        return false;
    memcpy(name, host, n);
    name[n] = 0;
    struct in_addr a;
    return !strcasecmp(name, "localhost") || inet_pton(AF_INET, name, &a) == 1 ||
           server_named(sv, name, n);
}

/* A write (POST, PUT, DELETE) that a page of another origin sent: a form or a fetch in "no-cors"
 * mode needs no preflight, and with no token nothing else would stop it. Browsers say where a
 * request comes from in Sec-Fetch-Site and Origin; tools send neither and pass. */
static bool cross_site_write(struct server *sv, struct request *rq, const char *method)
{
    if (is_get(method) || !strcmp(method, "OPTIONS"))
        return false;
    const char *site = header(rq->c, "Sec-Fetch-Site");
    if (site && (!strcasecmp(site, "cross-site") || !strcasecmp(site, "same-site")))
        return true;
    const char *origin = header(rq->c, "Origin");
    if (!origin)
        return false;
    const char *at = strstr(origin, "://"), *host = header(rq->c, MHD_HTTP_HEADER_HOST);
    if (!at || !host)
        return true; /* "null" (a sandboxed frame, a file) and the like */
    at += 3;
    if (!strcasecmp(at, host))
        return false;
    size_t n = at[0] == '[' ? strcspn(at, "]") + 1 : strcspn(at, ":");
    return !server_named(sv, at, n);
}

static enum MHD_Result route(struct server *sv, struct request *rq, const char *method,
                             const char *url)
{
    if (rq->bad_uri)
        return send_error(rq, MHD_HTTP_BAD_REQUEST, "bad_request", "NUL byte in the URL");
    if (!host_ok(sv, header(rq->c, MHD_HTTP_HEADER_HOST)))
        return send_error(rq, MHD_HTTP_MISDIRECTED_REQUEST, "bad_host",
                          "this server does not answer to that Host (set server-name to the "
                          "names it is reached by)");
    if (cross_site_write(sv, rq, method))
        return send_error(rq, MHD_HTTP_FORBIDDEN, "cross_site",
                          "a page of another site may not change this server's models or scenes");
    if (!strcmp(url, "/api/models") || !strcmp(url, "/api/models/")) {
        if (!strcmp(method, "POST"))
            return upload_begin(sv, rq);
        if (!is_get(method))
            return method_not_allowed(rq, "GET, HEAD, POST");
        return list_page(sv, rq, run_list_models);
    }
    const char *prefix = "/api/models/";
    if (!strncmp(url, prefix, strlen(prefix))) {
        char id[VTD_ID_LEN + 1];
        const char *slash = split_id(url + strlen(prefix), id);
        if (!slash)
            return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
        if (!*slash || !slash[1]) {
            if (!strcmp(method, "DELETE")) {
                if (!token_ok(sv, rq->c))
                    return send_error(rq, MHD_HTTP_UNAUTHORIZED, "token",
                                      "this server needs 'Authorization: Bearer TOKEN' to delete");
                return delete_model(sv, rq, id);
            }
            if (!is_get(method))
                return method_not_allowed(rq, "GET, HEAD, DELETE");
            return get_model(sv, rq, id);
        }
        if (!is_get(method))
            return method_not_allowed(rq, "GET, HEAD");
        const char *name = slash + 1;
        if (!strncmp(name, "textures/", 9))
            name += 9; /* textures are written beside model.gltf */
        if (!strcmp(slash + 1, "thumbnail.png"))
            return get_thumbnail(sv, rq, id);
        /* The URL arrives percent-decoded and with dot segments kept: the name must be a plain
         * file name, checked by the store, or nothing is opened. */
        if (!vtd_name_valid(name))
            return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such file");
        return serve_model_file(sv, rq, id, name);
    }
    if (!strcmp(url, "/api/scenes") || !strcmp(url, "/api/scenes/")) {
        if (!strcmp(method, "POST"))
            return scene_begin(sv, rq, NULL);
        if (is_get(method))
            return list_page(sv, rq, run_list_scenes);
        return method_not_allowed(rq, "GET, HEAD, POST");
    }
    if (!strncmp(url, "/api/scenes/", 12))
        return scene_route(sv, rq, method, url + 12);
    if (!strcmp(url, "/api/boards") || !strcmp(url, "/api/boards/")) {
        if (strcmp(method, "POST") != 0)
            return method_not_allowed(rq, "POST");
        rq->board = true;
        return scene_begin(sv, rq, NULL);
    }
    if (!strncmp(url, "/api/primitives/", 16)) {
        if (!is_get(method))
            return method_not_allowed(rq, "GET, HEAD");
        return get_primitive(sv, rq, url + 16);
    }
    if (!strncmp(url, "/api/", 5) || !strcmp(url, "/api"))
        return send_error(rq, MHD_HTTP_NOT_FOUND, "not_found", "no such resource");
    if (!is_get(method))
        return method_not_allowed(rq, "GET, HEAD");
    return serve_web(sv, rq, url);
}

static struct conn *conn_of(struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

static enum MHD_Result handle(struct server *sv, struct MHD_Connection *c, const char *url,
                              const char *method, const char *upload_data, size_t *upload_size,
                              struct request *rq);

/* Every call of the handler on a polling thread is timed: one that takes longer than the
 * event-thread budget (VTD_HANDLER_BUDGET_MS) is named in the log, as a bug to move to the
 * pool. */
#define VTD_HANDLER_BUDGET_MS 20.0

static enum MHD_Result on_request(void *cls, struct MHD_Connection *c, const char *url,
                                  const char *method, const char *version, const char *upload_data,
                                  size_t *upload_size, void **con_cls)
{
    struct server *sv = cls;
    (void)version;
    struct request *rq = *con_cls; /* made by log_uri, which sees every request first */
    if (!rq)
        return MHD_NO;
    struct timespec t0, c0, c1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    size_t had = *upload_size;
    enum MHD_Result r = handle(sv, c, url, method, upload_data, upload_size, rq);
    double ms = ms_since(&t0);
    if (ms > VTD_HANDLER_BUDGET_MS) {
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
        double cpu = (double)(c1.tv_sec - c0.tv_sec) * 1e3 + (double)(c1.tv_nsec - c0.tv_nsec) / 1e6;
        fprintf(stderr, "vitrined: req=%lu %s %s: a handler call took %.1f ms on the polling "
                        "thread (%.1f ms of CPU; %zu body bytes)\n",
                rq->id, rq->method, rq->uri, ms, cpu, had);
    }
    return r;
}

static enum MHD_Result handle(struct server *sv, struct MHD_Connection *c, const char *url,
                              const char *method, const char *upload_data, size_t *upload_size,
                              struct request *rq)
{
    if (!rq->seen) {
        rq->seen = true;
        rq->c = c;
        snprintf(rq->method, sizeof rq->method, "%s", method);
        rq->conn = conn_of(c);
        conn_phase(sv, rq, CONN_BODY); /* the header deadline is met; a body may follow */
        if (strcmp(method, "POST") != 0 && strcmp(method, "PUT") != 0)
            return MHD_YES; /* answered on the next call, which keeps the connection alive */
        return route(sv, rq, method, url);
    }
    if (rq->responded) {
        *upload_size = 0; /* answered already: the rest of the body is dropped */
        return MHD_YES;
    }
    if (rq->task_queued)
        return atomic_load(&rq->task_done) ? task_answer(sv, rq) : MHD_YES;
    if (rq->kind != UP_NONE) {
        if (*upload_size) {
            size_t n = *upload_size;
            *upload_size = 0;
            return upload_body(sv, rq, upload_data, n);
        }
        if (!rq->job_queued) {
            conn_phase(sv, rq, CONN_WORKING);
            stop_receiving(sv, rq);
            return upload_finish(sv, rq);
        }
        if (!atomic_load(&rq->job_done))
            return MHD_YES;
        char *reply = rq->reply;
        rq->reply = NULL;
        return send_text_json(rq, rq->reply_status, reply, rq->location, rq->retry_after);
    }
    if (rq->thumb)
        return thumbnail_answer(sv, rq);
    if (rq->scene_body) {
        if (*upload_size) {
            size_t n = *upload_size;
            *upload_size = 0;
            return scene_chunk(rq, upload_data, n);
        }
        return scene_finish(sv, rq);
    }
    if (*upload_size) {
        /* No other endpoint takes a body: discard it, then answer. */
        *upload_size = 0;
        return MHD_YES;
    }
    return route(sv, rq, method, url);
}

static void free_request(struct request *rq)
{
    if (rq->sv) {
        stop_receiving(rq->sv, rq);
        atomic_fetch_sub(&rq->sv->bodies, rq->body_cap);
    }
    free(rq->t_body);
    vtd_primcache_release((void *)rq->t_prim);
    for (size_t i = 0; i < rq->nargs; i++) {
        free(rq->args[i][0]);
        free(rq->args[i][1]);
    }
    if (rq->pp)
        MHD_destroy_post_processor(rq->pp);
    if (rq->out >= 0)
        close(rq->out);
    if (rq->original >= 0)
        close(rq->original);
    vtd_stage_abort(rq->stage); /* an upload cut short leaves nothing */
    for (size_t i = 0; i < rq->nfiles; i++)
        free(rq->files[i].name);
    free(rq->files);
    free(rq->part_name);
    free(rq->reply);
    free(rq->body);
    /* A connection is not closed while suspended: a thumbnail here has been rendered. */
    if (rq->thumb && atomic_load(&rq->thumb->done))
        free(rq->thumb);
    free(rq);
}

static void on_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    struct server *sv = cls;
    struct request *rq = *con_cls;
    if (!rq)
        return;
    struct conn *cn = conn_of(c);
    if (cn) {
        pthread_mutex_lock(&sv->conns_lock);
        cn->phase = CONN_HEADERS; /* the next request's headers are due from now */
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        pthread_mutex_unlock(&sv->conns_lock);
    }
    /* One line per request: what, the answer, how long. */
    if (!sv->cfg.quiet || toe != MHD_REQUEST_TERMINATED_COMPLETED_OK || rq->status >= 500)
        fprintf(stderr,
                "req=%lu from=%s method=%s path=\"%s\" status=%u bytes=%llu ms=%.1f%s%s%s\n",
                rq->id, rq->from, rq->method[0] ? rq->method : "-", rq->uri, rq->status,
                (unsigned long long)rq->bytes, ms_since(&rq->start),
                toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " aborted=1",
                rq->note[0] ? " " : "", rq->note);
    free_request(rq);
    *con_cls = NULL;
}

/* Called with the raw URI before anything else: starts the request's record (its return value
 * is the handler's *con_cls). */
static void *log_uri(void *cls, const char *uri, struct MHD_Connection *c)
{
    struct server *sv = cls;
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    char addr[64] = "?";
    if (ci && ci->client_addr && ci->client_addr->sa_family == AF_INET)
        inet_ntop(AF_INET, &((const struct sockaddr_in *)ci->client_addr)->sin_addr, addr,
                  sizeof addr);
    struct request *rq = calloc(1, sizeof *rq);
    if (!rq)
        return NULL;
    rq->sv = sv;
    rq->out = rq->original = -1;
    rq->id = atomic_fetch_add(&sv->next_request, 1) + 1;
    clock_gettime(CLOCK_MONOTONIC, &rq->start);
    rq->bad_uri = strstr(uri, "%00") != NULL;
    snprintf(rq->uri, sizeof rq->uri, "%s", uri);
    for (char *q = rq->uri; *q; q++)
        *q = (*q < 0x20 || *q == '"' || *q == 0x7f) ? '?' : *q; /* one log line, whatever it is */
    snprintf(rq->from, sizeof rq->from, "%s", addr);
    return rq;
}

/* ---- Connections and the header deadline -------------------------------------------------- */

static void on_connection(void *cls, struct MHD_Connection *c, void **socket_context,
                          enum MHD_ConnectionNotificationCode code)
{
    struct server *sv = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        struct conn *cn = calloc(1, sizeof *cn);
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
        if (!cn)
            return;
        cn->fd = ci ? ci->connect_fd : -1;
        cn->phase = CONN_HEADERS;
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        pthread_mutex_lock(&sv->conns_lock);
        cn->next = sv->conns;
        if (sv->conns)
            sv->conns->prev = cn;
        sv->conns = cn;
        pthread_mutex_unlock(&sv->conns_lock);
        *socket_context = cn;
    } else if (*socket_context) {
        /* Called before libmicrohttpd closes the socket: once unlinked here, the sweeper can
         * no longer touch this descriptor. */
        struct conn *cn = *socket_context;
        pthread_mutex_lock(&sv->conns_lock);
        if (cn->prev)
            cn->prev->next = cn->next;
        else
            sv->conns = cn->next;
        if (cn->next)
            cn->next->prev = cn->prev;
        pthread_mutex_unlock(&sv->conns_lock);
        free(cn);
        *socket_context = NULL;
    }
}

/* The request moves its connection to another phase: the sweeper's clock starts again. */
static void conn_phase(struct server *sv, struct request *rq, enum conn_phase phase)
{
    struct conn *cn = rq->conn;
    if (!cn)
        return;
    pthread_mutex_lock(&sv->conns_lock);
    if (cn->phase != phase) {
        cn->phase = phase;
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        cn->base = UINT64_MAX;
    }
    pthread_mutex_unlock(&sv->conns_lock);
}

/* The kernel's count of bytes this connection received (a body arriving) or had acknowledged
 * by the client (a response leaving): what a slow client cannot fake without moving them. */
static bool conn_bytes(int fd, enum conn_phase phase, uint64_t *out)
{
    struct tcp_info ti;
    socklen_t n = sizeof ti;
    memset(&ti, 0, sizeof ti);
    if (getsockopt(fd, IPPROTO_TCP, TCP_INFO, &ti, &n) != 0 ||
        n < offsetof(struct tcp_info, tcpi_bytes_received) + sizeof ti.tcpi_bytes_received)
        return false;
    *out = phase == CONN_BODY ? ti.tcpi_bytes_received : ti.tcpi_bytes_acked;
    return true;
}

/* libmicrohttpd's timeout is one of inactivity: a client that sends a header byte a second, or
 * reads a response a byte a second, is never dropped, and a few addresses could hold every
 * connection. Once a second: shut down connections whose request headers are overdue (idle
 * keep-alive ones included), and those whose body or response moved fewer than min-rate bytes
 * a second over the last min-rate-seconds; the polling thread then sees the socket close. */
static void *sweeper(void *arg)
{
    struct server *sv = arg;
    const struct vtd_config *cfg = &sv->cfg;
    while (!atomic_load(&sv->stopping)) {
        struct timespec one = {1, 0};
        nanosleep(&one, NULL);
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        unsigned late = 0, slow = 0;
        pthread_mutex_lock(&sv->conns_lock);
        for (struct conn *cn = sv->conns; cn; cn = cn->next) {
            if (cn->fd < 0)
                continue;
            double age = (double)(now.tv_sec - cn->since.tv_sec) +
                         (double)(now.tv_nsec - cn->since.tv_nsec) / 1e9;
            bool drop = false;
            uint64_t bytes;
            if (cn->phase == CONN_HEADERS) {
                drop = age > cfg->header_timeout;
                late += drop;
            } else if ((cn->phase == CONN_BODY || cn->phase == CONN_SENDING) && cfg->min_rate &&
                       conn_bytes(cn->fd, cn->phase, &bytes)) {
                if (cn->base == UINT64_MAX) {
                    cn->base = bytes;
                    cn->since = now;
                } else if (age >= cfg->min_rate_seconds) {
                    drop = bytes - cn->base < cfg->min_rate * cfg->min_rate_seconds;
                    slow += drop;
                    cn->base = bytes;
                    cn->since = now;
                }
            }
            if (drop) {
                shutdown(cn->fd, SHUT_RDWR);
                cn->fd = -1;
            }
        }
        pthread_mutex_unlock(&sv->conns_lock);
        if (late && !cfg->quiet)
            fprintf(stderr,
                    "vitrined: closed %u connection(s) that sent no complete request "
                    "headers in %u s\n",
                    late, cfg->header_timeout);
        if (slow && !cfg->quiet)
            fprintf(stderr,
                    "vitrined: closed %u connection(s) whose body or response moved less than "
                    "%llu bytes a second over %u s (min-rate)\n",
                    slow, (unsigned long long)cfg->min_rate, cfg->min_rate_seconds);
    }
    return NULL;
}

static void mhd_error(void *cls, const char *fmt, va_list ap) __attribute__((format(printf, 2, 0)));

static void mhd_error(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    fputs("libmicrohttpd: ", stderr);
    vfprintf(stderr, fmt, ap);
}

/* ---- Start-up ----------------------------------------------------------------------------- */

static char *beside_self(const char *name)
{
    char exe[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0)
        return NULL;
    exe[n] = 0;
    char *dir = dirname(exe);
    size_t len = strlen(dir) + strlen(name) + 2;
    char *p = malloc(len);
    if (p)
        snprintf(p, len, "%s/%s", dir, name);
    return p;
}

static void seed_done(struct vtd_job *job)
{
    (void)job;
}

/* Publishes the seed OBJ (with the files beside it) when the store holds no model. */
static bool seed_store(struct server *sv)
{
    const char *obj = sv->cfg.seed;
    char *d1 = strdup(obj), *b1 = strdup(obj);
    if (!d1 || !b1) {
        free(d1);
        free(b1);
        return false;
    }
    const char *dir = dirname(d1), *base = basename(b1);
    struct request rq;
    memset(&rq, 0, sizeof rq);
    rq.sv = sv;
    rq.out = rq.original = -1;
    struct vt_error err;
    bool ok = vtd_stage_begin(sv->store, &rq.stage, &err) == VT_OK &&
              (rq.original = vtd_stage_subdir(rq.stage, "original")) >= 0;
    DIR *dd = ok ? opendir(dir) : NULL;
    struct dirent *e;
    while (ok && dd && (e = readdir(dd))) {
        if (e->d_name[0] == '.')
            continue;
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        FILE *f = fopen(path, "re");
        struct stat st;
        if (!f || fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
            if (f)
                fclose(f);
            continue;
        }
        ok = upload_open(&rq, e->d_name);
        char buf[65536];
        size_t n;
        while (ok && (n = fread(buf, 1, sizeof buf, f)) > 0)
            ok = upload_write(&rq, buf, n);
        fclose(f);
    }
    if (dd)
        closedir(dd);
    if (rq.out >= 0)
        close(rq.out);
    rq.out = -1;
    ok = ok && dd && write_upload_record(&rq, "seed", NULL, base);
    if (ok) {
        rq.job.stage = vtd_stage_path(rq.stage);
        rq.job.done = seed_done;
        vtd_jobs_run_now(sv->jobs, &rq.job);
        char id[VTD_ID_LEN + 1];
        snprintf(id, sizeof id, "%s", vtd_stage_id(rq.stage));
        cJSON *meta = NULL;
        ok = rq.job.outcome == VTD_JOB_CONVERTED &&
             publish_stage(sv, rq.stage, &meta, 0) == PUBLISHED;
        if (rq.job.outcome == VTD_JOB_CONVERTED)
            rq.stage = NULL; /* publish_stage took it */
        if (ok)
            fprintf(stderr, "vitrined: the store was empty: published %s as model %s\n", obj, id);
        cJSON_Delete(meta);
    }
    if (!ok)
        fprintf(stderr, "vitrined: cannot publish the seed model %s\n", obj);
    if (rq.original >= 0)
        close(rq.original);
    vtd_stage_abort(rq.stage);
    for (size_t i = 0; i < rq.nfiles; i++)
        free(rq.files[i].name);
    free(rq.files);
    free(d1);
    free(b1);
    return ok;
}

/* Mesa keeps compiled shaders on disk, by default in ~/.cache: in the store instead, the one
 * place vitrined writes (the systemd unit allows no other). Before any thread starts: setenv
 * is not safe beside them. The renderers inherit it. */
static void mesa_cache_in_store(const struct vtd_config *cfg)
{
#ifdef VTD_HAVE_THUMBNAILS
    if (getenv("MESA_SHADER_CACHE_DIR") || getenv("MESA_SHADER_CACHE_DISABLE"))
        return;
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%s/cache", cfg->data);
    if ((mkdir(dir, 0750) == 0 || errno == EEXIST) &&
        (size_t)snprintf(dir, sizeof dir, "%s/cache/mesa", cfg->data) < sizeof dir)
        setenv("MESA_SHADER_CACHE_DIR", dir, 0);
#else
    (void)cfg;
#endif
}

#ifdef VTD_HAVE_THUMBNAILS
/* The first renderer is ready (on its thread): the default thumbnail of every model that has
 * none is queued. */
static void thumbnails_ready(void *user)
{
    struct server *sv = user;
    char **ids;
    size_t n;
    if (vtd_store_list(sv->store, &ids, &n, NULL) != VT_OK)
        return;
    for (size_t i = 0; i < n; i++) {
        queue_default_thumb(sv, ids[i]);
        free(ids[i]);
    }
    free(ids);
}
#endif

/* Starts the thumbnail renderers (where this build has them); once the first is ready, the
 * default thumbnail of every model that has none is queued. */
static void start_thumbnails(struct server *sv)
{
#ifdef VTD_HAVE_THUMBNAILS
    const struct vtd_config *cfg = &sv->cfg;
    struct vtd_thumbs_config tc = {
        .renderer = cfg->renderer,
        .data = cfg->data,
        .renderers = cfg->thumbnail_renderers,
        .queue = cfg->thumbnail_queue,
        .timeout_seconds = cfg->thumbnail_timeout,
        .memory = cfg->thumbnail_memory,
        .cache_bytes = cfg->thumbnail_models,
    };
    tc.on_ready = thumbnails_ready;
    tc.user = sv;
    tc.publish = &sv->thumbs; /* before the first renderer can be ready: on_ready reads it */
    struct vtd_thumbs *t = cfg->renderer ? vtd_thumbs_start(&tc) : NULL;
    if (!t) {
        fprintf(stderr, "vitrined: thumbnails are off: cannot start the renderer threads\n");
        return;
    }
    char fp[17], desc[256], why[512];
    vtd_thumbs_identity(t, fp, desc, sizeof desc);
    if (fp[0])
        fprintf(stderr, "vitrined: thumbnails by %s (%u renderer%s)\n", desc,
                cfg->thumbnail_renderers, cfg->thumbnail_renderers == 1 ? "" : "s");
    else if (vtd_thumbs_unavailable(t, why, sizeof why))
        fprintf(stderr, "vitrined: warning: thumbnails answer 503 for now: %s\n", why);
    else
        fprintf(stderr, "vitrined: the thumbnail renderer is slow to start; thumbnails answer "
                        "503 until it is ready\n");
#else
    (void)sv;
    fprintf(stderr, "vitrined: this build has no thumbnails (no EGL/OpenGL ES when it was "
                    "built): they answer 501\n");
#endif
}

static bool parse_listen(const char *arg, struct sockaddr_in *sa, char *host, size_t hostn)
{
    const char *colon = strrchr(arg, ':');
    char *end = NULL;
    long port = colon ? strtol(colon + 1, &end, 10) : -1;
    if (!colon || (size_t)(colon - arg) >= hostn || !end || *end || port < 0 || port > 65535 ||
        end == colon + 1)
        return false;
    memcpy(host, arg, (size_t)(colon - arg));
    host[colon - arg] = 0;
    memset(sa, 0, sizeof *sa);
    sa->sin_family = AF_INET;
    sa->sin_port = htons((uint16_t)port);
    return inet_pton(AF_INET, host, &sa->sin_addr) == 1;
}

/* The fuzz harness (tests/fuzz/fuzz_http.c) builds this file with VTD_MAIN=vtd_main and runs
 * the whole daemon in a thread of its own process. */
#ifndef VTD_MAIN
#define VTD_MAIN main
#endif
int VTD_MAIN(int argc, char **argv);
int VTD_MAIN(int argc, char **argv)
{
    struct server sv;
    memset(&sv, 0, sizeof sv);
    sv.web = sv.shaders = -1;
    int rc = vtd_config_load(&sv.cfg, argc, argv);
    if (rc) {
        vtd_config_free(&sv.cfg);
        return rc == 1 ? 0 : 2;
    }
    struct vtd_config *cfg = &sv.cfg;
    char host[64];
    struct sockaddr_in sa;
    if (!parse_listen(cfg->listen, &sa, host, sizeof host)) {
        fprintf(stderr, "vitrined: listen takes HOST:PORT with an IPv4 address, got '%s'\n",
                cfg->listen);
        vtd_config_free(cfg);
        return 2;
    }
    bool loopback = (ntohl(sa.sin_addr.s_addr) >> 24) == 127;
    if (!loopback && !cfg->token && !cfg->allow_no_token) {
        fprintf(stderr,
                "vitrined: refusing to listen on %s without a token: anyone who can reach it "
                "could upload and delete models. Set --token (or VITRINED_TOKEN), or pass "
                "--allow-no-token if that is what you want.\n",
                host);
        vtd_config_free(cfg);
        return 2;
    }
    if (!cfg->worker)
        cfg->worker = beside_self("vitrined-worker");
    if (cfg->worker && access(cfg->worker, X_OK) != 0) {
        char *installed = strdup(VTD_LIBEXECDIR "/vitrined-worker");
        if (installed && access(installed, X_OK) == 0) {
            free(cfg->worker);
            cfg->worker = installed;
        } else {
            free(installed);
        }
    }
    if (!cfg->worker || access(cfg->worker, X_OK) != 0) {
        fprintf(stderr, "vitrined: cannot find the converter vitrined-worker (%s); set --worker\n",
                cfg->worker ? cfg->worker : "?");
        vtd_config_free(cfg);
        return 1;
    }
#ifdef VTD_HAVE_THUMBNAILS
    if (!cfg->renderer) {
        cfg->renderer = beside_self("vitrined-render");
        if (!cfg->renderer || access(cfg->renderer, X_OK) != 0) {
            free(cfg->renderer);
            cfg->renderer = strdup(VTD_LIBEXECDIR "/vitrined-render");
        }
    }
#endif
    if (!cfg->web) {
        char *beside = beside_self("../share/vitrine/web");
        const char *cands[] = {beside, VTD_WEB_INSTALLED, VTD_WEB_SOURCE};
        for (size_t i = 0; i < 3 && !cfg->web; i++) {
            struct stat st;
            if (cands[i] && *cands[i] && stat(cands[i], &st) == 0 && S_ISDIR(st.st_mode))
                cfg->web = strdup(cands[i]);
        }
        free(beside);
    }
    if (cfg->web) {
        sv.web = open(cfg->web, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        if (sv.web < 0)
            fprintf(stderr, "vitrined: cannot open the viewer's files %s: %s\n", cfg->web,
                    strerror(errno));
        /* The shaders live beside web/ (in the source tree and under share/vitrine alike). */
        sv.shaders =
            sv.web >= 0 ? openat(sv.web, "../shaders", O_RDONLY | O_DIRECTORY | O_CLOEXEC) : -1;
    }

    struct vt_error err;
    if (vtd_store_open(&sv.store, cfg->data, &err) != VT_OK) {
        fprintf(stderr, "vitrined: %s: %s\n", err.file, err.message);
        vtd_config_free(cfg);
        return 1;
    }
    sv.catalog = vtd_catalog_load(sv.store);
    /* Can a converter read beyond its upload? Ask one to try the store itself. */
    char tmpdir[PATH_MAX];
    snprintf(tmpdir, sizeof tmpdir, "%s/tmp", cfg->data);
    int probe = vtd_jobs_probe(cfg->worker, tmpdir, cfg->data);
    if (probe == 0)
        fprintf(stderr, "vitrined: converters are confined by Landlock to their upload's "
                        "directory\n");
    else if (probe == 3)
        fprintf(stderr, "vitrined: this kernel has no Landlock: converters are held by their "
                        "resource limits only\n");
    else
        fprintf(stderr,
                "vitrined: warning: the converter's sandbox check failed (%d): "
                "converters may read what this user can\n",
                probe);
    /* Signals are taken by sigwait below, in this thread only; threads inherit the mask. */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);
    signal(SIGPIPE, SIG_IGN);
    pthread_mutex_init(&sv.conns_lock, NULL);
    struct vtd_jobs_config jc = {
        .worker = cfg->worker,
        .workers = cfg->workers,
        .queue = cfg->queue,
        .threads = cfg->threads,
        .cpu_seconds = cfg->convert_cpu,
        .timeout_seconds = cfg->convert_timeout,
        .max_files = cfg->max_files,
        .memory = cfg->convert_memory,
        .max_inflated = cfg->max_inflated,
        .fsize = cfg->max_inflated * 4 + (256ull << 20),
    };
    mesa_cache_in_store(cfg);
    sv.jobs = sv.catalog ? vtd_jobs_start(&jc) : NULL;
    if (!sv.jobs) {
        fprintf(stderr, "vitrined: cannot start: %s\n", strerror(errno));
        vtd_catalog_free(sv.catalog);
        vtd_store_close(sv.store);
        vtd_config_free(cfg);
        return 1;
    }
    if (cfg->seed && vtd_catalog_count(sv.catalog) == 0)
        seed_store(&sv);
    start_thumbnails(&sv);

    sv.maps = cfg->map_cache ? vtd_mapcache_new(cfg->map_cache, MAP_MAX_FILE) : NULL;
    sv.prims = vtd_primcache_new(cfg->primitive_cache, &sv.held);
    sv.pool = vtd_offload_start(cfg->http_workers, cfg->http_queue);
    sv.check_host = !cfg->token || (cfg->server_name && *cfg->server_name);
    if (!sv.prims || !sv.pool) {
        fprintf(stderr, "vitrined: cannot start the request workers: %s\n", strerror(errno));
        return 1;
    }
    unsigned http_threads = cfg->http_threads;
    if (!http_threads) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        http_threads = n < 1 ? 1 : n > 8 ? 8 : (unsigned)n;
    }
    /* The logger first, so that libmicrohttpd's messages from the other options reach it.
     * Each polling thread runs its own epoll loop over its share of the connections. */
    sv.daemon = MHD_start_daemon(
        MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_TURBO | MHD_USE_ERROR_LOG |
            MHD_ALLOW_SUSPEND_RESUME,
        0, NULL, NULL, on_request, &sv, MHD_OPTION_EXTERNAL_LOGGER, mhd_error, NULL,
        MHD_OPTION_THREAD_POOL_SIZE, http_threads, MHD_OPTION_SOCK_ADDR, (struct sockaddr *)&sa,
        MHD_OPTION_CONNECTION_LIMIT, cfg->max_connections, MHD_OPTION_PER_IP_CONNECTION_LIMIT,
        cfg->max_per_ip, MHD_OPTION_CONNECTION_TIMEOUT, cfg->idle_timeout,
        MHD_OPTION_NOTIFY_COMPLETED, on_completed, &sv, MHD_OPTION_NOTIFY_CONNECTION, on_connection,
        &sv, MHD_OPTION_URI_LOG_CALLBACK, log_uri, &sv, MHD_OPTION_LISTEN_BACKLOG_SIZE, 1024u,
        MHD_OPTION_END);
    pthread_t sweep;
    bool sweeping = sv.daemon && pthread_create(&sweep, NULL, sweeper, &sv) == 0;
    if (!sv.daemon || !sweeping) {
        fprintf(stderr, "vitrined: cannot listen on %s: %s\n", cfg->listen, strerror(errno));
        vtd_offload_stop(sv.pool);
        if (sv.daemon)
            MHD_stop_daemon(sv.daemon);
        vtd_primcache_free(sv.prims);
        vtd_mapcache_free(sv.maps);
        vtd_jobs_stop(sv.jobs);
        vtd_thumbs_stop(sv.thumbs);
        vtd_thumbs_free(sv.thumbs);
        vtd_catalog_free(sv.catalog);
        vtd_store_close(sv.store);
        vtd_config_free(cfg);
        return 1;
    }
    const union MHD_DaemonInfo *info = MHD_get_daemon_info(sv.daemon, MHD_DAEMON_INFO_BIND_PORT);
    unsigned port = info ? (unsigned)info->port : (unsigned)ntohs(sa.sin_port);
    fprintf(stderr, "vitrined: %zu model(s) in %s; viewer files from %s; %u converter(s)\n",
            vtd_catalog_count(sv.catalog), cfg->data, cfg->web ? cfg->web : "(none)", cfg->workers);
    printf("vitrined: serving %s on http://%s:%u/\n", cfg->data, host, port);
    fflush(stdout);

    int sig = 0;
    sigwait(&sigs, &sig);
    fprintf(stderr, "vitrined: signal %d, stopping\n", sig);
    /* Stop accepting, end the conversions in flight (their uploads answer 503 and leave
     * nothing), then close every connection. */
    atomic_store(&sv.stopping, true);
    MHD_socket lfd = MHD_quiesce_daemon(sv.daemon);
    vtd_jobs_stop(sv.jobs);
    vtd_thumbs_stop(sv.thumbs); /* requests waiting for a thumbnail answer 503 */
    vtd_offload_stop(sv.pool);  /* tasks not started answer 503; running ones finish */
    pthread_join(sweep, NULL);
    MHD_stop_daemon(sv.daemon);
    vtd_primcache_free(sv.prims);
    vtd_thumbs_free(sv.thumbs); /* no request can reach it now */
    if (lfd != MHD_INVALID_SOCKET)
        close(lfd);
    vtd_mapcache_free(sv.maps);
    vtd_catalog_free(sv.catalog);
    vtd_store_close(sv.store);
    if (sv.web >= 0)
        close(sv.web);
    if (sv.shaders >= 0)
        close(sv.shaders);
    pthread_mutex_destroy(&sv.conns_lock);
    vtd_config_free(cfg);
    return 0;
}
