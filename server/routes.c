/* The route table and the handler libmicrohttpd calls for every request: each request is
 * checked (NUL in the URL, Host, cross-site writes), matched against the table, and its calls
 * (headers, body pieces, the body's end, the calls after work elsewhere resumed it) passed to
 * the matched entry's handlers (see daemon.h for a request's life). One log line a request. */
#define _GNU_SOURCE
#include "daemon.h"

#include "primcache.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>

/* name (without a port) is one of server-name's (each may carry a port, ignored). */
static bool server_named(struct vtd_server *sv, const char *name, size_t n)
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
static bool host_ok(struct vtd_server *sv, const char *host)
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
static bool cross_site_write(struct vtd_server *sv, struct vtd_request *rq, const char *method)
{
    if (vtd_is_get(method) || !strcmp(method, "OPTIONS"))
        return false;
    const char *site = vtd_header(rq->c, "Sec-Fetch-Site");
    if (site && (!strcasecmp(site, "cross-site") || !strcasecmp(site, "same-site")))
        return true;
    const char *origin = vtd_header(rq->c, "Origin");
    if (!origin)
        return false;
    const char *at = strstr(origin, "://"), *host = vtd_header(rq->c, MHD_HTTP_HEADER_HOST);
    if (!at || !host)
        return true; /* "null" (a sandboxed frame, a file) and the like */
    at += 3;
    if (!strcasecmp(at, host))
        return false;
    size_t n = at[0] == '[' ? strcspn(at, "]") + 1 : strcspn(at, ":");
    return !server_named(sv, at, n);
}

/* The API and the viewer's files, matched in order. */
static const struct vtd_route routes[] = {
    {"/api/models",
     NULL,
     {{"GET", vtd_list_models, NULL, NULL, NULL},
      {"POST", vtd_upload_begin, vtd_upload_body, vtd_upload_finish, "to upload"}}},
    {"/api/models/{id}",
     "no such model",
     {{"GET", vtd_get_model, NULL, NULL, NULL},
      {"DELETE", vtd_delete_model, NULL, NULL, "to delete"}}},
    {"/api/models/{id}/thumbnail.png",
     "no such model",
     {{"GET", vtd_get_thumbnail, NULL, NULL, NULL}}},
    {"/api/models/{id}/*", "no such model", {{"GET", vtd_get_model_file, NULL, NULL, NULL}}},
    {"/api/scenes",
     NULL,
     {{"GET", vtd_list_scenes, NULL, NULL, NULL},
      {"POST", vtd_scene_post, vtd_scene_body, vtd_scene_finish, "to change scenes"}}},
    {"/api/scenes/{id}",
     "no such scene",
     {{"GET", vtd_get_scene, NULL, NULL, NULL},
      {"PUT", vtd_scene_put, vtd_scene_body, vtd_scene_finish, "to change scenes"},
      {"DELETE", vtd_delete_scene, NULL, NULL, "to delete"}}},
    {"/api/scenes/{id}/thumbnail.png",
     "no such scene",
     {{"GET", vtd_get_scene_thumbnail, NULL, NULL, NULL}}},
    {"/api/scenes/{id}/*", "no such scene", {{"GET", vtd_get_scene_file, NULL, NULL, NULL}}},
    {"/api/boards",
     NULL,
     {{"POST", vtd_board_post, vtd_scene_body, vtd_scene_finish, "to change scenes"}}},
    {"/api/primitives/*", NULL, {{"GET", vtd_get_primitive, NULL, NULL, NULL}}},
    {"/api", "no such resource", {{NULL}}},
    {"/api/*", "no such resource", {{NULL}}},
    {"*", NULL, {{"GET", vtd_get_web, NULL, NULL, NULL}}},
};

enum match { NO_MATCH, MATCHED, BAD_ID };

/* url against pattern: literal text, "{id}" (a valid store id: BAD_ID when it is not one), "*"
 * (the rest, "" included). A pattern that ends in a collection or "{id}" (not a file name)
 * also matches with one "/" after it. */
static enum match match(const char *pattern, const char *url, struct vtd_path *p)
{
    p->url = url;
    p->id[0] = 0;
    p->rest = "";
    const char *u = url, *q = pattern;
    while (*q) {
        if (!strncmp(q, "{id}", 4)) {
            size_t n = strcspn(u, "/");
            if (n != VTD_ID_LEN)
                return BAD_ID;
            memcpy(p->id, u, n);
            p->id[n] = 0;
            if (!vtd_id_valid(p->id))
                return BAD_ID;
            u += n;
            q += 4;
        } else if (*q == '*') {
            p->rest = u;
            return MATCHED;
        } else if (*q++ != *u++) {
            return NO_MATCH;
        }
    }
    const char *last = strrchr(pattern, '/');
    return !*u || (u[0] == '/' && !u[1] && !strchr(last ? last : pattern, '.')) ? MATCHED
                                                                                : NO_MATCH;
}

/* "GET, HEAD, POST": the methods of a route, for Allow. */
static void allowed(const struct vtd_route *r, char *out, size_t size)
{
    size_t used = 0;
    out[0] = 0;
    for (const struct vtd_route_method *m = r->methods; m->method && used < size; m++)
        used += (size_t)snprintf(out + used, size - used, "%s%s%s", used ? ", " : "", m->method,
                                 strcmp(m->method, "GET") ? "" : ", HEAD");
}

static enum MHD_Result route(struct vtd_server *sv, struct vtd_request *rq, const char *method,
                             const char *url)
{
    if (rq->bad_uri)
        return vtd_fail(rq, VTD_E_BAD_REQUEST, "NUL byte in the URL");
    if (!host_ok(sv, vtd_header(rq->c, MHD_HTTP_HEADER_HOST)))
        return vtd_fail(rq, VTD_E_BAD_HOST,
                        "this server does not answer to that Host (set server-name to the "
                        "names it is reached by)");
    if (cross_site_write(sv, rq, method))
        return vtd_fail(rq, VTD_E_CROSS_SITE,
                        "a page of another site may not change this server's models or scenes");
    const char *want = !strcmp(method, "HEAD") ? "GET" : method;
    for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++) {
        const struct vtd_route *r = &routes[i];
        struct vtd_path p;
        enum match m = match(r->pattern, url, &p);
        if (m == NO_MATCH)
            continue;
        /* A path under an id that is none (or a route that is only a 404), before any method. */
        if (m == BAD_ID || !r->methods[0].method)
            return vtd_fail(rq, VTD_E_NOT_FOUND, r->missing);
        for (const struct vtd_route_method *e = r->methods; e->method; e++) {
            if (strcmp(e->method, want) != 0)
                continue;
            if (e->token_for && !vtd_token_ok(sv, rq->c)) {
                char msg[96];
                snprintf(msg, sizeof msg, "this server needs 'Authorization: Bearer TOKEN' %s",
                         e->token_for);
                return vtd_fail(rq, VTD_E_TOKEN, msg);
            }
            rq->route = e;
            return e->begin(rq, &p);
        }
        char allow[64];
        allowed(r, allow, sizeof allow);
        return vtd_method_not_allowed(rq, allow);
    }
    return vtd_fail(rq, VTD_E_NOT_FOUND, "no such resource");
}

static struct vtd_conn *conn_of(struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

static enum MHD_Result handle(struct vtd_server *sv, struct MHD_Connection *c, const char *url,
                              const char *method, const char *upload_data, size_t *upload_size,
                              struct vtd_request *rq);

/* Every call of the handler on a polling thread is timed: one that takes longer than the
 * event-thread budget (VTD_HANDLER_BUDGET_MS) is named in the log, as a bug to move to the
 * pool. */
#define VTD_HANDLER_BUDGET_MS 20.0

enum MHD_Result vtd_on_request(void *cls, struct MHD_Connection *c, const char *url,
                               const char *method, const char *version, const char *upload_data,
                               size_t *upload_size, void **con_cls)
{
    struct vtd_server *sv = cls;
    (void)version;
    struct vtd_request *rq = *con_cls; /* made by log_uri, which sees every request first */
    if (!rq)
        return MHD_NO;
    struct timespec t0, c0, c1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    size_t had = *upload_size;
    enum MHD_Result r = handle(sv, c, url, method, upload_data, upload_size, rq);
    double ms = vtd_ms_since(&t0);
    if (ms > VTD_HANDLER_BUDGET_MS) {
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
        double cpu =
            (double)(c1.tv_sec - c0.tv_sec) * 1e3 + (double)(c1.tv_nsec - c0.tv_nsec) / 1e6;
        fprintf(stderr,
                "vitrined: req=%lu %s %s: a handler call took %.1f ms on the polling "
                "thread (%.1f ms of CPU; %zu body bytes)\n",
                rq->id, rq->method, rq->uri, ms, cpu, had);
    }
    return r;
}

static enum MHD_Result handle(struct vtd_server *sv, struct MHD_Connection *c, const char *url,
                              const char *method, const char *upload_data, size_t *upload_size,
                              struct vtd_request *rq)
{
    if (!rq->seen) {
        rq->seen = true;
        rq->c = c;
        snprintf(rq->method, sizeof rq->method, "%s", method);
        rq->conn = conn_of(c);
        vtd_conn_phase(sv, rq, VTD_CONN_BODY); /* the header deadline is met; a body may follow */
        if (strcmp(method, "POST") != 0 && strcmp(method, "PUT") != 0)
            return MHD_YES; /* answered on the next call, which keeps the connection alive */
        return route(sv, rq, method, url);
    }
    if (rq->responded) {
        *upload_size = 0; /* answered already: the rest of the body is dropped */
        return MHD_YES;
    }
    if (rq->wait)
        return rq->wait(rq);
    const struct vtd_route_method *e = rq->route;
    if (e) {
        /* Begun, neither answered nor waiting: only a body can come (else: a handler's bug). */
        if (!e->body || rq->body_done)
            return MHD_NO;
        if (*upload_size) {
            size_t n = *upload_size;
            *upload_size = 0;
            return e->body(rq, upload_data, n);
        }
        rq->body_done = true;
        return e->finish(rq);
    }
    if (*upload_size) {
        /* No other endpoint takes a body: discard it, then answer. */
        *upload_size = 0;
        return MHD_YES;
    }
    return route(sv, rq, method, url);
}

static void free_request(struct vtd_request *rq)
{
    if (rq->ctx_free)
        rq->ctx_free(rq);
    free(rq->t_body);
    vtd_primcache_release((void *)rq->t_prim);
    for (size_t i = 0; i < rq->nargs; i++) {
        free(rq->args[i][0]);
        free(rq->args[i][1]);
    }
    free(rq);
}

void vtd_request_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                           enum MHD_RequestTerminationCode toe)
{
    struct vtd_server *sv = cls;
    struct vtd_request *rq = *con_cls;
    if (!rq)
        return;
    struct vtd_conn *cn = conn_of(c);
    if (cn) {
        pthread_mutex_lock(&sv->conns_lock);
        cn->phase = VTD_CONN_HEADERS; /* the next request's headers are due from now */
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        pthread_mutex_unlock(&sv->conns_lock);
    }
    /* One line per request: what, the answer, how long. */
    if (!sv->cfg.quiet || toe != MHD_REQUEST_TERMINATED_COMPLETED_OK || rq->status >= 500 ||
        vtd_err_info(rq->err)->logged)
        fprintf(stderr,
                "req=%lu from=%s method=%s path=\"%s\" status=%u bytes=%llu ms=%.1f%s%s%s\n",
                rq->id, rq->from, rq->method[0] ? rq->method : "-", rq->uri, rq->status,
                (unsigned long long)rq->bytes, vtd_ms_since(&rq->start),
                toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " aborted=1",
                rq->note[0] ? " " : "", rq->note);
    free_request(rq);
    *con_cls = NULL;
}

/* Called with the raw URI before anything else: starts the request's record (its return value
 * is the handler's *con_cls). */
void *vtd_log_uri(void *cls, const char *uri, struct MHD_Connection *c)
{
    struct vtd_server *sv = cls;
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    char addr[64] = "?";
    if (ci && ci->client_addr && ci->client_addr->sa_family == AF_INET)
        inet_ntop(AF_INET, &((const struct sockaddr_in *)ci->client_addr)->sin_addr, addr,
                  sizeof addr);
    struct vtd_request *rq = calloc(1, sizeof *rq);
    if (!rq)
        return NULL;
    rq->sv = sv;
    rq->id = atomic_fetch_add(&sv->next_request, 1) + 1;
    clock_gettime(CLOCK_MONOTONIC, &rq->start);
    rq->bad_uri = strstr(uri, "%00") != NULL;
    snprintf(rq->uri, sizeof rq->uri, "%s", uri);
    for (char *q = rq->uri; *q; q++)
        *q = (*q < 0x20 || *q == '"' || *q == 0x7f) ? '?' : *q; /* one log line, whatever it is */
    snprintf(rq->from, sizeof rq->from, "%s", addr);
    return rq;
}
