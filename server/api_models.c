/* The models of the API: GET /api/models (a page of the catalog), GET and DELETE
 * /api/models/ID, and a model's files (/api/models/ID/NAME, textures/NAME). Uploads are in
 * upload.c, thumbnails in api_thumbs.c. */
#define _GNU_SOURCE
#include "daemon.h"

#include "catalog.h"
#include "mapcache.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* What the API shows of a model: its meta.json with urls and stats. */
cJSON *vtd_model_json(const cJSON *meta)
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

static cJSON *read_meta(struct vtd_server *sv, const char *id)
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
static bool page_args(struct vtd_request *rq, size_t *offset, size_t *limit)
{
    struct vtd_server *sv = rq->sv;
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
void vtd_page_links(cJSON *b, const char *path, size_t total, size_t offset, size_t limit)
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
    struct vtd_request *rq = t->user;
    cJSON *b = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(b, "models");
    size_t total = vtd_catalog_page(rq->sv->catalog, rq->t_offset, rq->t_limit, arr);
    vtd_page_links(b, "/api/models", total, rq->t_offset, rq->t_limit);
    vtd_task_json(rq, MHD_HTTP_OK, b);
}

/* A list's page (?offset=&limit=, read here) made by run on the pool. */
enum MHD_Result vtd_list_page(struct vtd_request *rq, void (*run)(struct vtd_task *))
{
    if (!page_args(rq, &rq->t_offset, &rq->t_limit))
        return vtd_fail(rq, VTD_E_BAD_REQUEST, "offset takes a number, limit a number from 1");
    return vtd_run_on_pool(rq, run, vtd_answer_json);
}

/* The model's meta.json (up to 16 MiB) read and parsed on the pool. */
static void run_get_model(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    if (vtd_task_over_budget(rq))
        return;
    cJSON *meta = read_meta(rq->sv, rq->target);
    cJSON *m = meta ? vtd_model_json(meta) : NULL;
    cJSON_Delete(meta);
    if (!m)
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such model");
    else
        vtd_task_json(rq, MHD_HTTP_OK, m);
}

enum MHD_Result vtd_list_models(struct vtd_request *rq, const struct vtd_path *p)
{
    (void)p;
    return vtd_list_page(rq, run_list_models);
}

enum MHD_Result vtd_get_model(struct vtd_request *rq, const struct vtd_path *p)
{
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
    return vtd_run_on_pool_big(rq, run_get_model, vtd_answer_json); /* meta.json may be MBs */
}

/* GET /api/models/ID/NAME (textures/NAME too: they are written beside model.gltf). The URL
 * arrives percent-decoded and with dot segments kept: the name must be a plain file name,
 * checked by the store, or nothing is opened. */
enum MHD_Result vtd_get_model_file(struct vtd_request *rq, const struct vtd_path *p)
{
    struct vtd_server *sv = rq->sv;
    const char *id = p->id, *name = p->rest;
    if (!strncmp(name, "textures/", 9))
        name += 9;
    if (!vtd_name_valid(name))
        return vtd_fail(rq, VTD_E_NOT_FOUND, "no such file");
    int fd;
    struct stat st;
    struct vt_error err;
    if (strcmp(name, "meta.json") == 0 ||
        vtd_store_open_file(sv->store, id, name, &fd, &st, &err) != VT_OK)
        return vtd_fail(rq, VTD_E_NOT_FOUND, "no such model or file");
    struct vtd_file_opts o = {
        vtd_content_type(name), "public, max-age=31536000, immutable", NULL, -1, {0}, NULL};
    if ((strcmp(name, "model.gltf") == 0 || strcmp(name, "model.bin") == 0) &&
        vtd_accepts_gzip(rq->c) && !vtd_header(rq->c, MHD_HTTP_HEADER_RANGE)) {
        char gzname[32];
        snprintf(gzname, sizeof gzname, "%s.gz", name);
        if (vtd_store_open_file(sv->store, id, gzname, &o.gz_fd, &o.gz_st, &err) != VT_OK)
            o.gz_fd = -1;
    }
    return vtd_serve_fd(rq, fd, &st, &o);
}

/* Removing a model's files (thousands of thumbnails and textures, perhaps) runs on the pool. */
static void run_delete_model(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    struct vtd_server *sv = rq->sv;
    const char *id = rq->target;
    struct vt_error err;
    if (vtd_store_remove(sv->store, id, &err) != VT_OK) {
        if (strstr(err.message, strerror(ENOENT))) {
            vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such model");
            return;
        }
        fprintf(stderr, "vitrined: req=%lu delete %s: %s\n", rq->id, id, err.message);
        vtd_task_fail(rq, VTD_E_STORE, "%s", err.message);
        return;
    }
    vtd_catalog_remove(sv->catalog, id);
    /* A mapping keeps its file's blocks allocated: let the deleted model's go now (unless a
     * download is still reading them); hot files are mapped again on their next request. */
    vtd_mapcache_trim(sv->maps);
    snprintf(rq->note, sizeof rq->note, "deleted=%s", id);
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "deleted", id);
    vtd_task_json(rq, MHD_HTTP_OK, b);
}

enum MHD_Result vtd_delete_model(struct vtd_request *rq, const struct vtd_path *p)
{
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
    return vtd_run_on_pool(rq, run_delete_model, vtd_answer_json);
}
