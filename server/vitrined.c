/* vitrined: serves the models of a store over HTTP (libmicrohttpd).
 *
 * This first part serves what the store holds: the list of models and each model's files,
 * with exact content types and JSON errors. Uploads come next (issue 3). */
#define _GNU_SOURCE
#include "store.h"

#include <arpa/inet.h>
#include <cjson/cJSON.h>
#include <errno.h>
#include <getopt.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

struct server {
    struct vtd_store *store;
    atomic_ulong next_request;
};

struct request {
    unsigned long id;
    struct timespec start;
    bool seen;    /* the handler has had its first call */
    bool bad_uri; /* the raw URI holds an encoded NUL, which decoding would cut it at */
    unsigned status;
    uint64_t bytes;
    char method[16];
    char uri[256]; /* as sent, shortened */
    char from[64]; /* client address */
};

static const char usage[] =
    "usage: vitrined [--listen HOST:PORT] [--data DIR]\n"
    "  --listen HOST:PORT  address to serve on (default 127.0.0.1:8080; port 0 picks a free one,\n"
    "                      printed at start)\n"
    "  --data DIR          the model store (default ./data)\n";

static double ms_since(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - t0->tv_sec) * 1e3 + (double)(t.tv_nsec - t0->tv_nsec) / 1e6;
}

static void common_headers(struct MHD_Response *r, const char *type)
{
    MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, type);
    MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
}

static enum MHD_Result send_json(struct request *rq, struct MHD_Connection *c, unsigned status,
                                 cJSON *body)
{
    char *text = cJSON_PrintUnformatted(body);
    cJSON_Delete(body);
    if (!text)
        return MHD_NO;
    size_t n = strlen(text);
    struct MHD_Response *r = MHD_create_response_from_buffer(n, text, MHD_RESPMEM_MUST_FREE);
    if (!r) {
        free(text);
        return MHD_NO;
    }
    common_headers(r, "application/json");
    rq->status = status;
    rq->bytes = n;
    enum MHD_Result ok = MHD_queue_response(c, status, r);
    MHD_destroy_response(r);
    return ok;
}

static enum MHD_Result send_error(struct request *rq, struct MHD_Connection *c, unsigned status,
                                  const char *code, const char *message)
{
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "error", code);
    cJSON_AddStringToObject(b, "message", message);
    return send_json(rq, c, status, b);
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
    };
    const char *dot = strrchr(name, '.');
    for (size_t i = 0; dot && i < sizeof map / sizeof map[0]; i++) {
        if (strcasecmp(dot, map[i][0]) == 0)
            return map[i][1];
    }
    return "application/octet-stream";
}

static enum MHD_Result list_models(struct server *sv, struct request *rq, struct MHD_Connection *c)
{
    char **ids;
    size_t n;
    struct vt_error err;
    if (vtd_store_list(sv->store, &ids, &n, &err) != VT_OK)
        return send_error(rq, c, MHD_HTTP_INTERNAL_SERVER_ERROR, "store", err.message);
    cJSON *b = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(b, "models");
    for (size_t i = 0; i < n; i++) {
        cJSON *m = cJSON_CreateObject();
        cJSON_AddStringToObject(m, "id", ids[i]);
        char url[64];
        snprintf(url, sizeof url, "/api/models/%s/model.gltf", ids[i]);
        cJSON_AddStringToObject(m, "gltf", url);
        cJSON_AddItemToArray(arr, m);
        free(ids[i]);
    }
    free(ids);
    return send_json(rq, c, MHD_HTTP_OK, b);
}

static enum MHD_Result serve_file(struct server *sv, struct request *rq, struct MHD_Connection *c,
                                  const char *id, const char *name)
{
    int fd;
    struct stat st;
    struct vt_error err;
    if (vtd_store_open_file(sv->store, id, name, &fd, &st, &err) != VT_OK)
        return send_error(rq, c, MHD_HTTP_NOT_FOUND, "not_found", "no such model or file");
    /* Published files never change: served straight from the descriptor. */
    struct MHD_Response *r = MHD_create_response_from_fd((uint64_t)st.st_size, fd);
    if (!r) {
        close(fd);
        return MHD_NO;
    }
    common_headers(r, content_type(name));
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL,
                            "public, max-age=31536000, immutable");
    rq->status = MHD_HTTP_OK;
    rq->bytes = (uint64_t)st.st_size;
    enum MHD_Result ok = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    return ok;
}

static enum MHD_Result route(struct server *sv, struct request *rq, struct MHD_Connection *c,
                             const char *method, const char *url)
{
    bool get = strcmp(method, "GET") == 0 || strcmp(method, "HEAD") == 0;
    if (strcmp(url, "/api/models") == 0 || strcmp(url, "/api/models/") == 0) {
        if (!get)
            return send_error(rq, c, MHD_HTTP_METHOD_NOT_ALLOWED, "method", "use GET");
        return list_models(sv, rq, c);
    }
    const char *prefix = "/api/models/";
    if (strncmp(url, prefix, strlen(prefix)) == 0) {
        const char *rest = url + strlen(prefix);
        const char *slash = strchr(rest, '/');
        char id[VTD_ID_LEN + 1];
        size_t idn = slash ? (size_t)(slash - rest) : strlen(rest);
        if (idn != VTD_ID_LEN)
            return send_error(rq, c, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
        memcpy(id, rest, idn);
        id[idn] = 0;
        if (!vtd_id_valid(id))
            return send_error(rq, c, MHD_HTTP_NOT_FOUND, "not_found", "no such model");
        if (!get)
            return send_error(rq, c, MHD_HTTP_METHOD_NOT_ALLOWED, "method", "use GET");
        /* The URL arrives percent-decoded and with dot segments kept: the name must be a plain
         * file name, checked by the store, or nothing is opened. */
        if (!slash || !vtd_name_valid(slash + 1))
            return send_error(rq, c, MHD_HTTP_NOT_FOUND, "not_found", "no such file");
        return serve_file(sv, rq, c, id, slash + 1);
    }
    return send_error(rq, c, MHD_HTTP_NOT_FOUND, "not_found", "no such resource");
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *c, const char *url,
                                  const char *method, const char *version, const char *upload_data,
                                  size_t *upload_size, void **con_cls)
{
    struct server *sv = cls;
    (void)version;
    (void)upload_data;
    struct request *rq = *con_cls; /* made by log_uri, which sees every request first */
    if (!rq)
        return MHD_NO;
    snprintf(rq->method, sizeof rq->method, "%s", method);
    if (!rq->seen) {
        /* First call: only the headers. Answering on the second call keeps the connection
         * alive (0.9.75 closes it otherwise). */
        rq->seen = true;
        return MHD_YES;
    }
    if (*upload_size) {
        /* No endpoint takes a body yet: discard it, then answer. */
        *upload_size = 0;
        return MHD_YES;
    }
    if (rq->bad_uri)
        return send_error(rq, c, MHD_HTTP_BAD_REQUEST, "bad_request", "NUL byte in the URL");
    return route(sv, rq, c, method, url);
}

static void on_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    (void)cls;
    (void)c;
    struct request *rq = *con_cls;
    if (!rq)
        return;
    /* One line per request: what, the answer, how long. */
    fprintf(stderr, "req=%lu from=%s method=%s path=\"%s\" status=%u bytes=%llu ms=%.1f%s\n",
            rq->id, rq->from, rq->method[0] ? rq->method : "-", rq->uri, rq->status,
            (unsigned long long)rq->bytes, ms_since(&rq->start),
            toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " aborted=1");
    free(rq);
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
    rq->id = atomic_fetch_add(&sv->next_request, 1) + 1;
    clock_gettime(CLOCK_MONOTONIC, &rq->start);
    rq->bad_uri = strstr(uri, "%00") != NULL;
    snprintf(rq->uri, sizeof rq->uri, "%s", uri);
    for (char *q = rq->uri; *q; q++)
        *q = (*q < 0x20 || *q == '"' || *q == 0x7f) ? '?' : *q; /* one log line, whatever it is */
    snprintf(rq->from, sizeof rq->from, "%s", addr);
    return rq;
}

static void mhd_error(void *cls, const char *fmt, va_list ap) __attribute__((format(printf, 2, 0)));

static void mhd_error(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    fputs("libmicrohttpd: ", stderr);
    vfprintf(stderr, fmt, ap);
}

int main(int argc, char **argv)
{
    const char *listen_arg = "127.0.0.1:8080", *data = "./data";
    static const struct option opts[] = {
        {"listen", required_argument, NULL, 'l'},
        {"data", required_argument, NULL, 'd'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    int o;
    while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (o) {
        case 'l': listen_arg = optarg; break;
        case 'd': data = optarg; break;
        case 'h': fputs(usage, stdout); return 0;
        default: fputs(usage, stderr); return 2;
        }
    }
    char host[64];
    const char *colon = strrchr(listen_arg, ':');
    char *end = NULL;
    long port = colon ? strtol(colon + 1, &end, 10) : -1;
    if (!colon || (size_t)(colon - listen_arg) >= sizeof host || !end || *end || port < 0 ||
        port > 65535) {
        fprintf(stderr, "vitrined: --listen takes HOST:PORT (IPv4), got '%s'\n", listen_arg);
        return 2;
    }
    memcpy(host, listen_arg, (size_t)(colon - listen_arg));
    host[colon - listen_arg] = 0;
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, host, &sa.sin_addr) != 1) {
        fprintf(stderr, "vitrined: '%s' is not an IPv4 address\n", host);
        return 2;
    }
    if ((ntohl(sa.sin_addr.s_addr) >> 24) != 127) {
        /* Uploads, deletes and tokens are not in yet: nothing but loopback for now. */
        fprintf(stderr, "vitrined: refusing to listen on %s: only loopback addresses for now\n",
                host);
        return 2;
    }

    struct server sv;
    memset(&sv, 0, sizeof sv);
    struct vt_error err;
    if (vtd_store_open(&sv.store, data, &err) != VT_OK) {
        fprintf(stderr, "vitrined: %s: %s\n", err.file, err.message);
        return 1;
    }
    /* Signals are taken by sigwait below, in this thread only. */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);
    signal(SIGPIPE, SIG_IGN);

    /* The logger first, so that libmicrohttpd's messages from the other options reach it. */
    struct MHD_Daemon *d = MHD_start_daemon(
        MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_ERROR_LOG, 0, NULL, NULL,
        on_request, &sv, MHD_OPTION_EXTERNAL_LOGGER, mhd_error, NULL, MHD_OPTION_SOCK_ADDR,
        (struct sockaddr *)&sa, MHD_OPTION_CONNECTION_LIMIT, (unsigned)512,
        MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)64, MHD_OPTION_CONNECTION_TIMEOUT,
        (unsigned)30, MHD_OPTION_NOTIFY_COMPLETED, on_completed, NULL, MHD_OPTION_URI_LOG_CALLBACK,
        log_uri, &sv, MHD_OPTION_END);
    if (!d) {
        fprintf(stderr, "vitrined: cannot listen on %s: %s\n", listen_arg, strerror(errno));
        vtd_store_close(sv.store);
        return 1;
    }
    const union MHD_DaemonInfo *info = MHD_get_daemon_info(d, MHD_DAEMON_INFO_BIND_PORT);
    printf("vitrined: serving %s on http://%s:%u/\n", data, host,
           info ? (unsigned)info->port : (unsigned)port);
    fflush(stdout);

    int sig = 0;
    sigwait(&sigs, &sig);
    fprintf(stderr, "vitrined: signal %d, stopping\n", sig);
    MHD_stop_daemon(d);
    vtd_store_close(sv.store);
    return 0;
}
