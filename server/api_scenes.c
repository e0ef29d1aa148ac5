/* Scenes and boards: POST /api/scenes, POST /api/boards (a board's description becomes a
 * scene), GET/PUT/DELETE /api/scenes/ID, GET /api/scenes (a page), and a scene's composed
 * files: scene.gltf, instances.bin and primitive/INDEX.gltf|.bin, made once per stored version
 * into scenes/ID.d/ (vtd_scene_composed) and served as files. Checking and composing are in
 * scene.c and board.c; everything heavy runs on the pool. Scene thumbnails: api_thumbs.c. */
#define _GNU_SOURCE
#include "daemon.h"

#include "board.h"
#include "primcache.h"
#include "scene.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define SCENE_MAX_BODY (16u << 20)

/* A scene's or board's body being received: the request's context. */
struct scene_body {
    char *text;
    size_t len, cap; /* cap counted in sv->bodies while held */
    bool board;      /* POST /api/boards: the body describes a board */
};

static void scene_body_free(struct vtd_request *rq)
{
    struct scene_body *sb = rq->ctx;
    atomic_fetch_sub(&rq->sv->bodies, sb->cap);
    free(sb->text);
    free(sb);
    rq->ctx = NULL;
}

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
static bool scene_small_file(struct vtd_server *sv, const char *id, const char *rel, char **buf,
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
static bool scene_fresh(struct vtd_server *sv, const char *id, const struct stat *st)
{
    char stamp[64], *had = NULL;
    scene_stamp(st, stamp);
    bool fresh = scene_small_file(sv, id, "version", &had, NULL, 64) && !strcmp(had, stamp);
    free(had);
    return fresh;
}

/* Every model that ID.d/models names (one id a line) is still stored. */
static bool scene_models_stored(struct vtd_server *sv, const char *id)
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
    cJSON_ArrayForEach(in, insts)
        n++;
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
            vtd_scene_file_write_for(f->store, f->id, f->version, rel, json, strlen(json), &err) ==
                VT_OK;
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
bool vtd_scene_composed(struct vtd_request *rq, const char *id, struct stat *st, cJSON **doc_out)
{
    struct vtd_server *sv = rq->sv;
    /* Composed already: nothing to read (the document may be 16 MiB) unless it is wanted. */
    if (!doc_out && vtd_scene_stat(sv->store, id, st, NULL) == VT_OK && scene_fresh(sv, id, st) &&
        scene_models_stored(sv, id))
        return true;
    char *text;
    size_t n;
    if (vtd_scene_read(sv->store, id, &text, &n, st, NULL) != VT_OK) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such scene");
        return false;
    }
    bool fresh = doc_out && scene_fresh(sv, id, st) && scene_models_stored(sv, id);
    cJSON *doc = cJSON_ParseWithLength(text, n); /* checked when it was stored */
    free(text);
    if (!doc) {
        vtd_task_fail(rq, VTD_E_SCENE_BROKEN, "the stored scene is not JSON");
        return false;
    }
    if (!fresh) {
        char msg[800];
        char *json = NULL, *models = NULL, *summary = NULL, stamp[64];
        uint8_t *data = NULL;
        size_t size = 0;
        struct scene_files files = {sv->store, id, st, true};
        struct vt_error why;
        if (vtd_scene_compose(&json, &data, &size, sv->store, doc, keep_scene_file, &files, &why) !=
            VT_OK) {
            cJSON_Delete(doc);
            vtd_task_fail(rq, VTD_E_SCENE_BROKEN, "%s", vt_error_string(&why, msg, sizeof msg));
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
            vtd_task_fail(rq, VTD_E_IO, "cannot write the scene's composed files");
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
    struct vtd_request *rq = t->user;
    struct vtd_server *sv = rq->sv;
    char(*ids)[VTD_ID_LEN + 1];
    time_t *mtimes;
    size_t total;
    struct vt_error err = {0};
    if (vtd_scene_list(sv->store, &ids, &mtimes, &total, &err) != VT_OK) {
        vtd_task_fail(rq, VTD_E_STORE, "%s", err.message);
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
            if (!vtd_scene_composed(rq, ids[i], &st, &doc)) {
                rq->t_err = VTD_E_NONE; /* deleted since the listing, or broken: not listed */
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
    vtd_page_links(b, "/api/scenes", total, rq->t_offset, rq->t_limit);
    rq->note[0] = 0;
    vtd_task_json(rq, MHD_HTTP_OK, b);
}

/* POST /api/scenes, PUT /api/scenes/ID or POST /api/boards: the body is collected (at most 16
 * MiB), then checked, stored and composed on the pool. */
static enum MHD_Result scene_begin(struct vtd_request *rq, const char *id, bool board)
{
    struct vtd_server *sv = rq->sv;
    const char *len = vtd_header(rq->c, MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (len && strtoull(len, NULL, 10) > SCENE_MAX_BODY)
        return vtd_fail(rq, VTD_E_TOO_LARGE, "a scene document is at most 16 MiB");
    if (atomic_load(&sv->bodies) > sv->cfg.body_memory) {
        rq->retry_after = 5;
        return vtd_fail(rq, VTD_E_BUSY,
                        "the server holds as many request bodies as it may (body-memory); try "
                        "again shortly");
    }
    /* A scene stores its document and composes beside it (instances, primitives' buffers). */
    if (!vtd_disk_room(sv, 8 * (uint64_t)SCENE_MAX_BODY))
        return vtd_fail(rq, VTD_E_DISK_FULL, "the store's disk is nearly full (disk-reserve)");
    struct scene_body *sb = calloc(1, sizeof *sb);
    if (!sb)
        return MHD_NO;
    sb->board = board;
    rq->ctx = sb;
    rq->ctx_free = scene_body_free;
    if (id)
        snprintf(rq->target, sizeof rq->target, "%s", id);
    vtd_conn_phase(sv, rq, VTD_CONN_BODY);
    return MHD_YES;
}

enum MHD_Result vtd_scene_post(struct vtd_request *rq, const struct vtd_path *p)
{
    (void)p;
    return scene_begin(rq, NULL, false);
}

enum MHD_Result vtd_board_post(struct vtd_request *rq, const struct vtd_path *p)
{
    (void)p;
    return scene_begin(rq, NULL, true);
}

enum MHD_Result vtd_scene_put(struct vtd_request *rq, const struct vtd_path *p)
{
    return scene_begin(rq, p->id, false);
}

enum MHD_Result vtd_scene_body(struct vtd_request *rq, const char *data, size_t n)
{
    struct scene_body *sb = rq->ctx;
    if (sb->len + n > SCENE_MAX_BODY)
        return vtd_fail(rq, VTD_E_TOO_LARGE, "a scene document is at most 16 MiB");
    if (sb->len + n + 1 > sb->cap) {
        size_t cap = (sb->len + n + 1) * 2;
        if (cap > SCENE_MAX_BODY + 1)
            cap = SCENE_MAX_BODY + 1;
        /* Counted while held: past body-memory, the body is refused (its rest dropped). */
        if (atomic_fetch_add(&rq->sv->bodies, cap - sb->cap) + (cap - sb->cap) >
            rq->sv->cfg.body_memory) {
            atomic_fetch_sub(&rq->sv->bodies, cap - sb->cap);
            rq->retry_after = 5;
            return vtd_fail(rq, VTD_E_BUSY,
                            "the server holds as many request bodies as it may (body-memory); "
                            "try again shortly");
        }
        char *b = realloc(sb->text, cap);
        if (!b) {
            atomic_fetch_sub(&rq->sv->bodies, cap - sb->cap);
            return MHD_NO;
        }
        sb->text = b;
        sb->cap = cap;
    }
    memcpy(sb->text + sb->len, data, n);
    sb->len += n;
    sb->text[sb->len] = 0;
    return MHD_YES;
}

/* The check's verdict as HTTP: a document too large 413, too much work 422, else 400. */
static void scene_refused(struct vtd_request *rq, enum vtd_scene_verdict v, const char *msg)
{
    const struct scene_body *sb = rq->ctx;
    if (v == VTD_SCENE_TOO_LARGE)
        vtd_task_fail(rq, VTD_E_TOO_LARGE, "%s", msg);
    else if (v == VTD_SCENE_TOO_MUCH_WORK)
        vtd_task_fail(rq, VTD_E_LIMIT, "%s", msg);
    else
        vtd_task_fail(rq, sb->board ? VTD_E_BAD_BOARD : VTD_E_BAD_SCENE, "%s", msg);
}

static void run_scene_store(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    struct scene_body *sb = rq->ctx;
    struct vtd_server *sv = rq->sv;
    char msg[800];
    struct vt_error why;
    cJSON *report = NULL;
    struct stat st;
    if (rq->target[0] && vtd_scene_stat(sv->store, rq->target, &st, NULL) != VT_OK) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such scene");
        return;
    }
    if (sb->board) {
        /* The board's scene replaces the body: checked and stored like any scene. */
        cJSON *scene;
        if (vtd_board_scene(&scene, &report, sb->text ? sb->text : "", sb->len, &why) != VT_OK) {
            vtd_task_fail(rq, VTD_E_BAD_BOARD, "%s", vt_error_string(&why, msg, sizeof msg));
            return;
        }
        char *text = cJSON_PrintUnformatted(scene);
        cJSON_Delete(scene);
        if (!text) {
            cJSON_Delete(report);
            vtd_task_fail(rq, VTD_E_INTERNAL, "out of memory");
            return;
        }
        free(sb->text);
        sb->text = text;
        sb->len = strlen(text);
    }
    enum vtd_scene_verdict verdict;
    cJSON *doc;
    if (vtd_scene_check_ex(&doc, sb->text ? sb->text : "", sb->len, sv->store, &verdict, &why) !=
        VT_OK) {
        cJSON_Delete(report);
        scene_refused(rq, verdict, vt_error_string(&why, msg, sizeof msg));
        return;
    }
    cJSON_Delete(doc);
    bool created = !rq->target[0];
    char id[VTD_ID_LEN + 1];
    if (created && !vtd_new_id(id)) {
        cJSON_Delete(report);
        vtd_task_fail(rq, VTD_E_IO, "no random id");
        return;
    }
    if (!created)
        snprintf(id, sizeof id, "%s", rq->target);
    struct vt_error err;
    if (vtd_scene_write(sv->store, id, sb->text, sb->len, &err) != VT_OK) {
        cJSON_Delete(report);
        fprintf(stderr, "vitrined: req=%lu scene %s: %s\n", rq->id, id, err.message);
        vtd_task_fail(rq, VTD_E_STORE, "cannot store the scene");
        return;
    }
    /* Composed now, once: its GETs then serve files. (A failure here is not the upload's: the
     * first GET composes again and says what is wrong.) */
    if (!vtd_scene_composed(rq, id, &st, NULL)) {
        fprintf(stderr, "vitrined: req=%lu scene %s stored, not composed: %s\n", rq->id, id,
                rq->t_msg);
        rq->t_err = VTD_E_NONE;
    }
    snprintf(rq->note, sizeof rq->note, "scene=%s", id);
    snprintf(rq->location, sizeof rq->location, "/api/scenes/%s", id);
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "id", id);
    cJSON_AddItemToObject(b, "urls", scene_urls(id));
    if (report)
        cJSON_AddItemToObject(b, "counts", report);
    vtd_task_json(rq, created ? MHD_HTTP_CREATED : MHD_HTTP_OK, b);
}

enum MHD_Result vtd_scene_finish(struct vtd_request *rq)
{
    return vtd_run_on_pool(rq, run_scene_store, vtd_answer_json);
}

/* Sends bytes (taken) with an ETag from the scene file's identity and what they are. */
static enum MHD_Result send_scene_bytes(struct vtd_request *rq, const struct stat *st,
                                        const char *kind, void *data, size_t n, const char *type)
{
    char etag[96];
    snprintf(etag, sizeof etag, "\"s%llx-%llx-%llx%.24s\"", (unsigned long long)st->st_ino,
             (unsigned long long)st->st_mtim.tv_sec, (unsigned long long)st->st_mtim.tv_nsec, kind);
    const char *inm = vtd_header(rq->c, MHD_HTTP_HEADER_IF_NONE_MATCH);
    struct MHD_Response *r;
    unsigned status = MHD_HTTP_OK;
    if (inm && vtd_etag_matches(inm, etag)) {
        free(data);
        n = 0;
        r = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
        status = MHD_HTTP_NOT_MODIFIED;
    } else {
        r = vtd_held_response(rq->sv, data, n);
    }
    if (!r)
        return MHD_NO;
    vtd_common_headers(r, status == MHD_HTTP_OK ? type : NULL);
    MHD_add_response_header(r, MHD_HTTP_HEADER_ETAG, etag);
    /* A scene can be replaced (PUT): revalidate every time. */
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-cache");
    return vtd_queue(rq, status, r, n);
}

/* GET /api/scenes/ID: the document, read on the pool. */
static void run_scene_doc(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    size_t n;
    if (vtd_task_over_budget(rq))
        return;
    if (vtd_scene_read(rq->sv->store, rq->target, &rq->t_body, &n, &rq->t_st, NULL) != VT_OK) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such scene");
        return;
    }
    rq->t_len = n;
}

static enum MHD_Result answer_scene_doc(struct vtd_server *sv, struct vtd_request *rq)
{
    (void)sv;
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    char *text = rq->t_body;
    rq->t_body = NULL;
    return send_scene_bytes(rq, &rq->t_st, "j", text, rq->t_len, "application/json");
}

/* GET .../scene.gltf or instances.bin: composed on the pool when this version has not been,
 * then served from ID.d/ as any stored file (ETag, ranges). */
static void run_scene_file(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    vtd_scene_composed(rq, rq->target, &rq->t_st, NULL);
}

static enum MHD_Result serve_scene_file(struct vtd_request *rq, int fd, const struct stat *st)
{
    struct vtd_file_opts o = {vtd_content_type(rq->t_file), "no-cache", NULL, -1, {0}, NULL};
    return vtd_serve_fd(rq, fd, st, &o);
}

static enum MHD_Result answer_scene_file(struct vtd_server *sv, struct vtd_request *rq)
{
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    int fd;
    struct stat st;
    if (vtd_scene_open_file(sv->store, rq->target, rq->t_file, &fd, &st, NULL) != VT_OK) {
        rq->retry_after = 1; /* replaced (or deleted) while it was composed */
        return vtd_fail(rq, VTD_E_BUSY, "the scene changed while it was composed; try again");
    }
    return serve_scene_file(rq, fd, &st);
}

/* GET .../primitive/INDEX.gltf|.bin: one instance's primitive (its manifest names INDEX.bin
 * beside it), built on the pool from the stored document and kept in the primitive cache. */
static void run_scene_primitive(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    char *text;
    size_t n;
    struct stat st;
    /* Not composed yet (or not since a start): composing writes it, if it is the first
     * instance of its primitive; the answer then serves the file. */
    if (!vtd_scene_composed(rq, rq->target, &st, NULL))
        return;
    int fd;
    struct stat fst;
    if (vtd_scene_open_file(rq->sv->store, rq->target, rq->t_file, &fd, &fst, NULL) == VT_OK) {
        close(fd);
        rq->t_from_file = true;
        return;
    }
    if (vtd_task_over_budget(rq))
        return;
    if (vtd_scene_read(rq->sv->store, rq->target, &text, &n, &st, NULL) != VT_OK) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such scene");
        return;
    }
    cJSON *doc = cJSON_ParseWithLength(text, n);
    free(text);
    char msg[800] = "the stored scene is not JSON";
    int index = (int)rq->t_offset;
    struct vt_primitive_mesh *p = NULL;
    struct vt_error why;
    if (doc && vtd_scene_primitive(&p, doc, index, &why) != VT_OK)
        vt_error_string(&why, msg, sizeof msg);
    cJSON_Delete(doc);
    if (!p) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "%s", msg);
        return;
    }
    char uri[32];
    snprintf(uri, sizeof uri, "%d.bin", index);
    const char *q = vt_primitive_query(p);
    size_t kn = strlen(q) + 64;
    char *key = malloc(kn);
    if (!key) {
        vt_primitive_destroy(p);
        vtd_task_fail(rq, VTD_E_INTERNAL, "out of memory");
        return;
    }
    /* Its manifest names INDEX.bin: keyed by that and the mesh's own parameters. */
    snprintf(key, kn, "scene %s %s", uri, q);
    vtd_cache_prim_as(rq, p, uri, key, NULL);
    free(key);
}

static enum MHD_Result answer_scene_primitive(struct vtd_server *sv, struct vtd_request *rq)
{
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    if (rq->t_from_file)
        return answer_scene_file(sv, rq);
    const struct vtd_prim *p = rq->t_prim;
    rq->t_prim = NULL;
    return vtd_send_prim(rq, p, rq->t_gltf, "no-cache");
}

static void run_scene_delete(struct vtd_task *t)
{
    struct vtd_request *rq = t->user;
    if (vtd_scene_remove(rq->sv->store, rq->target, NULL) != VT_OK) {
        vtd_task_fail(rq, VTD_E_NOT_FOUND, "no such scene");
        return;
    }
    cJSON *b = cJSON_CreateObject();
    cJSON_AddStringToObject(b, "deleted", rq->target);
    vtd_task_json(rq, MHD_HTTP_OK, b);
}

/* GET /api/scenes/ID: the document, read on the pool. */
enum MHD_Result vtd_get_scene(struct vtd_request *rq, const struct vtd_path *p)
{
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
    return vtd_run_on_pool_big(rq, run_scene_doc, answer_scene_doc);
}

enum MHD_Result vtd_delete_scene(struct vtd_request *rq, const struct vtd_path *p)
{
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
    return vtd_run_on_pool(rq, run_scene_delete, vtd_answer_json);
}

enum MHD_Result vtd_list_scenes(struct vtd_request *rq, const struct vtd_path *p)
{
    (void)p;
    return vtd_list_page(rq, run_list_scenes);
}

/* GET /api/scenes/ID/FILE: scene.gltf, instances.bin, primitive/INDEX.gltf|.bin. */
enum MHD_Result vtd_get_scene_file(struct vtd_request *rq, const struct vtd_path *p)
{
    const char *file = p->rest;
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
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
        if (vtd_scene_open_file(rq->sv->store, p->id, rq->t_file, &fd, &st, NULL) == VT_OK)
            return serve_scene_file(rq, fd, &st);
        return vtd_run_on_pool_big(rq, run_scene_primitive, answer_scene_primitive);
    }
    if (strcmp(file, "scene.gltf") != 0 && strcmp(file, "instances.bin") != 0)
        return vtd_fail(rq, VTD_E_NOT_FOUND, "a scene has scene.gltf and instances.bin");
    snprintf(rq->t_file, sizeof rq->t_file, "%s", file);
    return vtd_run_on_pool(rq, run_scene_file, answer_scene_file);
}
