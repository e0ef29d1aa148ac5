/* Scenes (scene.h): the checker and the glTF composer. */
#define _GNU_SOURCE
#include "scene.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define INSTANCING_MIN 2 /* copies of one model drawn through EXT_mesh_gpu_instancing */

bool vtd_say(char *msg, size_t size, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, size, fmt, ap);
    va_end(ap);
    return false;
}

/* ---- Keys to indices: a string-keyed open-addressing table -------------------------------- */

/* Groups instances by what they place (a model's id, a primitive's JSON or its canonical
 * TYPE?QUERY) in one pass: a linear search over earlier instances made a scene of 20,000
 * distinct boxes take minutes. Keys are borrowed: they outlive the table. */
struct slot {
    uint64_t hash;
    const char *key; /* NULL: empty */
    int value;
};

struct table {
    struct slot *slots;
    size_t cap, count; /* cap a power of two, at most half full */
};

static uint64_t hash_of(const char *key)
{
    uint64_t h = 0xcbf29ce484222325ull; /* FNV-1a */
    for (const unsigned char *p = (const unsigned char *)key; *p; p++)
        h = (h ^ *p) * 0x100000001b3ull;
    return h;
}

static bool table_grow(struct table *t)
{
    size_t cap = t->cap ? t->cap * 2 : 64;
    struct slot *slots = calloc(cap, sizeof *slots);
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
static int table_get(const struct table *t, const char *key)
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
static bool table_put(struct table *t, const char *key, int value)
{
    if ((t->count + 1) * 2 > t->cap && !table_grow(t))
        return false;
    uint64_t h = hash_of(key);
    size_t j = h & (t->cap - 1);
    while (t->slots[j].key)
        j = (j + 1) & (t->cap - 1);
    t->slots[j] = (struct slot){h, key, value};
    t->count++;
    return true;
}

static void table_finish(struct table *t)
{
    free(t->slots);
    *t = (struct table){0};
}

/* The instances of list in an array (cJSON_GetArrayItem walks the list from its head), *n of
 * them; NULL when there are none or memory runs out. The caller frees it. */
static const cJSON **index_items(const cJSON *list, size_t *n)
{
    size_t count = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, list) count++;
    *n = count;
    const cJSON **items = count ? malloc(count * sizeof *items) : NULL;
    size_t i = 0;
    if (items)
        cJSON_ArrayForEach(e, list) items[i++] = e;
    return items;
}

static bool is_hex6(const cJSON *v)
{
    const char *s = cJSON_GetStringValue(v);
    if (s && s[0] == '#')
        s++;
    return s && strlen(s) == 6 && strspn(s, "0123456789abcdefABCDEF") == 6;
}

static bool vec_of(const cJSON *v, int n, double lo, double hi, double *out)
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

bool vtd_json_known_fields(const cJSON *o, const char *const *allowed, const char *where,
                           char *msg, size_t size)
{
    const cJSON *f;
    cJSON_ArrayForEach(f, o) {
        bool ok = false;
        for (const char *const *a = allowed; *a && !ok; a++)
            ok = !strcmp(f->string, *a);
        if (!ok)
            return vtd_say(msg, size, "%s%s%.60s: unknown field", where, *where ? "." : "", f->string);
    }
    return true;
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

/* Builds prim (instance `where`'s) with at most max_vertices vertices; NULL with msg and *st
 * (VT_ERR_INVALID for a bad document, VT_ERR_LIMIT over a limit) when it cannot be. */
static struct vt_primitive_mesh *build_primitive(const cJSON *prim, const char *where,
                                                 size_t max_vertices, enum vt_status *st, char *msg,
                                                 size_t size)
{
    *st = VT_ERR_INVALID;
    static const char *const fields[] = {"type", "params", NULL};
    char at[64];
    snprintf(at, sizeof at, "%s.primitive", where);
    if (!cJSON_IsObject(prim)) {
        vtd_say(msg, size, "%s: an object {\"type\": ..., \"params\": {...}}", at);
        return NULL;
    }
    if (!vtd_json_known_fields(prim, fields, at, msg, size))
        return NULL;
    const char *type = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(prim, "type"));
    const cJSON *params = cJSON_GetObjectItemCaseSensitive(prim, "params");
    const char *const *names = vt_primitive_params(type);
    if (!names) {
        vtd_say(msg, size, "%s.type: no primitive '%.40s'", at, type ? type : "");
        return NULL;
    }
    if (params && !cJSON_IsObject(params)) {
        vtd_say(msg, size, "%s.params: an object of parameters", at);
        return NULL;
    }
    const cJSON *p;
    cJSON_ArrayForEach(p, params) {
        bool ok = false;
        for (const char *const *n = names; *n && !ok; n++)
            ok = !strcmp(p->string, *n);
        if (!ok || (!cJSON_IsString(p) && !cJSON_IsNumber(p))) {
            vtd_say(msg, size, "%s.params.%.40s: %s", at, p->string,
                ok ? "a string or a number" : "not a parameter of this primitive");
            return NULL;
        }
    }
    struct prim_args a = {params, ""};
    struct vt_primitive_mesh *m;
    struct vt_error err = {0};
    if ((*st = vt_primitive_create_limited(&m, type, prim_param, &a, max_vertices, &err)) !=
        VT_OK) {
        vtd_say(msg, size, "%s: %s", at, err.message);
        return NULL;
    }
    return m;
}

/* What a scene's distinct primitives have cost so far (check and compose alike). */
struct budget {
    size_t primitives, vertices;
};

/* Builds a primitive not built before for this scene, within the scene's budget; NULL with msg
 * and *verdict when it cannot be (VTD_SCENE_TOO_MUCH_WORK: a limit; VTD_SCENE_INVALID: the
 * document's fault). */
static struct vt_primitive_mesh *build_budgeted(const cJSON *prim, const char *where,
                                                struct budget *b, enum vtd_scene_verdict *verdict,
                                                char *msg, size_t size)
{
    if (b->primitives >= VTD_SCENE_MAX_PRIMITIVES) {
        *verdict = VTD_SCENE_TOO_MUCH_WORK;
        vtd_say(msg, size, "%s.primitive: more than %d distinct primitives in one scene", where,
                VTD_SCENE_MAX_PRIMITIVES);
        return NULL;
    }
    enum vt_status st;
    size_t left = VTD_SCENE_MAX_VERTICES - b->vertices;
    struct vt_primitive_mesh *m = build_primitive(prim, where, left, &st, msg, size);
    if (!m) {
        *verdict = st == VT_ERR_LIMIT   ? VTD_SCENE_TOO_MUCH_WORK
                   : st == VT_ERR_NOMEM ? VTD_SCENE_NOMEM
                                        : VTD_SCENE_INVALID;
        if (st == VT_ERR_LIMIT && b->vertices && strstr(msg, "vertices")) {
            size_t used = strlen(msg);
            snprintf(msg + used, size > used ? size - used : 0,
                     " (a scene's distinct primitives have at most %u vertices in all; %zu "
                     "before this one)",
                     VTD_SCENE_MAX_VERTICES, b->vertices);
        }
        return NULL;
    }
    b->primitives++;
    b->vertices += vt_primitive_vertex_count(m);
    return m;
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
    struct table models;     /* id (the document's string) -> 1 */
    struct table primitives; /* the primitive's JSON (in texts) -> 1 */
    char **texts;
    size_t ntexts, cap;
    struct budget budget;
    enum vtd_scene_verdict verdict; /* of a failed check */
};

/* Instance where's model (a stored model's id) or primitive, each distinct one once. */
static bool check_source(const cJSON *model, const cJSON *prim, const char *where,
                         struct seen *seen, char *msg, size_t size)
{
    if (model) {
        const char *id = cJSON_GetStringValue(model);
        int fd;
        struct stat st;
        if (id && table_get(&seen->models, id) >= 0)
            return true;
        if (!id || !vtd_id_valid(id) ||
            vtd_store_open_file(seen->store, id, "model.gltf", &fd, &st, NULL) != VT_OK)
            return vtd_say(msg, size, "%s.model: no stored model '%.40s'", where, id ? id : "?");
        close(fd);
        if (!table_put(&seen->models, id, 1)) {
            seen->verdict = VTD_SCENE_NOMEM;
            return vtd_say(msg, size, "out of memory");
        }
        return true;
    }
    char *text = cJSON_PrintUnformatted(prim);
    if (!text) {
        seen->verdict = VTD_SCENE_NOMEM;
        return vtd_say(msg, size, "out of memory");
    }
    if (table_get(&seen->primitives, text) >= 0) {
        free(text);
        return true; /* the same JSON builds the same mesh: checked already */
    }
    if (seen->ntexts == seen->cap) {
        size_t cap = seen->cap ? seen->cap * 2 : 16;
        char **texts = realloc(seen->texts, cap * sizeof *texts);
        if (!texts) {
            free(text);
            seen->verdict = VTD_SCENE_NOMEM;
            return vtd_say(msg, size, "out of memory");
        }
        seen->texts = texts;
        seen->cap = cap;
    }
    seen->texts[seen->ntexts++] = text;
    struct vt_primitive_mesh *m =
        build_budgeted(prim, where, &seen->budget, &seen->verdict, msg, size);
    if (!m)
        return false;
    vt_primitive_destroy(m);
    if (!table_put(&seen->primitives, text, 1)) {
        seen->verdict = VTD_SCENE_NOMEM;
        return vtd_say(msg, size, "out of memory");
    }
    return true;
}

static bool check_instance(const cJSON *in, int i, struct seen *seen, char *msg, size_t size)
{
    static const char *const fields[] = {"name", "model", "primitive", "translation", "rotation",
                                         "quaternion", "scale", "visible", "color", "overrides",
                                         "texture_filter", "layer", "info", "pickable", NULL};
    char where[48];
    snprintf(where, sizeof where, "instances[%d]", i);
    if (!cJSON_IsObject(in))
        return vtd_say(msg, size, "%s: an object", where);
    if (!vtd_json_known_fields(in, fields, where, msg, size))
        return false;
    const cJSON *model = cJSON_GetObjectItemCaseSensitive(in, "model");
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    if (!model == !prim)
        return vtd_say(msg, size, "%s: give either \"model\" (a stored model's id) or \"primitive\"",
                   where);
    if (!check_source(model, prim, where, seen, msg, size))
        return false;
    const cJSON *v;
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "name")) &&
        (!cJSON_IsString(v) || strlen(v->valuestring) > 200))
        return vtd_say(msg, size, "%s.name: a string of at most 200 bytes", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "translation")) && !vec_of(v, 3, -1e9, 1e9, NULL))
        return vtd_say(msg, size, "%s.translation: 3 finite numbers [x, y, z]", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "rotation")) && !vec_of(v, 3, -1e6, 1e6, NULL))
        return vtd_say(msg, size, "%s.rotation: 3 finite numbers, degrees about X, Y, Z", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "quaternion"))) {
        double q[4];
        if (cJSON_GetObjectItemCaseSensitive(in, "rotation"))
            return vtd_say(msg, size, "%s: give rotation or quaternion, not both", where);
        if (!vec_of(v, 4, -2, 2, q) || fabs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) > 1e-3)
            return vtd_say(msg, size, "%s.quaternion: 4 numbers [x, y, z, w] of length 1", where);
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "scale"))) {
        double s[3];
        bool ok = cJSON_IsNumber(v) ? isfinite(v->valuedouble) && v->valuedouble != 0 &&
                                          fabs(v->valuedouble) < 1e9
                                    : vec_of(v, 3, -1e9, 1e9, s) && s[0] && s[1] && s[2];
        if (!ok)
            return vtd_say(msg, size, "%s.scale: a number or 3 numbers, none of them 0", where);
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "visible")) && !cJSON_IsBool(v))
        return vtd_say(msg, size, "%s.visible: true or false", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "pickable")) && !cJSON_IsBool(v))
        return vtd_say(msg, size, "%s.pickable: true or false", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "color")) && !is_hex6(v))
        return vtd_say(msg, size, "%s.color: RRGGBB", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "texture_filter"))) {
        const char *f = cJSON_GetStringValue(v);
        if (!f || (strcmp(f, "nearest") && strcmp(f, "bilinear") && strcmp(f, "trilinear") &&
                   strcmp(f, "anisotropic")))
            return vtd_say(msg, size, "%s.texture_filter: nearest, bilinear, trilinear or anisotropic",
                       where);
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "layer")) &&
        (!cJSON_IsString(v) || strlen(v->valuestring) > 100))
        return vtd_say(msg, size, "%s.layer: a string of at most 100 bytes", where);
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "info"))) {
        if (!cJSON_IsObject(v))
            return vtd_say(msg, size, "%s.info: an object of strings", where);
        const cJSON *x;
        cJSON_ArrayForEach(x, v) if (!cJSON_IsString(x) || strlen(x->valuestring) > 500)
            return vtd_say(msg, size, "%s.info.%.40s: a string of at most 500 bytes", where, x->string);
    }
    if ((v = cJSON_GetObjectItemCaseSensitive(in, "overrides"))) {
        static const char *const ofields[] = {"color", "texture", NULL};
        if (!cJSON_IsObject(v))
            return vtd_say(msg, size, "%s.overrides: an object {geometry name: {color or texture}}",
                       where);
        const cJSON *g;
        cJSON_ArrayForEach(g, v) {
            char at[120];
            snprintf(at, sizeof at, "%s.overrides.%.40s", where, g->string);
            if (!cJSON_IsObject(g))
                return vtd_say(msg, size, "%s: an object {\"color\": RRGGBB} or {\"texture\": URL}", at);
            if (!vtd_json_known_fields(g, ofields, at, msg, size))
                return false;
            const cJSON *c = cJSON_GetObjectItemCaseSensitive(g, "color");
            const cJSON *t = cJSON_GetObjectItemCaseSensitive(g, "texture");
            if (c && !is_hex6(c))
                return vtd_say(msg, size, "%s.color: RRGGBB", at);
            if (t && !vtd_scene_texture_url_ok(cJSON_GetStringValue(t)))
                return vtd_say(msg, size,
                               "%s.texture: a URL path on this server (/api/...; not //host/..., "
                               "no backslashes, spaces or control characters)",
                               at);
        }
    }
    return true;
}

cJSON *vtd_scene_check_ex(const char *text, size_t n, struct vtd_store *store,
                          enum vtd_scene_verdict *verdict, char *msg, size_t size)
{
    static const char *const fields[] = {"name", "background", "ambient", "light", "camera",
                                         "instances", NULL};
    enum vtd_scene_verdict dummy;
    if (!verdict)
        verdict = &dummy;
    *verdict = VTD_SCENE_TOO_LARGE;
    if (n > VTD_SCENE_MAX_BYTES) {
        vtd_say(msg, size, "the scene is larger than %u MiB", VTD_SCENE_MAX_BYTES >> 20);
        return NULL;
    }
    *verdict = VTD_SCENE_INVALID;
    const char *end = NULL;
    cJSON *doc = cJSON_ParseWithLengthOpts(text, n, &end, false);
    if (!doc) {
        vtd_say(msg, size, "not JSON (at byte %zu)", end ? (size_t)(end - text) : (size_t)0);
        return NULL;
    }
    const cJSON *v;
    bool ok = true;
    if (!cJSON_IsObject(doc))
        ok = vtd_say(msg, size, "a scene is a JSON object");
    else if (!vtd_json_known_fields(doc, fields, "", msg, size))
        ok = false;
    else if ((v = cJSON_GetObjectItemCaseSensitive(doc, "name")) &&
             (!cJSON_IsString(v) || strlen(v->valuestring) > 200))
        ok = vtd_say(msg, size, "name: a string of at most 200 bytes");
    else if ((v = cJSON_GetObjectItemCaseSensitive(doc, "background")) && !is_hex6(v))
        ok = vtd_say(msg, size, "background: RRGGBB");
    else if ((v = cJSON_GetObjectItemCaseSensitive(doc, "ambient")) && !is_hex6(v))
        ok = vtd_say(msg, size, "ambient: RRGGBB");
    if (ok && (v = cJSON_GetObjectItemCaseSensitive(doc, "light"))) {
        static const char *const lf[] = {"direction", "color", NULL};
        const cJSON *d = cJSON_GetObjectItemCaseSensitive(v, "direction");
        const cJSON *c = cJSON_GetObjectItemCaseSensitive(v, "color");
        double dir[3] = {0, 0, 0};
        if (!cJSON_IsObject(v))
            ok = vtd_say(msg, size, "light: an object {\"direction\": [x, y, z], \"color\": RRGGBB}");
        else if (!vtd_json_known_fields(v, lf, "light", msg, size))
            ok = false;
        else if (d && (!vec_of(d, 3, -1e9, 1e9, dir) || !(dir[0] || dir[1] || dir[2])))
            ok = vtd_say(msg, size, "light.direction: 3 numbers, not all 0");
        else if (c && !is_hex6(c))
            ok = vtd_say(msg, size, "light.color: RRGGBB");
    }
    if (ok && (v = cJSON_GetObjectItemCaseSensitive(doc, "camera"))) {
        static const char *const cf[] = {"yaw", "pitch", NULL};
        const cJSON *y = cJSON_GetObjectItemCaseSensitive(v, "yaw");
        const cJSON *p = cJSON_GetObjectItemCaseSensitive(v, "pitch");
        if (!cJSON_IsObject(v))
            ok = vtd_say(msg, size, "camera: an object {\"yaw\": degrees, \"pitch\": degrees}");
        else if (!vtd_json_known_fields(v, cf, "camera", msg, size))
            ok = false;
        else if ((y && (!cJSON_IsNumber(y) || !isfinite(y->valuedouble))) ||
                 (p && (!cJSON_IsNumber(p) || !isfinite(p->valuedouble))))
            ok = vtd_say(msg, size, "camera: yaw and pitch are numbers of degrees");
    }
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(doc, "instances");
    if (ok && (!cJSON_IsArray(list) || !list->child))
        ok = vtd_say(msg, size, "instances: a list of 1 to %d instances", VTD_SCENE_MAX_INSTANCES);
    if (ok) {
        size_t count = 0;
        const cJSON *in;
        cJSON_ArrayForEach(in, list) count++;
        if (count > VTD_SCENE_MAX_INSTANCES) {
            *verdict = VTD_SCENE_TOO_LARGE;
            ok = vtd_say(msg, size, "instances: %zu of them, more than %d in one scene", count,
                         VTD_SCENE_MAX_INSTANCES);
        }
    }
    struct seen seen = {.store = store, .verdict = VTD_SCENE_INVALID};
    int i = 0;
    const cJSON *in;
    if (ok)
        cJSON_ArrayForEach(in, list) {
            if (!(ok = check_instance(in, i++, &seen, msg, size))) {
                *verdict = seen.verdict;
                break;
            }
        }
    table_finish(&seen.models);
    table_finish(&seen.primitives);
    for (size_t t = 0; t < seen.ntexts; t++)
        free(seen.texts[t]);
    free(seen.texts);
    if (!ok) {
        cJSON_Delete(doc);
        return NULL;
    }
    *verdict = VTD_SCENE_OK;
    return doc;
}

cJSON *vtd_scene_check(const char *text, size_t n, struct vtd_store *store, char *msg, size_t size)
{
    return vtd_scene_check_ex(text, n, store, NULL, msg, size);
}

/* ---- Composition ---------------------------------------------------------------------------- */

/* One distinct source (a stored model, or a primitive with its parameters), merged once. */
struct source {
    char *key;           /* the model id, or TYPE?QUERY (a batch of traces: 100s of KB) */
    cJSON *roots;        /* its root node indices in the output (array of numbers) */
    bool identity;       /* no node carries a transform: instanceable */
    int *instances;      /* indices into the scene's instance list */
    size_t count, cap;
};

/* A node's name for a source: the model id, or the primitive's type and the start of its
 * parameters (a batch of traces has hundreds of KB of them). */
static const char *source_name(const struct source *src, char *buf, size_t size)
{
    size_t n = strlen(src->key);
    if (n < 80)
        return src->key;
    snprintf(buf, size, "%.60s...", src->key);
    return buf;
}

/* An output array and its length (cJSON_GetArraySize walks the list: once per node added, it
 * made 100,000 instances quadratic). */
struct list {
    cJSON *a;
    int n;
};

struct out {
    cJSON *doc;
    struct list nodes, meshes, accessors, views, buffers, materials, textures, images, samplers;
    cJSON **node_at; /* nodes.a's items by index, for copies and instancing */
    size_t node_cap;
    bool texture_transform;
    bool nomem; /* an allocation failed on the way */
};

static void list_add(struct out *o, struct list *l, cJSON *e)
{
    if (!e || !cJSON_AddItemToArray(l->a, e)) {
        cJSON_Delete(e);
        o->nomem = true;
        return;
    }
    l->n++;
}

/* Appends node n (taken) to the output's nodes; its index, or -1 when memory ran out. */
static int add_node(struct out *o, cJSON *n)
{
    if ((size_t)o->nodes.n == o->node_cap) {
        size_t cap = o->node_cap ? o->node_cap * 2 : 256;
        cJSON **at = realloc(o->node_at, cap * sizeof *at);
        if (!at) {
            cJSON_Delete(n);
            o->nomem = true;
            return -1;
        }
        o->node_at = at;
        o->node_cap = cap;
    }
    int before = o->nodes.n;
    list_add(o, &o->nodes, n);
    if (o->nodes.n == before)
        return -1;
    o->node_at[before] = n;
    return before;
}

static cJSON *node_at(const struct out *o, int index)
{
    return index >= 0 && index < o->nodes.n ? o->node_at[index] : NULL;
}

static void shift(cJSON *o, const char *key, int by)
{
    cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (cJSON_IsNumber(v))
        cJSON_SetNumberValue(v, v->valuedouble + by);
}

static void shift_texture_info(cJSON *info, int tex_off)
{
    if (cJSON_IsObject(info))
        shift(info, "index", tex_off);
}

/* Moves array `key` of src into dst (the output's nodes when dst is NULL), each element passed
 * to fix. */
static void move_all(struct out *o, cJSON *src, const char *key, struct list *dst,
                     void (*fix)(cJSON *, const int *), const int *off)
{
    cJSON *a = cJSON_DetachItemFromObjectCaseSensitive(src, key);
    if (!cJSON_IsArray(a)) {
        cJSON_Delete(a);
        return;
    }
    cJSON *e;
    while ((e = cJSON_DetachItemFromArray(a, 0))) {
        if (fix)
            fix(e, off);
        if (dst)
            list_add(o, dst, e);
        else
            add_node(o, e);
    }
    cJSON_Delete(a);
}

enum { O_NODE, O_MESH, O_ACC, O_VIEW, O_BUF, O_MAT, O_TEX, O_IMG, O_SAMP };

static void fix_accessor(cJSON *e, const int *o) { shift(e, "bufferView", o[O_VIEW]); }
static void fix_view(cJSON *e, const int *o) { shift(e, "buffer", o[O_BUF]); }
static void fix_texture(cJSON *e, const int *o)
{
    shift(e, "source", o[O_IMG]);
    shift(e, "sampler", o[O_SAMP]);
}
static void fix_material(cJSON *e, const int *o)
{
    cJSON *pbr = cJSON_GetObjectItemCaseSensitive(e, "pbrMetallicRoughness");
    shift_texture_info(cJSON_GetObjectItemCaseSensitive(pbr, "baseColorTexture"), o[O_TEX]);
    shift_texture_info(cJSON_GetObjectItemCaseSensitive(pbr, "metallicRoughnessTexture"), o[O_TEX]);
    shift_texture_info(cJSON_GetObjectItemCaseSensitive(e, "normalTexture"), o[O_TEX]);
    shift_texture_info(cJSON_GetObjectItemCaseSensitive(e, "occlusionTexture"), o[O_TEX]);
    shift_texture_info(cJSON_GetObjectItemCaseSensitive(e, "emissiveTexture"), o[O_TEX]);
}
static void fix_mesh(cJSON *e, const int *o)
{
    cJSON *p;
    cJSON_ArrayForEach(p, cJSON_GetObjectItemCaseSensitive(e, "primitives")) {
        cJSON *a;
        cJSON_ArrayForEach(a, cJSON_GetObjectItemCaseSensitive(p, "attributes"))
            cJSON_SetNumberValue(a, a->valuedouble + o[O_ACC]);
        shift(p, "indices", o[O_ACC]);
        shift(p, "material", o[O_MAT]);
    }
}
static void fix_node(cJSON *e, const int *o)
{
    shift(e, "mesh", o[O_MESH]);
    cJSON *c;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(e, "children"))
        cJSON_SetNumberValue(c, c->valuedouble + o[O_NODE]);
}

/* Prefixes relative URIs of buffers or images with base. */
static void rebase_uris(cJSON *list, const char *base)
{
    cJSON *e;
    cJSON_ArrayForEach(e, list) {
        cJSON *u = cJSON_GetObjectItemCaseSensitive(e, "uri");
        const char *s = cJSON_GetStringValue(u);
        if (!s || strchr(s, ':') || s[0] == '/')
            continue;
        size_t n = strlen(base) + strlen(s) + 1;
        char *joined = malloc(n);
        if (!joined)
            continue;
        snprintf(joined, n, "%s%s", base, s);
        cJSON_ReplaceItemInObjectCaseSensitive(e, "uri", cJSON_CreateString(joined));
        free(joined);
    }
}

/* Merges a source's glTF (taken) into out; fills src->roots and src->identity. */
static bool merge(struct out *o, cJSON *g, const char *base, struct source *src, char *msg,
                  size_t size)
{
    int off[9] = {o->nodes.n,     o->meshes.n,   o->accessors.n, o->views.n,   o->buffers.n,
                  o->materials.n, o->textures.n, o->images.n,    o->samplers.n};
    cJSON *req = cJSON_GetObjectItemCaseSensitive(g, "extensionsRequired");
    const cJSON *e;
    cJSON_ArrayForEach(e, req) {
        const char *x = cJSON_GetStringValue(e);
        if (!x || strcmp(x, "KHR_texture_transform"))
            return vtd_say(msg, size, "%s needs the extension %s, which scenes do not carry", src->key,
                       x ? x : "?");
    }
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(g, "extensionsUsed"))
        if (cJSON_GetStringValue(e) && !strcmp(e->valuestring, "KHR_texture_transform"))
            o->texture_transform = true;
    src->identity = true;
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(g, "nodes"))
        if (cJSON_GetObjectItemCaseSensitive(e, "matrix") ||
            cJSON_GetObjectItemCaseSensitive(e, "translation") ||
            cJSON_GetObjectItemCaseSensitive(e, "rotation") ||
            cJSON_GetObjectItemCaseSensitive(e, "scale"))
            src->identity = false;
    rebase_uris(cJSON_GetObjectItemCaseSensitive(g, "buffers"), base);
    rebase_uris(cJSON_GetObjectItemCaseSensitive(g, "images"), base);
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(g, "images"))
        shift((cJSON *)e, "bufferView", off[O_VIEW]);
    /* Roots: the default scene's nodes (or every node no one's child). */
    src->roots = cJSON_CreateArray();
    const cJSON *scenes = cJSON_GetObjectItemCaseSensitive(g, "scenes");
    const cJSON *sc = cJSON_GetArrayItem(scenes, cJSON_IsNumber(cJSON_GetObjectItem(g, "scene"))
                                                     ? cJSON_GetObjectItem(g, "scene")->valueint
                                                     : 0);
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(sc, "nodes"))
        if (cJSON_IsNumber(e))
            cJSON_AddItemToArray(src->roots, cJSON_CreateNumber(e->valuedouble + off[O_NODE]));
    move_all(o, g, "nodes", NULL, fix_node, off);
    move_all(o, g, "meshes", &o->meshes, fix_mesh, off);
    move_all(o, g, "accessors", &o->accessors, fix_accessor, off);
    move_all(o, g, "bufferViews", &o->views, fix_view, off);
    move_all(o, g, "buffers", &o->buffers, NULL, off);
    move_all(o, g, "materials", &o->materials, fix_material, off);
    move_all(o, g, "textures", &o->textures, fix_texture, off);
    move_all(o, g, "images", &o->images, NULL, off);
    move_all(o, g, "samplers", &o->samplers, NULL, off);
    cJSON_Delete(g);
    return true;
}

/* Copies the node subtree rooted at index (output indices) and returns the copy's index. */
static int copy_subtree(struct out *o, int index, int depth)
{
    const cJSON *from = node_at(o, index);
    cJSON *n = from && depth <= 64 ? cJSON_Duplicate(from, true) : NULL;
    if (!n)
        return -1;
    cJSON *kids = cJSON_DetachItemFromObjectCaseSensitive(n, "children");
    int me = add_node(o, n);
    if (me < 0) {
        cJSON_Delete(kids);
        return -1;
    }
    if (kids) {
        cJSON *copy = cJSON_CreateArray();
        cJSON *c;
        cJSON_ArrayForEach(c, kids) {
            int k = copy_subtree(o, c->valueint, depth + 1);
            if (k >= 0)
                cJSON_AddItemToArray(copy, cJSON_CreateNumber(k));
        }
        cJSON_AddItemToObject(n, "children", copy);
        cJSON_Delete(kids);
    }
    return me;
}

/* An instance's TRS: translation, rotation (Euler degrees X then Y then Z, as a quaternion),
 * scale. */
static void trs_of(const cJSON *in, double *t, double *q, double *s)
{
    t[0] = t[1] = t[2] = 0;
    vec_of(cJSON_GetObjectItemCaseSensitive(in, "translation"), 3, -1e9, 1e9, t);
    double r[3] = {0, 0, 0};
    vec_of(cJSON_GetObjectItemCaseSensitive(in, "rotation"), 3, -1e6, 1e6, r);
    const cJSON *sc = cJSON_GetObjectItemCaseSensitive(in, "scale");
    s[0] = s[1] = s[2] = cJSON_IsNumber(sc) ? sc->valuedouble : 1;
    if (cJSON_IsArray(sc))
        vec_of(sc, 3, -1e9, 1e9, s);
    /* q = qz * qy * qx (math.js quatFromEuler) */
    double hx = r[0] * M_PI / 360, hy = r[1] * M_PI / 360, hz = r[2] * M_PI / 360;
    double qx[4] = {sin(hx), 0, 0, cos(hx)}, qy[4] = {0, sin(hy), 0, cos(hy)},
           qz[4] = {0, 0, sin(hz), cos(hz)}, a[4];
#define QMUL(o, x, y)                                                                              \
    do {                                                                                           \
        double _r[4] = {x[3] * y[0] + x[0] * y[3] + x[1] * y[2] - x[2] * y[1],                     \
                        x[3] * y[1] - x[0] * y[2] + x[1] * y[3] + x[2] * y[0],                     \
                        x[3] * y[2] + x[0] * y[1] - x[1] * y[0] + x[2] * y[3],                     \
                        x[3] * y[3] - x[0] * y[0] - x[1] * y[1] - x[2] * y[2]};                    \
        memcpy(o, _r, sizeof _r);                                                                  \
    } while (0)
    QMUL(a, qy, qx);
    QMUL(q, qz, a);
#undef QMUL
    vec_of(cJSON_GetObjectItemCaseSensitive(in, "quaternion"), 4, -2, 2, q); /* wins if given */
    double l = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++)
        q[i] /= l;
}

/* The instance's overrides for our viewer (glTF has no place for them). */
static cJSON *instance_extras(const cJSON *in, int index)
{
    cJSON *x = cJSON_CreateObject();
    cJSON_AddNumberToObject(x, "instance", index);
    static const char *const keep[] = {"name", "visible", "color", "overrides", "texture_filter",
                                       "layer", "info", "pickable", NULL};
    for (const char *const *k = keep; *k; k++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(in, *k);
        if (v)
            cJSON_AddItemToObject(x, *k, cJSON_Duplicate(v, true));
    }
    /* A texture override that is a stored model's file gets its "uri" relative to the scene's
     * document (../../models/ID/NAME: right beside /api/scenes/ID/ and in the store's
     * scenes/ID.d/ alike), for renderers that read files. */
    cJSON *g;
    cJSON_ArrayForEach(g, cJSON_GetObjectItemCaseSensitive(x, "overrides")) {
        const char *t = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(g, "texture"));
        if (t && !vtd_scene_texture_url_ok(t)) {
            /* Stored before the check refused it (//elsewhere/...): never handed on. */
            cJSON_DeleteItemFromObjectCaseSensitive(g, "texture");
            continue;
        }
        if (!t || strncmp(t, "/api/models/", 12) != 0 || strlen(t) < 12 + VTD_ID_LEN + 2 ||
            t[12 + VTD_ID_LEN] != '/')
            continue;
        char id[VTD_ID_LEN + 1], name[300], uri[400];
        memcpy(id, t + 12, VTD_ID_LEN);
        id[VTD_ID_LEN] = 0;
        const char *rest = t + 12 + VTD_ID_LEN + 1;
        if (!strncmp(rest, "textures/", 9))
            rest += 9; /* served from beside model.gltf, as the server does */
        /* The file name as the server reads the URL: up to ? or #, percent-decoded. Only names
         * a URI can carry as they are (the converter's own) get a uri. */
        size_t n = 0;
        bool ok = true;
        for (const char *c = rest; *c && *c != '?' && *c != '#' && ok; c++) {
            int ch = (unsigned char)*c;
            if (ch == '%') {
                unsigned v;
                ok = isxdigit((unsigned char)c[1]) && isxdigit((unsigned char)c[2]) &&
                     sscanf(c + 1, "%2x", &v) == 1;
                if (!ok)
                    break;
                ch = (int)v;
                c += 2;
            }
            ok = ok && n + 1 < sizeof name && (isalnum(ch) || ch == '.' || ch == '_' || ch == '-');
            if (ok)
                name[n++] = (char)ch;
        }
        name[n] = 0;
        if (ok && n && vtd_id_valid(id) && vtd_name_valid(name)) {
            snprintf(uri, sizeof uri, "../../models/%s/%s", id, name);
            cJSON_AddStringToObject(g, "uri", uri);
        }
    }
    return x;
}

static cJSON *numbers_json(const double *v, int n)
{
    cJSON *a = cJSON_CreateArray();
    for (int i = 0; i < n; i++)
        cJSON_AddItemToArray(a, cJSON_CreateNumber(v[i]));
    return a;
}

struct blob {
    uint8_t *data;
    size_t size, cap;
};

static bool blob_add(struct blob *b, const void *p, size_t n)
{
    if (b->size + n > b->cap) {
        size_t cap = (b->size + n) * 2 + 1024;
        uint8_t *d = realloc(b->data, cap);
        if (!d)
            return false;
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->size, p, n);
    b->size += n;
    return true;
}

/* Adds a float accessor of count elements (comps each) for the instances buffer; returns its
 * index. */
static int instance_accessor(struct out *o, struct blob *b, int buffer, const float *data,
                             size_t count, int comps)
{
    size_t offset = b->size;
    if (!blob_add(b, data, count * (size_t)comps * sizeof(float)))
        return -1;
    cJSON *v = cJSON_CreateObject();
    cJSON_AddNumberToObject(v, "buffer", buffer);
    cJSON_AddNumberToObject(v, "byteOffset", (double)offset);
    cJSON_AddNumberToObject(v, "byteLength", (double)(count * (size_t)comps * sizeof(float)));
    list_add(o, &o->views, v);
    cJSON *a = cJSON_CreateObject();
    cJSON_AddNumberToObject(a, "bufferView", o->views.n - 1);
    cJSON_AddNumberToObject(a, "componentType", 5126);
    cJSON_AddNumberToObject(a, "count", (double)count);
    cJSON_AddStringToObject(a, "type", comps == 3 ? "VEC3" : "VEC4");
    list_add(o, &o->accessors, a);
    return o->nomem ? -1 : o->accessors.n - 1;
}

/* Where compose is: the sources found so far and how instances map to them. */
struct sources {
    struct source *v;
    size_t n;
    struct table keys;       /* a source's key -> its index */
    struct table primitives; /* a primitive's JSON (in texts) -> its source's index */
    char **texts;
    size_t ntexts;
    struct budget budget;
};

static bool add_instance(struct source *src, int k)
{
    if (src->count == src->cap) {
        size_t cap = src->cap ? src->cap * 2 : 4;
        int *g = realloc(src->instances, cap * sizeof *g);
        if (!g)
            return false;
        src->instances = g;
        src->cap = cap;
    }
    src->instances[src->count++] = k;
    return true;
}

/* A new source for key (taken): model id's glTF, or the primitive pm's (first placed by
 * instance k), merged into o. Its index, or -1 with msg. */
static int new_source(struct vtd_store *store, struct out *o, struct sources *ss, char *key,
                      const char *id, const struct vt_primitive_mesh *pm, int k,
                      vtd_scene_buffer_fn keep, void *user, char *msg, size_t size)
{
    struct source *src = &ss->v[ss->n];
    *src = (struct source){.key = key};
    int s = (int)ss->n++;
    if (!table_put(&ss->keys, key, s)) {
        vtd_say(msg, size, "out of memory");
        return -1;
    }
    cJSON *g = NULL;
    char base[4300];
    if (id) {
        char *text;
        size_t n;
        struct vt_error err;
        if (vtd_store_read_file(store, id, "model.gltf", &text, &n, 64u << 20, &err) == VT_OK) {
            g = cJSON_ParseWithLength(text, n);
            free(text);
        }
        snprintf(base, sizeof base, "../../models/%s/", id);
    } else {
        char *json;
        uint8_t *pbin;
        size_t pn;
        struct vt_error err;
        /* Served by the scene itself (a batch of traces is too long for a URL). */
        char uri[64];
        snprintf(uri, sizeof uri, "primitive/%d.bin", k);
        if (vt_primitive_gltf(pm, uri, &json, &pbin, &pn, &err) == VT_OK) {
            g = cJSON_Parse(json);
            if (keep)
                keep(user, k, pm, pbin, pn);
            free(json);
            free(pbin);
        }
        base[0] = 0;
    }
    if (!g) {
        if (id)
            vtd_say(msg, size, "instances[%d].model: no stored model '%.40s'", k, id);
        else
            vtd_say(msg, size, "instances[%d]: the primitive cannot be written", k);
        return -1;
    }
    return merge(o, g, base, src, msg, size) ? s : -1;
}

/* The source of instance k (in), found or made: each distinct model read once, each distinct
 * primitive (by its JSON) built once. Its index, or -1 with msg. */
static int source_of(struct vtd_store *store, struct out *o, struct sources *ss, const cJSON *in,
                     int k, vtd_scene_buffer_fn keep, void *user, char *msg, size_t size)
{
    const char *id = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(in, "model"));
    if (id) {
        int s = table_get(&ss->keys, id);
        if (s >= 0)
            return s;
        char *key = strdup(id);
        if (!key) {
            vtd_say(msg, size, "out of memory");
            return -1;
        }
        return new_source(store, o, ss, key, id, NULL, k, keep, user, msg, size);
    }
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    char *text = cJSON_IsObject(prim) ? cJSON_PrintUnformatted(prim) : NULL;
    int s = text ? table_get(&ss->primitives, text) : -1;
    if (s >= 0) {
        free(text);
        return s;
    }
    enum vtd_scene_verdict verdict;
    char where[32];
    snprintf(where, sizeof where, "instances[%d]", k);
    struct vt_primitive_mesh *pm = build_budgeted(prim, where, &ss->budget, &verdict, msg, size);
    if (!pm) {
        free(text);
        return -1;
    }
    /* The same mesh from other JSON (keys in another order, "1" for 1): one source. */
    const char *type = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(prim, "type"));
    const char *q = vt_primitive_query(pm);
    size_t n = strlen(type) + strlen(q) + 2;
    char *key = malloc(n);
    if (key)
        snprintf(key, n, "%s?%s", type, q);
    if (!key || !text) {
        free(key);
        free(text);
        vt_primitive_destroy(pm);
        vtd_say(msg, size, "out of memory");
        return -1;
    }
    s = table_get(&ss->keys, key);
    if (s >= 0)
        free(key);
    else
        s = new_source(store, o, ss, key, NULL, pm, k, keep, user, msg, size);
    vt_primitive_destroy(pm);
    if (s >= 0) {
        ss->texts[ss->ntexts++] = text; /* room for one per instance */
        if (!table_put(&ss->primitives, text, s)) {
            vtd_say(msg, size, "out of memory");
            s = -1;
        }
    } else {
        free(text);
    }
    return s;
}

bool vtd_scene_compose(struct vtd_store *store, const cJSON *scene, char **gltf, uint8_t **bin,
                       size_t *bin_size, vtd_scene_buffer_fn keep, void *user, char *msg,
                       size_t size)
{
    *gltf = NULL;
    *bin = NULL;
    *bin_size = 0;
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(scene, "instances");
    size_t ninst = 0;
    const cJSON **items = index_items(cJSON_IsArray(list) ? list : NULL, &ninst);
    if (ninst > VTD_SCENE_MAX_INSTANCES) {
        free(items);
        return vtd_say(msg, size, "instances: %zu of them, more than %d in one scene", ninst,
                       VTD_SCENE_MAX_INSTANCES);
    }
    struct sources ss = {0};
    ss.v = calloc(ninst + 1, sizeof *ss.v);
    ss.texts = calloc(ninst + 1, sizeof *ss.texts);
    struct out o = {0};
    o.doc = cJSON_CreateObject();
    bool ok = ss.v && ss.texts && o.doc && (items || !ninst);
    if (!ok)
        vtd_say(msg, size, "out of memory");
    struct blob b = {0};
    if (ok) {
        cJSON *asset = cJSON_AddObjectToObject(o.doc, "asset");
        cJSON_AddStringToObject(asset, "version", "2.0");
        cJSON_AddStringToObject(asset, "generator", "Vitrine " VT_VERSION_STRING " scene");
        o.nodes.a = cJSON_AddArrayToObject(o.doc, "nodes");
        o.meshes.a = cJSON_AddArrayToObject(o.doc, "meshes");
        o.accessors.a = cJSON_AddArrayToObject(o.doc, "accessors");
        o.views.a = cJSON_AddArrayToObject(o.doc, "bufferViews");
        o.buffers.a = cJSON_AddArrayToObject(o.doc, "buffers");
        o.materials.a = cJSON_AddArrayToObject(o.doc, "materials");
        o.textures.a = cJSON_AddArrayToObject(o.doc, "textures");
        o.images.a = cJSON_AddArrayToObject(o.doc, "images");
        o.samplers.a = cJSON_AddArrayToObject(o.doc, "samplers");
    }
    /* Each distinct source once, in the order of its first instance. */
    for (size_t k = 0; ok && k < ninst; k++) {
        int s = source_of(store, &o, &ss, items[k], (int)k, keep, user, msg, size);
        if (s < 0)
            ok = false;
        else if (!add_instance(&ss.v[s], (int)k))
            ok = vtd_say(msg, size, "out of memory");
    }
    /* The nodes of the scene: per source, its copies. */
    cJSON *roots = cJSON_CreateArray();
    char name_buf[80];
    int instance_buffer = -1;
    cJSON *instance_buf = NULL;
    for (size_t s = 0; ok && s < ss.n; s++) {
        struct source *src = &ss.v[s];
        if (src->count >= INSTANCING_MIN && src->identity) {
            /* EXT_mesh_gpu_instancing: one node per mesh node of the source, all sharing the
             * instances' TRANSLATION, ROTATION and SCALE. */
            if (instance_buffer < 0) {
                instance_buffer = o.buffers.n;
                instance_buf = cJSON_CreateObject();
                cJSON_AddStringToObject(instance_buf, "uri", "instances.bin");
                list_add(&o, &o.buffers, instance_buf); /* byteLength set at the end */
            }
            float *t = malloc(src->count * 3 * sizeof *t), *r = malloc(src->count * 4 * sizeof *r),
                  *sc = malloc(src->count * 3 * sizeof *sc);
            if (!t || !r || !sc) {
                free(t);
                free(r);
                free(sc);
                ok = vtd_say(msg, size, "out of memory");
                break;
            }
            cJSON *extras = cJSON_CreateArray();
            for (size_t i = 0; i < src->count; i++) {
                const cJSON *x = items[src->instances[i]];
                double tt[3], q[4], ss3[3];
                trs_of(x, tt, q, ss3);
                for (int c = 0; c < 3; c++) {
                    t[i * 3 + c] = (float)tt[c];
                    sc[i * 3 + c] = (float)ss3[c];
                }
                for (int c = 0; c < 4; c++)
                    r[i * 4 + c] = (float)q[c];
                cJSON_AddItemToArray(extras, instance_extras(x, src->instances[i]));
            }
            int at = instance_accessor(&o, &b, instance_buffer, t, src->count, 3);
            int ar = instance_accessor(&o, &b, instance_buffer, r, src->count, 4);
            int as = instance_accessor(&o, &b, instance_buffer, sc, src->count, 3);
            free(t);
            free(r);
            free(sc);
            if (at < 0 || ar < 0 || as < 0) {
                cJSON_Delete(extras);
                ok = vtd_say(msg, size, "out of memory");
                break;
            }
            /* The group: a node without a mesh holding one instanced node per mesh node. */
            cJSON *group = cJSON_CreateObject();
            cJSON_AddStringToObject(group, "name", source_name(src, name_buf, sizeof name_buf));
            cJSON *kids = cJSON_AddArrayToObject(group, "children");
            cJSON *gx = cJSON_AddObjectToObject(group, "extras");
            cJSON_AddItemToObject(cJSON_AddObjectToObject(gx, "vitrine"), "instances", extras);
            /* Mesh nodes of the source: its roots and their descendants. */
            int stack[256], top = 0;
            cJSON *rn;
            cJSON_ArrayForEach(rn, src->roots) if (top < 256) stack[top++] = rn->valueint;
            while (top) {
                cJSON *node = node_at(&o, stack[--top]);
                cJSON *c;
                cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(node, "children"))
                    if (top < 256) stack[top++] = c->valueint;
                cJSON *mesh = cJSON_GetObjectItemCaseSensitive(node, "mesh");
                if (!cJSON_IsNumber(mesh))
                    continue;
                cJSON *inst = cJSON_CreateObject();
                const char *nm = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
                if (nm)
                    cJSON_AddStringToObject(inst, "name", nm);
                cJSON_AddNumberToObject(inst, "mesh", mesh->valuedouble);
                cJSON *attrs = cJSON_AddObjectToObject(
                    cJSON_AddObjectToObject(cJSON_AddObjectToObject(inst, "extensions"),
                                            "EXT_mesh_gpu_instancing"),
                    "attributes");
                cJSON_AddNumberToObject(attrs, "TRANSLATION", at);
                cJSON_AddNumberToObject(attrs, "ROTATION", ar);
                cJSON_AddNumberToObject(attrs, "SCALE", as);
                int ni = add_node(&o, inst);
                if (ni >= 0)
                    cJSON_AddItemToArray(kids, cJSON_CreateNumber(ni));
            }
            int gi = add_node(&o, group);
            if (gi >= 0)
                cJSON_AddItemToArray(roots, cJSON_CreateNumber(gi));
        } else {
            /* One node per instance, holding a copy of the source's node tree. */
            for (size_t i = 0; i < src->count; i++) {
                const cJSON *x = items[src->instances[i]];
                double tt[3], q[4], ss3[3];
                trs_of(x, tt, q, ss3);
                cJSON *node = cJSON_CreateObject();
                const char *nm = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(x, "name"));
                cJSON_AddStringToObject(node, "name",
                                        nm ? nm : source_name(src, name_buf, sizeof name_buf));
                cJSON_AddItemToObject(node, "translation", numbers_json(tt, 3));
                cJSON_AddItemToObject(node, "rotation", numbers_json(q, 4));
                cJSON_AddItemToObject(node, "scale", numbers_json(ss3, 3));
                cJSON *kids = cJSON_AddArrayToObject(node, "children");
                cJSON *rn;
                int nkids = 0;
                cJSON_ArrayForEach(rn, src->roots) {
                    /* The first instance takes the merged nodes; the others copies of them. */
                    int c = i == 0 ? rn->valueint : copy_subtree(&o, rn->valueint, 0);
                    if (c >= 0) {
                        cJSON_AddItemToArray(kids, cJSON_CreateNumber(c));
                        nkids++;
                    }
                }
                if (!nkids)
                    cJSON_DeleteItemFromObjectCaseSensitive(node, "children");
                cJSON *ex = cJSON_AddObjectToObject(node, "extras");
                cJSON_AddItemToObject(ex, "vitrine", instance_extras(x, src->instances[i]));
                int ni = add_node(&o, node);
                if (ni >= 0)
                    cJSON_AddItemToArray(roots, cJSON_CreateNumber(ni));
            }
        }
    }
    if (ok && o.nomem)
        ok = vtd_say(msg, size, "out of memory");
    if (ok) {
        if (instance_buffer >= 0) {
            while (b.size % 4)
                blob_add(&b, "", 1);
            cJSON_AddNumberToObject(instance_buf, "byteLength", (double)b.size);
        }
        cJSON *used = cJSON_CreateArray();
        if (o.texture_transform)
            cJSON_AddItemToArray(used, cJSON_CreateString("KHR_texture_transform"));
        if (instance_buffer >= 0) {
            cJSON_AddItemToArray(used, cJSON_CreateString("EXT_mesh_gpu_instancing"));
            cJSON *req = cJSON_AddArrayToObject(o.doc, "extensionsRequired");
            cJSON_AddItemToArray(req, cJSON_CreateString("EXT_mesh_gpu_instancing"));
        }
        if (used && used->child)
            cJSON_AddItemToObject(o.doc, "extensionsUsed", used);
        else
            cJSON_Delete(used);
        cJSON_AddNumberToObject(o.doc, "scene", 0);
        cJSON *scenes = cJSON_AddArrayToObject(o.doc, "scenes");
        cJSON *sc = cJSON_CreateObject();
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(scene, "name"));
        if (name)
            cJSON_AddStringToObject(sc, "name", name);
        cJSON_AddItemToObject(sc, "nodes", roots);
        roots = NULL;
        /* Lights, background and camera for our viewer. */
        cJSON *vx = cJSON_AddObjectToObject(cJSON_AddObjectToObject(sc, "extras"), "vitrine");
        static const char *const viewer[] = {"background", "ambient", "light", "camera", NULL};
        for (const char *const *kk = viewer; *kk; kk++) {
            const cJSON *v = cJSON_GetObjectItemCaseSensitive(scene, *kk);
            if (v)
                cJSON_AddItemToObject(vx, *kk, cJSON_Duplicate(v, true));
        }
        cJSON_AddItemToArray(scenes, sc);
        /* Empty arrays are not allowed in glTF. */
        const struct {
            const char *name;
            const struct list *l;
        } arrays[] = {{"meshes", &o.meshes},       {"accessors", &o.accessors},
                      {"bufferViews", &o.views},   {"buffers", &o.buffers},
                      {"materials", &o.materials}, {"textures", &o.textures},
                      {"images", &o.images},       {"samplers", &o.samplers}};
        for (size_t a = 0; a < sizeof arrays / sizeof *arrays; a++)
            if (!arrays[a].l->n)
                cJSON_DeleteItemFromObjectCaseSensitive(o.doc, arrays[a].name);
        *gltf = cJSON_PrintUnformatted(o.doc);
        ok = *gltf != NULL;
        if (!ok)
            vtd_say(msg, size, "out of memory");
    }
    cJSON_Delete(roots);
    for (size_t s = 0; s < ss.n; s++) {
        free(ss.v[s].key);
        cJSON_Delete(ss.v[s].roots);
        free(ss.v[s].instances);
    }
    for (size_t t = 0; t < ss.ntexts; t++)
        free(ss.texts[t]);
    free(ss.texts);
    free(ss.v);
    table_finish(&ss.keys);
    table_finish(&ss.primitives);
    free(items);
    free(o.node_at);
    cJSON_Delete(o.doc);
    if (!ok) {
        free(b.data);
        free(*gltf);
        *gltf = NULL;
        return false;
    }
    *bin = b.data;
    *bin_size = b.size;
    return true;
}

struct vt_primitive_mesh *vtd_scene_primitive(const cJSON *scene, int index, char *msg,
                                              size_t size)
{
    const cJSON *in = cJSON_GetArrayItem(cJSON_GetObjectItemCaseSensitive(scene, "instances"),
                                         index);
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    if (index < 0 || !prim) {
        vtd_say(msg, size, "instance %d is not a primitive", index);
        return NULL;
    }
    char where[32];
    snprintf(where, sizeof where, "instances[%d]", index);
    enum vt_status st;
    return build_primitive(prim, where, VTD_SCENE_MAX_VERTICES, &st, msg, size);
}
