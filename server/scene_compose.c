/* Composing a checked scene into one glTF 2.0 document (scene.h) through vitrine/gltf.h: each
 * distinct source (a stored model's glTF, a primitive's) merged once (vt_gltf_merge: its
 * indices shifted, its URIs rebased, after the module's checks), its instances placed as copies
 * of its node tree or through EXT_mesh_gpu_instancing, the viewer's extras carried; and
 * vtd_scene_primitive, one instance's primitive built again for its own GET. The checking, the
 * key table and the primitive budget are scene_check.c's. */
#define _GNU_SOURCE
#include "scene_internal.h"

#include <vitrine/gltf.h>
#include <vitrine/transform.h>

#include <ctype.h>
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
    char *key;  /* the model id, or TYPE?QUERY (a batch of traces: 100s of KB) */
    int *roots; /* its root nodes' indices in the output */
    size_t nroots;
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

/* The document being built. */
struct out {
    struct vt_gltf_doc *doc;
    bool texture_transform; /* a source declares KHR_texture_transform */
};

/* Source src's own transforms, and that it needs no extension but KHR_texture_transform (the
 * one scenes carry, noted in o). */
static enum vt_status take_extensions(struct out *o, const struct vt_gltf_doc *g,
                                      struct source *src, struct vt_error *err)
{
    const cJSON *root = vt_gltf_doc_root((struct vt_gltf_doc *)g), *e;
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(root, "extensionsRequired")) {
        const char *x = cJSON_GetStringValue(e);
        if (!x || strcmp(x, "KHR_texture_transform"))
            return vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                                 "%s needs the extension %s, which scenes do not carry", src->key,
                                 x ? x : "?");
    }
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(root, "extensionsUsed"))
        if (cJSON_GetStringValue(e) && !strcmp(e->valuestring, "KHR_texture_transform"))
            o->texture_transform = true;
    src->identity = true;
    for (size_t i = 0; i < vt_gltf_count(g, VT_GLTF_NODES); i++) {
        const cJSON *n = vt_gltf_element(g, VT_GLTF_NODES, (int64_t)i);
        if (cJSON_GetObjectItemCaseSensitive(n, "matrix") ||
            cJSON_GetObjectItemCaseSensitive(n, "translation") ||
            cJSON_GetObjectItemCaseSensitive(n, "rotation") ||
            cJSON_GetObjectItemCaseSensitive(n, "scale"))
            src->identity = false;
    }
    return VT_OK;
}

/* Merges a source's glTF g (destroyed here, whatever happens) into o, its relative URIs
 * rebased on base; fills src->roots (its default scene's nodes) and src->identity. where: the
 * instance that first placed it, for errors. */
static enum vt_status merge(struct out *o, struct vt_gltf_doc *g, const char *base,
                            struct source *src, const char *where, struct vt_error *err)
{
    struct vt_gltf_merged m = {{0}};
    struct vt_error why = {0};
    enum vt_status st = take_extensions(o, g, src, err);
    if (st == VT_OK && (st = vt_gltf_merge(o->doc, g, base, &m, &why)) != VT_OK)
        st = st == VT_ERR_NOMEM ? vt_fail_nomem(err)
                                : vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                                                "%.100s is not a glTF document scenes can place: "
                                                "%s: %s",
                                                src->key, why.file, why.message);
    const cJSON *sc = vt_gltf_element(
        g, VT_GLTF_SCENES, vt_gltf_int(vt_gltf_doc_root(g), "scene", 0)); /* indices checked */
    const cJSON *nodes = cJSON_GetObjectItemCaseSensitive(sc, "nodes"), *e;
    size_t n = (size_t)cJSON_GetArraySize(nodes);
    src->roots = st == VT_OK && n ? malloc(n * sizeof *src->roots) : NULL;
    if (st == VT_OK && n && !src->roots)
        st = vt_fail_nomem(err);
    if (src->roots)
        cJSON_ArrayForEach(e, nodes)
            src->roots[src->nroots++] = (int)e->valuedouble + m.offset[VT_GLTF_NODES];
    vt_gltf_doc_destroy(g);
    return st;
}

/* Copies the node subtree rooted at index (output indices) and returns the copy's index. */
static int copy_subtree(struct vt_gltf_doc *d, int index, int depth)
{
    const cJSON *from = vt_gltf_element(d, VT_GLTF_NODES, index);
    cJSON *n = from && depth <= 64 ? cJSON_Duplicate(from, true) : NULL;
    if (!n)
        return -1;
    cJSON *kids = cJSON_DetachItemFromObjectCaseSensitive(n, "children"), *c;
    int me = vt_gltf_append(d, VT_GLTF_NODES, n);
    if (me >= 0)
        cJSON_ArrayForEach(c, kids) {
            int k = copy_subtree(d, (int)c->valuedouble, depth + 1);
            if (k >= 0)
                vt_gltf_add_child(d, me, k);
        }
    cJSON_Delete(kids);
    return me;
}

/* An instance's TRS: translation, rotation (Euler degrees X then Y then Z, as a quaternion, or
 * its "quaternion", which the check has made of length 1), scale. */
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
    vt_quat_from_euler(q, r);
    vtd_json_vec(cJSON_GetObjectItemCaseSensitive(in, "quaternion"), 4, -2, 2,
                 q); /* wins if given */
    vt_quat_normalize(q, q);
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
 * index (-1 when memory ran out). */
static int instance_accessor(struct vt_gltf_doc *d, struct blob *b, int buffer, const float *data,
                             size_t count, int comps)
{
    size_t offset = b->size, length = count * (size_t)comps * sizeof(float);
    if (!blob_add(b, data, length))
        return -1;
    int view = vt_gltf_add_view(d, buffer, offset, length, 0, 0);
    return vt_gltf_add_accessor(d, &(struct vt_gltf_accessor_desc){
                                       .view = view,
                                       .component_type = VT_GLTF_FLOAT,
                                       .count = count,
                                       .type = comps == 3 ? "VEC3" : "VEC4",
                                   });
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
    struct vt_gltf_doc *g = NULL;
    char base[4300];
    struct vt_error why;
    if (id) {
        char *text;
        size_t n;
        if (vtd_store_read_file(store, id, "model.gltf", &text, &n, 64u << 20, &why) == VT_OK) {
            vt_gltf_doc_parse(&g, text, n, &why);
            free(text);
        }
        snprintf(base, sizeof base, "../../models/%s/", id);
    } else {
        char *json;
        uint8_t *pbin;
        size_t pn;
        /* Served by the scene itself (a batch of traces is too long for a URL). */
        char uri[64];
        snprintf(uri, sizeof uri, "primitive/%d.bin", k);
        if (vt_primitive_gltf(pm, uri, &json, &pbin, &pn, &why) == VT_OK) {
            vt_gltf_doc_parse(&g, json, strlen(json), &why);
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
    return merge(o, g, base, src, where, err);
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
    int instance_buffer; /* instances.bin's index in buffers, or -1 */
    int *kids;           /* room for one source's roots (place_copies) */
    char name_buf[80];
};

/* The instance list indexed, the limit on it kept, the document and its one scene made. */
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
    c->o.doc = vt_gltf_doc_create("Vitrine " VT_VERSION_STRING " scene");
    if (!c->ss.v || !c->ss.texts || !c->o.doc || (!c->items && c->ninst))
        return vt_fail_nomem(err);
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(c->scene, "name"));
    return vt_gltf_add_scene(c->o.doc, name) == 0 ? VT_OK : vt_fail_nomem(err);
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

/* The TRANSLATION, ROTATION and SCALE accessors of src's instances in instances.bin (their
 * indices in at), and the instances' extras in *extras. */
static enum vt_status instance_attributes(struct compose *c, const struct source *src, int at[3],
                                          cJSON **extras, struct vt_error *err)
{
    float *t = malloc(src->count * 3 * sizeof *t), *r = malloc(src->count * 4 * sizeof *r),
          *sc = malloc(src->count * 3 * sizeof *sc);
    *extras = cJSON_CreateArray();
    for (size_t i = 0; t && r && sc && i < src->count; i++) {
        const cJSON *x = c->items[src->instances[i]];
        double tt[3], q[4], ss3[3];
        trs_of(x, tt, q, ss3);
        for (int k = 0; k < 3; k++) {
            t[i * 3 + k] = (float)tt[k];
            sc[i * 3 + k] = (float)ss3[k];
        }
        for (int k = 0; k < 4; k++)
            r[i * 4 + k] = (float)q[k];
        cJSON_AddItemToArray(*extras, instance_extras(x, src->instances[i]));
    }
    bool ok = t && r && sc && *extras;
    at[0] = ok ? instance_accessor(c->o.doc, &c->b, c->instance_buffer, t, src->count, 3) : -1;
    at[1] = ok ? instance_accessor(c->o.doc, &c->b, c->instance_buffer, r, src->count, 4) : -1;
    at[2] = ok ? instance_accessor(c->o.doc, &c->b, c->instance_buffer, sc, src->count, 3) : -1;
    free(t);
    free(r);
    free(sc);
    return at[0] >= 0 && at[1] >= 0 && at[2] >= 0 ? VT_OK : vt_fail_nomem(err);
}

/* One node per mesh node of src (its roots and their descendants), each drawing its mesh at
 * the instances through the accessors at. They follow each other: the first's index, *n of
 * them. */
static int instanced_nodes(struct compose *c, const struct source *src, const int at[3], int *n)
{
    struct vt_gltf_doc *d = c->o.doc;
    int first = (int)vt_gltf_count(d, VT_GLTF_NODES), stack[256], top = 0;
    *n = 0;
    for (size_t i = 0; i < src->nroots && top < 256; i++)
        stack[top++] = src->roots[i];
    while (top) {
        const cJSON *node = vt_gltf_element(d, VT_GLTF_NODES, stack[--top]), *ch;
        cJSON_ArrayForEach(ch, cJSON_GetObjectItemCaseSensitive(node, "children"))
            if (top < 256)
                stack[top++] = (int)ch->valuedouble;
        int64_t mesh = vt_gltf_int(node, "mesh", -1);
        if (mesh < 0)
            continue;
        cJSON *ext = cJSON_CreateObject(),
              *attrs = cJSON_AddObjectToObject(
                  cJSON_AddObjectToObject(ext, "EXT_mesh_gpu_instancing"), "attributes");
        cJSON_AddNumberToObject(attrs, "TRANSLATION", at[0]);
        cJSON_AddNumberToObject(attrs, "ROTATION", at[1]);
        cJSON_AddNumberToObject(attrs, "SCALE", at[2]);
        const char *nm = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
        if (vt_gltf_add_node(
                d, &(struct vt_gltf_node_desc){
                       .name = nm, .has_mesh = true, .mesh = (int)mesh, .extensions = ext}) >= 0)
            (*n)++;
    }
    return first;
}

/* EXT_mesh_gpu_instancing: one node per mesh node of the source, all sharing the instances'
 * TRANSLATION, ROTATION and SCALE, under a group node that carries the instances' extras. */
static enum vt_status place_instanced(struct compose *c, struct source *src, struct vt_error *err)
{
    struct vt_gltf_doc *d = c->o.doc;
    if (c->instance_buffer < 0)
        c->instance_buffer = vt_gltf_add_buffer(d, "instances.bin", 0); /* length at the end */
    int at[3], n;
    cJSON *extras;
    enum vt_status st = instance_attributes(c, src, at, &extras, err);
    if (st != VT_OK) {
        cJSON_Delete(extras);
        return st;
    }
    int first = instanced_nodes(c, src, at, &n);
    cJSON *gx = cJSON_CreateObject();
    cJSON_AddItemToObject(cJSON_AddObjectToObject(gx, "vitrine"), "instances", extras);
    int group = vt_gltf_add_node(
        d, &(struct vt_gltf_node_desc){.name = source_name(src, c->name_buf, sizeof c->name_buf),
                                       .extras = gx});
    for (int i = 0; group >= 0 && i < n; i++)
        vt_gltf_add_child(d, group, first + i);
    if (group >= 0)
        vt_gltf_add_root(d, 0, group);
    return VT_OK;
}

/* One node per instance, holding a copy of the source's node tree (the first instance takes
 * the merged nodes themselves). */
static enum vt_status place_copies(struct compose *c, struct source *src, struct vt_error *err)
{
    struct vt_gltf_doc *d = c->o.doc;
    free(c->kids);
    c->kids = src->nroots ? malloc(src->nroots * sizeof *c->kids) : NULL;
    if (src->nroots && !c->kids)
        return vt_fail_nomem(err);
    for (size_t i = 0; i < src->count; i++) {
        const cJSON *x = c->items[src->instances[i]];
        double tt[3], q[4], ss3[3];
        trs_of(x, tt, q, ss3);
        size_t nkids = 0;
        for (size_t r = 0; r < src->nroots; r++) {
            int k = i == 0 ? src->roots[r] : copy_subtree(d, src->roots[r], 0);
            if (k >= 0)
                c->kids[nkids++] = k;
        }
        const char *nm = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(x, "name"));
        cJSON *ex = cJSON_CreateObject();
        cJSON_AddItemToObject(ex, "vitrine", instance_extras(x, src->instances[i]));
        int node = vt_gltf_add_node(
            d, &(struct vt_gltf_node_desc){
                   .name = nm ? nm : source_name(src, c->name_buf, sizeof c->name_buf),
                   .translation = tt,
                   .rotation = q,
                   .scale = ss3,
                   .extras = ex});
        for (size_t k = 0; node >= 0 && k < nkids; k++)
            vt_gltf_add_child(d, node, c->kids[k]);
        if (node >= 0)
            vt_gltf_add_root(d, 0, node);
    }
    return VT_OK;
}

/* The nodes of the scene: per source, its copies (instanced when there are enough of them and
 * the source carries no transform of its own). */
static enum vt_status place_sources(struct compose *c, struct vt_error *err)
{
    for (size_t s = 0; s < c->ss.n; s++) {
        struct source *src = &c->ss.v[s];
        enum vt_status st = src->count >= INSTANCING_MIN && src->identity
                                ? place_instanced(c, src, err)
                                : place_copies(c, src, err);
        if (st != VT_OK)
            return st;
    }
    return VT_OK;
}

/* The document's extensions and its scene's extras (the viewer's lights, background and
 * camera), printed into *gltf (VT_ERR_NOMEM when memory ran out on the way). */
static enum vt_status finish_document(struct compose *c, char **gltf, struct vt_error *err)
{
    struct vt_gltf_doc *d = c->o.doc;
    if (c->instance_buffer >= 0) {
        while (c->b.size % 4)
            blob_add(&c->b, "", 1);
        vt_gltf_set_buffer_length(d, c->instance_buffer, c->b.size);
    }
    if (c->o.texture_transform)
        vt_gltf_use_extension(d, "KHR_texture_transform", false);
    if (c->instance_buffer >= 0)
        vt_gltf_use_extension(d, "EXT_mesh_gpu_instancing", true);
    cJSON *vx = cJSON_AddObjectToObject(
        cJSON_AddObjectToObject(vt_gltf_element(d, VT_GLTF_SCENES, 0), "extras"), "vitrine");
    static const char *const viewer[] = {"background", "ambient", "light", "camera", NULL};
    for (const char *const *kk = viewer; *kk; kk++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(c->scene, *kk);
        if (v && !cJSON_AddItemToObject(vx, *kk, cJSON_Duplicate(v, true)))
            return vt_fail_nomem(err);
    }
    *gltf = vx ? vt_gltf_doc_print(d, NULL, err) : NULL;
    return *gltf ? VT_OK : vt_fail_nomem(err);
}

/* Frees what the composition made but the caller does not get. */
static void compose_finish(struct compose *c)
{
    for (size_t s = 0; s < c->ss.n; s++) {
        free(c->ss.v[s].key);
        free(c->ss.v[s].roots);
        free(c->ss.v[s].instances);
    }
    for (size_t t = 0; t < c->ss.ntexts; t++)
        free(c->ss.texts[t]);
    free(c->ss.texts);
    free(c->ss.v);
    vtd_table_destroy(&c->ss.keys);
    vtd_table_destroy(&c->ss.primitives);
    free(c->items);
    free(c->kids);
    vt_gltf_doc_destroy(c->o.doc);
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
    if (st == VT_OK)
        st = place_sources(&c, err);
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
