/* One glTF document over cJSON (vitrine/gltf.h): the arrays indexed as they grow, so that
 * adding and looking up an element costs the same at the 100,000th as at the first. */
#include "internal.h"
#include "vitrine/gltf.h"

#include <cjson/cJSON.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

struct list {
    cJSON *a;   /* the array in the tree; NULL until the first element */
    cJSON **at; /* its elements by index */
    size_t n, cap;
};

struct vt_gltf_doc {
    cJSON *root;
    struct list l[VT_GLTF_ARRAY_COUNT];
    bool nomem; /* an allocation failed while building */
};

static const char *const array_key[VT_GLTF_ARRAY_COUNT] = {
    "scenes",  "nodes",     "meshes",   "accessors", "bufferViews",
    "buffers", "materials", "textures", "images",    "samplers",
};

static const char *const default_order[] = {
    "asset",
    "scene",
    "scenes",
    "nodes",
    "meshes",
    "accessors",
    "bufferViews",
    "materials",
    "samplers",
    "images",
    "textures",
    "extensionsUsed",
    "extensionsRequired",
    "buffers",
    NULL,
};

/* ---- the document ---- */

static bool list_push(struct list *l, cJSON *e)
{
    if (l->n == l->cap) {
        size_t cap = l->cap ? l->cap * 2 : 16;
        cJSON **at = realloc(l->at, cap * sizeof *at);
        if (!at)
            return false;
        l->at = at;
        l->cap = cap;
    }
    l->at[l->n++] = e;
    return true;
}

/* Appends e (taken) to array a; its index, or -1 (and doc->nomem) when memory ran out. */
static int append(struct vt_gltf_doc *doc, enum vt_gltf_array a, cJSON *e)
{
    struct list *l = &doc->l[a];
    if (!l->a && e)
        l->a = cJSON_AddArrayToObject(doc->root, array_key[a]);
    if (!e || !l->a || l->n >= INT32_MAX || !list_push(l, e)) {
        cJSON_Delete(e);
        doc->nomem = true;
        return -1;
    }
    cJSON_AddItemToArray(l->a, e);
    return (int)(l->n - 1);
}

static bool index_arrays(struct vt_gltf_doc *doc)
{
    for (int a = 0; a < VT_GLTF_ARRAY_COUNT; a++) {
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(doc->root, array_key[a]);
        if (!cJSON_IsArray(arr))
            continue;
        doc->l[a].a = arr;
        cJSON *e;
        cJSON_ArrayForEach(e, arr)
            if (!list_push(&doc->l[a], e))
                return false;
    }
    return true;
}

/* glTF is UTF-8; names from OBJ and MTL files may not be. */
static void add_str(cJSON *obj, const char *key, const char *value)
{
    char *u = vt_utf8_dup(value ? value : "");
    cJSON_AddStringToObject(obj, key, u ? u : "");
    free(u);
}

static cJSON *numbers(const double *v, int n)
{
    cJSON *a = cJSON_CreateArray();
    for (int i = 0; a && i < n; i++)
        cJSON_AddItemToArray(a, cJSON_CreateNumber(v[i]));
    return a;
}

struct vt_gltf_doc *vt_gltf_doc_create(const char *generator)
{
    struct vt_gltf_doc *doc = calloc(1, sizeof *doc);
    if (doc)
        doc->root = cJSON_CreateObject();
    cJSON *asset = doc && doc->root ? cJSON_AddObjectToObject(doc->root, "asset") : NULL;
    if (!asset) {
        vt_gltf_doc_destroy(doc);
        return NULL;
    }
    add_str(asset, "version", "2.0");
    if (generator)
        add_str(asset, "generator", generator);
    return doc;
}

void vt_gltf_doc_destroy(struct vt_gltf_doc *doc)
{
    if (!doc)
        return;
    for (int a = 0; a < VT_GLTF_ARRAY_COUNT; a++)
        free(doc->l[a].at);
    cJSON_Delete(doc->root);
    free(doc);
}

cJSON *vt_gltf_doc_root(struct vt_gltf_doc *doc)
{
    return doc ? doc->root : NULL;
}

cJSON *vt_gltf_element(const struct vt_gltf_doc *doc, enum vt_gltf_array a, int64_t index)
{
    const struct list *l = &doc->l[a];
    return index >= 0 && (uint64_t)index < l->n ? l->at[index] : NULL;
}

size_t vt_gltf_count(const struct vt_gltf_doc *doc, enum vt_gltf_array a)
{
    return doc->l[a].n;
}

char *vt_gltf_doc_print(struct vt_gltf_doc *doc, const char *const *order, struct vt_error *err)
{
    if (doc->nomem) {
        vt_fail_nomem(err);
        return NULL;
    }
    /* Relinked in order, in place (the root stays the caller's): the named members, then the
     * rest as they were made. */
    cJSON *held = cJSON_CreateArray(), *e;
    if (!held) {
        vt_fail_nomem(err);
        return NULL;
    }
    for (const char *const *k = order ? order : default_order; *k; k++)
        if ((e = cJSON_DetachItemFromObjectCaseSensitive(doc->root, *k)))
            cJSON_AddItemToArray(held, e);
    while ((e = doc->root->child))
        cJSON_AddItemToArray(held, cJSON_DetachItemViaPointer(doc->root, e));
    while ((e = held->child))
        cJSON_AddItemToArray(doc->root, cJSON_DetachItemViaPointer(held, e));
    cJSON_Delete(held);
    for (int a = 0; a < VT_GLTF_ARRAY_COUNT; a++) {
        struct list *l = &doc->l[a];
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(doc->root, array_key[a]);
        if (cJSON_IsArray(arr) && !arr->child) {
            cJSON_DeleteItemFromObjectCaseSensitive(doc->root, array_key[a]);
            l->a = NULL; /* made again by the next element added */
        }
    }
    char *s = cJSON_PrintUnformatted(doc->root);
    if (!s)
        vt_fail_nomem(err);
    return s;
}

/* ---- writing ---- */

int vt_gltf_add_buffer(struct vt_gltf_doc *doc, const char *uri, uint64_t byte_length)
{
    cJSON *b = cJSON_CreateObject();
    cJSON_AddNumberToObject(b, "byteLength", (double)byte_length);
    if (uri)
        add_str(b, "uri", uri);
    return append(doc, VT_GLTF_BUFFERS, b);
}

void vt_gltf_set_buffer_length(struct vt_gltf_doc *doc, int buffer, uint64_t byte_length)
{
    cJSON *b = vt_gltf_element(doc, VT_GLTF_BUFFERS, buffer);
    cJSON *len = cJSON_GetObjectItemCaseSensitive(b, "byteLength");
    if (len)
        cJSON_SetNumberValue(len, (double)byte_length);
    else if (b && !cJSON_AddNumberToObject(b, "byteLength", (double)byte_length))
        doc->nomem = true;
}

int vt_gltf_add_view(struct vt_gltf_doc *doc, int buffer, uint64_t offset, uint64_t length,
                     uint32_t stride, uint32_t target)
{
    cJSON *v = cJSON_CreateObject();
    cJSON_AddNumberToObject(v, "buffer", buffer);
    if (offset)
        cJSON_AddNumberToObject(v, "byteOffset", (double)offset);
    cJSON_AddNumberToObject(v, "byteLength", (double)length);
    if (stride)
        cJSON_AddNumberToObject(v, "byteStride", stride);
    if (target)
        cJSON_AddNumberToObject(v, "target", target);
    return append(doc, VT_GLTF_VIEWS, v);
}

/* Components of an accessor type, 0 for none. */
static int type_components(const char *type)
{
    static const struct {
        const char *name;
        int n;
    } types[] = {{"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4},
                 {"MAT2", 4},   {"MAT3", 9}, {"MAT4", 16}};
    for (size_t i = 0; type && i < VT_ARRAY_LEN(types); i++)
        if (!strcmp(type, types[i].name))
            return types[i].n;
    return 0;
}

int vt_gltf_add_accessor(struct vt_gltf_doc *doc, const struct vt_gltf_accessor_desc *d)
{
    cJSON *a = cJSON_CreateObject();
    cJSON_AddNumberToObject(a, "bufferView", d->view);
    if (d->offset)
        cJSON_AddNumberToObject(a, "byteOffset", (double)d->offset);
    cJSON_AddNumberToObject(a, "componentType", d->component_type);
    if (d->normalized)
        cJSON_AddTrueToObject(a, "normalized");
    cJSON_AddNumberToObject(a, "count", (double)d->count);
    add_str(a, "type", d->type);
    int n = type_components(d->type);
    if (d->min && d->max && n) {
        cJSON_AddItemToObject(a, "min", numbers(d->min, n));
        cJSON_AddItemToObject(a, "max", numbers(d->max, n));
    }
    return append(doc, VT_GLTF_ACCESSORS, a);
}

void vt_gltf_float_bounds(const void *data, size_t count, size_t stride, int comps, double *min,
                          double *max)
{
    for (int k = 0; k < comps; k++) {
        min[k] = INFINITY;
        max[k] = -INFINITY;
    }
    const unsigned char *p = data;
    for (size_t i = 0; i < count; i++, p += stride)
        for (int k = 0; k < comps; k++) {
            float v;
            memcpy(&v, p + (size_t)k * sizeof v, sizeof v);
            min[k] = fmin(min[k], v);
            max[k] = fmax(max[k], v);
        }
}

int vt_gltf_add_mesh(struct vt_gltf_doc *doc, const char *name)
{
    cJSON *m = cJSON_CreateObject();
    if (name)
        add_str(m, "name", name);
    if (!cJSON_AddArrayToObject(m, "primitives")) {
        cJSON_Delete(m);
        m = NULL;
    }
    return append(doc, VT_GLTF_MESHES, m);
}

int vt_gltf_add_primitive(struct vt_gltf_doc *doc, int mesh, const struct vt_gltf_primitive_desc *d)
{
    cJSON *prims =
        cJSON_GetObjectItemCaseSensitive(vt_gltf_element(doc, VT_GLTF_MESHES, mesh), "primitives");
    cJSON *p = cJSON_CreateObject();
    cJSON *attrs = cJSON_AddObjectToObject(p, "attributes");
    for (size_t i = 0; attrs && i < d->attribute_count; i++)
        cJSON_AddNumberToObject(attrs, d->attributes[i].name, d->attributes[i].accessor);
    if (d->has_indices)
        cJSON_AddNumberToObject(p, "indices", d->indices);
    if (d->has_material)
        cJSON_AddNumberToObject(p, "material", d->material);
    cJSON_AddNumberToObject(p, "mode", d->mode);
    if (d->extras)
        cJSON_AddItemToObject(p, "extras", d->extras);
    int index = cJSON_GetArraySize(prims);
    if (!prims || !attrs || !cJSON_AddItemToArray(prims, p)) {
        cJSON_Delete(p);
        doc->nomem = true;
        return -1;
    }
    return index;
}

int vt_gltf_add_node(struct vt_gltf_doc *doc, const struct vt_gltf_node_desc *d)
{
    cJSON *n = cJSON_CreateObject();
    if (d->name)
        add_str(n, "name", d->name);
    if (d->has_mesh)
        cJSON_AddNumberToObject(n, "mesh", d->mesh);
    if (d->translation)
        cJSON_AddItemToObject(n, "translation", numbers(d->translation, 3));
    if (d->rotation)
        cJSON_AddItemToObject(n, "rotation", numbers(d->rotation, 4));
    if (d->scale)
        cJSON_AddItemToObject(n, "scale", numbers(d->scale, 3));
    if (d->matrix)
        cJSON_AddItemToObject(n, "matrix", numbers(d->matrix, 16));
    if (d->extensions)
        cJSON_AddItemToObject(n, "extensions", d->extensions);
    if (d->extras)
        cJSON_AddItemToObject(n, "extras", d->extras);
    return append(doc, VT_GLTF_NODES, n);
}

/* Appends number v to array key of obj (made on first use). */
static void push_index(struct vt_gltf_doc *doc, cJSON *obj, const char *key, int v)
{
    cJSON *a = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!a && obj)
        a = cJSON_AddArrayToObject(obj, key);
    if (!cJSON_IsArray(a) || !cJSON_AddItemToArray(a, cJSON_CreateNumber(v)))
        doc->nomem = true;
}

void vt_gltf_add_child(struct vt_gltf_doc *doc, int node, int child)
{
    push_index(doc, vt_gltf_element(doc, VT_GLTF_NODES, node), "children", child);
}

int vt_gltf_add_scene(struct vt_gltf_doc *doc, const char *name)
{
    cJSON *s = cJSON_CreateObject();
    if (name)
        add_str(s, "name", name);
    cJSON_AddArrayToObject(s, "nodes");
    int i = append(doc, VT_GLTF_SCENES, s);
    if (i == 0 && !cJSON_AddNumberToObject(doc->root, "scene", 0))
        doc->nomem = true;
    return i;
}

void vt_gltf_add_root(struct vt_gltf_doc *doc, int scene, int node)
{
    push_index(doc, vt_gltf_element(doc, VT_GLTF_SCENES, scene), "nodes", node);
}

static cJSON *texture_ref(const struct vt_gltf_texture_ref *t)
{
    cJSON *ti = cJSON_CreateObject();
    cJSON_AddNumberToObject(ti, "index", t->index);
    if (t->transform) {
        cJSON *tt = cJSON_CreateObject();
        cJSON_AddItemToObject(tt, "offset", numbers(t->offset, 2));
        cJSON_AddItemToObject(tt, "scale", numbers(t->scale, 2));
        cJSON *ext = cJSON_CreateObject();
        cJSON_AddItemToObject(ext, "KHR_texture_transform", tt);
        cJSON_AddItemToObject(ti, "extensions", ext);
    }
    if (t->has_scale)
        cJSON_AddNumberToObject(ti, "scale", t->normal_scale);
    return ti;
}

int vt_gltf_add_material(struct vt_gltf_doc *doc, const struct vt_gltf_material_desc *d)
{
    cJSON *m = cJSON_CreateObject();
    if (d->name)
        add_str(m, "name", d->name);
    cJSON *pbr = cJSON_AddObjectToObject(m, "pbrMetallicRoughness");
    cJSON_AddItemToObject(pbr, "baseColorFactor", numbers(d->base_color, 4));
    if (d->base_color_texture.present)
        cJSON_AddItemToObject(pbr, "baseColorTexture", texture_ref(&d->base_color_texture));
    cJSON_AddNumberToObject(pbr, "metallicFactor", d->metallic);
    cJSON_AddNumberToObject(pbr, "roughnessFactor", d->roughness);
    if (d->normal_texture.present)
        cJSON_AddItemToObject(m, "normalTexture", texture_ref(&d->normal_texture));
    if (d->has_emissive)
        cJSON_AddItemToObject(m, "emissiveFactor", numbers(d->emissive, 3));
    if (d->emissive_texture.present)
        cJSON_AddItemToObject(m, "emissiveTexture", texture_ref(&d->emissive_texture));
    if (d->alpha_mode)
        add_str(m, "alphaMode", d->alpha_mode);
    if (d->sides != VT_GLTF_SIDES_UNSAID)
        cJSON_AddBoolToObject(m, "doubleSided", d->sides == VT_GLTF_SIDES_TWO);
    if (d->extras)
        cJSON_AddItemToObject(m, "extras", d->extras);
    return append(doc, VT_GLTF_MATERIALS, m);
}

int vt_gltf_add_sampler(struct vt_gltf_doc *doc, int mag_filter, int min_filter, int wrap_s,
                        int wrap_t)
{
    cJSON *s = cJSON_CreateObject();
    cJSON_AddNumberToObject(s, "magFilter", mag_filter);
    cJSON_AddNumberToObject(s, "minFilter", min_filter);
    cJSON_AddNumberToObject(s, "wrapS", wrap_s);
    cJSON_AddNumberToObject(s, "wrapT", wrap_t);
    return append(doc, VT_GLTF_SAMPLERS, s);
}

int vt_gltf_add_image(struct vt_gltf_doc *doc, const char *name, int view, const char *uri,
                      const char *mime)
{
    cJSON *img = cJSON_CreateObject();
    if (name)
        add_str(img, "name", name);
    if (view >= 0)
        cJSON_AddNumberToObject(img, "bufferView", view);
    else
        add_str(img, "uri", uri);
    if (mime)
        add_str(img, "mimeType", mime);
    return append(doc, VT_GLTF_IMAGES, img);
}

int vt_gltf_add_texture(struct vt_gltf_doc *doc, int sampler, int source)
{
    cJSON *t = cJSON_CreateObject();
    cJSON_AddNumberToObject(t, "sampler", sampler);
    cJSON_AddNumberToObject(t, "source", source);
    return append(doc, VT_GLTF_TEXTURES, t);
}

static void list_once(struct vt_gltf_doc *doc, const char *key, const char *name)
{
    cJSON *a = cJSON_GetObjectItemCaseSensitive(doc->root, key), *e;
    if (!a)
        a = cJSON_AddArrayToObject(doc->root, key);
    cJSON_ArrayForEach(e, a)
        if (cJSON_IsString(e) && !strcmp(e->valuestring, name))
            return;
    if (!cJSON_IsArray(a) || !cJSON_AddItemToArray(a, cJSON_CreateString(name)))
        doc->nomem = true;
}

void vt_gltf_use_extension(struct vt_gltf_doc *doc, const char *name, bool required)
{
    list_once(doc, "extensionsUsed", name);
    if (required)
        list_once(doc, "extensionsRequired", name);
}

int vt_gltf_append(struct vt_gltf_doc *doc, enum vt_gltf_array a, cJSON *e)
{
    return append(doc, a, e);
}

/* ---- reading ---- */

static enum vt_status bad(struct vt_error *err, const char *where, const char *fmt, ...)
    VT_PRINTF(3, 4);
static enum vt_status bad(struct vt_error *err, const char *where, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vt_failv(err, VT_ERR_PARSE, where, 0, 0, fmt, ap);
    va_end(ap);
    return VT_ERR_PARSE;
}

enum vt_status vt_gltf_doc_adopt(struct vt_gltf_doc **out, cJSON *root, struct vt_error *err)
{
    *out = NULL;
    if (!cJSON_IsObject(root)) {
        cJSON_Delete(root);
        return bad(err, NULL, "not a glTF document (not a JSON object)");
    }
    struct vt_gltf_doc *doc = calloc(1, sizeof *doc);
    if (!doc) {
        cJSON_Delete(root);
        return vt_fail_nomem(err);
    }
    doc->root = root;
    if (!index_arrays(doc)) {
        vt_gltf_doc_destroy(doc);
        return vt_fail_nomem(err);
    }
    *out = doc;
    return VT_OK;
}

enum vt_status vt_gltf_doc_parse(struct vt_gltf_doc **out, const char *text, size_t n,
                                 struct vt_error *err)
{
    *out = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(text, n, NULL, false);
    if (!root)
        return bad(err, NULL, "not JSON");
    return vt_gltf_doc_adopt(out, root, err);
}

enum vt_status vt_gltf_check_asset(const struct vt_gltf_doc *doc, const char *const *supported,
                                   struct vt_error *err)
{
    const cJSON *asset = cJSON_GetObjectItemCaseSensitive(doc->root, "asset");
    const char *version = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(asset, "version"));
    if (!version || strncmp(version, "2.", 2) != 0)
        return bad(err, "asset.version", "not glTF 2.0 (asset.version)");
    const cJSON *req;
    int i = 0;
    cJSON_ArrayForEach(req, cJSON_GetObjectItemCaseSensitive(doc->root, "extensionsRequired")) {
        const char *e = cJSON_GetStringValue(req);
        const char *const *s = supported;
        while (e && s && *s && strcmp(e, *s))
            s++;
        if (!e || !s || !*s) {
            char where[48];
            snprintf(where, sizeof where, "extensionsRequired[%d]", i);
            return bad(err, where, "needs extension %s, which is not supported", e ? e : "?");
        }
        i++;
    }
    return VT_OK;
}

int64_t vt_gltf_int(const cJSON *obj, const char *key, int64_t def)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v)
        return def;
    if (!cJSON_IsNumber(v) || v->valuedouble < 0 || v->valuedouble > 9007199254740991.0 ||
        v->valuedouble != floor(v->valuedouble))
        return -1;
    return (int64_t)v->valuedouble;
}

enum vt_status vt_gltf_read_buffer(const struct vt_gltf_doc *doc, int64_t i,
                                   struct vt_gltf_buffer *out, struct vt_error *err)
{
    char where[64];
    const cJSON *b = vt_gltf_element(doc, VT_GLTF_BUFFERS, i);
    snprintf(where, sizeof where, "buffers[%" PRId64 "]", i);
    if (!cJSON_IsObject(b))
        return bad(err, where, "buffer %" PRId64 " does not exist", i);
    int64_t len = vt_gltf_int(b, "byteLength", -1);
    if (len < 0) {
        snprintf(where, sizeof where, "buffers[%" PRId64 "].byteLength", i);
        return bad(err, where,
                   "buffer %" PRId64 " is malformed: byteLength is not a "
                   "non-negative integer",
                   i);
    }
    out->uri = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(b, "uri"));
    out->byte_length = (uint64_t)len;
    return VT_OK;
}

enum vt_status vt_gltf_read_view(const struct vt_gltf_doc *doc, int64_t i, struct vt_gltf_view *out,
                                 struct vt_error *err)
{
    char where[80];
    const cJSON *v = vt_gltf_element(doc, VT_GLTF_VIEWS, i);
    snprintf(where, sizeof where, "bufferViews[%" PRId64 "]", i);
    if (!cJSON_IsObject(v))
        return bad(err, where, "bufferView %" PRId64 " does not exist", i);
    static const char *const keys[] = {"buffer", "byteOffset", "byteLength", "byteStride"};
    int64_t val[4] = {vt_gltf_int(v, "buffer", -1), vt_gltf_int(v, "byteOffset", 0),
                      vt_gltf_int(v, "byteLength", -1), vt_gltf_int(v, "byteStride", 0)};
    for (int k = 0; k < 4; k++) {
        if (val[k] < 0) {
            snprintf(where, sizeof where, "bufferViews[%" PRId64 "].%s", i, keys[k]);
            return bad(err, where, "bufferView %" PRId64 " is malformed: %s is %s", i, keys[k],
                       cJSON_GetObjectItemCaseSensitive(v, keys[k]) ? "not a non-negative integer"
                                                                    : "missing");
        }
    }
    int64_t st = val[3];
    if (st && (st < 4 || st > 252 || st % 4)) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].byteStride", i);
        return bad(err, where,
                   "bufferView %" PRId64 " is malformed: byteStride %" PRId64
                   " is not 4 to 252 and a multiple of 4",
                   i, st);
    }
    if ((uint64_t)val[0] >= vt_gltf_count(doc, VT_GLTF_BUFFERS)) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].buffer", i);
        return bad(err, where,
                   "bufferView %" PRId64 " is malformed: buffer %" PRId64 " does not exist", i,
                   val[0]);
    }
    struct vt_gltf_buffer b;
    enum vt_status s = vt_gltf_read_buffer(doc, val[0], &b, err);
    if (s != VT_OK)
        return s;
    uint64_t off = (uint64_t)val[1], len = (uint64_t)val[2];
    if (off > b.byte_length || len > b.byte_length - off) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].byteLength", i);
        return bad(err, where,
                   "bufferView %" PRId64 " runs past the end of buffer %" PRId64 " (%" PRIu64
                   " bytes)",
                   i, val[0], b.byte_length);
    }
    out->buffer = val[0];
    out->offset = off;
    out->length = len;
    out->stride = (uint32_t)st;
    out->target = (uint32_t)vt_gltf_int(v, "target", 0);
    return VT_OK;
}

static uint32_t component_size(int64_t t)
{
    switch (t) {
    case VT_GLTF_BYTE:
    case VT_GLTF_UNSIGNED_BYTE: return 1;
    case VT_GLTF_SHORT:
    case VT_GLTF_UNSIGNED_SHORT: return 2;
    case VT_GLTF_UNSIGNED_INT:
    case VT_GLTF_FLOAT: return 4;
    default: return 0;
    }
}

bool vt_gltf_numbers(const cJSON *o, const char *key, double *out, int n)
{
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(o, key);
    if (n < 0 || n > 16 || !cJSON_IsArray(a) || cJSON_GetArraySize(a) != n)
        return false;
    double tmp[16];
    int i = 0;
    const cJSON *v;
    cJSON_ArrayForEach(v, a) {
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble))
            return false;
        tmp[i++] = v->valuedouble;
    }
    memcpy(out, tmp, (size_t)n * sizeof *out);
    return true;
}

enum vt_status vt_gltf_read_accessor(const struct vt_gltf_doc *doc, int64_t i,
                                     struct vt_gltf_accessor *a, struct vt_error *err)
{
    char where[80];
    const cJSON *o = vt_gltf_element(doc, VT_GLTF_ACCESSORS, i);
#define AT(member) snprintf(where, sizeof where, "accessors[%" PRId64 "]%s", i, member)
    AT("");
    if (!cJSON_IsObject(o))
        return bad(err, where, "accessor %" PRId64 " does not exist", i);
    memset(a, 0, sizeof *a);
    if (cJSON_GetObjectItemCaseSensitive(o, "sparse")) {
        AT(".sparse");
        return bad(err, where, "accessor %" PRId64 " is sparse (not supported)", i);
    }
    a->view = vt_gltf_int(o, "bufferView", -2);
    int64_t off = vt_gltf_int(o, "byteOffset", 0), count = vt_gltf_int(o, "count", -1);
    int64_t ct = vt_gltf_int(o, "componentType", -1);
    const char *type = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(o, "type"));
    a->components = type_components(type);
    a->component_size = component_size(ct);
    AT(".bufferView");
    if (a->view == -2)
        return bad(err, where, "accessor %" PRId64 " has no bufferView (not supported)", i);
    if (a->view < 0)
        return bad(err, where, "accessor %" PRId64 " is malformed: bufferView is not an index", i);
    if (off < 0) {
        AT(".byteOffset");
        return bad(err, where,
                   "accessor %" PRId64 " is malformed: byteOffset is not a "
                   "non-negative integer",
                   i);
    }
    if (count < 1) {
        AT(".count");
        return bad(err, where,
                   "accessor %" PRId64 " is malformed: count is not a positive "
                   "integer",
                   i);
    }
    if (!a->component_size) {
        AT(".componentType");
        return bad(err, where,
                   "accessor %" PRId64 " is malformed: componentType is not a glTF "
                   "component type",
                   i);
    }
    if (a->components < 1 || a->components > 4) {
        AT(".type");
        return bad(err, where,
                   "accessor %" PRId64 " is malformed: type is not SCALAR, VEC2, "
                   "VEC3 or VEC4",
                   i);
    }
    enum vt_status st = vt_gltf_read_view(doc, a->view, &a->v, err);
    if (st != VT_OK)
        return st;
    a->component_type = (uint32_t)ct;
    a->normalized = cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(o, "normalized"));
    a->element_size = a->component_size * (size_t)a->components;
    a->stride = a->v.stride ? a->v.stride : a->element_size;
    a->offset = (uint64_t)off;
    a->count = (uint64_t)count;
    if (a->stride < a->element_size) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].byteStride", a->view);
        return bad(err, where,
                   "accessor %" PRId64 ": stride or offset does not fit its elements (a stride "
                   "of %zu for %zu-byte elements)",
                   i, a->stride, a->element_size);
    }
    if (a->offset % a->component_size) {
        AT(".byteOffset");
        return bad(err, where,
                   "accessor %" PRId64 ": stride or offset does not fit its elements (byteOffset "
                   "%" PRIu64 " is not a multiple of %" PRIu32 ")",
                   i, a->offset, a->component_size);
    }
    /* Last byte read: offset + (count - 1) * stride + element_size, all within the view. */
    uint64_t n = a->v.length;
    if (a->offset > n || (a->count - 1) > (n - a->offset) / a->stride ||
        (a->count - 1) * a->stride + a->element_size > n - a->offset) {
        AT(".count");
        return bad(err, where,
                   "accessor %" PRId64 " (%" PRIu64 " elements) runs past the end of bufferView "
                   "%" PRId64,
                   i, a->count, a->view);
    }
#undef AT
    a->has_bounds = vt_gltf_numbers(o, "min", a->min, a->components) &&
                    vt_gltf_numbers(o, "max", a->max, a->components);
    return VT_OK;
}

const cJSON *vt_gltf_primitives(const struct vt_gltf_doc *doc, int64_t mesh)
{
    const cJSON *prims =
        cJSON_GetObjectItemCaseSensitive(vt_gltf_element(doc, VT_GLTF_MESHES, mesh), "primitives");
    return cJSON_IsArray(prims) ? prims : NULL;
}

/* Index member key of o (absent: -1 in *out): an integer naming one of n elements. */
static enum vt_status index_member(const cJSON *o, const char *key, size_t n, const char *what,
                                   const char *path, int64_t mesh, int64_t *out,
                                   struct vt_error *err)
{
    char where[160];
    int64_t v = vt_gltf_int(o, key, -2);
    *out = v == -2 ? -1 : v;
    if (v == -2 || (v >= 0 && (uint64_t)v < n))
        return VT_OK;
    snprintf(where, sizeof where, "%s.%s", path, key);
    if (v < 0)
        return bad(err, where, "mesh %" PRId64 ": %s is not an index", mesh, key);
    return bad(err, where, "mesh %" PRId64 ": %s %" PRId64 " does not exist", mesh, what, v);
}

enum vt_status vt_gltf_read_primitive(const struct vt_gltf_doc *doc, const cJSON *p, int64_t mesh,
                                      int64_t index, struct vt_gltf_primitive *out,
                                      struct vt_error *err)
{
    char path[80];
    memset(out, 0, sizeof *out);
    snprintf(path, sizeof path, "meshes[%" PRId64 "].primitives[%" PRId64 "]", mesh, index);
    if (!cJSON_IsObject(p))
        return bad(err, path, "mesh %" PRId64 ": primitive %" PRId64 " is not an object", mesh,
                   index);
    const cJSON *attrs = cJSON_GetObjectItemCaseSensitive(p, "attributes");
    char apath[120];
    snprintf(apath, sizeof apath, "%s.attributes", path);
    if (attrs && !cJSON_IsObject(attrs))
        return bad(err, apath, "mesh %" PRId64 ": attributes is not an object", mesh);
    size_t nacc = vt_gltf_count(doc, VT_GLTF_ACCESSORS);
    const cJSON *e;
    cJSON_ArrayForEach(e, attrs) {
        int64_t v;
        enum vt_status st = index_member(attrs, e->string, nacc, "accessor", apath, mesh, &v, err);
        if (st != VT_OK)
            return st;
    }
    out->attributes = attrs;
    enum vt_status st =
        index_member(p, "indices", nacc, "accessor", path, mesh, &out->indices, err);
    if (st == VT_OK)
        st = index_member(p, "material", vt_gltf_count(doc, VT_GLTF_MATERIALS), "material", path,
                          mesh, &out->material, err);
    if (st != VT_OK)
        return st;
    int64_t mode = vt_gltf_int(p, "mode", 4);
    if (mode < 0 || mode > 6) {
        char where[100];
        snprintf(where, sizeof where, "%s.mode", path);
        return bad(err, where, "mesh %" PRId64 ": primitive mode %" PRId64 " is not a glTF mode",
                   mesh, mode);
    }
    out->mode = (int)mode;
    return VT_OK;
}

int64_t vt_gltf_attribute(const struct vt_gltf_primitive *p, const char *name)
{
    int64_t v = vt_gltf_int(p->attributes, name, -1);
    return v;
}

/* ---- merging ---- */

static const char *const element_name[VT_GLTF_ARRAY_COUNT] = {
    "scene",  "node",     "mesh",    "accessor", "bufferView",
    "buffer", "material", "texture", "image",    "sampler",
};

/* One pass over the indices src's elements hold: checking them (by NULL), then renumbering them
 * by dst's counts (by[a] for an index into array a) and rebasing URIs. */
struct refs {
    const struct vt_gltf_doc *src;
    const int *by;
    const char *base;
    enum vt_gltf_array a; /* the element walked: its array, its index, its primitive (or -1) */
    size_t i;
    int prim;
    struct vt_error *err;
    bool bad, nomem;
};

/* Index v (NULL: absent), at member key (then .sub, or [k] for k >= 0) of the element walked,
 * naming an element of array to. */
static void ref(struct refs *r, cJSON *v, enum vt_gltf_array to, const char *key, const char *sub,
                int k)
{
    if (!v || r->bad)
        return;
    double n = cJSON_IsNumber(v) ? v->valuedouble : -1;
    bool integer = n >= 0 && n == floor(n);
    if (integer && n < (double)vt_gltf_count(r->src, to)) {
        if (r->by)
            cJSON_SetNumberValue(v, n + r->by[to]);
        return;
    }
    char where[200], prim[24] = "", item[24] = "";
    if (r->prim >= 0)
        snprintf(prim, sizeof prim, ".primitives[%d]", r->prim);
    if (k >= 0)
        snprintf(item, sizeof item, "[%d]", k);
    snprintf(where, sizeof where, "%s[%zu]%s.%s%s%.80s%s", array_key[r->a], r->i, prim, key,
             sub ? "." : "", sub ? sub : "", item);
    if (integer)
        bad(r->err, where, "%s %zu names %s %.0f, which does not exist", element_name[r->a], r->i,
            element_name[to], n);
    else
        bad(r->err, where, "%s %zu is malformed: %s is not an index", element_name[r->a], r->i,
            key);
    r->bad = true;
}

/* Array member key of the element walked: indices into array to. */
static void ref_list(struct refs *r, cJSON *list, enum vt_gltf_array to, const char *key)
{
    if (list && !cJSON_IsArray(list)) {
        ref(r, list, to, key, NULL, -1); /* not a number either: "not an index" */
        return;
    }
    int k = 0;
    cJSON *v;
    cJSON_ArrayForEach(v, list)
        ref(r, v, to, key, NULL, k++);
}

/* A relative uri of the element walked gets r->base in front. */
static void rebase(struct refs *r, cJSON *e)
{
    const char *s = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(e, "uri"));
    if (!s || strchr(s, ':') || s[0] == '/')
        return;
    size_t n = strlen(r->base) + strlen(s) + 1;
    char *joined = malloc(n);
    if (joined)
        snprintf(joined, n, "%s%s", r->base, s);
    cJSON *u = joined ? cJSON_CreateString(joined) : NULL;
    free(joined);
    if (!u || !cJSON_ReplaceItemInObjectCaseSensitive(e, "uri", u)) {
        cJSON_Delete(u);
        r->nomem = true;
    }
}

static void element_refs(struct refs *r, cJSON *e)
{
    static const struct {
        const char *parent, *name, *path;
    } infos[] = {
        {"pbrMetallicRoughness", "baseColorTexture", "pbrMetallicRoughness.baseColorTexture"},
        {"pbrMetallicRoughness", "metallicRoughnessTexture",
         "pbrMetallicRoughness.metallicRoughnessTexture"},
        {NULL, "normalTexture", "normalTexture"},
        {NULL, "occlusionTexture", "occlusionTexture"},
        {NULL, "emissiveTexture", "emissiveTexture"},
    };
#define MEMBER(key) cJSON_GetObjectItemCaseSensitive(e, key)
    switch (r->a) {
    case VT_GLTF_SCENES: ref_list(r, MEMBER("nodes"), VT_GLTF_NODES, "nodes"); break;
    case VT_GLTF_NODES:
        ref(r, MEMBER("mesh"), VT_GLTF_MESHES, "mesh", NULL, -1);
        ref_list(r, MEMBER("children"), VT_GLTF_NODES, "children");
        break;
    case VT_GLTF_MESHES: {
        cJSON *p, *v;
        r->prim = 0;
        cJSON_ArrayForEach(p, MEMBER("primitives")) {
            cJSON_ArrayForEach(v, cJSON_GetObjectItemCaseSensitive(p, "attributes"))
                ref(r, v, VT_GLTF_ACCESSORS, "attributes", v->string, -1);
            ref(r, cJSON_GetObjectItemCaseSensitive(p, "indices"), VT_GLTF_ACCESSORS, "indices",
                NULL, -1);
            ref(r, cJSON_GetObjectItemCaseSensitive(p, "material"), VT_GLTF_MATERIALS, "material",
                NULL, -1);
            r->prim++;
        }
        r->prim = -1;
        break;
    }
    case VT_GLTF_ACCESSORS:
        ref(r, MEMBER("bufferView"), VT_GLTF_VIEWS, "bufferView", NULL, -1);
        break;
    case VT_GLTF_VIEWS: ref(r, MEMBER("buffer"), VT_GLTF_BUFFERS, "buffer", NULL, -1); break;
    case VT_GLTF_MATERIALS:
        for (size_t t = 0; t < VT_ARRAY_LEN(infos); t++) {
            cJSON *info = cJSON_GetObjectItemCaseSensitive(
                infos[t].parent ? MEMBER(infos[t].parent) : e, infos[t].name);
            if (cJSON_IsObject(info))
                ref(r, cJSON_GetObjectItemCaseSensitive(info, "index"), VT_GLTF_TEXTURES,
                    infos[t].path, "index", -1);
        }
        break;
    case VT_GLTF_TEXTURES:
        ref(r, MEMBER("source"), VT_GLTF_IMAGES, "source", NULL, -1);
        ref(r, MEMBER("sampler"), VT_GLTF_SAMPLERS, "sampler", NULL, -1);
        break;
    case VT_GLTF_IMAGES:
        ref(r, MEMBER("bufferView"), VT_GLTF_VIEWS, "bufferView", NULL, -1); /* fallthrough */
    case VT_GLTF_BUFFERS:
        if (r->by && r->base && *r->base)
            rebase(r, e);
        break;
    default: break;
    }
#undef MEMBER
}

/* Every element of arrays from..VT_GLTF_ARRAY_COUNT - 1 of r->src through element_refs. */
static void walk_refs(struct refs *r, enum vt_gltf_array from)
{
    for (int a = from; a < VT_GLTF_ARRAY_COUNT && !r->bad; a++) {
        r->a = (enum vt_gltf_array)a;
        for (r->i = 0; r->i < r->src->l[a].n && !r->bad; r->i++)
            element_refs(r, r->src->l[a].at[r->i]);
    }
}

/* src's nodes (their children already checked indices) form trees: none the child of two
 * nodes or of itself, and every one reached from those that are no one's child (with one parent
 * each, a node that is not sits on a cycle or below one). */
static enum vt_status check_trees(const struct vt_gltf_doc *src, struct vt_error *err)
{
    const struct list *l = &src->l[VT_GLTF_NODES];
    int64_t *parent = malloc((l->n + 1) * sizeof *parent);
    size_t *stack = malloc((l->n + 1) * sizeof *stack), top = 0, reached = 0;
    enum vt_status st = parent && stack ? VT_OK : vt_fail_nomem(err);
    for (size_t i = 0; st == VT_OK && i < l->n; i++)
        parent[i] = -1;
    char where[64];
    for (size_t i = 0; st == VT_OK && i < l->n; i++) {
        const cJSON *c;
        int k = 0;
        cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(l->at[i], "children")) {
            size_t ch = (size_t)c->valuedouble;
            snprintf(where, sizeof where, "nodes[%zu].children[%d]", i, k++);
            if (ch == i || parent[ch] >= 0) {
                st = ch == i ? bad(err, where, "node %zu is its own child", i)
                             : bad(err, where,
                                   "node %zu is the child of node %" PRId64 " and of node %zu", ch,
                                   parent[ch], i);
                break;
            }
            parent[ch] = (int64_t)i;
        }
    }
    for (size_t i = 0; st == VT_OK && i < l->n; i++)
        if (parent[i] < 0)
            stack[top++] = i;
    while (st == VT_OK && top) {
        size_t i = stack[--top];
        const cJSON *c;
        reached++;
        parent[i] = -2; /* reached */
        cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(l->at[i], "children"))
            stack[top++] = (size_t)c->valuedouble;
    }
    for (size_t i = 0; st == VT_OK && reached < l->n && i < l->n; i++)
        if (parent[i] != -2) {
            snprintf(where, sizeof where, "nodes[%zu].children", i);
            st = bad(err, where, "node %zu is in or below a cycle of children", i);
        }
    free(parent);
    free(stack);
    return st;
}

enum vt_status vt_gltf_merge(struct vt_gltf_doc *dst, struct vt_gltf_doc *src, const char *base,
                             struct vt_gltf_merged *out, struct vt_error *err)
{
    struct refs r = {.src = src, .base = base, .prim = -1, .err = err};
    walk_refs(&r, VT_GLTF_SCENES);
    if (r.bad)
        return VT_ERR_PARSE;
    enum vt_status st = check_trees(src, err);
    if (st != VT_OK)
        return st;
    struct vt_gltf_merged m;
    for (int a = 0; a < VT_GLTF_ARRAY_COUNT; a++)
        m.offset[a] = (int)dst->l[a].n;
    r.by = m.offset;
    walk_refs(&r, VT_GLTF_NODES); /* scenes stay in src */
    for (int a = VT_GLTF_NODES; a < VT_GLTF_ARRAY_COUNT; a++) {
        struct list *l = &src->l[a];
        for (size_t i = 0; i < l->n; i++)
            append(dst, (enum vt_gltf_array)a, cJSON_DetachItemViaPointer(l->a, l->at[i]));
        l->n = 0;
    }
    if (out)
        *out = m;
    return r.nomem || dst->nomem ? vt_fail_nomem(err) : VT_OK;
}
