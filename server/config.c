/* vitrined's settings: see config.h. */
#define _GNU_SOURCE
#include "config.h"

#include <vitrine/error.h>

#include <vitrine/vitrine.h>

#include <ctype.h>
#include <errno.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum kind { K_STR, K_BOOL, K_UINT, K_BYTES };

struct setting {
    const char *name;
    enum kind kind;
    size_t offset;
    uint64_t min, max; /* for numbers */
    const char *help;
};

#define AT(f) offsetof(struct vtd_config, f)
static const struct setting settings[] = {
    {"listen", K_STR, AT(listen), 0, 0, "HOST:PORT to serve on; port 0 picks a free one"},
    {"data", K_STR, AT(data), 0, 0, "the model store's directory"},
    {"token", K_STR, AT(token), 0, 0, "bearer token required for uploads and deletes"},
    {"cors-origins", K_STR, AT(cors_origins), 0, 0,
     "origins (scheme://host[:port], comma-separated, or *) whose pages may read models, scenes "
     "and thumbnails; none by default"},
    {"web", K_STR, AT(web), 0, 0, "directory of the viewer's static files"},
    {"worker", K_STR, AT(worker), 0, 0, "the conversion program (vitrined-worker)"},
    {"seed", K_STR, AT(seed), 0, 0, "an OBJ file published when the store is empty"},
    {"allow-no-token", K_BOOL, AT(allow_no_token), 0, 0,
     "permit a non-loopback address without a token"},
    {"workers", K_UINT, AT(workers), 1, 64, "conversions running at once"},
    {"queue", K_UINT, AT(queue), 0, 10000, "conversions waiting at most (then 503)"},
    {"threads", K_UINT, AT(threads), 1, 64, "parser threads per conversion"},
    {"max-upload", K_BYTES, AT(max_upload), 1, UINT64_MAX, "request body size at most"},
    {"max-files", K_UINT, AT(max_files), 1, 100000, "files per upload, zip entries included"},
    {"max-inflated", K_BYTES, AT(max_inflated), 1, UINT64_MAX,
     "bytes after gunzip/unzip, all files together"},
    {"convert-cpu", K_UINT, AT(convert_cpu), 1, 86400, "CPU seconds per conversion"},
    {"convert-memory", K_BYTES, AT(convert_memory), 1 << 24, UINT64_MAX,
     "address space per conversion"},
    {"convert-timeout", K_UINT, AT(convert_timeout), 1, 86400, "wall-clock seconds per conversion"},
    {"header-timeout", K_UINT, AT(header_timeout), 1, 3600,
     "seconds a client may take to send a request's headers"},
    {"idle-timeout", K_UINT, AT(idle_timeout), 1, 3600,
     "seconds of silence before a connection is closed"},
    {"max-connections", K_UINT, AT(max_connections), 1, 100000, "connections at once"},
    {"max-per-ip", K_UINT, AT(max_per_ip), 1, 100000, "connections from one address"},
    {"http-threads", K_UINT, AT(http_threads), 0, 64,
     "threads answering HTTP (0: one per CPU, at most 8)"},
    {"map-cache", K_BYTES, AT(map_cache), 0, UINT64_MAX,
     "bytes of served files kept mapped in memory (0: send every file with sendfile)"},
    {"page-size", K_UINT, AT(page_size), 1, 10000, "models per page of the list, at most"},
    {"quiet", K_BOOL, AT(quiet), 0, 0, "no per-request log lines"},
    {"renderer", K_STR, AT(renderer), 0, 0, "the thumbnail renderer (vitrined-render)"},
    {"thumbnail-renderers", K_UINT, AT(thumbnail_renderers), 1, 64, "thumbnail renderer processes"},
    {"thumbnail-queue", K_UINT, AT(thumbnail_queue), 1, 100000,
     "thumbnails waiting at most (then 503)"},
    {"thumbnail-timeout", K_UINT, AT(thumbnail_timeout), 1, 3600,
     "seconds a thumbnail may take before its renderer is killed (503)"},
    {"thumbnail-memory", K_BYTES, AT(thumbnail_memory), 1 << 26, UINT64_MAX,
     "address space per renderer process"},
    {"thumbnail-models", K_BYTES, AT(thumbnail_models), 0, UINT64_MAX,
     "GL memory for models a renderer keeps loaded"},
    {"thumbnail-cache", K_BYTES, AT(thumbnail_cache), 0, UINT64_MAX,
     "disk bytes of rendered thumbnails kept per model (and per scene)"},
    {"server-name", K_STR, AT(server_name), 0, 0,
     "host names clients reach this server by (comma-separated); without a token, requests "
     "whose Host is none of them, nor an IP address or localhost, are refused (421)"},
    {"min-rate", K_BYTES, AT(min_rate), 0, UINT64_MAX,
     "bytes a second a request body or a response must move at least (0: no minimum)"},
    {"min-rate-seconds", K_UINT, AT(min_rate_seconds), 1, 3600,
     "seconds over which min-rate is measured"},
    {"response-memory", K_BYTES, AT(response_memory), 1 << 20, UINT64_MAX,
     "bytes of responses built in memory held at most, all together (then 503)"},
    {"primitive-cache", K_BYTES, AT(primitive_cache), 0, UINT64_MAX,
     "bytes of built primitives kept for the next request"},
    {"primitive-vertices", K_UINT, AT(primitive_vertices), 24, 4u << 20,
     "vertices one GET /api/primitives/... may build"},
    {"http-workers", K_UINT, AT(http_workers), 1, 64,
     "threads that do requests' heavy work (compose a scene, build a primitive, list pages)"},
    {"http-queue", K_UINT, AT(http_queue), 1, 100000,
     "requests waiting for those threads at most (then 503)"},
    {"body-memory", K_BYTES, AT(body_memory), 1 << 20, UINT64_MAX,
     "bytes of scene and board bodies held in memory at most, all together (then 503)"},
    {"max-receiving", K_UINT, AT(max_receiving), 0, 100000,
     "uploads receiving their bodies at once (0: workers + queue; then 503)"},
    {"disk-reserve", K_BYTES, AT(disk_reserve), 0, UINT64_MAX,
     "free bytes kept on the store's disk: an upload or scene that could pass it is 507"},
};
#define NSETTINGS (sizeof settings / sizeof settings[0])

bool vtd_parse_bytes(const char *s, uint64_t *out)
{
    char *end;
    errno = 0;
    if (!s || !isdigit((unsigned char)s[0]))
        return false;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno)
        return false;
    uint64_t mul = 1;
    switch (*end) {
    case 0: break;
    case 'k':
    case 'K': mul = 1ull << 10; break;
    case 'm':
    case 'M': mul = 1ull << 20; break;
    case 'g':
    case 'G': mul = 1ull << 30; break;
    case 't':
    case 'T': mul = 1ull << 40; break;
    default: return false;
    }
    const char *rest = *end ? end + 1 : end;
    if (*rest && strcmp(rest, "B") != 0 && strcmp(rest, "iB") != 0)
        return false;
    if (v > UINT64_MAX / mul)
        return false;
    *out = v * mul;
    return true;
}

static const struct setting *find(const char *name, size_t n)
{
    for (size_t i = 0; i < NSETTINGS; i++) {
        if (strlen(settings[i].name) == n && strncmp(settings[i].name, name, n) == 0)
            return &settings[i];
    }
    return NULL;
}

/* Sets one value; `where` names its source for the message. */
static enum vt_status set(struct vtd_config *cfg, const struct setting *s, const char *value,
                          const char *where, struct vt_error *err)
{
    void *field = (char *)cfg + s->offset;
    switch (s->kind) {
    case K_STR: {
        char *v = strdup(value);
        if (!v)
            return vt_fail_nomem(err);
        free(*(char **)field);
        *(char **)field = v;
        return VT_OK;
    }
    case K_BOOL:
        if (!strcmp(value, "1") || !strcasecmp(value, "yes") || !strcasecmp(value, "true") ||
            !strcasecmp(value, "on"))
            *(bool *)field = true;
        else if (!strcmp(value, "0") || !strcasecmp(value, "no") || !strcasecmp(value, "false") ||
                 !strcasecmp(value, "off"))
            *(bool *)field = false;
        else {
            return vt_fail(err, VT_ERR_INVALID, where, 0, 0, "%s takes yes or no, got '%s'",
                           s->name, value);
        }
        return VT_OK;
    case K_UINT:
    case K_BYTES: {
        uint64_t v = 0;
        bool ok;
        if (s->kind == K_BYTES) {
            ok = vtd_parse_bytes(value, &v);
        } else {
            char *end;
            errno = 0;
            v = strtoull(value, &end, 10);
            ok = isdigit((unsigned char)value[0]) && !*end && !errno;
        }
        if (!ok || v < s->min || v > s->max) {
            if (s->kind == K_BYTES)
                return vt_fail(err, VT_ERR_INVALID, where, 0, 0,
                               "%s takes a size (like 256M), got '%s'", s->name, value);
            return vt_fail(err, VT_ERR_INVALID, where, 0, 0,
                           "%s takes a number from %llu to %llu, got '%s'", s->name,
                           (unsigned long long)s->min, (unsigned long long)s->max, value);
        }
        if (s->kind == K_BYTES)
            *(uint64_t *)field = v;
        else
            *(unsigned *)field = (unsigned)v;
        return VT_OK;
    }
    }
    return vt_fail(err, VT_ERR_INVALID, where, 0, 0, "%s: unknown kind of setting", s->name);
}

static char *trim(char *s)
{
    while (isspace((unsigned char)*s))
        s++;
    size_t n = strlen(s);
    while (n && isspace((unsigned char)s[n - 1]))
        s[--n] = 0;
    return s;
}

static enum vt_status load_file(struct vtd_config *cfg, const char *path, struct vt_error *err)
{
    FILE *f = fopen(path, "re");
    if (!f) {
        return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "cannot read config file %s: %s", path,
                       strerror(errno));
    }
    char line[4096];
    unsigned no = 0;
    enum vt_status st = VT_OK;
    while (st == VT_OK && fgets(line, sizeof line, f)) {
        no++;
        char where[512];
        snprintf(where, sizeof where, "%s:%u", path, no);
        if (!strchr(line, '\n') && !feof(f)) {
            st = vt_fail(err, VT_ERR_INVALID, where, 0, 0, "line too long");
            break;
        }
        char *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        char *s = trim(line);
        if (!*s)
            continue;
        char *eq = strchr(s, '=');
        if (!eq) {
            st = vt_fail(err, VT_ERR_INVALID, where, 0, 0, "expected 'name = value'");
            break;
        }
        *eq = 0;
        char *key = trim(s), *value = trim(eq + 1);
        const struct setting *one = find(key, strlen(key));
        if (!one || !strcmp(key, "config")) {
            st = vt_fail(err, VT_ERR_INVALID, where, 0, 0, "unknown setting '%s'", key);
            break;
        }
        st = set(cfg, one, value, where, err);
    }
    fclose(f);
    return st;
}

static void env_name(const struct setting *s, char *out, size_t size)
{
    size_t n = (size_t)snprintf(out, size, "VITRINED_%s", s->name);
    for (size_t i = 9; i < n && i < size; i++)
        out[i] = out[i] == '-' ? '_' : (char)toupper((unsigned char)out[i]);
}

static void usage(FILE *to)
{
    fputs("usage: vitrined [--listen 127.0.0.1:8080] [--data ./data] [--token T] [--config FILE] "
          "[options]\n\nEvery setting can also be given as VITRINED_NAME in the environment or "
          "as 'name = value'\nin the config file; the command line wins over the environment, "
          "which wins over the file.\n\n  --config FILE          read settings from FILE "
          "(also VITRINED_CONFIG)\n"
          "  --print-config         print the settings in effect (token hidden) and exit\n",
          to);
    for (size_t i = 0; i < NSETTINGS; i++) {
        char flag[64];
        snprintf(flag, sizeof flag, "--%s%s", settings[i].name,
                 settings[i].kind == K_BOOL    ? ""
                 : settings[i].kind == K_BYTES ? " SIZE"
                 : settings[i].kind == K_UINT  ? " N"
                                               : " VALUE");
        fprintf(to, "  %-22s %s\n", flag, settings[i].help);
    }
}

/* cors-origins: "*" or origins as browsers send them (scheme://host[:port], no path), each
 * checked, so that a typo is said at start rather than never matching. */
static enum vt_status cors_ok(const char *list, struct vt_error *err)
{
    const char *p = list;
    while (*p) {
        size_t n = strcspn(p, ",");
        char one[256];
        size_t a = 0, b = n;
        while (a < b && isspace((unsigned char)p[a]))
            a++;
        while (b > a && isspace((unsigned char)p[b - 1]))
            b--;
        if (b - a >= sizeof one) {
            return vt_fail(err, VT_ERR_INVALID, "cors-origins", 0, 0,
                           "an origin longer than %zu bytes", sizeof one);
        }
        memcpy(one, p + a, b - a);
        one[b - a] = 0;
        const char *host = !strncmp(one, "https://", 8)  ? one + 8
                           : !strncmp(one, "http://", 7) ? one + 7
                                                         : NULL;
        size_t hl = host ? strlen(host) : 0;
        bool default_port = host && ((one[4] == 's' && hl > 4 && !strcmp(host + hl - 4, ":443")) ||
                                     (one[4] == ':' && hl > 3 && !strcmp(host + hl - 3, ":80")));
        if (default_port) {
            return vt_fail(err, VT_ERR_INVALID, "cors-origins", 0, 0,
                           "'%s' names its scheme's default port, which browsers leave out of "
                           "Origin: write it without",
                           one);
        }
        if (strcmp(one, "*") != 0 &&
            (!host || !*host ||
             strspn(host, "abcdefghijklmnopqrstuvwxyz0123456789.-:[]") != strlen(host))) {
            return vt_fail(err, VT_ERR_INVALID, "cors-origins", 0, 0,
                           "'%s' is not an origin (http://host[:port] or https://host[:port], "
                           "lower case, no path) nor *",
                           one);
        }
        p += n;
        if (*p == ',')
            p++;
    }
    return VT_OK;
}

static void print_config(const struct vtd_config *cfg)
{
    for (size_t i = 0; i < NSETTINGS; i++) {
        const struct setting *s = &settings[i];
        const void *field = (const char *)cfg + s->offset;
        switch (s->kind) {
        case K_STR: {
            const char *v = *(char *const *)field;
            if (!strcmp(s->name, "token") && v)
                v = "(set)"; /* never printed */
            printf("%s = %s\n", s->name, v ? v : "");
            break;
        }
        case K_BOOL: printf("%s = %s\n", s->name, *(const bool *)field ? "yes" : "no"); break;
        case K_UINT: printf("%s = %u\n", s->name, *(const unsigned *)field); break;
        case K_BYTES:
            printf("%s = %llu\n", s->name, (unsigned long long)*(const uint64_t *)field);
            break;
        }
    }
}

enum vt_status vtd_config_load(struct vtd_config *cfg, int argc, char **argv, bool *done,
                               struct vt_error *err)
{
    *done = false;
    memset(cfg, 0, sizeof *cfg);
    cfg->listen = strdup("127.0.0.1:8080");
    cfg->data = strdup("./data");
    cfg->workers = 2;
    cfg->queue = 16;
    cfg->threads = 2;
    cfg->max_upload = 256ull << 20;
    cfg->max_files = 256;
    cfg->max_inflated = 1ull << 30;
    cfg->convert_cpu = 120;
    cfg->convert_memory = 4ull << 30;
    cfg->convert_timeout = 300;
    cfg->header_timeout = 10;
    cfg->idle_timeout = 30;
    cfg->max_connections = 512;
    cfg->max_per_ip = 64;
    cfg->page_size = 100;
    cfg->map_cache = 256ull << 20;
    cfg->thumbnail_renderers = 1;
    cfg->thumbnail_queue = 64;
    cfg->thumbnail_timeout = 30;
    cfg->thumbnail_memory = 8ull << 30;
    cfg->thumbnail_models = 1ull << 30;
    cfg->thumbnail_cache = 32ull << 20;
    cfg->min_rate = 1024;
    cfg->min_rate_seconds = 10;
    cfg->response_memory = 256ull << 20;
    cfg->primitive_cache = 64ull << 20;
    cfg->primitive_vertices = 256u << 10;
    cfg->http_workers = 2;
    cfg->http_queue = 256;
    cfg->body_memory = 256ull << 20;
    cfg->disk_reserve = 1ull << 30;
    if (!cfg->listen || !cfg->data)
        return vt_fail_nomem(err);

    /* The config file first: --config on the command line, else VITRINED_CONFIG. */
    const char *file = getenv("VITRINED_CONFIG");
    bool print = false;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--config") && i + 1 < argc)
            file = argv[++i];
        else if (!strncmp(argv[i], "--config=", 9))
            file = argv[i] + 9;
        else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            *done = true;
            return VT_OK;
        } else if (!strcmp(argv[i], "--version")) {
            printf("vitrined %s\n", VT_VERSION_STRING);
            *done = true;
            return VT_OK;
        }
    }
    enum vt_status st = file && *file ? load_file(cfg, file, err) : VT_OK;
    if (st != VT_OK)
        return st;
    for (size_t i = 0; i < NSETTINGS; i++) {
        char name[64];
        env_name(&settings[i], name, sizeof name);
        const char *v = getenv(name);
        if (v && (st = set(cfg, &settings[i], v, name, err)) != VT_OK)
            return st;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strncmp(a, "--", 2) != 0) {
            return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "unexpected argument '%s' (see --help)",
                           a);
        }
        a += 2;
        const char *eq = strchr(a, '=');
        size_t n = eq ? (size_t)(eq - a) : strlen(a);
        if (n == 6 && !strncmp(a, "config", 6)) {
            if (!eq)
                i++;
            continue;
        }
        if (n == 12 && !strncmp(a, "print-config", 12) && !eq) {
            print = true;
            continue;
        }
        const struct setting *s = find(a, n);
        bool no =
            !s && n > 3 && !strncmp(a, "no-", 3) && (s = find(a + 3, n - 3)) && s->kind == K_BOOL;
        if (!s) {
            return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "unknown option '%s' (see --help)",
                           argv[i]);
        }
        const char *value;
        if (s->kind == K_BOOL && !eq)
            value = no ? "no" : "yes";
        else if (eq)
            value = eq + 1;
        else if (i + 1 < argc)
            value = argv[++i];
        else {
            return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "--%s needs a value", s->name);
        }
        char where[80];
        snprintf(where, sizeof where, "--%s", s->name);
        if ((st = set(cfg, s, value, where, err)) != VT_OK)
            return st;
    }
    if (cfg->token && !*cfg->token) {
        free(cfg->token);
        cfg->token = NULL;
    }
    if (cfg->cors_origins && (st = cors_ok(cfg->cors_origins, err)) != VT_OK)
        return st;
    if (print) {
        print_config(cfg);
        *done = true;
    }
    return VT_OK;
}

void vtd_config_destroy(struct vtd_config *cfg)
{
    for (size_t i = 0; i < NSETTINGS; i++) {
        if (settings[i].kind == K_STR) {
            char **f = (char **)((char *)cfg + settings[i].offset);
            free(*f);
            *f = NULL;
        }
    }
}
