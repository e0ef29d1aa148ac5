/* Uploads: POST /api/models streams the body (raw OBJ, gzip, zip or multipart) into a stage
 * of the store, records what was sent (original/upload.json), and suspends the connection
 * while a converter (jobs.h: vitrined-worker in a limited child process) runs on it; the stage
 * is then published or removed and the connection resumed with the answer. The seed model at
 * start goes the same way. */
#define _GNU_SOURCE
#include "daemon.h"

#include "catalog.h"
#include "jobs.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <limits.h>
#include <dirent.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/statvfs.h>
#include <unistd.h>

enum upload_kind { UP_NONE, UP_RAW, UP_ZIP, UP_MULTIPART };

struct upload_file {
    char stored[16]; /* our name under original/ */
    char *name;      /* the client's */
    uint64_t size;
};

/* An upload: the request's context (rq->ctx), or the seed's. */
struct upload {
    struct vtd_server *sv;
    enum upload_kind kind;
    struct vtd_stage *stage;
    int original; /* fd of STAGE/original */
    int out;      /* file being written */
    uint64_t body_bytes;
    struct MHD_PostProcessor *pp;
    struct upload_file *files;
    size_t nfiles;
    char field_name[256], field_obj[256]; /* multipart form fields */
    char *part_name;                      /* the client's name of the part being written */
    enum vtd_err err;                     /* an error found while reading the body */
    char err_msg[512];
    bool counted_receiving; /* counted in sv->receiving */
    struct vtd_job job;
    atomic_bool job_done;
    unsigned reply_status;
    char *reply; /* JSON */
};

static void upload_fail(struct upload *up, enum vtd_err e, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void upload_fail(struct upload *up, enum vtd_err e, const char *fmt, ...)
{
    if (up->err)
        return;
    up->err = e;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(up->err_msg, sizeof up->err_msg, fmt, ap);
    va_end(ap);
}

/* Starts the next stored file of the upload (client name `name`). */
static bool upload_open(struct upload *up, const char *name)
{
    struct vtd_server *sv = up->sv;
    if (up->out >= 0) {
        close(up->out);
        up->out = -1;
    }
    if (up->nfiles >= sv->cfg.max_files) {
        upload_fail(up, VTD_E_TOO_LARGE, "more than %u files in one upload (max-files)",
                    sv->cfg.max_files);
        return false;
    }
    if (!vtd_upload_name_safe(name)) {
        upload_fail(up, VTD_E_BAD_FILENAME,
                    "refused file name '%.200s': names must be relative, without '..', "
                    "drive letters, %%XX escapes or control characters",
                    name);
        return false;
    }
    struct upload_file *v = realloc(up->files, (up->nfiles + 1) * sizeof *v);
    if (!v) {
        upload_fail(up, VTD_E_INTERNAL, "out of memory");
        return false;
    }
    up->files = v;
    struct upload_file *f = &up->files[up->nfiles];
    memset(f, 0, sizeof *f);
    snprintf(f->stored, sizeof f->stored, "f%04zu", up->nfiles + 1);
    f->name = strdup(name);
    up->out =
        openat(up->original, f->stored, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (!f->name || up->out < 0) {
        free(f->name);
        upload_fail(up, VTD_E_IO, "cannot store the upload: %s", strerror(errno));
        return false;
    }
    up->nfiles++;
    return true;
}

static bool upload_write(struct upload *up, const char *data, size_t n)
{
    if (up->out < 0 || !up->nfiles)
        return false;
    if (!vtd_write_all(up->out, data, n)) {
        upload_fail(up, errno == EFBIG || errno == ENOSPC ? VTD_E_DISK_FULL : VTD_E_IO,
                    "cannot store the upload: %s", strerror(errno));
        return false;
    }
    up->files[up->nfiles - 1].size += n;
    return true;
}

static enum MHD_Result on_part(void *cls, enum MHD_ValueKind kind, const char *key,
                               const char *filename, const char *ctype, const char *encoding,
                               const char *data, uint64_t off, size_t size)
{
    struct upload *up = cls;
    (void)kind;
    (void)ctype;
    (void)encoding;
    if (!filename) {
        /* A form field: name (display name) or obj (which OBJ to convert); others ignored. */
        char *dst = key && !strcmp(key, "name")  ? up->field_name
                    : key && !strcmp(key, "obj") ? up->field_obj
                                                 : NULL;
        if (!dst)
            return MHD_YES;
        if (off + size >= sizeof up->field_name) {
            upload_fail(up, VTD_E_BAD_UPLOAD, "form field '%s' is too long", key);
            return MHD_NO;
        }
        memcpy(dst + off, data, size);
        dst[off + size] = 0;
        return MHD_YES;
    }
    bool new_part = off == 0 && (!up->part_name || strcmp(up->part_name, filename) != 0 ||
                                 (up->nfiles && up->files[up->nfiles - 1].size > 0));
    if (new_part) {
        if (!*filename && size == 0)
            return MHD_YES; /* an empty file input */
        free(up->part_name);
        up->part_name = strdup(filename);
        if (!up->part_name || !upload_open(up, filename))
            return MHD_NO;
    }
    return size == 0 || upload_write(up, data, size) ? MHD_YES : MHD_NO;
}

static bool type_is(const char *ct, const char *want)
{
    size_t n = strlen(want);
    return ct && strncasecmp(ct, want, n) == 0 && (ct[n] == 0 || ct[n] == ';' || ct[n] == ' ');
}

bool vtd_disk_room(struct vtd_server *sv, uint64_t need)
{
    struct statvfs f;
    if (!sv->cfg.disk_reserve || statvfs(vtd_store_root(sv->store), &f) != 0)
        return true;
    uint64_t free_bytes = (uint64_t)f.f_bavail * f.f_frsize;
    return free_bytes > need && free_bytes - need >= sv->cfg.disk_reserve;
}

static void stop_receiving(struct upload *up)
{
    if (up->counted_receiving) {
        atomic_fetch_sub(&up->sv->receiving, 1);
        up->counted_receiving = false;
    }
}

/* Whatever of the upload is left when its request ends (an upload cut short leaves nothing). */
static void upload_release(struct upload *up)
{
    stop_receiving(up);
    if (up->pp)
        MHD_destroy_post_processor(up->pp);
    if (up->out >= 0)
        close(up->out);
    if (up->original >= 0)
        close(up->original);
    vtd_stage_abort(up->stage);
    for (size_t i = 0; i < up->nfiles; i++)
        free(up->files[i].name);
    free(up->files);
    free(up->part_name);
    free(up->reply);
}

static void upload_free(struct vtd_request *rq)
{
    upload_release(rq->ctx);
    free(rq->ctx);
    rq->ctx = NULL;
}

/* The first call of POST /api/models: headers only. Answers at once what needs no body. */
enum MHD_Result vtd_upload_begin(struct vtd_request *rq, const struct vtd_path *p)
{
    struct vtd_server *sv = rq->sv;
    struct MHD_Connection *c = rq->c;
    (void)p;
    struct upload *up = calloc(1, sizeof *up);
    if (!up)
        return MHD_NO;
    up->sv = sv;
    up->out = up->original = -1;
    rq->ctx = up;
    rq->ctx_free = upload_free;
    const char *cl = vtd_header(c, MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (cl) {
        char *end;
        errno = 0;
        unsigned long long n = strtoull(cl, &end, 10);
        if (!errno && *end == 0 && n > sv->cfg.max_upload) {
            char msg[160];
            snprintf(msg, sizeof msg, "the upload is %llu bytes; this server takes at most %llu", n,
                     (unsigned long long)sv->cfg.max_upload);
            return vtd_fail(rq, VTD_E_TOO_LARGE, msg);
        }
    }
    const char *ct = vtd_header(c, MHD_HTTP_HEADER_CONTENT_TYPE);
    const char *ce = vtd_header(c, MHD_HTTP_HEADER_CONTENT_ENCODING);
    const char *fname = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "filename");
    const char *deflt = NULL;
    if (ce && strcasecmp(ce, "gzip") != 0 && strcasecmp(ce, "identity") != 0)
        return vtd_fail(rq, VTD_E_UNSUPPORTED, "Content-Encoding must be gzip or identity");
    if (type_is(ct, "multipart/form-data")) {
        up->kind = UP_MULTIPART;
    } else if (type_is(ct, "model/obj") || type_is(ct, "text/plain")) {
        up->kind = UP_RAW;
        deflt = ce && !strcasecmp(ce, "gzip") ? "model.obj.gz" : "model.obj";
    } else if (type_is(ct, "application/gzip") || type_is(ct, "application/x-gzip")) {
        up->kind = UP_RAW;
        deflt = "model.obj.gz";
    } else if (type_is(ct, "application/zip") || type_is(ct, "application/x-zip-compressed")) {
        up->kind = UP_ZIP;
        deflt = "upload.zip";
    } else {
        char msg[300];
        snprintf(msg, sizeof msg,
                 "unsupported Content-Type '%.100s': send multipart/form-data, model/obj, "
                 "application/gzip or application/zip",
                 ct ? ct : "(none)");
        return vtd_fail(rq, VTD_E_UNSUPPORTED, msg);
    }
    if (vtd_jobs_full(sv->jobs)) {
        rq->retry_after = 10;
        return vtd_fail(rq, VTD_E_BUSY,
                        "every converter is busy and the queue is full; try again shortly");
    }
    /* Bodies being written to the disk at once: no more than can be converted soon. */
    unsigned most = sv->cfg.max_receiving ? sv->cfg.max_receiving : sv->cfg.workers + sv->cfg.queue;
    if (atomic_fetch_add(&sv->receiving, 1) >= most) {
        atomic_fetch_sub(&sv->receiving, 1);
        rq->retry_after = 10;
        return vtd_fail(rq, VTD_E_BUSY,
                        "as many uploads as this server takes at once are arriving "
                        "(max-receiving); try again shortly");
    }
    up->counted_receiving = true;
    /* An upload may inflate to max-inflated beside its body: room for both, or 507. */
    if (!vtd_disk_room(sv, sv->cfg.max_upload + sv->cfg.max_inflated))
        return vtd_fail(rq, VTD_E_DISK_FULL,
                        "the store's disk is nearly full (disk-reserve); the upload was not "
                        "taken");
    struct vt_error err;
    if (vtd_stage_begin(sv->store, &up->stage, &err) != VT_OK ||
        (up->original = vtd_stage_subdir(up->stage, "original")) < 0) {
        fprintf(stderr, "vitrined: req=%lu: %s\n", rq->id, err.message);
        return vtd_fail(rq, VTD_E_STORE, "cannot stage the upload");
    }
    if (up->kind == UP_MULTIPART) {
        up->pp = MHD_create_post_processor(c, 64 * 1024, on_part, up);
        if (!up->pp)
            return vtd_fail(rq, VTD_E_BAD_UPLOAD, "malformed multipart/form-data (no boundary?)");
    } else {
        if (!upload_open(up, fname ? fname : deflt))
            return vtd_fail(rq, up->err, up->err_msg);
    }
    return MHD_YES;
}

/* Body bytes of an upload: counted against max-upload whatever Content-Length said. A response
 * cannot be queued while a body is arriving (libmicrohttpd 0.9.75): after an error the rest is
 * dropped unread-into-anything and the error answered at its end; a client that keeps sending
 * 64 MiB past the limit is disconnected. */
enum MHD_Result vtd_upload_body(struct vtd_request *rq, const char *data, size_t n)
{
    struct vtd_server *sv = rq->sv;
    struct upload *up = rq->ctx;
    up->body_bytes += n;
    if (!up->err) {
        if (up->body_bytes > sv->cfg.max_upload)
            upload_fail(up, VTD_E_TOO_LARGE, "the upload is larger than %llu bytes (max-upload)",
                        (unsigned long long)sv->cfg.max_upload);
        else if (up->pp && MHD_post_process(up->pp, data, n) != MHD_YES)
            upload_fail(up, VTD_E_BAD_UPLOAD, "malformed multipart/form-data body");
        else if (!up->pp)
            upload_write(up, data, n);
        if (up->err) {
            /* Nothing of this upload is kept from here on. */
            if (up->out >= 0)
                close(up->out);
            up->out = -1;
            vtd_stage_abort(up->stage);
            up->stage = NULL;
        }
    }
    if (up->err && up->body_bytes > sv->cfg.max_upload + (64u << 20)) {
        snprintf(rq->note, sizeof rq->note, "error=%s disconnected=1", vtd_err_info(up->err)->code);
        rq->status = vtd_err_info(up->err)->status;
        return MHD_NO;
    }
    return MHD_YES;
}

static void utc_now(char *out, size_t size)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    struct tm tm;
    gmtime_r(&t.tv_sec, &tm);
    char base[24];
    strftime(base, sizeof base, "%Y-%m-%dT%H:%M:%S", &tm);
    snprintf(out, size, "%.19s.%03dZ", base, (int)(t.tv_nsec / 1000000) % 1000);
}

/* Writes STAGE/original/upload.json: what the client sent, under which stored names. */
static bool write_upload_record(struct upload *up, const char *kind, const char *name,
                                const char *obj)
{
    cJSON *u = cJSON_CreateObject();
    char created[40];
    utc_now(created, sizeof created);
    cJSON_AddStringToObject(u, "id", vtd_stage_id(up->stage));
    cJSON_AddStringToObject(u, "created", created);
    cJSON_AddStringToObject(u, "kind", kind);
    if (name && *name)
        cJSON_AddStringToObject(u, "name", name);
    if (obj && *obj)
        cJSON_AddStringToObject(u, "obj", obj);
    cJSON *files = cJSON_AddArrayToObject(u, "files");
    for (size_t i = 0; i < up->nfiles; i++) {
        cJSON *f = cJSON_CreateObject();
        cJSON_AddStringToObject(f, "stored", up->files[i].stored);
        cJSON_AddStringToObject(f, "name", up->files[i].name);
        cJSON_AddNumberToObject(f, "size", (double)up->files[i].size);
        cJSON_AddItemToArray(files, f);
    }
    char *text = cJSON_Print(u);
    cJSON_Delete(u);
    bool ok = false;
    int fd = text ? openat(up->original, "upload.json",
                           O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644)
                  : -1;
    if (fd >= 0) {
        ok = vtd_write_all(fd, text, strlen(text));
        ok = close(fd) == 0 && ok;
    }
    free(text);
    return ok;
}

static const char *signal_text(int sig)
{
    const char *s = sigdescr_np(sig);
    return s ? s : "unknown signal";
}

/* STAGE/name parsed as JSON (at most max bytes); NULL when missing, too large or not JSON. */
static cJSON *read_stage_json(const char *stage_path, const char *name, size_t max)
{
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s", stage_path, name);
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    struct stat st;
    cJSON *doc = NULL;
    if (fd >= 0 && fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && (uint64_t)st.st_size <= max) {
        char *text = vtd_read_fd(fd, (size_t)st.st_size);
        if (text)
            doc = cJSON_ParseWithLength(text, (size_t)st.st_size);
        free(text);
    }
    if (fd >= 0)
        close(fd);
    return doc;
}

enum publish { PUBLISHED, NO_META, NOT_STORED };

/* Publishes a converted stage and frees it, whatever happens: its meta.json is read, the stage
 * committed and the model listed. On PUBLISHED *meta is the model's metadata (caller deletes). */
static enum publish publish_stage(struct vtd_server *sv, struct vtd_stage *stage, cJSON **meta,
                                  unsigned long req)
{
    *meta = read_stage_json(vtd_stage_path(stage), "meta.json", 1 << 24);
    if (!*meta) {
        vtd_stage_abort(stage);
        return NO_META;
    }
    char id[VTD_ID_LEN + 1];
    snprintf(id, sizeof id, "%s", vtd_stage_id(stage));
    struct vt_error err;
    if (vtd_stage_commit(stage, &err) != VT_OK) {
        fprintf(stderr, "vitrined: req=%lu publish %s: %s\n", req, id, err.message);
        cJSON_Delete(*meta);
        *meta = NULL;
        return NOT_STORED;
    }
    vtd_catalog_add(sv->catalog, *meta);
    return PUBLISHED;
}

/* What a conversion that was not published answers: the error and its message. */
static enum vtd_err job_failure(const struct vtd_job *job, const struct vtd_config *cfg, char *msg,
                                size_t size)
{
    switch (job->outcome) {
    case VTD_JOB_CPU:
        snprintf(msg, size,
                 "the conversion used more than %u CPU seconds (convert-cpu) and was stopped",
                 cfg->convert_cpu);
        return VTD_E_CPU_LIMIT;
    case VTD_JOB_TIMEOUT:
        snprintf(msg, size,
                 "the conversion did not finish in %u seconds (convert-timeout) and was stopped",
                 cfg->convert_timeout);
        return VTD_E_TIMEOUT;
    case VTD_JOB_CRASHED:
        if (job->detail > 0)
            snprintf(msg, size, "the converter died (signal %d, %s); the upload was not stored",
                     job->detail, signal_text(job->detail));
        else
            snprintf(msg, size, "the converter exited with status %d; not stored", -job->detail);
        return VTD_E_CONVERTER_CRASHED;
    case VTD_JOB_STOPPED:
        snprintf(msg, size, "the server is stopping; try again later");
        return VTD_E_STOPPING;
    case VTD_JOB_SPAWN:
        snprintf(msg, size, "cannot start the converter %s: %s", cfg->worker,
                 strerror(job->detail));
        return VTD_E_CONVERTER;
    default:
        snprintf(msg, size, "the converter failed without saying why; the upload was not stored");
        return VTD_E_CONVERTER_CRASHED;
    }
}

/* On a worker thread when the conversion is over: publish or discard, compose the answer,
 * resume the connection. */
static void job_done(struct vtd_job *job)
{
    struct vtd_request *rq = job->user;
    struct vtd_server *sv = rq->sv;
    struct upload *up = rq->ctx;
    char msg[600];
    cJSON *body = NULL;
    unsigned status = MHD_HTTP_INTERNAL_SERVER_ERROR;
    if (job->outcome == VTD_JOB_CONVERTED) {
        char id[VTD_ID_LEN + 1];
        snprintf(id, sizeof id, "%s", vtd_stage_id(up->stage));
        cJSON *meta;
        enum publish how = publish_stage(sv, up->stage, &meta, rq->id);
        up->stage = NULL;
        if (how == NO_META) {
            body = vtd_error_body("io", "the converter wrote no readable metadata");
        } else if (how == NOT_STORED) {
            body = vtd_error_body("store", "cannot store the model");
        } else {
            body = vtd_model_json(meta);
            status = MHD_HTTP_CREATED;
            snprintf(rq->location, sizeof rq->location, "/api/models/%s", id);
            snprintf(rq->note, sizeof rq->note, "model=%s convert_s=%.2f", id, job->seconds);
            vtd_queue_default_thumb(sv, id); /* the gallery should not have to wait for it */
        }
        cJSON_Delete(meta);
    } else {
        /* The converter's own error (error.json names it), or what stopped it. */
        if (job->outcome == VTD_JOB_REFUSED)
            body = read_stage_json(vtd_stage_path(up->stage), "error.json", 65536);
        const char *code = cJSON_GetStringValue(cJSON_GetObjectItem(body, "error"));
        enum vtd_err e;
        if (code) {
            e = vtd_err_of_code(code);
        } else {
            cJSON_Delete(body);
            e = job_failure(job, &sv->cfg, msg, sizeof msg);
            if (e == VTD_E_CONVERTER)
                fprintf(stderr, "vitrined: req=%lu: %s\n", rq->id, msg);
            body = vtd_error_body(vtd_err_info(e)->code,
                                  e == VTD_E_CONVERTER ? "cannot start the converter" : msg);
        }
        status = vtd_err_info(e)->status;
        rq->err = e;
        if (job->outcome == VTD_JOB_TIMEOUT)
            rq->retry_after = 60;
    }
    if (status != MHD_HTTP_CREATED) {
        const char *code = cJSON_GetStringValue(cJSON_GetObjectItem(body, "error"));
        const char *m = cJSON_GetStringValue(cJSON_GetObjectItem(body, "message"));
        snprintf(rq->note, sizeof rq->note, "error=%s", code ? code : "?");
        fprintf(stderr, "vitrined: req=%lu upload refused (%u %s): %s\n", rq->id, status,
                code ? code : "?", m ? m : "");
        vtd_stage_abort(up->stage);
        up->stage = NULL;
        if (status == MHD_HTTP_SERVICE_UNAVAILABLE && !rq->retry_after)
            rq->retry_after = 10;
    }
    up->reply = body ? cJSON_PrintUnformatted(body) : NULL;
    cJSON_Delete(body);
    up->reply_status = status;
    atomic_store(&up->job_done, true);
    MHD_resume_connection(rq->c);
}

/* The handler's calls while the conversion runs, then the answer job_done composed. */
static enum MHD_Result upload_wait(struct vtd_request *rq)
{
    struct upload *up = rq->ctx;
    if (!atomic_load(&up->job_done))
        return MHD_YES;
    rq->wait = NULL;
    char *reply = up->reply;
    up->reply = NULL;
    return vtd_send_text_json(rq, up->reply_status, reply, rq->location, rq->retry_after);
}

/* The body is complete: record it, queue the conversion and suspend the connection. */
enum MHD_Result vtd_upload_finish(struct vtd_request *rq)
{
    struct vtd_server *sv = rq->sv;
    struct upload *up = rq->ctx;
    vtd_conn_phase(sv, rq, VTD_CONN_WORKING);
    stop_receiving(up);
    if (up->err)
        return vtd_fail(rq, up->err, up->err_msg);
    if (up->pp) {
        enum MHD_Result done = MHD_destroy_post_processor(up->pp);
        up->pp = NULL;
        if (done != MHD_YES)
            upload_fail(up, VTD_E_BAD_UPLOAD, "malformed or truncated multipart/form-data body");
    }
    if (up->out >= 0) {
        close(up->out);
        up->out = -1;
    }
    if (!up->err && up->nfiles == 0)
        upload_fail(up, VTD_E_BAD_UPLOAD,
                    "the upload holds no file (send the .obj as a form field with a filename)");
    if (up->err)
        return vtd_fail(rq, up->err, up->err_msg);
    struct MHD_Connection *c = rq->c;
    const char *name = up->field_name[0]
                           ? up->field_name
                           : MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "name");
    const char *obj = up->field_obj[0]
                          ? up->field_obj
                          : MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "obj");
    const char *kind = up->kind == UP_MULTIPART ? "multipart" : up->kind == UP_ZIP ? "zip" : "raw";
    if (!write_upload_record(up, kind, name, obj))
        return vtd_fail(rq, VTD_E_IO, "cannot store the upload");
    up->job.stage = vtd_stage_path(up->stage);
    up->job.req = rq->id;
    up->job.done = job_done;
    up->job.user = rq;
    rq->wait = upload_wait;
    MHD_suspend_connection(c);
    if (!vtd_jobs_submit(sv->jobs, &up->job)) {
        MHD_resume_connection(c);
        rq->wait = NULL;
        rq->retry_after = 10;
        return vtd_fail(rq, VTD_E_BUSY,
                        "every converter is busy and the queue is full; try again shortly");
    }
    return MHD_YES;
}

static void seed_done(struct vtd_job *job)
{
    (void)job;
}

bool vtd_seed_store(struct vtd_server *sv)
{
    const char *obj = sv->cfg.seed;
    char *d1 = strdup(obj), *b1 = strdup(obj);
    if (!d1 || !b1) {
        free(d1);
        free(b1);
        return false;
    }
    const char *dir = dirname(d1), *base = basename(b1);
    struct upload up = {.sv = sv, .out = -1, .original = -1};
    struct vt_error err;
    bool ok = vtd_stage_begin(sv->store, &up.stage, &err) == VT_OK &&
              (up.original = vtd_stage_subdir(up.stage, "original")) >= 0;
    DIR *dd = ok ? opendir(dir) : NULL;
    struct dirent *e;
    while (ok && dd && (e = readdir(dd))) {
        if (e->d_name[0] == '.')
            continue;
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        FILE *f = fopen(path, "re");
        struct stat st;
        if (!f || fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
            if (f)
                fclose(f);
            continue;
        }
        ok = upload_open(&up, e->d_name);
        char buf[65536];
        size_t n;
        while (ok && (n = fread(buf, 1, sizeof buf, f)) > 0)
            ok = upload_write(&up, buf, n);
        fclose(f);
    }
    if (dd)
        closedir(dd);
    if (up.out >= 0)
        close(up.out);
    up.out = -1;
    ok = ok && dd && write_upload_record(&up, "seed", NULL, base);
    if (ok) {
        up.job.stage = vtd_stage_path(up.stage);
        up.job.done = seed_done;
        vtd_jobs_run_now(sv->jobs, &up.job);
        char id[VTD_ID_LEN + 1];
        snprintf(id, sizeof id, "%s", vtd_stage_id(up.stage));
        cJSON *meta = NULL;
        ok = up.job.outcome == VTD_JOB_CONVERTED &&
             publish_stage(sv, up.stage, &meta, 0) == PUBLISHED;
        if (up.job.outcome == VTD_JOB_CONVERTED)
            up.stage = NULL; /* publish_stage took it */
        if (ok)
            fprintf(stderr, "vitrined: the store was empty: published %s as model %s\n", obj, id);
        cJSON_Delete(meta);
    }
    if (!ok)
        fprintf(stderr, "vitrined: cannot publish the seed model %s\n", obj);
    upload_release(&up);
    free(d1);
    free(b1);
    return ok;
}
