/* Reading a glTF document with checks (vitrine/gltf.h): parsing, the asset, and bounds-checked
 * buffers, views, accessors and primitives, each failure with its JSON path. */
#include "gltfdoc_internal.h"

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum vt_status vt_gltfdoc_bad(struct vt_error *err, const char *where, const char *fmt, ...)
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
        return vt_gltfdoc_bad(err, NULL, "not a glTF document (not a JSON object)");
    }
    struct vt_gltf_doc *doc = calloc(1, sizeof *doc);
    if (!doc) {
        cJSON_Delete(root);
        return vt_fail_nomem(err);
    }
    doc->root = root;
    if (!vt_gltfdoc_index(doc)) {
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
        return vt_gltfdoc_bad(err, NULL, "not JSON");
    return vt_gltf_doc_adopt(out, root, err);
}

enum vt_status vt_gltf_check_asset(const struct vt_gltf_doc *doc, const char *const *supported,
                                   struct vt_error *err)
{
    const cJSON *asset = cJSON_GetObjectItemCaseSensitive(doc->root, "asset");
    const char *version = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(asset, "version"));
    if (!version || strncmp(version, "2.", 2) != 0)
        return vt_gltfdoc_bad(err, "asset.version", "not glTF 2.0 (asset.version)");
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
            return vt_gltfdoc_bad(err, where, "needs extension %s, which is not supported",
                                  e ? e : "?");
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
        return vt_gltfdoc_bad(err, where, "buffer %" PRId64 " does not exist", i);
    int64_t len = vt_gltf_int(b, "byteLength", -1);
    if (len < 0) {
        snprintf(where, sizeof where, "buffers[%" PRId64 "].byteLength", i);
        return vt_gltfdoc_bad(err, where,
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
        return vt_gltfdoc_bad(err, where, "bufferView %" PRId64 " does not exist", i);
    static const char *const keys[] = {"buffer", "byteOffset", "byteLength", "byteStride"};
    int64_t val[4] = {vt_gltf_int(v, "buffer", -1), vt_gltf_int(v, "byteOffset", 0),
                      vt_gltf_int(v, "byteLength", -1), vt_gltf_int(v, "byteStride", 0)};
    for (int k = 0; k < 4; k++) {
        if (val[k] < 0) {
            snprintf(where, sizeof where, "bufferViews[%" PRId64 "].%s", i, keys[k]);
            return vt_gltfdoc_bad(
                err, where, "bufferView %" PRId64 " is malformed: %s is %s", i, keys[k],
                cJSON_GetObjectItemCaseSensitive(v, keys[k]) ? "not a non-negative integer"
                                                             : "missing");
        }
    }
    int64_t st = val[3];
    if (st && (st < 4 || st > 252 || st % 4)) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].byteStride", i);
        return vt_gltfdoc_bad(err, where,
                              "bufferView %" PRId64 " is malformed: byteStride %" PRId64
                              " is not 4 to 252 and a multiple of 4",
                              i, st);
    }
    if ((uint64_t)val[0] >= vt_gltf_count(doc, VT_GLTF_BUFFERS)) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].buffer", i);
        return vt_gltfdoc_bad(
            err, where, "bufferView %" PRId64 " is malformed: buffer %" PRId64 " does not exist", i,
            val[0]);
    }
    struct vt_gltf_buffer b;
    enum vt_status s = vt_gltf_read_buffer(doc, val[0], &b, err);
    if (s != VT_OK)
        return s;
    uint64_t off = (uint64_t)val[1], len = (uint64_t)val[2];
    if (off > b.byte_length || len > b.byte_length - off) {
        snprintf(where, sizeof where, "bufferViews[%" PRId64 "].byteLength", i);
        return vt_gltfdoc_bad(err, where,
                              "bufferView %" PRId64 " runs past the end of buffer %" PRId64
                              " (%" PRIu64 " bytes)",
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
        return vt_gltfdoc_bad(err, where, "accessor %" PRId64 " does not exist", i);
    memset(a, 0, sizeof *a);
    if (cJSON_GetObjectItemCaseSensitive(o, "sparse")) {
        AT(".sparse");
        return vt_gltfdoc_bad(err, where, "accessor %" PRId64 " is sparse (not supported)", i);
    }
    a->view = vt_gltf_int(o, "bufferView", -2);
    int64_t off = vt_gltf_int(o, "byteOffset", 0), count = vt_gltf_int(o, "count", -1);
    int64_t ct = vt_gltf_int(o, "componentType", -1);
    const char *type = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(o, "type"));
    a->components = vt_gltfdoc_components(type);
    a->component_size = component_size(ct);
    AT(".bufferView");
    if (a->view == -2)
        return vt_gltfdoc_bad(err, where, "accessor %" PRId64 " has no bufferView (not supported)",
                              i);
    if (a->view < 0)
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64 " is malformed: bufferView is not an index", i);
    if (off < 0) {
        AT(".byteOffset");
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64 " is malformed: byteOffset is not a "
                              "non-negative integer",
                              i);
    }
    if (count < 1) {
        AT(".count");
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64 " is malformed: count is not a positive "
                              "integer",
                              i);
    }
    if (!a->component_size) {
        AT(".componentType");
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64 " is malformed: componentType is not a glTF "
                              "component type",
                              i);
    }
    if (a->components < 1 || a->components > 4) {
        AT(".type");
        return vt_gltfdoc_bad(err, where,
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
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64
                              ": stride or offset does not fit its elements (a stride "
                              "of %zu for %zu-byte elements)",
                              i, a->stride, a->element_size);
    }
    if (a->offset % a->component_size) {
        AT(".byteOffset");
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64
                              ": stride or offset does not fit its elements (byteOffset "
                              "%" PRIu64 " is not a multiple of %" PRIu32 ")",
                              i, a->offset, a->component_size);
    }
    /* Last byte read: offset + (count - 1) * stride + element_size, all within the view. */
    uint64_t n = a->v.length;
    if (a->offset > n || (a->count - 1) > (n - a->offset) / a->stride ||
        (a->count - 1) * a->stride + a->element_size > n - a->offset) {
        AT(".count");
        return vt_gltfdoc_bad(err, where,
                              "accessor %" PRId64 " (%" PRIu64
                              " elements) runs past the end of bufferView "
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
        return vt_gltfdoc_bad(err, where, "mesh %" PRId64 ": %s is not an index", mesh, key);
    return vt_gltfdoc_bad(err, where, "mesh %" PRId64 ": %s %" PRId64 " does not exist", mesh, what,
                          v);
}

enum vt_status vt_gltf_read_primitive(const struct vt_gltf_doc *doc, const cJSON *p, int64_t mesh,
                                      int64_t index, struct vt_gltf_primitive *out,
                                      struct vt_error *err)
{
    char path[80];
    memset(out, 0, sizeof *out);
    snprintf(path, sizeof path, "meshes[%" PRId64 "].primitives[%" PRId64 "]", mesh, index);
    if (!cJSON_IsObject(p))
        return vt_gltfdoc_bad(err, path, "mesh %" PRId64 ": primitive %" PRId64 " is not an object",
                              mesh, index);
    const cJSON *attrs = cJSON_GetObjectItemCaseSensitive(p, "attributes");
    char apath[120];
    snprintf(apath, sizeof apath, "%s.attributes", path);
    if (attrs && !cJSON_IsObject(attrs))
        return vt_gltfdoc_bad(err, apath, "mesh %" PRId64 ": attributes is not an object", mesh);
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
        return vt_gltfdoc_bad(err, where,
                              "mesh %" PRId64 ": primitive mode %" PRId64 " is not a glTF mode",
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
