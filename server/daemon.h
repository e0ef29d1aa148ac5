/* vitrined's HTTP layer, shared by its modules: the server, a request and its life, the route
 * table, and the helpers every handler answers with.
 *
 * A request's life (routes.c): libmicrohttpd calls the handler once with the headers, then
 * with each piece of the body, then once more at the body's end. The first call of a POST or
 * PUT, the second of any other method, matches the route table; the route's method entry may
 * refuse at once (a 4xx without reading the body), take the body (body, then finish), or start
 * work elsewhere and set rq->wait: the connection is suspended until that work resumes it,
 * and each later call goes to wait until it has answered. Handlers never block the polling
 * thread: anything slow goes to the pool (vtd_run_on_pool), a converter (upload.c) or a
 * renderer (api_thumbs.c). A handler's own state lives in rq->ctx, freed by rq->ctx_free.
 *
 * Which file holds what: http.c (responses, files, errors, pool tasks), routes.c (the table and
 * the handler libmicrohttpd calls), conns.c (connections' deadlines), api_models.c, upload.c,
 * api_scenes.c, api_prims.c, api_thumbs.c, web.c (the viewer's files), vitrined.c (start-up). */
#ifndef VITRINE_SERVER_DAEMON_H
#define VITRINE_SERVER_DAEMON_H

#include "config.h"
#include "offload.h"
#include "store.h"

#include <cjson/cJSON.h>
#include <microhttpd.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <sys/stat.h>
#include <time.h>

/* Files larger than this go by sendfile, not from the map cache (see mapcache.h). */
#define VTD_MAP_MAX_FILE (2u << 20)

/* Where a connection is, for the sweeper's deadlines: the headers of its next request are due
 * within header-timeout; a body arriving or a response leaving must move min-rate bytes a
 * second (measured by the kernel: TCP_INFO's bytes received and bytes acknowledged); while the
 * server works for it (conversion, render, compose) nothing is due. */
enum vtd_conn_phase { VTD_CONN_HEADERS, VTD_CONN_BODY, VTD_CONN_WORKING, VTD_CONN_SENDING };

/* A connection, tracked to enforce those deadlines (conns.c). */
struct vtd_conn {
    int fd;
    enum vtd_conn_phase phase;
    struct timespec since; /* when the phase (or the rate's window) began */
    uint64_t base;         /* the kernel's byte count then; UINT64_MAX: not read yet */
    struct vtd_conn *prev, *next;
};

struct vtd_server {
    struct vtd_config cfg;
    struct vtd_store *store;
    struct vtd_catalog *catalog;
    struct vtd_jobs *jobs;
    struct vtd_mapcache *maps; /* NULL: every file goes by sendfile */
    struct vtd_thumbs *thumbs; /* NULL: this build (or start) has no thumbnails */
    struct vtd_offload *pool;  /* heavy work of requests, off the polling threads */
    struct vtd_primcache *prims;
    atomic_ullong held;    /* bytes of response bodies built in memory and not yet sent */
    atomic_ullong bodies;  /* bytes of request bodies (scenes, boards) held in memory */
    atomic_uint receiving; /* uploads whose bodies are arriving */
    bool check_host;       /* Host must name this server (no token, or server-name set) */
    struct MHD_Daemon *daemon;
    int web;            /* directory fd of the viewer's files, or -1 */
    int shaders;        /* directory fd of the GLSL shaders (beside web/), or -1 */
    char *module_links; /* vitrine.js's modules as Link preloads (vtd_web_module_links) */
    atomic_ulong next_request;
    pthread_mutex_t conns_lock;
    struct vtd_conn *conns;
    atomic_bool stopping;
};

/* ---- Errors: the one table from a failure to its answer (http.c) ------------------------- */

enum vtd_err {
    VTD_E_NONE,
    VTD_E_BAD_REQUEST,
    VTD_E_BAD_PARAMETER,
    VTD_E_BAD_UPLOAD,
    VTD_E_BAD_FILENAME,
    VTD_E_BAD_SCENE,
    VTD_E_BAD_BOARD,
    VTD_E_PARSE,
    VTD_E_INVALID,      /* 400 */
    VTD_E_TOKEN,        /* 401 */
    VTD_E_CROSS_SITE,   /* 403 */
    VTD_E_NOT_FOUND,    /* 404 */
    VTD_E_METHOD,       /* 405 */
    VTD_E_SCENE_BROKEN, /* 409 */
    VTD_E_TOO_LARGE,    /* 413 */
    VTD_E_UNSUPPORTED,  /* 415 */
    VTD_E_RANGE,        /* 416 */
    VTD_E_BAD_HOST,     /* 421 */
    VTD_E_LIMIT,
    VTD_E_EMPTY,
    VTD_E_NO_OBJ,
    VTD_E_NOMEM,
    VTD_E_CPU_LIMIT,
    VTD_E_CONVERTER_CRASHED, /* 422 */
    VTD_E_INTERNAL,
    VTD_E_IO,
    VTD_E_STORE,
    VTD_E_CONVERTER,
    VTD_E_RENDER_FAILED,   /* 500 */
    VTD_E_NOT_IMPLEMENTED, /* 501 */
    VTD_E_BUSY,
    VTD_E_STOPPING,
    VTD_E_TIMEOUT,
    VTD_E_RENDER_TIMEOUT,
    VTD_E_RENDERER_CRASHED,
    VTD_E_RENDERER_UNAVAILABLE, /* 503 */
    VTD_E_DISK_FULL,            /* 507 */
    VTD_E_COUNT
};

/* An error's status and its code in the body ({"error": code, "message": ...}); logged says
 * whether the request's log line is written even with quiet (the server's own failures). */
struct vtd_err_info {
    unsigned status;
    const char *code;
    bool logged;
};
const struct vtd_err_info *vtd_err_info(enum vtd_err e);
/* The error a code names (a converter's error.json says one), VTD_E_INTERNAL when none. */
enum vtd_err vtd_err_of_code(const char *code);

/* ---- A request ----------------------------------------------------------------------------- */

struct vtd_request;
struct vtd_route_method;

/* A thumbnail's view: size, angles, background (RRGGBB). */
struct vtd_thumb_view {
    int w, h;
    double yaw, pitch;
    char bg[7];
};

struct vtd_request {
    unsigned long id;
    struct timespec start;
    struct vtd_server *sv;
    struct MHD_Connection *c;
    struct vtd_conn *conn;
    const struct vtd_route_method *route; /* the matched entry: its body and finish handlers */
    bool seen;                            /* the handler has had its first call */
    bool bad_uri;   /* the raw URI holds an encoded NUL, which decoding would cut it at */
    bool responded; /* a response is queued */
    bool body_done; /* the route's finish has run */
    unsigned status;
    uint64_t bytes;
    char method[16];
    char uri[256];    /* as sent, shortened, for the log */
    char from[64];    /* client address */
    char note[96];    /* for the log: what happened */
    enum vtd_err err; /* the error answered, if any (for the log's level) */
    char location[96];
    unsigned retry_after;
    char target[VTD_ID_LEN + 1]; /* the model or scene the request names (PUT: the one replaced) */

    /* While the request waits for work elsewhere (a task, a conversion, a render): called on
     * each handler call until it has answered; it clears itself first. */
    enum MHD_Result (*wait)(struct vtd_request *rq);
    /* A handler's own state (an upload, a scene's body, a render), freed with the request. */
    void *ctx;
    void (*ctx_free)(struct vtd_request *rq);

    /* Heavy work done off the polling thread (vtd_run_on_pool): run there, answer here. */
    struct vtd_task task;
    enum MHD_Result (*answer)(struct vtd_server *sv, struct vtd_request *rq);
    atomic_bool task_done;
    /* What the task left for its answer. */
    enum vtd_err t_err;
    unsigned t_status; /* of the JSON body, when there is no error */
    char t_msg[600];
    char *t_body; /* JSON text, or a scene document's bytes */
    size_t t_len;
    const struct vtd_prim *t_prim; /* a built primitive (referenced) */
    bool t_gltf;                   /* its manifest, not its buffer */
    bool t_own_bg;                 /* a scene thumbnail's request names its background */
    bool t_from_file;              /* a scene's primitive: composed into t_file, serve that */
    char t_file[48];               /* a scene's composed file to serve (ID.d/...) */
    struct stat t_st;              /* the scene document's, for ETags */
    struct vtd_thumb_view t_view;  /* a scene thumbnail's view */
    char t_name[112];              /* ... and its cache file's name */
    size_t t_offset, t_limit;      /* a list's page */
    char *args[16][2];             /* the query's arguments, copied for the task */
    size_t nargs;
};

/* ---- The route table (routes.c) ------------------------------------------------------------ */

/* What a path's pattern matched: the id in "{id}" and what "*" stood for, in the whole path. */
struct vtd_path {
    const char *url;
    char id[VTD_ID_LEN + 1];
    const char *rest;
};

/* One method of a route. begin runs once the headers are in (a request with a body: before
 * it); with body set the body is passed to body piece by piece and finish runs at its end. */
struct vtd_route_method {
    const char *method; /* "GET" answers HEAD too */
    enum MHD_Result (*begin)(struct vtd_request *rq, const struct vtd_path *p);
    enum MHD_Result (*body)(struct vtd_request *rq, const char *data, size_t n);
    enum MHD_Result (*finish)(struct vtd_request *rq);
    const char *token_for; /* needs the token when set: "to delete", said when it is missing */
};

/* A path pattern and its methods. A pattern is literal text, "{id}" (a valid store id) and, at
 * its end, "*" (the rest of the path): "/api/models", "/api/models/{id}",
 * "/api/models/{id}/thumbnail.png", "/api/primitives/" then "*". A collection's path also
 * matches with a trailing slash, "{id}" with one after it. missing: the 404's message when the id
 * is not a valid one (or, for a route without methods, for every path it matches). */
struct vtd_route {
    const char *pattern;
    const char *missing;
    struct vtd_route_method methods[4];
};

/* libmicrohttpd's callbacks (routes.c, conns.c). */
enum MHD_Result vtd_on_request(void *cls, struct MHD_Connection *c, const char *url,
                               const char *method, const char *version, const char *upload_data,
                               size_t *upload_size, void **con_cls);
void *vtd_log_uri(void *cls, const char *uri, struct MHD_Connection *c);
void vtd_request_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                           enum MHD_RequestTerminationCode toe);
void vtd_connection_notify(void *cls, struct MHD_Connection *c, void **socket_context,
                           enum MHD_ConnectionNotificationCode code);
/* The request moves its connection to another phase: the sweeper's clock starts again. */
void vtd_conn_phase(struct vtd_server *sv, struct vtd_request *rq, enum vtd_conn_phase phase);
/* The thread that closes connections past their deadlines (arg: the server). */
void *vtd_sweeper(void *arg);

/* ---- Answers (http.c) ---------------------------------------------------------------------- */

double vtd_ms_since(const struct timespec *t0);
bool vtd_is_get(const char *method);
const char *vtd_header(struct MHD_Connection *c, const char *name);
bool vtd_accepts_gzip(struct MHD_Connection *c);
bool vtd_etag_matches(const char *inm, const char *etag);
const char *vtd_content_type(const char *name);
bool vtd_token_ok(struct vtd_server *sv, struct MHD_Connection *c);

void vtd_common_headers(struct MHD_Response *r, const char *type);
/* A response of the n bytes at data (taken, freed whatever happens), counted in sv->held until
 * it is sent: past response-memory, heavy work is refused (vtd_over_budget). */
struct MHD_Response *vtd_held_response(struct vtd_server *sv, void *data, size_t n);
bool vtd_over_budget(struct vtd_server *sv);
/* Queues r (taken) with status; bytes for the log. */
enum MHD_Result vtd_queue(struct vtd_request *rq, unsigned status, struct MHD_Response *r,
                          uint64_t bytes);
/* JSON text (taken) with Location and Retry-After when given. */
enum MHD_Result vtd_send_text_json(struct vtd_request *rq, unsigned status, char *text,
                                   const char *location, unsigned retry_after);
enum MHD_Result vtd_send_json(struct vtd_request *rq, unsigned status, cJSON *body);
cJSON *vtd_error_body(const char *code, const char *message);
/* The error's answer: its status, {"error", "message"}; 503s with Retry-After (rq->retry_after
 * or 5), 401 with WWW-Authenticate, 405 with Allow (allow). */
enum MHD_Result vtd_fail(struct vtd_request *rq, enum vtd_err e, const char *message);
enum MHD_Result vtd_method_not_allowed(struct vtd_request *rq, const char *allow);

/* How a file is served. */
struct vtd_file_opts {
    const char *type;
    const char *cache; /* Cache-Control */
    const char *csp;   /* Content-Security-Policy, for HTML */
    int gz_fd;         /* a gzip copy, or -1 */
    struct stat gz_st;
    const char *link; /* a Link header, or NULL */
};
/* Serves an open file (fd is taken): ETag/If-None-Match, Range, a gzip copy when accepted. */
enum MHD_Result vtd_serve_fd(struct vtd_request *rq, int fd, const struct stat *st,
                             struct vtd_file_opts *o);

/* ---- Work on the pool (http.c) ------------------------------------------------------------- */

/* Suspends the request and has run do its work on the pool; answer then replies on the polling
 * thread from what run left in rq->t_*. A full queue is 503. */
enum MHD_Result vtd_run_on_pool(struct vtd_request *rq, void (*run)(struct vtd_task *),
                                enum MHD_Result (*answer)(struct vtd_server *,
                                                          struct vtd_request *));
/* The same for work whose answer may be large: 503 while response-memory is all held. */
enum MHD_Result vtd_run_on_pool_big(struct vtd_request *rq, void (*run)(struct vtd_task *),
                                    enum MHD_Result (*answer)(struct vtd_server *,
                                                              struct vtd_request *));
/* On the pool, before building a large body: true (with the task's error set) when
 * response-memory is held. */
bool vtd_task_over_budget(struct vtd_request *rq);
/* What a task leaves: an error ... */
void vtd_task_fail(struct vtd_request *rq, enum vtd_err e, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* ... or a JSON body (taken). */
void vtd_task_json(struct vtd_request *rq, unsigned status, cJSON *body);
/* The usual answer: the task's error or its JSON. */
enum MHD_Result vtd_answer_json(struct vtd_server *sv, struct vtd_request *rq);
/* The query's arguments copied into rq->args (a task must not read the connection); false
 * when there are more than fit. vtd_copied_arg reads them (user: the request). */
bool vtd_copy_args(struct vtd_request *rq);
const char *vtd_copied_arg(void *user, const char *name);

/* ---- The handlers' entry points ------------------------------------------------------------ */

/* api_models.c */
enum MHD_Result vtd_list_models(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_get_model(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_delete_model(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_get_model_file(struct vtd_request *rq, const struct vtd_path *p);
/* A list's page (?offset=&limit=, read here; 400 when they are bad) made by run on the pool
 * into rq->t_offset, t_limit; its total, offset, limit and next link (vtd_page_links). */
enum MHD_Result vtd_list_page(struct vtd_request *rq, void (*run)(struct vtd_task *));
void vtd_page_links(cJSON *b, const char *path, size_t total, size_t offset, size_t limit);
/* What the API shows of a model: its meta.json with urls and stats. */
cJSON *vtd_model_json(const cJSON *meta);

/* upload.c */
enum MHD_Result vtd_upload_begin(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_upload_body(struct vtd_request *rq, const char *data, size_t n);
enum MHD_Result vtd_upload_finish(struct vtd_request *rq);
/* Room on the store's disk for need more bytes, disk-reserve kept free. */
bool vtd_disk_room(struct vtd_server *sv, uint64_t need);
/* Publishes the seed OBJ (with the files beside it) when the store holds no model. */
bool vtd_seed_store(struct vtd_server *sv);

/* api_scenes.c */
enum MHD_Result vtd_list_scenes(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_scene_post(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_board_post(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_scene_put(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_scene_body(struct vtd_request *rq, const char *data, size_t n);
enum MHD_Result vtd_scene_finish(struct vtd_request *rq);
enum MHD_Result vtd_get_scene(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_delete_scene(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_get_scene_file(struct vtd_request *rq, const struct vtd_path *p);
/* On the pool: scenes/ID.d/ holds what the stored document's current version composes to
 * (see api_scenes.c). false with the task's error set. */
bool vtd_scene_composed(struct vtd_request *rq, const char *id, struct stat *st, cJSON **doc_out);

/* api_prims.c */
enum MHD_Result vtd_get_primitive(struct vtd_request *rq, const struct vtd_path *p);
/* A built primitive's manifest or buffer (its reference taken), or 304. */
enum MHD_Result vtd_send_prim(struct vtd_request *rq, const struct vtd_prim *p, bool gltf,
                              const char *cache);
/* Builds p's glTF (buffer URI uri) into the cache under keytext (alias: another key, or NULL),
 * left in rq->t_prim; on failure a task error. p is destroyed. */
struct vt_primitive_mesh;
void vtd_cache_prim_as(struct vtd_request *rq, struct vt_primitive_mesh *p, const char *uri,
                       const char *keytext, const char *alias);

/* api_thumbs.c */
enum MHD_Result vtd_get_thumbnail(struct vtd_request *rq, const struct vtd_path *p);
enum MHD_Result vtd_get_scene_thumbnail(struct vtd_request *rq, const struct vtd_path *p);
/* Queues the default thumbnail of a model that has none (after an upload, at start). */
void vtd_queue_default_thumb(struct vtd_server *sv, const char *id);

/* web.c */
enum MHD_Result vtd_get_web(struct vtd_request *rq, const struct vtd_path *p);
/* "</vitrine/a.js>; rel=modulepreload, ..." for every module in web/vitrine/ (web: the viewer's
 * directory, or -1): what a viewer page preloads with vitrine.js. Caller frees. */
char *vtd_web_module_links(int web);

#endif
