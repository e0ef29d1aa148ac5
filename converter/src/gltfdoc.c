/* One glTF document over cJSON (vitrine/gltf.h): the arrays indexed as they grow, so that
 * adding and looking up an element costs the same at the 100,000th as at the first. */
#include "gltfdoc_internal.h"

#include <cjson/cJSON.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

const char *const vt_gltfdoc_key[VT_GLTF_ARRAY_COUNT] = {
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
int vt_gltfdoc_append(struct vt_gltf_doc *doc, enum vt_gltf_array a, cJSON *e)
{
    struct list *l = &doc->l[a];
    if (!l->a && e)
        l->a = cJSON_AddArrayToObject(doc->root, vt_gltfdoc_key[a]);
    if (!e || !l->a || l->n >= INT32_MAX || !list_push(l, e)) {
        cJSON_Delete(e);
        doc->nomem = true;
        return -1;
    }
    cJSON_AddItemToArray(l->a, e);
    return (int)(l->n - 1);
}

bool vt_gltfdoc_index(struct vt_gltf_doc *doc)
{
    for (int a = 0; a < VT_GLTF_ARRAY_COUNT; a++) {
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(doc->root, vt_gltfdoc_key[a]);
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
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(doc->root, vt_gltfdoc_key[a]);
        if (cJSON_IsArray(arr) && !arr->child) {
            cJSON_DeleteItemFromObjectCaseSensitive(doc->root, vt_gltfdoc_key[a]);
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
    return vt_gltfdoc_append(doc, VT_GLTF_BUFFERS, b);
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
    return vt_gltfdoc_append(doc, VT_GLTF_VIEWS, v);
}

/* Components of an accessor type, 0 for none. */
int vt_gltfdoc_components(const char *type)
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
    int n = vt_gltfdoc_components(d->type);
    if (d->min && d->max && n) {
        cJSON_AddItemToObject(a, "min", numbers(d->min, n));
        cJSON_AddItemToObject(a, "max", numbers(d->max, n));
    }
    return vt_gltfdoc_append(doc, VT_GLTF_ACCESSORS, a);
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
    return vt_gltfdoc_append(doc, VT_GLTF_MESHES, m);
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
    return vt_gltfdoc_append(doc, VT_GLTF_NODES, n);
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
    int i = vt_gltfdoc_append(doc, VT_GLTF_SCENES, s);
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
    return vt_gltfdoc_append(doc, VT_GLTF_MATERIALS, m);
}

int vt_gltf_add_sampler(struct vt_gltf_doc *doc, int mag_filter, int min_filter, int wrap_s,
                        int wrap_t)
{
    cJSON *s = cJSON_CreateObject();
    cJSON_AddNumberToObject(s, "magFilter", mag_filter);
    cJSON_AddNumberToObject(s, "minFilter", min_filter);
    cJSON_AddNumberToObject(s, "wrapS", wrap_s);
    cJSON_AddNumberToObject(s, "wrapT", wrap_t);
    return vt_gltfdoc_append(doc, VT_GLTF_SAMPLERS, s);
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
    return vt_gltfdoc_append(doc, VT_GLTF_IMAGES, img);
}

int vt_gltf_add_texture(struct vt_gltf_doc *doc, int sampler, int source)
{
    cJSON *t = cJSON_CreateObject();
    cJSON_AddNumberToObject(t, "sampler", sampler);
    cJSON_AddNumberToObject(t, "source", source);
    return vt_gltfdoc_append(doc, VT_GLTF_TEXTURES, t);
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
    return vt_gltfdoc_append(doc, a, e);
}
