/* Composing a checked scene into one glTF 2.0 document (scene.h): each distinct source (a
 * stored model's glTF, a primitive's) merged once with its indices shifted, its instances
 * placed as copies of its node tree or through EXT_mesh_gpu_instancing, the viewer's extras
 * carried; and vtd_scene_primitive, one instance's primitive built again for its own GET. The
 * checking, the key table and the primitive budget are scene_check.c's. Past ~800 lines as one
 * concern: the merge's index shifting and the placement of copies read the same output
 * document (struct out) and are changed together. */
#define _GNU_SOURCE
#include "scene_internal.h"

#include <ctype.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define INSTANCING_MIN 2 /* copies of one model drawn through EXT_mesh_gpu_instancing */

/* ---- Composition ---------------------------------------------------------------------------- */

/* The instances of list in an array (cJSON_GetArrayItem walks the list from its head), *n of
 * them; NULL when there are none or memory runs out. The caller frees it. */
static const cJSON **index_items(const cJSON *list, size_t *n)
{
    size_t count = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, list)
        count++;
    *n = count;
    const cJSON **items = count ? malloc(count * sizeof *items) : NULL;
    size_t i = 0;
    if (items)
        cJSON_ArrayForEach(e, list)
            items[i++] = e;
    return items;
}

/* One distinct source (a stored model, or a primitive with its parameters), merged once. */
struct source {
    char *key;      /* the model id, or TYPE?QUERY (a batch of traces: 100s of KB) */
    cJSON *roots;   /* its root node indices in the output (array of numbers) */
    bool identity;  /* no node carries a transform: instanceable */
    int *instances; /* indices into the scene's instance list */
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

static void fix_accessor(cJSON *e, const int *o)
{
    shift(e, "bufferView", o[O_VIEW]);
}
static void fix_view(cJSON *e, const int *o)
{
    shift(e, "buffer", o[O_BUF]);
}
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
static enum vt_status merge(struct out *o, cJSON *g, const char *base, struct source *src,
                            struct vt_error *err)
{
    int off[9] = {o->nodes.n,     o->meshes.n,   o->accessors.n, o->views.n,   o->buffers.n,
                  o->materials.n, o->textures.n, o->images.n,    o->samplers.n};
    cJSON *req = cJSON_GetObjectItemCaseSensitive(g, "extensionsRequired");
    const cJSON *e;
    cJSON_ArrayForEach(e, req) {
        const char *x = cJSON_GetStringValue(e);
        if (!x || strcmp(x, "KHR_texture_transform")) {
            enum vt_status st = vtd_json_fail(
                err, VT_ERR_INVALID, NULL, NULL,
                "%s needs the extension %s, which scenes do not carry", src->key, x ? x : "?");
            cJSON_Delete(g); /* taken, whatever happens */
            return st;
        }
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
    return VT_OK;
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
    vtd_json_vec(cJSON_GetObjectItemCaseSensitive(in, "translation"), 3, -1e9, 1e9, t);
    double r[3] = {0, 0, 0};
    vtd_json_vec(cJSON_GetObjectItemCaseSensitive(in, "rotation"), 3, -1e6, 1e6, r);
    const cJSON *sc = cJSON_GetObjectItemCaseSensitive(in, "scale");
    s[0] = s[1] = s[2] = cJSON_IsNumber(sc) ? sc->valuedouble : 1;
    if (cJSON_IsArray(sc))
        vtd_json_vec(sc, 3, -1e9, 1e9, s);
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
    vtd_json_vec(cJSON_GetObjectItemCaseSensitive(in, "quaternion"), 4, -2, 2,
                 q); /* wins if given */
    double l = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++)
        q[i] /= l;
}

/* The instance's overrides for our viewer (glTF has no place for them). */
static cJSON *instance_extras(const cJSON *in, int index)
{
    cJSON *x = cJSON_CreateObject();
    cJSON_AddNumberToObject(x, "instance", index);
    static const char *const keep[] = {"name",      "visible",        "color",
                                       "overrides", "texture_filter", "layer",
                                       "info",      "pickable",       NULL};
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
    struct vtd_table keys;       /* a source's key -> its index */
    struct vtd_table primitives; /* a primitive's JSON (in texts) -> its source's index */
    char **texts;
    size_t ntexts;
    struct vtd_scene_budget budget;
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
 * instance k), merged into o; its index in *index. */
static enum vt_status new_source(int *index, struct vtd_store *store, struct out *o,
                                 struct sources *ss, char *key, const char *id,
                                 const struct vt_primitive_mesh *pm, int k,
                                 vtd_scene_buffer_fn keep, void *user, struct vt_error *err)
{
    struct source *src = &ss->v[ss->n];
    *src = (struct source){.key = key};
    int s = (int)ss->n++;
    if (!vtd_table_put(&ss->keys, key, s))
        return vt_fail_nomem(err);
    cJSON *g = NULL;
    char base[4300];
    if (id) {
        char *text;
        size_t n;
        struct vt_error why;
        if (vtd_store_read_file(store, id, "model.gltf", &text, &n, 64u << 20, &why) == VT_OK) {
            g = cJSON_ParseWithLength(text, n);
            free(text);
        }
        snprintf(base, sizeof base, "../../models/%s/", id);
    } else {
        char *json;
        uint8_t *pbin;
        size_t pn;
        struct vt_error why;
        /* Served by the scene itself (a batch of traces is too long for a URL). */
        char uri[64];
        snprintf(uri, sizeof uri, "primitive/%d.bin", k);
        if (vt_primitive_gltf(pm, uri, &json, &pbin, &pn, &why) == VT_OK) {
            g = cJSON_Parse(json);
            if (keep)
                keep(user, k, pm, pbin, pn);
            free(json);
            free(pbin);
        }
        base[0] = 0;
    }
    char where[32];
    snprintf(where, sizeof where, "instances[%d]", k);
    if (!g)
        return id ? vtd_json_fail(err, VT_ERR_INVALID, where, "model", "no stored model '%.40s'",
                                  id)
                  : vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                                  "the primitive cannot be written");
    *index = s;
    return merge(o, g, base, src, err);
}

/* The source of instance k (in), found or made: each distinct model read once, each distinct
 * primitive (by its JSON) built once. Its index in *index. */
static enum vt_status source_of(int *index, struct vtd_store *store, struct out *o,
                                struct sources *ss, const cJSON *in, int k,
                                vtd_scene_buffer_fn keep, void *user, struct vt_error *err)
{
    const char *id = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(in, "model"));
    if (id) {
        if ((*index = vtd_table_get(&ss->keys, id)) >= 0)
            return VT_OK;
        char *key = strdup(id);
        if (!key)
            return vt_fail_nomem(err);
        return new_source(index, store, o, ss, key, id, NULL, k, keep, user, err);
    }
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    char *text = cJSON_IsObject(prim) ? cJSON_PrintUnformatted(prim) : NULL;
    if ((*index = text ? vtd_table_get(&ss->primitives, text) : -1) >= 0) {
        free(text);
        return VT_OK;
    }
    char where[32];
    snprintf(where, sizeof where, "instances[%d]", k);
    struct vt_primitive_mesh *pm;
    enum vt_status st = vtd_scene_build_budgeted(&pm, prim, where, &ss->budget, err);
    if (st != VT_OK) {
        free(text);
        return st;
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
        return vt_fail_nomem(err);
    }
    int s = vtd_table_get(&ss->keys, key);
    if (s >= 0)
        free(key);
    else
        st = new_source(&s, store, o, ss, key, NULL, pm, k, keep, user, err);
    vt_primitive_destroy(pm);
    if (st != VT_OK) {
        free(text);
        return st;
    }
    ss->texts[ss->ntexts++] = text; /* room for one per instance */
    if (!vtd_table_put(&ss->primitives, text, s))
        return vt_fail_nomem(err);
    *index = s;
    return VT_OK;
}

/* One composition: the scene's instances, the sources they place, the document being built. */
struct compose {
    struct vtd_store *store;
    const cJSON *scene;
    vtd_scene_buffer_fn keep;
    void *user;
    const cJSON **items; /* the instances, by index */
    size_t ninst;
    struct sources ss;
    struct out o;
    struct blob b;       /* instances.bin */
    cJSON *roots;        /* the scene's root nodes */
    int instance_buffer; /* instances.bin's index in buffers, or -1 */
    cJSON *instance_buf; /* its entry (byteLength set at the end) */
    char name_buf[80];
};

/* The instance list indexed, the limit on it kept, the document's arrays made. */
static enum vt_status compose_begin(struct compose *c, struct vt_error *err)
{
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(c->scene, "instances");
    c->items = index_items(cJSON_IsArray(list) ? list : NULL, &c->ninst);
    c->instance_buffer = -1;
    if (c->ninst > VTD_SCENE_MAX_INSTANCES)
        return vtd_json_fail(err, VT_ERR_LIMIT, NULL, "instances",
                             "%zu of them, more than %d in one scene", c->ninst,
                             VTD_SCENE_MAX_INSTANCES);
    c->ss.v = calloc(c->ninst + 1, sizeof *c->ss.v);
    c->ss.texts = calloc(c->ninst + 1, sizeof *c->ss.texts);
    c->o.doc = cJSON_CreateObject();
    if (!c->ss.v || !c->ss.texts || !c->o.doc || (!c->items && c->ninst))
        return vt_fail_nomem(err);
    struct out *o = &c->o;
    cJSON *asset = cJSON_AddObjectToObject(o->doc, "asset");
    cJSON_AddStringToObject(asset, "version", "2.0");
    cJSON_AddStringToObject(asset, "generator", "Vitrine " VT_VERSION_STRING " scene");
    o->nodes.a = cJSON_AddArrayToObject(o->doc, "nodes");
    o->meshes.a = cJSON_AddArrayToObject(o->doc, "meshes");
    o->accessors.a = cJSON_AddArrayToObject(o->doc, "accessors");
    o->views.a = cJSON_AddArrayToObject(o->doc, "bufferViews");
    o->buffers.a = cJSON_AddArrayToObject(o->doc, "buffers");
    o->materials.a = cJSON_AddArrayToObject(o->doc, "materials");
    o->textures.a = cJSON_AddArrayToObject(o->doc, "textures");
    o->images.a = cJSON_AddArrayToObject(o->doc, "images");
    o->samplers.a = cJSON_AddArrayToObject(o->doc, "samplers");
    return VT_OK;
}

/* Each distinct source once, in the order of its first instance; each instance listed on its
 * source. */
static enum vt_status gather_sources(struct compose *c, struct vt_error *err)
{
    for (size_t k = 0; k < c->ninst; k++) {
        int s;
        enum vt_status st =
            source_of(&s, c->store, &c->o, &c->ss, c->items[k], (int)k, c->keep, c->user, err);
        if (st != VT_OK)
            return st;
        if (!add_instance(&c->ss.v[s], (int)k))
            return vt_fail_nomem(err);
    }
    return VT_OK;
}

/* EXT_mesh_gpu_instancing: one node per mesh node of the source, all sharing the instances'
 * TRANSLATION, ROTATION and SCALE, under a group node. */
static enum vt_status place_instanced(struct compose *c, struct source *src, struct vt_error *err)
{
    struct out *o = &c->o;
    if (c->instance_buffer < 0) {
        c->instance_buffer = o->buffers.n;
        c->instance_buf = cJSON_CreateObject();
        cJSON_AddStringToObject(c->instance_buf, "uri", "instances.bin");
        list_add(o, &o->buffers, c->instance_buf); /* byteLength set at the end */
    }
    float *t = malloc(src->count * 3 * sizeof *t), *r = malloc(src->count * 4 * sizeof *r),
          *sc = malloc(src->count * 3 * sizeof *sc);
    if (!t || !r || !sc) {
        free(t);
        free(r);
        free(sc);
        return vt_fail_nomem(err);
    }
    cJSON *extras = cJSON_CreateArray();
    for (size_t i = 0; i < src->count; i++) {
        const cJSON *x = c->items[src->instances[i]];
        double tt[3], q[4], ss3[3];
        trs_of(x, tt, q, ss3);
        for (int k = 0; k < 3; k++) {
            t[i * 3 + k] = (float)tt[k];
            sc[i * 3 + k] = (float)ss3[k];
        }
        for (int k = 0; k < 4; k++)
            r[i * 4 + k] = (float)q[k];
        cJSON_AddItemToArray(extras, instance_extras(x, src->instances[i]));
    }
    int at = instance_accessor(o, &c->b, c->instance_buffer, t, src->count, 3);
    int ar = instance_accessor(o, &c->b, c->instance_buffer, r, src->count, 4);
    int as = instance_accessor(o, &c->b, c->instance_buffer, sc, src->count, 3);
    free(t);
    free(r);
    free(sc);
    if (at < 0 || ar < 0 || as < 0) {
        cJSON_Delete(extras);
        return vt_fail_nomem(err);
    }
    /* The group: a node without a mesh holding one instanced node per mesh node. */
    cJSON *group = cJSON_CreateObject();
    cJSON_AddStringToObject(group, "name", source_name(src, c->name_buf, sizeof c->name_buf));
    cJSON *kids = cJSON_AddArrayToObject(group, "children");
    cJSON *gx = cJSON_AddObjectToObject(group, "extras");
    cJSON_AddItemToObject(cJSON_AddObjectToObject(gx, "vitrine"), "instances", extras);
    /* Mesh nodes of the source: its roots and their descendants. */
    int stack[256], top = 0;
    cJSON *rn;
    cJSON_ArrayForEach(rn, src->roots)
        if (top < 256)
            stack[top++] = rn->valueint;
    while (top) {
        cJSON *node = node_at(o, stack[--top]);
        cJSON *ch;
        cJSON_ArrayForEach(ch, cJSON_GetObjectItemCaseSensitive(node, "children"))
            if (top < 256)
                stack[top++] = ch->valueint;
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
        int ni = add_node(o, inst);
        if (ni >= 0)
            cJSON_AddItemToArray(kids, cJSON_CreateNumber(ni));
    }
    int gi = add_node(o, group);
    if (gi >= 0)
        cJSON_AddItemToArray(c->roots, cJSON_CreateNumber(gi));
    return VT_OK;
}

/* One node per instance, holding a copy of the source's node tree (the first instance takes
 * the merged nodes themselves). */
static void place_copies(struct compose *c, struct source *src)
{
    struct out *o = &c->o;
    for (size_t i = 0; i < src->count; i++) {
        const cJSON *x = c->items[src->instances[i]];
        double tt[3], q[4], ss3[3];
        trs_of(x, tt, q, ss3);
        cJSON *node = cJSON_CreateObject();
        const char *nm = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(x, "name"));
        cJSON_AddStringToObject(node, "name",
                                nm ? nm : source_name(src, c->name_buf, sizeof c->name_buf));
        cJSON_AddItemToObject(node, "translation", numbers_json(tt, 3));
        cJSON_AddItemToObject(node, "rotation", numbers_json(q, 4));
        cJSON_AddItemToObject(node, "scale", numbers_json(ss3, 3));
        cJSON *kids = cJSON_AddArrayToObject(node, "children");
        cJSON *rn;
        int nkids = 0;
        cJSON_ArrayForEach(rn, src->roots) {
            int k = i == 0 ? rn->valueint : copy_subtree(o, rn->valueint, 0);
            if (k >= 0) {
                cJSON_AddItemToArray(kids, cJSON_CreateNumber(k));
                nkids++;
            }
        }
        if (!nkids)
            cJSON_DeleteItemFromObjectCaseSensitive(node, "children");
        cJSON *ex = cJSON_AddObjectToObject(node, "extras");
        cJSON_AddItemToObject(ex, "vitrine", instance_extras(x, src->instances[i]));
        int ni = add_node(o, node);
        if (ni >= 0)
            cJSON_AddItemToArray(c->roots, cJSON_CreateNumber(ni));
    }
}

/* The nodes of the scene: per source, its copies (instanced when there are enough of them and
 * the source carries no transform of its own). */
static enum vt_status place_sources(struct compose *c, struct vt_error *err)
{
    for (size_t s = 0; s < c->ss.n; s++) {
        struct source *src = &c->ss.v[s];
        if (src->count >= INSTANCING_MIN && src->identity) {
            enum vt_status st = place_instanced(c, src, err);
            if (st != VT_OK)
                return st;
        } else {
            place_copies(c, src);
        }
    }
    return c->o.nomem ? vt_fail_nomem(err) : VT_OK;
}

/* The document's extensions, its scene (roots, and the viewer's lights, background and camera)
 * and no empty array (glTF allows none), printed into *gltf. */
static enum vt_status finish_document(struct compose *c, char **gltf, struct vt_error *err)
{
    struct out *o = &c->o;
    if (c->instance_buffer >= 0) {
        while (c->b.size % 4)
            blob_add(&c->b, "", 1);
        cJSON_AddNumberToObject(c->instance_buf, "byteLength", (double)c->b.size);
    }
    cJSON *used = cJSON_CreateArray();
    if (o->texture_transform)
        cJSON_AddItemToArray(used, cJSON_CreateString("KHR_texture_transform"));
    if (c->instance_buffer >= 0) {
        cJSON_AddItemToArray(used, cJSON_CreateString("EXT_mesh_gpu_instancing"));
        cJSON *req = cJSON_AddArrayToObject(o->doc, "extensionsRequired");
        cJSON_AddItemToArray(req, cJSON_CreateString("EXT_mesh_gpu_instancing"));
    }
    if (used && used->child)
        cJSON_AddItemToObject(o->doc, "extensionsUsed", used);
    else
        cJSON_Delete(used);
    cJSON_AddNumberToObject(o->doc, "scene", 0);
    cJSON *scenes = cJSON_AddArrayToObject(o->doc, "scenes");
    cJSON *sc = cJSON_CreateObject();
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(c->scene, "name"));
    if (name)
        cJSON_AddStringToObject(sc, "name", name);
    cJSON_AddItemToObject(sc, "nodes", c->roots);
    c->roots = NULL;
    /* Lights, background and camera for our viewer. */
    cJSON *vx = cJSON_AddObjectToObject(cJSON_AddObjectToObject(sc, "extras"), "vitrine");
    static const char *const viewer[] = {"background", "ambient", "light", "camera", NULL};
    for (const char *const *kk = viewer; *kk; kk++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(c->scene, *kk);
        if (v)
            cJSON_AddItemToObject(vx, *kk, cJSON_Duplicate(v, true));
    }
    cJSON_AddItemToArray(scenes, sc);
    const struct {
        const char *name;
        const struct list *l;
    } arrays[] = {{"meshes", &o->meshes},       {"accessors", &o->accessors},
                  {"bufferViews", &o->views},   {"buffers", &o->buffers},
                  {"materials", &o->materials}, {"textures", &o->textures},
                  {"images", &o->images},       {"samplers", &o->samplers}};
    for (size_t a = 0; a < sizeof arrays / sizeof *arrays; a++)
        if (!arrays[a].l->n)
            cJSON_DeleteItemFromObjectCaseSensitive(o->doc, arrays[a].name);
    *gltf = cJSON_PrintUnformatted(o->doc);
    return *gltf ? VT_OK : vt_fail_nomem(err);
}

/* Frees what the composition made but the caller does not get. */
static void compose_finish(struct compose *c)
{
    cJSON_Delete(c->roots);
    for (size_t s = 0; s < c->ss.n; s++) {
        free(c->ss.v[s].key);
        cJSON_Delete(c->ss.v[s].roots);
        free(c->ss.v[s].instances);
    }
    for (size_t t = 0; t < c->ss.ntexts; t++)
        free(c->ss.texts[t]);
    free(c->ss.texts);
    free(c->ss.v);
    vtd_table_finish(&c->ss.keys);
    vtd_table_finish(&c->ss.primitives);
    free(c->items);
    free(c->o.node_at);
    cJSON_Delete(c->o.doc);
}

enum vt_status vtd_scene_compose(char **gltf, uint8_t **bin, size_t *bin_size,
                                 struct vtd_store *store, const cJSON *scene,
                                 vtd_scene_buffer_fn keep, void *user, struct vt_error *err)
{
    *gltf = NULL;
    *bin = NULL;
    *bin_size = 0;
    struct compose c = {.store = store, .scene = scene, .keep = keep, .user = user};
    enum vt_status st = compose_begin(&c, err);
    if (st == VT_OK)
        st = gather_sources(&c, err);
    if (st == VT_OK) {
        c.roots = cJSON_CreateArray();
        st = place_sources(&c, err);
    }
    if (st == VT_OK)
        st = finish_document(&c, gltf, err);
    compose_finish(&c);
    if (st != VT_OK) {
        free(c.b.data);
        free(*gltf);
        *gltf = NULL;
        return st;
    }
    *bin = c.b.data;
    *bin_size = c.b.size;
    return VT_OK;
}

enum vt_status vtd_scene_primitive(struct vt_primitive_mesh **out, const cJSON *scene, int index,
                                   struct vt_error *err)
{
    *out = NULL;
    const cJSON *in =
        cJSON_GetArrayItem(cJSON_GetObjectItemCaseSensitive(scene, "instances"), index);
    const cJSON *prim = cJSON_GetObjectItemCaseSensitive(in, "primitive");
    if (index < 0 || !prim)
        return vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, "instance %d is not a primitive",
                             index);
    char where[32];
    snprintf(where, sizeof where, "instances[%d]", index);
    return vtd_scene_build_primitive(out, prim, where, VTD_SCENE_MAX_VERTICES, err);
}
