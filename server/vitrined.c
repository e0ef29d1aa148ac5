/* vitrined: the Vitrine model server (libmicrohttpd). Start-up and shut-down: the settings,
 * the store, the converters, the renderers, the request pool and the HTTP daemon.
 *
 * One polling thread (epoll) per core answers requests; anything slow happens elsewhere (see
 * daemon.h for a request's life and which file holds which part). See README.md and
 * docs/api.md. */
#define _GNU_SOURCE
#include "catalog.h"
#include "daemon.h"
#include "jobs.h"
#include "mapcache.h"
#include "primcache.h"
#include "thumbs.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <limits.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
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

static void mhd_error(void *cls, const char *fmt, va_list ap) __attribute__((format(printf, 2, 0)));

static void mhd_error(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    fputs("libmicrohttpd: ", stderr);
    vfprintf(stderr, fmt, ap);
}

#ifdef VTD_HAVE_THUMBNAILS
/* The first renderer is ready (on its thread): the default thumbnail of every model that has
 * none is queued. */
static void thumbnails_ready(void *user)
{
    struct vtd_server *sv = user;
    char **ids;
    size_t n;
    if (vtd_store_list(sv->store, &ids, &n, NULL) != VT_OK)
        return;
    for (size_t i = 0; i < n; i++) {
        vtd_queue_default_thumb(sv, ids[i]);
        free(ids[i]);
    }
    free(ids);
}
#endif

/* Starts the thumbnail renderers (where this build has them); once the first is ready, the
 * default thumbnail of every model that has none is queued. */
static void start_thumbnails(struct vtd_server *sv)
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
/* The settings, the listening address and the token rule: -1 to go on, else main's exit code
 * (0 after --help, --version or --print-config; 2 for a bad setting). */
static int load_settings(struct vtd_server *sv, int argc, char **argv, struct sockaddr_in *sa,
                         char *host, size_t hostn)
{
    bool done;
    struct vt_error err;
    if (vtd_config_load(&sv->cfg, argc, argv, &done, &err) != VT_OK || done) {
        char msg[800];
        if (!done)
            fprintf(stderr, "vitrined: %s\n", vt_error_string(&err, msg, sizeof msg));
        return done ? 0 : 2;
    }
    struct vtd_config *cfg = &sv->cfg;
    if (!parse_listen(cfg->listen, sa, host, hostn)) {
        fprintf(stderr, "vitrined: listen takes HOST:PORT with an IPv4 address, got '%s'\n",
                cfg->listen);
        return 2;
    }
    bool loopback = (ntohl(sa->sin_addr.s_addr) >> 24) == 127;
    if (!loopback && !cfg->token && !cfg->allow_no_token) {
        fprintf(stderr,
                "vitrined: refusing to listen on %s without a token: anyone who can reach it "
                "could upload and delete models. Set --token (or VITRINED_TOKEN), or pass "
                "--allow-no-token if that is what you want.\n",
                host);
        return 2;
    }
    return -1;
}

/* The converter, the renderer and the viewer's files where the settings do not say: beside
 * this program, then where they are installed. false when there is no converter. */
static bool find_programs(struct vtd_config *cfg)
{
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
        return false;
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
    return true;
}

/* The viewer's directory, the shaders beside it, and the modules a viewer page preloads. */
static void open_web(struct vtd_server *sv)
{
    const struct vtd_config *cfg = &sv->cfg;
    if (cfg->web) {
        sv->web = open(cfg->web, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        if (sv->web < 0)
            fprintf(stderr, "vitrined: cannot open the viewer's files %s: %s\n", cfg->web,
                    strerror(errno));
        /* The shaders live beside web/ (in the source tree and under share/vitrine alike). */
        sv->shaders =
            sv->web >= 0 ? openat(sv->web, "../shaders", O_RDONLY | O_DIRECTORY | O_CLOEXEC) : -1;
    }
    sv->module_links = vtd_web_module_links(sv->web);
}

/* Can a converter read beyond its upload? One is asked to try the store itself. */
static void report_confinement(const struct vtd_config *cfg)
{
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
}

/* The conversion queue and its threads. */
static bool start_jobs(struct vtd_server *sv)
{
    const struct vtd_config *cfg = &sv->cfg;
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
    sv->jobs = sv->catalog ? vtd_jobs_start(&jc) : NULL;
    if (!sv->jobs)
        fprintf(stderr, "vitrined: cannot start: %s\n", strerror(errno));
    return sv->jobs != NULL;
}

/* The caches and the request pool, then the HTTP daemon and the sweeper of its connections. */
static bool start_http(struct vtd_server *sv, const struct sockaddr_in *sa, pthread_t *sweep)
{
    const struct vtd_config *cfg = &sv->cfg;
    sv->maps = cfg->map_cache ? vtd_mapcache_create(cfg->map_cache, VTD_MAP_MAX_FILE) : NULL;
    sv->prims = vtd_primcache_create(cfg->primitive_cache, &sv->held);
    sv->pool = vtd_offload_start(cfg->http_workers, cfg->http_queue);
    sv->check_host = !cfg->token || (cfg->server_name && *cfg->server_name);
    if (!sv->prims || !sv->pool) {
        fprintf(stderr, "vitrined: cannot start the request workers: %s\n", strerror(errno));
        return false;
    }
    unsigned http_threads = cfg->http_threads;
    if (!http_threads) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        http_threads = n < 1 ? 1 : n > 8 ? 8 : (unsigned)n;
    }
    /* The logger first, so that libmicrohttpd's messages from the other options reach it.
     * Each polling thread runs its own epoll loop over its share of the connections. */
    sv->daemon = MHD_start_daemon(
        MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_TURBO | MHD_USE_ERROR_LOG |
            MHD_ALLOW_SUSPEND_RESUME,
        0, NULL, NULL, vtd_on_request, sv, MHD_OPTION_EXTERNAL_LOGGER, mhd_error, NULL,
        MHD_OPTION_THREAD_POOL_SIZE, http_threads, MHD_OPTION_SOCK_ADDR, (struct sockaddr *)sa,
        MHD_OPTION_CONNECTION_LIMIT, cfg->max_connections, MHD_OPTION_PER_IP_CONNECTION_LIMIT,
        cfg->max_per_ip, MHD_OPTION_CONNECTION_TIMEOUT, cfg->idle_timeout,
        MHD_OPTION_NOTIFY_COMPLETED, vtd_request_completed, sv, MHD_OPTION_NOTIFY_CONNECTION,
        vtd_connection_notify, sv, MHD_OPTION_URI_LOG_CALLBACK, vtd_log_uri, sv,
        MHD_OPTION_LISTEN_BACKLOG_SIZE, 1024u, MHD_OPTION_END);
    if (!sv->daemon || pthread_create(sweep, NULL, vtd_sweeper, sv) != 0) {
        fprintf(stderr, "vitrined: cannot listen on %s: %s\n", cfg->listen, strerror(errno));
        return false;
    }
    return true;
}

/* Stop accepting, end the conversions in flight (their uploads answer 503 and leave nothing),
 * then close every connection and free everything; sweep: the sweeper's thread, or NULL when
 * it never started. Whatever part of the start-up ran. */
static void shut_down(struct vtd_server *sv, pthread_t *sweep)
{
    atomic_store(&sv->stopping, true);
    MHD_socket lfd = sv->daemon ? MHD_quiesce_daemon(sv->daemon) : MHD_INVALID_SOCKET;
    vtd_jobs_destroy(sv->jobs);
    vtd_thumbs_stop(sv->thumbs);   /* requests waiting for a thumbnail answer 503 */
    vtd_offload_destroy(sv->pool); /* tasks not started answer 503; running ones finish */
    if (sweep)
        pthread_join(*sweep, NULL);
    if (sv->daemon)
        MHD_stop_daemon(sv->daemon);
    vtd_primcache_destroy(sv->prims);
    vtd_thumbs_destroy(sv->thumbs); /* no request can reach it now */
    if (lfd != MHD_INVALID_SOCKET)
        close(lfd);
    vtd_mapcache_destroy(sv->maps);
    vtd_catalog_destroy(sv->catalog);
    vtd_store_destroy(sv->store);
    if (sv->web >= 0)
        close(sv->web);
    if (sv->shaders >= 0)
        close(sv->shaders);
    free(sv->module_links);
    pthread_mutex_destroy(&sv->conns_lock);
    vtd_config_destroy(&sv->cfg);
}

int VTD_MAIN(int argc, char **argv)
{
    struct vtd_server sv;
    memset(&sv, 0, sizeof sv);
    sv.web = sv.shaders = -1;
    pthread_mutex_init(&sv.conns_lock, NULL);
    char host[64];
    struct sockaddr_in sa;
    int rc = load_settings(&sv, argc, argv, &sa, host, sizeof host);
    if (rc < 0 && !find_programs(&sv.cfg))
        rc = 1;
    if (rc >= 0) {
        shut_down(&sv, NULL);
        return rc;
    }
    struct vtd_config *cfg = &sv.cfg;
    open_web(&sv);
    struct vt_error err;
    if (vtd_store_open(&sv.store, cfg->data, &err) != VT_OK) {
        fprintf(stderr, "vitrined: %s: %s\n", err.file, err.message);
        shut_down(&sv, NULL);
        return 1;
    }
    sv.catalog = vtd_catalog_load(sv.store);
    report_confinement(cfg);
    /* Signals are taken by sigwait below, in this thread only; threads inherit the mask. */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);
    signal(SIGPIPE, SIG_IGN);
    mesa_cache_in_store(cfg);
    if (!start_jobs(&sv)) {
        shut_down(&sv, NULL);
        return 1;
    }
    if (cfg->seed && vtd_catalog_count(sv.catalog) == 0)
        vtd_seed_store(&sv);
    start_thumbnails(&sv);
    pthread_t sweep;
    if (!start_http(&sv, &sa, &sweep)) {
        shut_down(&sv, NULL);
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
    shut_down(&sv, &sweep);
    return 0;
}
