/* Thumbnails: GET /api/models/ID/thumbnail.png and /api/scenes/ID/thumbnail.png. A view
 * (?w=&h=&yaw=&pitch=&bg=) is looked up in the model's (or scene's) thumbs/ cache by a name
 * that carries the renderer's fingerprint; a miss is queued to a renderer process (thumbs.h)
 * while the connection is suspended, and the file served when it is written. Default
 * thumbnails are queued after each upload and, at start, for every model without one. */
#define _GNU_SOURCE
#include "daemon.h"

#include "thumbs.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* A render job and what it is for: a request's context while it waits. */
struct thumb {
    struct vtd_thumb_job job;
    struct vtd_server *sv;
    struct vtd_request *rq; /* NULL: a default thumbnail nobody waits for */
    char id[VTD_ID_LEN + 1], name[112];
    bool scene; /* a scene's thumbnail (scenes/ID.d/thumbs/), not a model's */
    atomic_bool done;
};

static const char *const thumb_params[] = {"w", "h", "yaw", "pitch", "bg"};

/* The viewer's start: 35 degrees round, 25 above, its background (0.93, 0.94, 0.95). */
static const struct vtd_thumb_view thumb_default = {512, 512, 35, 25, "edf0f2"};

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
static bool parse_thumb_view(struct MHD_Connection *c, struct vtd_thumb_view *v, char *msg,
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
static bool thumb_file_name(struct vtd_server *sv, const struct vtd_thumb_view *v, char *out,
                            size_t size)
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

static enum MHD_Result serve_thumb(struct vtd_server *sv, struct vtd_request *rq, const char *id,
                                   const char *name, bool scene)
{
    int fd;
    struct stat st;
    struct vt_error err;
    if ((scene ? vtd_scene_open_thumb : vtd_store_open_thumb)(sv->store, id, name, &fd, &st,
                                                              &err) != VT_OK)
        return vtd_fail(rq, VTD_E_IO, "the thumbnail was rendered but cannot be read");
    /* A day: the same URL may be drawn anew by a newer renderer (a new ETag then). A scene's
     * can change with the scene (PUT): revalidated every time, as on a cached hit. */
    struct vtd_file_opts o = {
        "image/png", scene ? "no-cache" : "public, max-age=86400", NULL, -1, {0}, NULL};
    return vtd_serve_fd(rq, fd, &st, &o);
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
    struct vtd_request *rq = t->rq;
    atomic_store(&t->done, true);
    MHD_resume_connection(rq->c);
}

/* A job for model id's view v into thumbs/name. NULL with errno set when it cannot be made. */
static struct thumb *thumb_job(struct vtd_server *sv, const char *id, const char *name,
                               const struct vtd_thumb_view *v, struct vtd_request *rq, bool scene)
{
    struct thumb *t = calloc(1, sizeof *t);
    if (!t)
        return NULL;
    struct vt_error err;
    if ((scene ? vtd_scene_thumb_paths : vtd_store_thumb_paths)(sv->store, id, name, t->job.gltf,
                                                                sizeof t->job.gltf, t->job.out,
                                                                sizeof t->job.out, &err) != VT_OK) {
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
void vtd_queue_default_thumb(struct vtd_server *sv, const char *id)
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

static enum MHD_Result thumbnail_answer(struct vtd_request *rq);

/* A request that leaves while its render is queued cannot: its connection is suspended until
 * thumb_done, so by now the render is over. */
static void thumb_forget(struct vtd_request *rq)
{
    struct thumb *t = rq->ctx;
    if (t && atomic_load(&t->done))
        free(t);
    rq->ctx = NULL;
}

/* Queues a request's render and suspends its connection until it is done (thumb_done
 * resumes it); a full queue is 503. */
static enum MHD_Result submit_thumb(struct vtd_server *sv, struct vtd_request *rq, struct thumb *t)
{
    rq->ctx = t;
    rq->ctx_free = thumb_forget;
    rq->wait = thumbnail_answer;
    vtd_conn_phase(sv, rq, VTD_CONN_WORKING);
    MHD_suspend_connection(rq->c);
    if (!vtd_thumbs_submit(sv->thumbs, &t->job)) {
        MHD_resume_connection(rq->c);
        rq->ctx = NULL;
        rq->wait = NULL;
        free(t);
        rq->retry_after = 5;
        return vtd_fail(rq, VTD_E_BUSY,
                        "every thumbnail renderer is busy and the queue is full; try again "
                        "shortly");
    }
    return MHD_YES;
}

enum MHD_Result vtd_get_thumbnail(struct vtd_request *rq, const struct vtd_path *p)
{
    struct vtd_server *sv = rq->sv;
    const char *id = p->id;
    struct vtd_thumb_view v;
    char msg[160];
    if (!parse_thumb_view(rq->c, &v, msg, sizeof msg))
        return vtd_fail(rq, VTD_E_BAD_PARAMETER, msg);
    int fd;
    struct stat st;
    char why[512], name[64];
    /* Cached: one open (a model's thumbs/ goes with it when it is deleted). */
    if (sv->thumbs && thumb_file_name(sv, &v, name, sizeof name) &&
        vtd_store_open_thumb(sv->store, id, name, &fd, &st, NULL) == VT_OK) {
        snprintf(rq->note, sizeof rq->note, "thumb=cached");
        struct vtd_file_opts o = {"image/png", "public, max-age=86400", NULL, -1, {0}, NULL};
        return vtd_serve_fd(rq, fd, &st, &o);
    }
    if (vtd_store_open_file(sv->store, id, "model.gltf", &fd, &st, NULL) != VT_OK)
        return vtd_fail(rq, VTD_E_NOT_FOUND, "no such model");
    close(fd);
    if (!sv->thumbs)
        return vtd_fail(rq, VTD_E_NOT_IMPLEMENTED,
                        "this server was built without thumbnails (EGL and OpenGL ES were not "
                        "found when it was built)");
    if (!thumb_file_name(sv, &v, name, sizeof name)) {
        if (!vtd_thumbs_unavailable(sv->thumbs, why, sizeof why))
            snprintf(why, sizeof why, "the thumbnail renderer has not started yet");
        rq->retry_after = 10;
        return vtd_fail(rq, VTD_E_RENDERER_UNAVAILABLE, why);
    }
    struct thumb *t = thumb_job(sv, id, name, &v, rq, false);
    if (!t)
        return vtd_fail(rq, VTD_E_NOT_FOUND, "no such model");
    return submit_thumb(sv, rq, t);
}

/* The handler's call after the render: the file, or why there is none. */
static enum MHD_Result thumbnail_answer(struct vtd_request *rq)
{
    struct vtd_server *sv = rq->sv;
    struct thumb *t = rq->ctx;
    if (!atomic_load(&t->done))
        return MHD_YES;
    rq->wait = NULL;
    rq->ctx = NULL;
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
    case VTD_THUMB_FAILED: r = vtd_fail(rq, VTD_E_RENDER_FAILED, j->message); break;
    case VTD_THUMB_CRASHED:
        rq->retry_after = 2;
        r = vtd_fail(rq, VTD_E_RENDERER_CRASHED, j->message);
        break;
    case VTD_THUMB_TIMEOUT:
        rq->retry_after = 10;
        r = vtd_fail(rq, VTD_E_RENDER_TIMEOUT, j->message);
        break;
    case VTD_THUMB_UNAVAILABLE:
        rq->retry_after = 10;
        r = vtd_fail(rq, VTD_E_RENDERER_UNAVAILABLE, j->message);
        break;
    default:
        rq->retry_after = 10;
        r = vtd_fail(rq, VTD_E_STOPPING, "the server is stopping; try again later");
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
    struct vtd_request *rq = t->user;
    struct vtd_server *sv = rq->sv;
    cJSON *doc = NULL;
    struct vtd_thumb_view *v = &rq->t_view;
    if (!vtd_scene_composed(rq, rq->target, &rq->t_st, &doc))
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
        vtd_task_fail(rq, VTD_E_RENDERER_UNAVAILABLE, "%s", why);
        return;
    }
    /* The name also carries the scene document's identity: a changed scene, a new image. */
    const struct stat *sst = &rq->t_st;
    snprintf(rq->t_name, sizeof rq->t_name, "%llx-%llx-%.63s", (unsigned long long)sst->st_ino,
             (unsigned long long)sst->st_mtim.tv_nsec ^ (unsigned long long)sst->st_mtim.tv_sec,
             base);
}

static enum MHD_Result answer_scene_thumb(struct vtd_server *sv, struct vtd_request *rq)
{
    if (rq->t_err)
        return vtd_fail(rq, rq->t_err, rq->t_msg);
    int fd;
    struct stat st;
    if (vtd_scene_open_thumb(sv->store, rq->target, rq->t_name, &fd, &st, NULL) == VT_OK) {
        snprintf(rq->note, sizeof rq->note, "thumb=cached");
        struct vtd_file_opts o = {"image/png", "no-cache", NULL, -1, {0}, NULL};
        return vtd_serve_fd(rq, fd, &st, &o);
    }
    struct thumb *t = thumb_job(sv, rq->target, rq->t_name, &rq->t_view, rq, true);
    if (!t)
        return vtd_fail(rq, VTD_E_IO, "cannot prepare the render");
    return submit_thumb(sv, rq, t);
}

enum MHD_Result vtd_get_scene_thumbnail(struct vtd_request *rq, const struct vtd_path *p)
{
    struct vtd_server *sv = rq->sv;
    snprintf(rq->target, sizeof rq->target, "%s", p->id);
    char msg[160];
    if (!parse_thumb_view(rq->c, &rq->t_view, msg, sizeof msg))
        return vtd_fail(rq, VTD_E_BAD_PARAMETER, msg);
    if (!sv->thumbs)
        return vtd_fail(rq, VTD_E_NOT_IMPLEMENTED, "this server was built without thumbnails");
    rq->t_own_bg = MHD_lookup_connection_value(rq->c, MHD_GET_ARGUMENT_KIND, "bg") != NULL;
    return vtd_run_on_pool(rq, run_scene_thumb, answer_scene_thumb);
}
