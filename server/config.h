/* vitrined's settings: built-in defaults, then a config file, then the environment, then the
 * command line; each later source overrides the earlier ones (see README's "Configuration").
 *
 * Every setting has one name used everywhere: `--max-upload 256M` on the command line,
 * `max-upload = 256M` in the file, VITRINED_MAX_UPLOAD=256M in the environment. */
#ifndef VITRINE_SERVER_CONFIG_H
#define VITRINE_SERVER_CONFIG_H

#include <vitrine/vitrine.h>

#include <stdbool.h>
#include <stdint.h>

struct vtd_config {
    char *listen;          /* HOST:PORT, IPv4 [127.0.0.1:8080] */
    char *data;            /* the store's directory [./data] */
    char *token;           /* bearer token for uploads and deletes [none] */
    char *cors_origins;    /* origins whose pages may read the API, comma-separated, or * [none] */
    char *web;             /* the viewer's static files [beside the binary, or the install's] */
    char *worker;          /* the conversion program [vitrined-worker beside vitrined] */
    char *seed;            /* an OBJ published when the store is empty [none] */
    bool allow_no_token;   /* permit a non-loopback address without a token [no] */
    unsigned workers;      /* conversions at once [2] */
    unsigned queue;        /* conversions waiting at most; past it 503 [16] */
    unsigned threads;      /* parser threads per conversion [2] */
    uint64_t max_upload;   /* request body bytes [256M] */
    unsigned max_files;    /* files in one upload, zip entries included [256] */
    uint64_t max_inflated; /* bytes after gunzip/unzip, all files together [1G] */
    unsigned convert_cpu;  /* CPU seconds per conversion [120] */
    uint64_t convert_memory;      /* address space per conversion [4G] */
    unsigned convert_timeout;     /* wall-clock seconds per conversion [300] */
    unsigned header_timeout;      /* seconds a client may take to send a request's headers [10] */
    unsigned idle_timeout;        /* seconds of silence before a connection is closed [30] */
    unsigned max_connections;     /* [512] */
    unsigned max_per_ip;          /* connections from one address [64] */
    unsigned http_threads;        /* libmicrohttpd polling threads [0: one per CPU, at most 8] */
    uint64_t map_cache;           /* bytes of served files kept mapped between requests [256M] */
    unsigned page_size;           /* models per page of GET /api/models, at most [100] */
    bool quiet;                   /* no per-request log lines [no] */
    char *renderer;               /* the thumbnail renderer [vitrined-render beside vitrined] */
    unsigned thumbnail_renderers; /* renderer processes [1] */
    unsigned thumbnail_queue;     /* thumbnails waiting at most; past it 503 [64] */
    unsigned thumbnail_timeout;   /* seconds per thumbnail before its renderer is killed [30] */
    uint64_t thumbnail_memory;    /* address space per renderer [8G] */
    uint64_t thumbnail_models;    /* GL memory for models kept loaded, per renderer [1G] */
    uint64_t thumbnail_cache;     /* disk bytes of thumbnails kept per model [32M] */
    char *server_name;            /* names clients use in Host, comma-separated [none] */
    uint64_t min_rate;            /* bytes/s a body or response must move, at least [1K] */
    unsigned min_rate_seconds;    /* ... measured over this many seconds [10] */
    uint64_t response_memory;     /* response bytes held in memory at most, all together [256M] */
    uint64_t primitive_cache;     /* bytes of built primitives kept between GETs [64M] */
    unsigned primitive_vertices;  /* vertices one GET of a primitive may build [262144] */
    unsigned http_workers;        /* threads doing requests' heavy work (compose, build) [2] */
    unsigned http_queue;          /* such requests waiting at most; past it 503 [256] */
    uint64_t body_memory;         /* scene bodies held in memory at most, all together [256M] */
    unsigned max_receiving;       /* uploads receiving their bodies at once [0: workers + queue] */
    uint64_t disk_reserve;        /* free bytes the store's disk keeps; writes past it 507 [1G] */
};

/* Fills cfg from the sources above. A bad value is VT_ERR_INVALID with err naming its source
 * as the location (the file's "path:line", the variable or the flag) and what is wrong; a file
 * that cannot be read VT_ERR_IO. *done is true (with VT_OK) when --help, --version or
 * --print-config printed what was asked and there is nothing to run. Caller frees with
 * vtd_config_destroy, whatever is returned. */
enum vt_status vtd_config_load(struct vtd_config *cfg, int argc, char **argv, bool *done,
                               struct vt_error *err);
void vtd_config_destroy(struct vtd_config *cfg);

/* Parses "256M", "1G", "4096" (K, M, G as powers of 1024). */
bool vtd_parse_bytes(const char *s, uint64_t *out);

#endif
