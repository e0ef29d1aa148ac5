/* Primitives built from parameters, written as glTF (vitrine.h, "Primitives").
 *
 * Each builder appends vertices (position, normal, uv: 8 floats) and triangles to one mesh.
 * Winding is counter-clockwise seen from outside (or from the side a flat shape faces); normals
 * are unit length and point out; round shapes are polygons inscribed in their circle, so a part
 * never pokes past the size it was given. */
#include "primitive_internal.h"
#include "vitrine/gltf.h"
#include "vitrine/shading.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const P_BOX[] = {"w", "h", "d", "color", NULL};
static const char *const P_RECT[] = {"w", "h", "color", NULL};
static const char *const P_QUAD[] = {"p", "color", NULL};
static const char *const P_TRI[] = {"p", "color", NULL};
static const char *const P_CIRCLE[] = {"r", "segments", "color", NULL};
static const char *const P_CYL[] = {"r", "h", "segments", "capped", "color", NULL};
static const char *const P_SPHERE[] = {"r", "segments", "color", NULL};
static const char *const P_LINE[] = {"a", "b", "width", "z", "segments", "side", "color", NULL};
static const char *const P_POLY[] = {"lines",    "points", "width", "z",
                                     "segments", "side",   "color", NULL};

static const char *const P_SLAB[] = {"points", "h", "color", NULL};
static const char *const P_TEXT[] = {"text",     "size", "width", "z",
                                     "segments", "side", "color", NULL};

static const struct {
    const char *type;
    const char *const *params;
} TYPES[] = {
    {"slab", P_SLAB},     {"text", P_TEXT},    {"box", P_BOX},       {"rectangle", P_RECT},
    {"quad", P_QUAD},     {"triangle", P_TRI}, {"circle", P_CIRCLE}, {"cylinder", P_CYL},
    {"sphere", P_SPHERE}, {"line", P_LINE},    {"polyline", P_POLY},
};

const char *const *vt_primitive_params(const char *type)
{
    for (size_t i = 0; type && i < VT_ARRAY_LEN(TYPES); i++)
        if (!strcmp(type, TYPES[i].type))
            return TYPES[i].params;
    return NULL;
}

/* ---- Parameters ---------------------------------------------------------------------------- */

enum vt_status vt_prim_bad(struct args *a, const char *fmt, ...)
{
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return vt_fail(a->err, VT_ERR_INVALID, NULL, 0, 0, "%s: %s", a->p->type, msg);
}

/* Appends name=value, the value percent-encoded where a URL query needs it (text: spaces,
 * & and =; a number's + exponent), so that the canonical query is also a usable URL query. */
bool vt_prim_query_add(struct vt_primitive_mesh *p, const char *name, const char *value)
{
    size_t need = p->query_len + strlen(name) + strlen(value) * 3 + 3;
    if (need > p->query_cap) {
        size_t cap = need * 2 + 64;
        char *q = realloc(p->query, cap);
        if (!q)
            return false;
        p->query = q;
        p->query_cap = cap;
    }
    char *o = p->query + p->query_len;
    o += snprintf(o, p->query_cap - p->query_len, "%s%s=", p->query_len ? "&" : "", name);
    for (const unsigned char *c = (const unsigned char *)value; *c; c++) {
        if ((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') ||
            strchr("-._~,;:!*()'/", *c))
            *o++ = (char)*c;
        else
            o += snprintf(o, 4, "%%%02X", *c);
    }
    *o = 0;
    p->query_len = (size_t)(o - p->query);
    return true;
}

static void fmt_num(char *out, size_t n, double v)
{
    snprintf(out, n, "%.9g", v == 0 ? 0.0 : v); /* no "-0" */
}

/* One finite number; *out = def when absent. lo/hi bound it (inclusive); positive: > 0. */
enum vt_status vt_prim_number(struct args *a, const char *name, double def, double lo, double hi,
                              bool positive, double *out)
{
    const char *s = a->get(a->user, name);
    double v = def;
    if (s) {
        char *end;
        errno = 0;
        v = strtod(s, &end);
        if (!s[0] || *end || errno || !isfinite(v) || strspn(s, "+-.0123456789eE") != strlen(s))
            return vt_prim_bad(a, "%s must be a number, not '%.40s'", name, s);
    }
    if ((positive && !(v > 0)) || v < lo || v > hi)
        return vt_prim_bad(a, "%s must be %s%g and at most %g, not %g", name,
                           positive ? "above " : "at least ", positive ? 0.0 : lo, hi, v);
    char buf[32];
    fmt_num(buf, sizeof buf, v);
    if (!vt_prim_query_add(a->p, name, buf))
        return vt_fail_nomem(a->err);
    *out = v;
    return VT_OK;
}

enum vt_status vt_prim_integer(struct args *a, const char *name, long def, long lo, long hi,
                               long *out)
{
    const char *s = a->get(a->user, name);
    long v = def;
    if (s) {
        char *end;
        errno = 0;
        v = strtol(s, &end, 10);
        if (!s[0] || *end || errno || strspn(s, "+-0123456789") != strlen(s))
            return vt_prim_bad(a, "%s must be a whole number, not '%.40s'", name, s);
    }
    if (v < lo || v > hi)
        return vt_prim_bad(a, "%s must be from %ld to %ld, not %ld", name, lo, hi, v);
    char buf[32];
    snprintf(buf, sizeof buf, "%ld", v);
    if (!vt_prim_query_add(a->p, name, buf))
        return vt_fail_nomem(a->err);
    *out = v;
    return VT_OK;
}

/* n comma-separated finite numbers (exactly n). */
enum vt_status vt_prim_numbers(struct args *a, const char *name, const char *def, double *out,
                               int n)
{
    const char *s = a->get(a->user, name);
    if (!s)
        s = def;
    if (!s)
        return vt_prim_bad(a, "%s is required: %d numbers separated by commas", name, n);
    const char *p = s;
    char canon[400] = "";
    size_t used = 0;
    for (int i = 0; i < n; i++) {
        char *end;
        errno = 0;
        double v = strtod(p, &end);
        if (end == p || errno || !isfinite(v) || fabs(v) > 1e9 || (i < n - 1 && *end != ',') ||
            (i == n - 1 && *end))
            return vt_prim_bad(a, "%s must be %d numbers separated by commas, not '%.60s'", name, n,
                               s);
        out[i] = v;
        char buf[32];
        fmt_num(buf, sizeof buf, v);
        used += (size_t)snprintf(canon + used, sizeof canon - used, "%s%s", i ? "," : "", buf);
        p = end + 1;
    }
    if (!vt_prim_query_add(a->p, name, canon))
        return vt_fail_nomem(a->err);
    return VT_OK;
}

static enum vt_status color(struct args *a)
{
    const char *s = a->get(a->user, "color");
    if (!s)
        s = "cccccc";
    if (s[0] == '#')
        s++;
    if (strlen(s) != 6 || strspn(s, "0123456789abcdefABCDEF") != 6)
        return vt_prim_bad(a, "color must be 6 hex digits, RRGGBB, not '%.20s'", s);
    unsigned long v = strtoul(s, NULL, 16);
    for (int i = 0; i < 3; i++)
        a->p->color[i] = (float)((v >> (16 - 8 * i)) & 0xff) / 255.0f;
    char buf[8];
    snprintf(buf, sizeof buf, "%06lx", v);
    return vt_prim_query_add(a->p, "color", buf) ? VT_OK : vt_fail_nomem(a->err);
}

enum vt_status vt_primitive_create(struct vt_primitive_mesh **out, const char *type,
                                   vt_param_fn get, void *user, struct vt_error *err)
{
    return vt_primitive_create_limited(out, type, get, user, MAX_VERTICES, err);
}

enum vt_status vt_primitive_create_limited(struct vt_primitive_mesh **out, const char *type,
                                           vt_param_fn get, void *user, size_t max_vertices,
                                           struct vt_error *err)
{
    *out = NULL;
    if (!vt_primitive_params(type))
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0,
                       "no primitive '%.40s': box, rectangle, quad, triangle, circle, cylinder, "
                       "sphere, line, polyline, slab or text",
                       type ? type : "");
    struct vt_primitive_mesh *p = calloc(1, sizeof *p);
    if (!p)
        return vt_fail_nomem(err);
    snprintf(p->type, sizeof p->type, "%s", type);
    p->max_v = max_vertices < MAX_VERTICES ? max_vertices : MAX_VERTICES;
    struct args a = {p, get, user, err};
    enum vt_status st;
    p->flat = strcmp(type, "box") && strcmp(type, "cylinder") && strcmp(type, "sphere") &&
              strcmp(type, "slab");
    if (!strcmp(type, "box"))
        st = vt_prim_build_box(&a);
    else if (!strcmp(type, "rectangle"))
        st = vt_prim_build_rectangle(&a);
    else if (!strcmp(type, "quad"))
        st = vt_prim_build_corners(&a, 4);
    else if (!strcmp(type, "triangle"))
        st = vt_prim_build_corners(&a, 3);
    else if (!strcmp(type, "circle"))
        st = vt_prim_build_circle(&a);
    else if (!strcmp(type, "cylinder"))
        st = vt_prim_build_cylinder(&a);
    else if (!strcmp(type, "sphere"))
        st = vt_prim_build_sphere(&a);
    else if (!strcmp(type, "line"))
        st = vt_prim_build_line(&a);
    else if (!strcmp(type, "slab"))
        st = vt_prim_build_slab(&a);
    else if (!strcmp(type, "text"))
        st = vt_prim_build_text(&a);
    else
        st = vt_prim_build_polyline(&a);
    if (!st)
        st = color(&a);
    if (st) {
        vt_primitive_destroy(p);
        return st;
    }
    *out = p;
    return VT_OK;
}

const char *vt_primitive_query(const struct vt_primitive_mesh *p)
{
    return p->query ? p->query : "";
}

size_t vt_primitive_vertex_count(const struct vt_primitive_mesh *p)
{
    return p->nv;
}

size_t vt_primitive_triangle_count(const struct vt_primitive_mesh *p)
{
    return p->nt;
}

void vt_primitive_destroy(struct vt_primitive_mesh *p)
{
    if (!p)
        return;
    free(p->v);
    free(p->ix);
    free(p->query);
    free(p);
}

/* ---- glTF ---------------------------------------------------------------------------------- */

/* The document's members in the order the primitive API has always written them. */
static const char *const gltf_order[] = {"asset",   "scene",       "scenes",    "nodes",
                                         "meshes",  "bufferViews", "accessors", "materials",
                                         "buffers", NULL};

/* One node, one mesh of one indexed triangle primitive, one material. */
static void build_gltf(struct vt_gltf_doc *doc, const struct vt_primitive_mesh *p,
                       const char *bin_uri, size_t vbytes, size_t ibytes, size_t total, bool wide)
{
    int buf = vt_gltf_add_buffer(doc, bin_uri, total);
    int vview = vt_gltf_add_view(doc, buf, 0, vbytes, 32, VT_GLTF_ARRAY_BUFFER);
    int iview = vt_gltf_add_view(doc, buf, vbytes, ibytes, 0, VT_GLTF_ELEMENT_ARRAY_BUFFER);
    double mn[3], mx[3];
    vt_gltf_float_bounds(p->v, p->nv, 8 * sizeof *p->v, 3, mn, mx);
    static const struct {
        const char *name;
        size_t offset;
        const char *type;
    } vattrs[3] = {{"POSITION", 0, "VEC3"}, {"NORMAL", 12, "VEC3"}, {"TEXCOORD_0", 24, "VEC2"}};
    struct vt_gltf_attribute attrs[3];
    for (int i = 0; i < 3; i++)
        attrs[i] = (struct vt_gltf_attribute){
            vattrs[i].name, vt_gltf_add_accessor(doc, &(struct vt_gltf_accessor_desc){
                                                          .view = vview,
                                                          .offset = vattrs[i].offset,
                                                          .component_type = VT_GLTF_FLOAT,
                                                          .count = p->nv,
                                                          .type = vattrs[i].type,
                                                          .min = i == 0 ? mn : NULL,
                                                          .max = i == 0 ? mx : NULL,
                                                      })};
    int indices = vt_gltf_add_accessor(
        doc, &(struct vt_gltf_accessor_desc){
                 .view = iview,
                 .component_type = wide ? VT_GLTF_UNSIGNED_INT : VT_GLTF_UNSIGNED_SHORT,
                 .count = p->nt * 3,
                 .type = "SCALAR",
             });
    int material =
        vt_gltf_add_material(doc, &(struct vt_gltf_material_desc){
                                      .name = p->type,
                                      .base_color = {p->color[0], p->color[1], p->color[2], 1},
                                      .metallic = 0,
                                      .roughness = 0.8,
                                      .sides = p->flat ? VT_GLTF_SIDES_TWO : VT_GLTF_SIDES_UNSAID,
                                  });
    vt_shading_add(vt_gltf_element(doc, VT_GLTF_MATERIALS, material)); /* vitrine/shading.h */
    int mesh = vt_gltf_add_mesh(doc, p->type);
    vt_gltf_add_primitive(doc, mesh,
                          &(struct vt_gltf_primitive_desc){
                              .attributes = attrs,
                              .attribute_count = 3,
                              .has_indices = true,
                              .indices = indices,
                              .has_material = true,
                              .material = material,
                              .mode = 4,
                          });
    int scene = vt_gltf_add_scene(doc, NULL);
    vt_gltf_add_root(doc, scene,
                     vt_gltf_add_node(doc, &(struct vt_gltf_node_desc){
                                               .name = p->type, .has_mesh = true, .mesh = mesh}));
}

enum vt_status vt_primitive_gltf(const struct vt_primitive_mesh *p, const char *bin_uri,
                                 char **json, uint8_t **bin, size_t *bin_size, struct vt_error *err)
{
    *json = NULL;
    *bin = NULL;
    bool wide = p->nv > 65535;
    size_t vbytes = p->nv * 32, ibytes = p->nt * 3 * (wide ? 4 : 2);
    size_t pad = (4 - ibytes % 4) % 4, total = vbytes + ibytes + pad;
    uint8_t *b = calloc(total ? total : 1, 1);
    if (!b)
        return vt_fail_nomem(err);
    memcpy(b, p->v, vbytes);
    for (size_t i = 0; i < p->nt * 3; i++) {
        if (wide) {
            memcpy(b + vbytes + i * 4, &p->ix[i], 4);
        } else {
            uint16_t v = (uint16_t)p->ix[i];
            memcpy(b + vbytes + i * 2, &v, 2);
        }
    }
    struct vt_gltf_doc *doc = vt_gltf_doc_create("Vitrine " VT_VERSION_STRING);
    cJSON *root = vt_gltf_doc_root(doc);
    if (doc)
        build_gltf(doc, p, bin_uri, vbytes, ibytes, total, wide);
    cJSON *extras = cJSON_AddObjectToObject(cJSON_GetObjectItem(root, "asset"), "extras");
    cJSON *vx = cJSON_AddObjectToObject(extras, "vitrine");
    cJSON_AddStringToObject(vx, "primitive", p->type);
    /* The parameters, unless they are a batch's hundreds of KB (they made the buffer, which is
     * all a reader needs). */
    if (strlen(vt_primitive_query(p)) <= 4096)
        cJSON_AddStringToObject(vx, "params", vt_primitive_query(p));
    cJSON_AddNumberToObject(vx, "vertices", (double)p->nv);
    cJSON_AddNumberToObject(vx, "triangles", (double)p->nt);
    char *text = doc ? vt_gltf_doc_print(doc, gltf_order, NULL) : NULL;
    vt_gltf_doc_destroy(doc);
    if (!text) {
        free(b);
        return vt_fail_nomem(err);
    }
    *json = text;
    *bin = b;
    *bin_size = total;
    return VT_OK;
}
