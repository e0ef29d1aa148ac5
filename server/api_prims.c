/* GET /api/primitives/{type}.gltf|.bin: a primitive (box, sphere, line, text...) built from the
 * query on the pool, at most primitive-vertices vertices, kept in the primitive cache
 * (primcache.h) and served from it; scenes' primitives (api_scenes.c) go through the same
 * cache. */
#define _GNU_SOURCE
#include "daemon.h"

#include "primcache.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <vitrine/vitrine.h>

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
enum MHD_Result vtd_send_prim(struct vtd_request *rq, const struct vtd_prim *p, bool gltf,
                              const char *cache)
{
    char etag[48];
    snprintf(etag, sizeof etag, "%s%s\"", p->etag, gltf ? "g" : "b");
    const char *inm = vtd_header(rq->c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    struct MHD_Response *r;
    unsigned status = MHD_HTTP_OK;
    uint64_t bytes = 0;
    if (inm && vtd_etag_matches(inm, etag)) {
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
        vtd_common_headers(r, gltf ? "model/gltf+json" : "application/octet-stream");
    }
    if (!r)
        return MHD_NO;
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, cache);
    return vtd_queue(rq, status, r, bytes);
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
void vtd_cache_prim_as(struct vtd_request *rq, struct vt_primitive_mesh *p, const char *uri,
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
        vtd_task_fail(rq, VTD_E_INTERNAL, "out of memory");
}

/* The query as the client spelled it, as a cache alias: TYPE.bin?K=V&... */
static char *spelled_uri(struct vtd_request *rq, const char *type)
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
    struct vtd_request *rq = t->user;
    struct vtd_server *sv = rq->sv;
    const char *type = rq->t_file;
    struct vt_primitive_mesh *p;
    struct vt_error err = {0};
    if (vtd_task_over_budget(rq))
        return;
    enum vt_status st =
        vt_primitive_create_limited(&p, type, vtd_copied_arg, rq, sv->cfg.primitive_vertices, &err);
    if (st == VT_ERR_LIMIT) {
        vtd_task_fail(
            rq, VTD_E_LIMIT,
            "%s (a GET builds at most %u: primitive-vertices; a scene's primitives may be "
            "larger)",
            err.message, sv->cfg.primitive_vertices);
        return;
    }
    if (st != VT_OK) {
        vtd_task_fail(rq, VTD_E_BAD_PARAMETER, "%s", err.message);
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
        vtd_task_fail(rq, VTD_E_INTERNAL, "out of memory");
        return;
    }
    snprintf(uri, urin, "%s.bin?%s", type, q);
    vtd_cache_prim_as(rq, p, uri, uri, alias);
    free(uri);
    free(alias);
}

static enum MHD_Result answer_primitive(struct vtd_server *sv, struct vtd_request *rq)
{
    (void)sv;
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    const struct vtd_prim *p = rq->t_prim;
    rq->t_prim = NULL;
    return vtd_send_prim(rq, p, rq->t_gltf, "public, max-age=86400");
}

/* A primitive built from the query: the manifest, whose buffer is {type}.bin with the same
 * (canonical) query, or that buffer. Both are a function of the canonical query and this
 * version: an ETag from them, cached for a day. Built on the pool (at most primitive-vertices
 * vertices) and kept in the primitive cache, found again by its canonical query or the query as
 * this client spelled it; a repeat is answered here without building anything. */
enum MHD_Result vtd_get_primitive(struct vtd_request *rq, const struct vtd_path *path)
{
    struct vtd_server *sv = rq->sv;
    const char *name = path->rest;
    char type[24];
    const char *dot = strrchr(name, '.');
    size_t n = dot ? (size_t)(dot - name) : 0;
    bool gltf = dot && !strcmp(dot, ".gltf"), bin = dot && !strcmp(dot, ".bin");
    if (!n || n >= sizeof type || (!gltf && !bin))
        return vtd_fail(rq, VTD_E_NOT_FOUND,
                        "no such primitive: ask for /api/primitives/TYPE.gltf");
    memcpy(type, name, n);
    type[n] = 0;
    const char *const *allowed = vt_primitive_params(type);
    if (!allowed)
        return vtd_fail(rq, VTD_E_NOT_FOUND,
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
        return vtd_fail(rq, VTD_E_BAD_PARAMETER, msg);
    }
    if (!vtd_copy_args(rq))
        return vtd_fail(rq, VTD_E_BAD_PARAMETER, "a primitive takes at most 15 parameters");
    snprintf(rq->t_file, sizeof rq->t_file, "%s", type);
    rq->t_gltf = gltf;
    char *alias = spelled_uri(rq, type), *key = alias ? prim_key(alias) : NULL;
    const struct vtd_prim *p = key ? vtd_primcache_get(sv->prims, key) : NULL;
    free(alias);
    free(key);
    if (p) {
        snprintf(rq->note, sizeof rq->note, "primitive=cached");
        return vtd_send_prim(rq, p, gltf, "public, max-age=86400");
    }
    return vtd_run_on_pool_big(rq, run_primitive, answer_primitive);
}
