/* Checking a scene document (scene.h): the key table both halves group instances with, the
 * limits (each distinct primitive built within the scene's budget), every field of the document
 * and of each instance, the models and primitives they place, texture URLs; and the JSON error
 * helpers (vtd_json_fail, vtd_json_known_fields) the boards' reader shares. Composition into
 * glTF is scene_compose.c. */
#define _GNU_SOURCE
#include "scene_internal.h"

#include <vitrine/error.h>

#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

enum vt_status vtd_json_fail(struct vt_error *err, enum vt_status status, const char *where,
                             const char *field, const char *fmt, ...)
{
    char path[256];
    snprintf(path, sizeof path, "%s%s%s", where ? where : "", where && *where && field ? "." : "",
             field ? field : "");
    va_list ap;
    va_start(ap, fmt);
    vt_failv(err, status, path, 0, 0, fmt, ap);
    va_end(ap);
    return status;
}

/* ---- Keys to indices: a string-keyed open-addressing table -------------------------------- */

static uint64_t hash_of(const char *key)
{
    uint64_t h = 0xcbf29ce484222325ull; /* FNV-1a */
    for (const unsigned char *p = (const unsigned char *)key; *p; p++)
        h = (h ^ *p) * 0x100000001b3ull;
    return h;
}

static bool table_grow(struct vtd_table *t)
{
    size_t cap = t->cap ? t->cap * 2 : 64;
    struct vtd_table_slot *slots = calloc(cap, sizeof *slots);
    if (!slots)
        return false;
    for (size_t i = 0; i < t->cap; i++) {
        if (!t->slots[i].key)
            continue;
        size_t j = t->slots[i].hash & (cap - 1);
        while (slots[j].key)
            j = (j + 1) & (cap - 1);
        slots[j] = t->slots[i];
    }
    free(t->slots);
    t->slots = slots;
    t->cap = cap;
    return true;
}

/* The value of key, or -1 when absent. */
int vtd_table_get(const struct vtd_table *t, const char *key)
{
    if (!t->cap)
        return -1;
    uint64_t h = hash_of(key);
    for (size_t j = h & (t->cap - 1); t->slots[j].key; j = (j + 1) & (t->cap - 1))
        if (t->slots[j].hash == h && !strcmp(t->slots[j].key, key))
            return t->slots[j].value;
    return -1;
}

/* Adds key (absent) with value; false when memory runs out. */
bool vtd_table_put(struct vtd_table *t, const char *key, int value)
{
    if ((t->count + 1) * 2 > t->cap && !table_grow(t))
        return false;
    uint64_t h = hash_of(key);
    size_t j = h & (t->cap - 1);
    while (t->slots[j].key)
        j = (j + 1) & (t->cap - 1);
    t->slots[j] = (struct vtd_table_slot){h, key, value};
    t->count++;
    return true;
}

void vtd_table_destroy(struct vtd_table *t)
{
    free(t->slots);
    *t = (struct vtd_table){0};
}

static bool is_hex6(const cJSON *v)
{
    const char *s = cJSON_GetStringValue(v);
    if (s && s[0] == '#')
        s++;
    return s && strlen(s) == 6 && strspn(s, "0123456789abcdefABCDEF") == 6;
}

bool vtd_json_vec(const cJSON *v, int n, double lo, double hi, double *out)
{
    if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != n)
        return false;
    int i = 0;
    const cJSON *x;
    cJSON_ArrayForEach(x, v) {
        if (!cJSON_IsNumber(x) || !isfinite(x->valuedouble) || x->valuedouble < lo ||
            x->valuedouble > hi)
            return false;
        if (out)
            out[i] = x->valuedouble;
        i++;
    }
    return true;
}

enum vt_status vtd_json_known_fields(const cJSON *o, const char *const *allowed, const char *where,
                                     struct vt_error *err)
{
    const cJSON *f;
    cJSON_ArrayForEach(f, o) {
        bool ok = false;
        for (const char *const *a = allowed; *a && !ok; a++)
            ok = !strcmp(f->string, *a);
        if (!ok) {
            char field[61];
            snprintf(field, sizeof field, "%.60s", f->string);
            if (!*where && !*field) /* {"": ...}: no path to name; answered ": unknown field" */
                return vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, ": unknown field");
            return vtd_json_fail(err, VT_ERR_INVALID, where, field, "unknown field");
        }
    }
    return VT_OK;
}

struct prim_args {
    const cJSON *params;
    char buf[64];
};

/* A primitive's parameters from its JSON object: strings as they are, numbers printed. */
static const char *prim_param(void *user, const char *name)
{
    struct prim_args *a = user;
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(a->params, name);
    if (cJSON_IsString(v))
        return v->valuestring;
    if (cJSON_IsNumber(v)) {
        snprintf(a->buf, sizeof a->buf, "%.17g", v->valuedouble);
        return a->buf;
    }
    return NULL;
}

/* Builds prim (instance `where`'s) with at most max_vertices vertices into *out; VT_ERR_INVALID
 * for a bad document, VT_ERR_LIMIT over a limit, VT_ERR_NOMEM, each with err at
 * WHERE.primitive. */
enum vt_status vtd_scene_build_primitive(struct vt_primitive_mesh **out, const cJSON *prim,
                                         const char *where, size_t max_vertices,
                                         struct vt_error *err)
{
    static const char *const fields[] = {"type", "params", NULL};
    *out = NULL;
    char at[64];
    snprintf(at, sizeof at, "%s.primitive", where);
    if (!cJSON_IsObject(prim))
        return vtd_json_fail(err, VT_ERR_INVALID, at, NULL,
                             "an object {\"type\": ..., \"params\": {...}}");
    enum vt_status st = vtd_json_known_fields(prim, fields, at, err);
    if (st != VT_OK)
        return st;
    const char *type = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(prim, "type"));
    const cJSON *params = cJSON_GetObjectItemCaseSensitive(prim, "params");
    const char *const *names = vt_primitive_params(type);
    if (!names)
        return vtd_json_fail(err, VT_ERR_INVALID, at, "type", "no primitive '%.40s'",
                             type ? type : "");
    if (params && !cJSON_IsObject(params))
        return vtd_json_fail(err, VT_ERR_INVALID, at, "params", "an object of parameters");
    const cJSON *p;
    cJSON_ArrayForEach(p, params) {
        bool ok = false;
        for (const char *const *n = names; *n && !ok; n++)
            ok = !strcmp(p->string, *n);
        if (!ok || (!cJSON_IsString(p) && !cJSON_IsNumber(p))) {
            char path[120];
            snprintf(path, sizeof path, "%s.params.%.40s", at, p->string);
            return vtd_json_fail(err, VT_ERR_INVALID, path, NULL, "%s",
                                 ok ? "a string or a number" : "not a parameter of this primitive");
        }
    }
    struct prim_args a = {params, ""};
    struct vt_error why = {0};
    st = vt_primitive_create_limited(out, type, prim_param, &a, max_vertices, &why);
    if (st == VT_OK)
        return VT_OK;
    *out = NULL;
    return vtd_json_fail(err, st == VT_ERR_LIMIT || st == VT_ERR_NOMEM ? st : VT_ERR_INVALID, at,
                         NULL, "%s", why.message);
}

enum vt_status vtd_scene_build_budgeted(struct vt_primitive_mesh **out, const cJSON *prim,
                                        const char *where, struct vtd_scene_budget *b,
                                        struct vt_error *err)
{
    *out = NULL;
    if (b->primitives >= VTD_SCENE_MAX_PRIMITIVES)
        return vtd_json_fail(err, VT_ERR_LIMIT, where, "primitive",
                             "more than %d distinct primitives in one scene",
                             VTD_SCENE_MAX_PRIMITIVES);
    size_t left = VTD_SCENE_MAX_VERTICES - b->vertices;
    enum vt_status st = vtd_scene_build_primitive(out, prim, where, left, err);
    if (st != VT_OK) {
        if (err && st == VT_ERR_LIMIT && b->vertices && strstr(err->message, "vertices")) {
            size_t used = strlen(err->message), size = sizeof err->message;
            snprintf(err->message + used, size > used ? size - used : 0,
                     " (a scene's distinct primitives have at most %u vertices in all; %zu "
                     "before this one)",
                     VTD_SCENE_MAX_VERTICES, b->vertices);
        }
        return st;
    }
    b->primitives++;
    b->vertices += vt_primitive_vertex_count(*out);
    return VT_OK;
}

bool vtd_scene_texture_url_ok(const char *url)
{
    size_t n = url ? strlen(url) : 0;
    if (n < 2 || n > 1000 || url[0] != '/' || url[1] == '/' || url[1] == '\\')
        return false;
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)url[i];
        if (c <= ' ' || c == 0x7f || c == '\\')
            return false;
    }
    return true;
}

/* What the check has seen of a scene: models looked up, primitives built (by their JSON). */
struct seen {
    struct vtd_store *store;
    struct vtd_table models;     /* id (the document's string) -> 1 */
    struct vtd_table primitives; /* the primitive's JSON (in texts) -> 1 */
    char **texts;
    size_t ntexts, cap;
    struct vtd_scene_budget budget;
};

/* Instance where's model (a stored model's id) or primitive, each distinct one once. */
static enum vt_status check_source(const cJSON *model, const cJSON *prim, const char *where,
                                   struct seen *seen, struct vt_error *err)
{
    if (model) {
        const char *id = cJSON_GetStringValue(model);
        int fd;
        struct stat st;
        if (id && vtd_table_get(&seen->models, id) >= 0)
            return VT_OK;
        if (!id || !vtd_id_valid(id) ||
            vtd_store_open_file(seen->store, id, "model.gltf", &fd, &st, NULL) != VT_OK)
            return vtd_json_fail(err, VT_ERR_INVALID, where, "model", "no stored model '%.40s'",
                                 id ? id : "?");
        close(fd);
        return vtd_table_put(&seen->models, id, 1) ? VT_OK : vt_fail_nomem(err);
    }
    char *text = cJSON_PrintUnformatted(prim);
    if (!text)
        return vt_fail_nomem(err);
    if (vtd_table_get(&seen->primitives, text) >= 0) {
        free(text);
        return VT_OK; /* the same JSON builds the same mesh: checked already */
    }
    if (seen->ntexts == seen->cap) {
        size_t cap = seen->cap ? seen->cap * 2 : 16;
        char **texts = realloc(seen->texts, cap * sizeof *texts);
        if (!texts) {
            free(text);
            return vt_fail_nomem(err);
        }
        seen->texts = texts;
        seen->cap = cap;
    }
    seen->texts[seen->ntexts++] = text;
    struct vt_primitive_mesh *m;
    enum vt_status st = vtd_scene_build_budgeted(&m, prim, where, &seen->budget, err);
    if (st != VT_OK)
        return st;
    vt_primitive_destroy(m);
    return vtd_table_put(&seen->primitives, text, 1) ? VT_OK : vt_fail_nomem(err);
}

static enum vt_status check_instance(const cJSON *in, int i, struct seen *seen,
                                     struct vt_error *err)
{
    static const char *const fields[] = {
        "name",           "model", "primitive", "translation", "rotation",
        "quaternion",     "scale", "visible",   "color",       "overrides",
        "texture_filter", "layer", "info",      "pickable",    NULL};
    char where[48];
    snprintf(where, sizeof where, "instances[%d]", i);
    if (!cJSON_IsObject(in))
        return vtd_json_fail(err, VT_ERR_INVALID, where, NULL, "an object");
    enum vt_status st = vtd_json_known_fields(in, fields, where, err);
    if (st != VT_OK)
        return st;
    const cJSON *model = cJSON_GetObjectItemCaseSensitive(in, "model");
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    if (!model == !prim)
        return vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                             "give either \"model\" (a stored model's id) or \"primitive\"");
    if ((st = check_source(model, prim, where, seen, err)) != VT_OK)
        return st;
    const cJSON *v;
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "name")) &&
        (!cJSON_IsString(v) || strlen(v->valuestring) > 200))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "name", "a string of at most 200 bytes");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "translation")) &&
        !vtd_json_vec(v, 3, -1e9, 1e9, NULL))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "translation",
                             "3 finite numbers [x, y, z]");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "rotation")) &&
        !vtd_json_vec(v, 3, -1e6, 1e6, NULL))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "rotation",
                             "3 finite numbers, degrees about X, Y, Z");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "quaternion"))) {
        double q[4];
        if (cJSON_GetObjectItemCaseSensitive(in, "rotation"))
            return vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                                 "give rotation or quaternion, not both");
        if (!vtd_json_vec(v, 4, -2, 2, q) ||
            fabs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) > 1e-3)
            return vtd_json_fail(err, VT_ERR_INVALID, where, "quaternion",
                                 "4 numbers [x, y, z, w] of length 1");
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "scale"))) {
        double s[3];
        bool ok = cJSON_IsNumber(v) ? isfinite(v->valuedouble) && v->valuedouble != 0 &&
                                          fabs(v->valuedouble) < 1e9
                                    : vtd_json_vec(v, 3, -1e9, 1e9, s) && s[0] && s[1] && s[2];
        if (!ok)
            return vtd_json_fail(err, VT_ERR_INVALID, where, "scale",
                                 "a number or 3 numbers, none of them 0");
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "visible")) && !cJSON_IsBool(v))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "visible", "true or false");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "pickable")) && !cJSON_IsBool(v))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "pickable", "true or false");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "color")) && !is_hex6(v))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "color", "RRGGBB");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "texture_filter"))) {
        const char *f = cJSON_GetStringValue(v);
        if (!f || (strcmp(f, "nearest") && strcmp(f, "bilinear") && strcmp(f, "trilinear") &&
                   strcmp(f, "anisotropic")))
            return vtd_json_fail(err, VT_ERR_INVALID, where, "texture_filter",
                                 "nearest, bilinear, trilinear or anisotropic");
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "layer")) &&
        (!cJSON_IsString(v) || strlen(v->valuestring) > 100))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "layer", "a string of at most 100 bytes");
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "info"))) {
        if (!cJSON_IsObject(v))
            return vtd_json_fail(err, VT_ERR_INVALID, where, "info", "an object of strings");
        const cJSON *x;
        cJSON_ArrayForEach(x, v)
            if (!cJSON_IsString(x) || strlen(x->valuestring) > 500) {
                char path[120];
                snprintf(path, sizeof path, "%s.info.%.40s", where, x->string);
                return vtd_json_fail(err, VT_ERR_INVALID, path, NULL,
                                     "a string of at most 500 bytes");
            }
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "overrides"))) {
        static const char *const ofields[] = {"color", "texture", NULL};
        if (!cJSON_IsObject(v))
            return vtd_json_fail(err, VT_ERR_INVALID, where, "overrides",
                                 "an object {geometry name: {color or texture}}");
        const cJSON *g;
        cJSON_ArrayForEach(g, v) {
            char at[120];
            snprintf(at, sizeof at, "%s.overrides.%.40s", where, g->string);
            if (!cJSON_IsObject(g))
                return vtd_json_fail(err, VT_ERR_INVALID, at, NULL,
                                     "an object {\"color\": RRGGBB} or {\"texture\": URL}");
            if ((st = vtd_json_known_fields(g, ofields, at, err)) != VT_OK)
                return st;
            const cJSON *c = cJSON_GetObjectItemCaseSensitive(g, "color");
            const cJSON *t = cJSON_GetObjectItemCaseSensitive(g, "texture");
            if (c && !is_hex6(c))
                return vtd_json_fail(err, VT_ERR_INVALID, at, "color", "RRGGBB");
            if (t && !vtd_scene_texture_url_ok(cJSON_GetStringValue(t)))
                return vtd_json_fail(err, VT_ERR_INVALID, at, "texture",
                                     "a URL path on this server (/api/...; not //host/..., no "
                                     "backslashes, spaces or control characters)");
        }
    }
    return VT_OK;
}

/* The document's own fields: name, background, ambient, light, camera. */
static enum vt_status check_viewer_fields(const cJSON *doc, struct vt_error *err)
{
    static const char *const fields[] = {"name",   "background", "ambient", "light",
                                         "camera", "instances",  NULL};
    const cJSON *v;
    enum vt_status st;
    if (!cJSON_IsObject(doc))
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, "a scene is a JSON object");
    if ((st = vtd_json_known_fields(doc, fields, "", err)) != VT_OK)
        return st;
    if ((v = cJSON_GetObjectItemCaseSensitive(doc, "name")) &&
        (!cJSON_IsString(v) || strlen(v->valuestring) > 200))
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, "name", "a string of at most 200 bytes");
    if ((v = cJSON_GetObjectItemCaseSensitive(doc, "background")) && !is_hex6(v))
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, "background", "RRGGBB");
    if ((v = cJSON_GetObjectItemCaseSensitive(doc, "ambient")) && !is_hex6(v))
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, "ambient", "RRGGBB");
    if ((v = cJSON_GetObjectItemCaseSensitive(doc, "light"))) {
        static const char *const lf[] = {"direction", "color", NULL};
        const cJSON *d = cJSON_GetObjectItemCaseSensitive(v, "direction");
        const cJSON *c = cJSON_GetObjectItemCaseSensitive(v, "color");
        double dir[3] = {0, 0, 0};
        if (!cJSON_IsObject(v))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, "light",
                                 "an object {\"direction\": [x, y, z], \"color\": RRGGBB}");
        if ((st = vtd_json_known_fields(v, lf, "light", err)) != VT_OK)
            return st;
        if (d && (!vtd_json_vec(d, 3, -1e9, 1e9, dir) || !(dir[0] || dir[1] || dir[2])))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, "light.direction",
                                 "3 numbers, not all 0");
        if (c && !is_hex6(c))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, "light.color", "RRGGBB");
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(doc, "camera"))) {
        static const char *const cf[] = {"yaw", "pitch", NULL};
        const cJSON *y = cJSON_GetObjectItemCaseSensitive(v, "yaw");
        const cJSON *p = cJSON_GetObjectItemCaseSensitive(v, "pitch");
        if (!cJSON_IsObject(v))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, "camera",
                                 "an object {\"yaw\": degrees, \"pitch\": degrees}");
        if ((st = vtd_json_known_fields(v, cf, "camera", err)) != VT_OK)
            return st;
        if ((y && (!cJSON_IsNumber(y) || !isfinite(y->valuedouble))) ||
            (p && (!cJSON_IsNumber(p) || !isfinite(p->valuedouble))))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, "camera",
                                 "yaw and pitch are numbers of degrees");
    }
    return VT_OK;
}

/* The instance list: 1 to VTD_SCENE_MAX_INSTANCES of them (more: *verdict TOO_LARGE), each
 * checked, each distinct source once. */
static enum vt_status check_instances(const cJSON *list, struct vtd_store *store,
                                      enum vtd_scene_verdict *verdict, struct vt_error *err)
{
    if (!cJSON_IsArray(list) || !list->child)
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, "instances", "a list of 1 to %d instances",
                             VTD_SCENE_MAX_INSTANCES);
    size_t count = 0;
    const cJSON *in;
    cJSON_ArrayForEach(in, list)
        count++;
    if (count > VTD_SCENE_MAX_INSTANCES) {
        *verdict = VTD_SCENE_TOO_LARGE;
        return vtd_json_fail(err, VT_ERR_LIMIT, NULL, "instances",
                             "%zu of them, more than %d in one scene", count,
                             VTD_SCENE_MAX_INSTANCES);
    }
    struct seen seen = {.store = store};
    enum vt_status st = VT_OK;
    int i = 0;
    cJSON_ArrayForEach(in, list) {
        if ((st = check_instance(in, i++, &seen, err)) != VT_OK)
            break;
    }
    vtd_table_destroy(&seen.models);
    vtd_table_destroy(&seen.primitives);
    for (size_t t = 0; t < seen.ntexts; t++)
        free(seen.texts[t]);
    free(seen.texts);
    *verdict = st == VT_OK          ? VTD_SCENE_OK
               : st == VT_ERR_LIMIT ? VTD_SCENE_TOO_MUCH_WORK
               : st == VT_ERR_NOMEM ? VTD_SCENE_NOMEM
                                    : VTD_SCENE_INVALID;
    return st;
}

enum vt_status vtd_scene_check_ex(cJSON **doc, const char *text, size_t n, struct vtd_store *store,
                                  enum vtd_scene_verdict *verdict, struct vt_error *err)
{
    enum vtd_scene_verdict dummy;
    if (!verdict)
        verdict = &dummy;
    *doc = NULL;
    *verdict = VTD_SCENE_TOO_LARGE;
    if (n > VTD_SCENE_MAX_BYTES)
        return vtd_json_fail(err, VT_ERR_LIMIT, NULL, NULL, "the scene is larger than %u MiB",
                             VTD_SCENE_MAX_BYTES >> 20);
    *verdict = VTD_SCENE_INVALID;
    const char *end = NULL;
    cJSON *d = cJSON_ParseWithLengthOpts(text, n, &end, false);
    if (!d)
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, "not JSON (at byte %zu)",
                             end ? (size_t)(end - text) : (size_t)0);
    enum vt_status st = check_viewer_fields(d, err);
    if (st == VT_OK)
        st = check_instances(cJSON_GetObjectItemCaseSensitive(d, "instances"), store, verdict, err);
    if (st != VT_OK) {
        if (*verdict == VTD_SCENE_OK)
            *verdict = VTD_SCENE_INVALID;
        cJSON_Delete(d);
        return st;
    }
    *doc = d;
    return VT_OK;
}

enum vt_status vtd_scene_check(cJSON **doc, const char *text, size_t n, struct vtd_store *store,
                               struct vt_error *err)
{
    return vtd_scene_check_ex(doc, text, n, store, NULL, err);
}
