/* What a glTF scene draws (vitrine/render.h's vtr_load, vtr_load_within): the node walk from the
 * scene's roots with its matrices, EXT_mesh_gpu_instancing's copies and a scene's extras
 * (vitrine: visible, color, overrides, per-copy instances), the lights, and the draw items, one
 * per primitive and run of instances, with the instance texture mesh.vert reads and the bounds
 * the camera frames. The loading that reads the file first is render_load.c's. */
#define _GNU_SOURCE
#include "render_internal.h"

#include <vitrine/transform.h> /* the daemon's one copy of the matrix functions */

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MAX_DEPTH 64

/* A JSON number as a non-negative index, -1 when it is not one (or too large to be one). */
static long long index_of(const cJSON *v)
{
    return cJSON_IsNumber(v) && v->valuedouble >= 0 && v->valuedouble < 2147483648.0 &&
                   v->valuedouble == floor(v->valuedouble)
               ? (long long)v->valuedouble
               : -1;
}

struct node_ref {
    long long mesh;
    bool mirrored;
    double matrix[16];
    float tint[4]; /* a = 1: drawn in rgb (a scene's colour override) */
    int texture;   /* a scene's texture override (index into walk.uris), or -1 */
};

struct walk {
    struct loader *ld;
    struct node_ref *refs;
    size_t count, cap, visits;
    unsigned char *on_path; /* nodes between the root and the one walked: a cycle if seen */
    const char *uris[MAX_OVERRIDE_TEXTURES]; /* texture overrides' files (in ld->root) */
    size_t nuris;
};

/* "RRGGBB" (or "#RRGGBB", the string under key in o) into rgb; false when there is none. */
static bool rgb_of(const cJSON *o, const char *key, float *rgb)
{
    const char *c = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(o, key));
    if (c && c[0] == '#')
        c++;
    if (!c || strlen(c) != 6 || strspn(c, "0123456789abcdefABCDEF") != 6)
        return false;
    unsigned long v = strtoul(c, NULL, 16);
    for (int i = 0; i < 3; i++)
        rgb[i] = (float)((v >> (16 - 8 * i)) & 0xff) / 255.0f;
    return true;
}

/* The colour of a scene's override into tint (a = 1); false when there is none. */
static bool tint_of(const cJSON *o, float *tint)
{
    if (!rgb_of(o, "color", tint))
        return false;
    tint[3] = 1;
    return true;
}

static bool hidden(const cJSON *o)
{
    return cJSON_IsFalse(cJSON_GetObjectItemCaseSensitive(o, "visible"));
}

static enum vt_status add_ref(struct walk *w, long long mesh, const double *m, const float *tint,
                              int texture)
{
    if (w->count == w->cap) {
        size_t cap = w->cap ? w->cap * 2 : 64;
        struct node_ref *r = realloc(w->refs, cap * sizeof *r);
        if (!r)
            return vt_fail_nomem(w->ld->err);
        w->refs = r;
        w->cap = cap;
    }
    struct node_ref *r = &w->refs[w->count++];
    r->mesh = mesh;
    r->mirrored = vt_mat4_determinant3(m) < 0;
    memcpy(r->matrix, m, sizeof r->matrix);
    memcpy(r->tint, tint, sizeof r->tint);
    r->texture = texture;
    return VT_OK;
}

/* An EXT_mesh_gpu_instancing attribute: count elements of comps floats, malloc'd. */
static float *instance_floats(struct loader *ld, const cJSON *attrs, const char *name, int comps,
                              size_t *count, enum vt_status *st)
{
    *st = VT_OK;
    long long idx = int_of(attrs, name, -2);
    if (idx == -2)
        return NULL;
    struct vt_gltf_accessor a;
    if ((*st = vtr_accessor(ld, idx, &a)) != VT_OK)
        return NULL;
    if (a.component_type != GL_FLOAT || a.components != comps) {
        *st = vtr_bad(ld, "accessor %lld: EXT_mesh_gpu_instancing %s must be float VEC%d", idx,
                      name, comps);
        return NULL;
    }
    const uint8_t *p = view_data(ld, &a.v);
    float *out = malloc(a.count * (size_t)comps * sizeof *out);
    if (!out) {
        *st = vt_fail_nomem(ld->err);
        return NULL;
    }
    for (size_t i = 0; i < a.count; i++)
        memcpy(out + i * (size_t)comps, p + a.offset + i * a.stride, (size_t)comps * sizeof *out);
    *count = a.count;
    return out;
}

/* The texture override of node under overrides ({name: {texture, uri}}: the uri, relative to the
 * document, scene.c adds for a stored model's file) as an index into w->uris, or -1. */
static int override_texture(struct walk *w, const cJSON *overrides, const cJSON *node)
{
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
    if (!name || !cJSON_IsObject(overrides))
        return -1;
    const char *uri = cJSON_GetStringValue(
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(overrides, name), "uri"));
    if (!uri)
        return -1;
    for (size_t i = 0; i < w->nuris; i++)
        if (!strcmp(w->uris[i], uri))
            return (int)i;
    if (w->nuris == MAX_OVERRIDE_TEXTURES)
        return -1; /* drawn with its own texture */
    w->uris[w->nuris] = uri;
    return (int)w->nuris++;
}

/* The tint of the node named name under overrides ({name: {color}}), else tint. */
static void override_tint(const cJSON *overrides, const cJSON *node, const float *tint, float *out)
{
    memcpy(out, tint, 4 * sizeof *out);
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
    if (name && cJSON_IsObject(overrides))
        tint_of(cJSON_GetObjectItemCaseSensitive(overrides, name), out);
}

/* Node n's matrix under parent's (NULL: the root's identity). */
static void node_matrix(const cJSON *n, const double *parent, double *m)
{
    double local[16];
    if (!vt_gltf_numbers(n, "matrix", local, 16)) {
        double t[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, sc[3] = {1, 1, 1};
        vt_gltf_numbers(n, "translation", t, 3);
        vt_gltf_numbers(n, "rotation", q, 4);
        vt_gltf_numbers(n, "scale", sc, 3);
        vt_mat4_compose(local, t, q, sc);
    }
    if (parent)
        vt_mat4_multiply(m, parent, local);
    else
        memcpy(m, local, 16 * sizeof *m);
}

/* Copy i of EXT_mesh_gpu_instancing's attributes (t, r, sc: each NULL when absent) under the
 * node's matrix m. */
static void copy_matrix(double *out, const double *m, const float *t, const float *r,
                        const float *sc, size_t i)
{
    double tt[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, ss[3] = {1, 1, 1}, im[16];
    for (int k = 0; k < 3; k++) {
        if (t)
            tt[k] = t[i * 3 + k];
        if (sc)
            ss[k] = sc[i * 3 + k];
    }
    if (r)
        for (int k = 0; k < 4; k++)
            q[k] = r[i * 4 + k];
    vt_mat4_compose(im, tt, q, ss);
    vt_mat4_multiply(out, m, im);
}

/* Node index's mesh once per EXT_mesh_gpu_instancing copy (attributes attrs) that copies (the
 * scene's per-copy extras) does not hide, each copy tinted by its own colour after tint. */
static enum vt_status add_copies(struct walk *w, long long index, const cJSON *n,
                                 const cJSON *attrs, long long mesh, const double *m,
                                 const float *tint, const cJSON *copies)
{
    size_t nt = 0, nr = 0, ns = 0;
    enum vt_status s1, s2, s3;
    float *t = instance_floats(w->ld, attrs, "TRANSLATION", 3, &nt, &s1);
    float *r = instance_floats(w->ld, attrs, "ROTATION", 4, &nr, &s2);
    float *sc = instance_floats(w->ld, attrs, "SCALE", 3, &ns, &s3);
    size_t count = t ? nt : r ? nr : ns;
    enum vt_status st = s1 ? s1 : s2 ? s2 : s3;
    if (!st && ((t && nt != count) || (r && nr != count) || (sc && ns != count)))
        st = vtr_bad(w->ld, "node %lld: its instancing attributes differ in count", index);
    if (!st && w->count + count > MAX_NODES)
        st = vtr_bad(w->ld, "more than %d instances", MAX_NODES);
    for (size_t i = 0; !st && i < count; i++) {
        const cJSON *copy = cJSON_GetArrayItem(copies, (int)i);
        if (hidden(copy))
            continue;
        float ti[4], tc[4];
        memcpy(tc, tint, sizeof tc);
        tint_of(copy, tc);
        const cJSON *co = cJSON_GetObjectItemCaseSensitive(copy, "overrides");
        override_tint(co, n, tc, ti);
        double mm[16];
        copy_matrix(mm, m, t, r, sc, i);
        st = add_ref(w, mesh, mm, ti, override_texture(w, co, n));
    }
    free(t);
    free(r);
    free(sc);
    return st;
}

/* Node index's mesh (if it has one) under matrix m: once, or once per instancing copy. */
static enum vt_status add_mesh(struct walk *w, long long index, const cJSON *n, const double *m,
                               const float *tint, const cJSON *copies, const cJSON *overrides)
{
    long long mesh = int_of(n, "mesh", -2);
    if (mesh == -2)
        return VT_OK;
    if (mesh < 0 || (size_t)mesh >= w->ld->nmeshes)
        return vtr_bad(w->ld, "node %lld: mesh %lld does not exist", index, mesh);
    const cJSON *attrs = cJSON_GetObjectItemCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(n, "extensions"),
                                         "EXT_mesh_gpu_instancing"),
        "attributes");
    if (attrs)
        return add_copies(w, index, n, attrs, mesh, m, tint, copies);
    float tn[4];
    override_tint(overrides, n, tint, tn);
    return add_ref(w, mesh, m, tn, override_texture(w, overrides, n));
}

/* Node index and its subtree under parent's matrix. A scene's extras (vitrine: visible,
 * color, overrides per geometry and per-copy instances for instanced nodes) hide or tint what
 * they say: a geometry's own colour before its instance's, as in the viewer. */
static enum vt_status walk_node(struct walk *w, long long index, const double *parent, int depth,
                                const cJSON *copies, const float *tint_in, const cJSON *overrides)
{
    const cJSON *n = vt_gltf_element(w->ld->doc, VT_GLTF_NODES, index);
    if (!cJSON_IsObject(n))
        return vtr_bad(w->ld, "node %lld does not exist", index);
    if (depth > MAX_DEPTH || w->on_path[index])
        return vtr_bad(w->ld, "node %lld is part of a cycle or nested deeper than %d", index,
                       MAX_DEPTH);
    /* A node reached twice (listed twice, or the child of two) is drawn twice, as the viewer
     * does; a bound on visits keeps such sharing from exploding. */
    if (++w->visits > MAX_NODES)
        return vtr_bad(w->ld, "more than %d node instances", MAX_NODES);
    const cJSON *vx =
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(n, "extras"), "vitrine");
    if (hidden(vx))
        return VT_OK;
    float tint[4];
    memcpy(tint, tint_in, sizeof tint);
    tint_of(vx, tint);
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(vx, "instances");
    if (cJSON_IsArray(list))
        copies = list;
    const cJSON *own = cJSON_GetObjectItemCaseSensitive(vx, "overrides");
    if (cJSON_IsObject(own))
        overrides = own;
    double m[16];
    node_matrix(n, parent, m);
    enum vt_status st = add_mesh(w, index, n, m, tint, copies, overrides);
    if (st)
        return st;
    const cJSON *c;
    w->on_path[index] = 1;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(n, "children")) {
        st = walk_node(w, index_of(c), m, depth + 1, copies, tint, overrides);
        if (st != VT_OK)
            return st;
    }
    w->on_path[index] = 0;
    return VT_OK;
}

static int ref_order(const void *a, const void *b)
{
    const struct node_ref *x = a, *y = b;
    if (x->mesh != y->mesh)
        return x->mesh < y->mesh ? -1 : 1;
    if (x->mirrored != y->mirrored)
        return (int)x->mirrored - (int)y->mirrored;
    return x->texture - y->texture;
}

/* The viewer's lights (vitrine.js: ambient 0.35, a light of 0.85 from (0.4, 0.7, 0.6) in view
 * space), or those a scene's extras.vitrine give (ambient RRGGBB, light {direction, color}). */
static void scene_lights(struct vtr_scene *s, const cJSON *scene)
{
    static const double dir[3] = {0.4, 0.7, 0.6};
    double d[3];
    memcpy(d, dir, sizeof d);
    for (int i = 0; i < 3; i++)
        s->ambient[i] = 0.35f, s->light_color[i] = 0.85f;
    const cJSON *vx = cJSON_GetObjectItemCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(scene, "extras"), "vitrine");
    const cJSON *light = cJSON_GetObjectItemCaseSensitive(vx, "light");
    rgb_of(vx, "ambient", s->ambient);
    rgb_of(light, "color", s->light_color);
    double q[3];
    if (vt_gltf_numbers(light, "direction", q, 3) && (q[0] || q[1] || q[2]))
        memcpy(d, q, sizeof d);
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(l > 1e-150) || !isfinite(l)) { /* too short to have a direction (1e-200, 0, 0) */
        memcpy(d, dir, sizeof d);
        l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    for (int i = 0; i < 3; i++)
        s->light_direction[i] = (float)(d[i] / l);
}

/* The walk from the scene's roots; with no scene, every node that is no other's child is one. */
static enum vt_status walk_roots(struct walk *w, const cJSON *scene)
{
    static const float no_tint[4] = {0, 0, 0, 0};
    struct loader *ld = w->ld;
    size_t nn = ld->nnodes;
    enum vt_status st = VT_OK;
    if (scene) {
        const cJSON *r;
        cJSON_ArrayForEach(r, cJSON_GetObjectItemCaseSensitive(scene, "nodes")) {
            if ((st = walk_node(w, index_of(r), NULL, 0, NULL, no_tint, NULL)) != VT_OK)
                break;
        }
        return st;
    }
    unsigned char *child = calloc(nn + 1, 1);
    if (!child)
        return vt_fail_nomem(ld->err);
    for (size_t i = 0; i < nn; i++) {
        const cJSON *c;
        cJSON_ArrayForEach(
            c, cJSON_GetObjectItemCaseSensitive(vt_gltf_element(ld->doc, VT_GLTF_NODES, (int64_t)i),
                                                "children")) {
            long long ci = index_of(c);
            if (ci >= 0 && (size_t)ci < nn)
                child[ci] = 1;
        }
    }
    for (size_t i = 0; i < nn && st == VT_OK; i++)
        if (!child[i])
            st = walk_node(w, (long long)i, NULL, 0, NULL, no_tint, NULL);
    free(child);
    return st;
}

/* The walk's texture overrides into s->overrides, within MAX_OVERRIDE_PIXELS. */
static enum vt_status load_overrides(struct loader *ld, struct vtr_scene *s, const struct walk *w)
{
    if (!w->nuris)
        return VT_OK;
    s->overrides = calloc(w->nuris, sizeof *s->overrides);
    if (!s->overrides)
        return vt_fail_nomem(ld->err);
    s->noverrides = w->nuris;
    const char *warning = NULL;
    size_t budget = MAX_OVERRIDE_PIXELS;
    for (size_t i = 0; i < w->nuris; i++)
        vtr_load_override(ld, s, &s->overrides[i], w->uris[i], &budget, &warning);
    return VT_OK;
}

/* One item per primitive of each run of the sorted refs that share mesh, handedness and
 * texture override, into s->items. */
static enum vt_status make_items(struct loader *ld, struct vtr_scene *s, const struct walk *w,
                                 const size_t *prim_first)
{
    size_t items_cap = 16, nitems = 0;
    struct item *items = malloc(items_cap * sizeof *items);
    if (!items)
        return vt_fail_nomem(ld->err);
    const struct node_ref *refs = w->refs;
    for (size_t i = 0; i < w->count;) {
        size_t j = i;
        while (j < w->count && refs[j].mesh == refs[i].mesh &&
               refs[j].mirrored == refs[i].mirrored && refs[j].texture == refs[i].texture)
            j++;
        size_t first = prim_first[refs[i].mesh], last = prim_first[refs[i].mesh + 1];
        for (size_t k = first; k < last; k++) {
            if (nitems == items_cap) {
                items_cap *= 2;
                struct item *grown = realloc(items, items_cap * sizeof *items);
                if (!grown) {
                    free(items);
                    return vt_fail_nomem(ld->err);
                }
                items = grown;
            }
            struct item *it = &items[nitems++];
            it->prim = &s->prims[k];
            it->base = (int)i;
            it->count = (int)(j - i);
            it->texture = refs[i].texture;
            it->mirrored = refs[i].mirrored;
            double c[3] = {0, 0, 0};
            if (it->prim->has_bounds)
                for (int d = 0; d < 3; d++)
                    c[d] = (it->prim->min[d] + it->prim->max[d]) / 2;
            vt_mat4_transform_point(it->center, refs[i].matrix, c);
        }
        i = j;
    }
    s->items = items;
    s->nitems = nitems;
    return VT_OK;
}

/* Bounds, as the viewer's computeBounds: every instance's primitive boxes (0 where none), from
 * the POSITION bounds load_primitive kept. */
static void scene_bounds(struct loader *ld, struct vtr_scene *s, const struct walk *w,
                         const size_t *prim_first)
{
    for (int i = 0; i < 3; i++) {
        s->min[i] = INFINITY;
        s->max[i] = -INFINITY;
    }
    for (size_t i = 0; i < w->count; i++) {
        const struct node_ref *r = &w->refs[i];
        if (!vt_gltf_primitives(ld->doc, r->mesh))
            continue; /* "primitives" not an array: its members give no box */
        for (size_t k = prim_first[r->mesh]; k < prim_first[r->mesh + 1]; k++) {
            const struct prim *p = &s->prims[k];
            if (!p->has_bounds)
                continue;
            for (int c = 0; c < 8; c++) {
                double q[3] = {c & 1 ? p->max[0] : p->min[0], c & 2 ? p->max[1] : p->min[1],
                               c & 4 ? p->max[2] : p->min[2]};
                vt_mat4_transform_point(q, r->matrix, q);
                for (int d = 0; d < 3; d++) {
                    s->min[d] = fmin(s->min[d], q[d]);
                    s->max[d] = fmax(s->max[d], q[d]);
                }
            }
        }
    }
    if (!(s->min[0] <= s->max[0]))
        for (int i = 0; i < 3; i++)
            s->min[i] = s->max[i] = 0;
    /* A blended primitive without POSITION bounds sorts by the file's centre, untransformed
     * (the viewer's itemCenter). */
    for (size_t i = 0; i < s->nitems; i++)
        if (!s->items[i].prim->has_bounds)
            for (int k = 0; k < 3; k++)
                s->items[i].center[k] = (s->min[k] + s->max[k]) / 2;
}

/* The instance texture mesh.vert reads: per ref its matrix, then its tint. */
static enum vt_status instance_texture(struct loader *ld, struct vtr_scene *s, const struct walk *w)
{
    size_t rows = (w->count + INSTANCES_PER_ROW - 1) / INSTANCES_PER_ROW;
    if (!rows)
        rows = 1;
    float *tex = calloc(rows * INSTANCES_PER_ROW * 20, sizeof *tex);
    if (!tex)
        return vt_fail_nomem(ld->err);
    for (size_t i = 0; i < w->count; i++) {
        to_float(tex + i * 20, w->refs[i].matrix, 16);
        memcpy(tex + i * 20 + 16, w->refs[i].tint, 4 * sizeof *tex);
    }
    glGenTextures(1, &s->instances);
    glBindTexture(GL_TEXTURE_2D, s->instances);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, INSTANCES_PER_ROW * 5, (GLsizei)rows, 0, GL_RGBA,
                 GL_FLOAT, tex);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    free(tex);
    return VT_OK;
}

/* Nodes with meshes, sorted by mesh (then mirrored last), are the instances: consecutive ids
 * per mesh, so each primitive draws all its copies in one instanced call per handedness. */
static enum vt_status build_items(struct loader *ld, struct vtr_scene *s, const size_t *prim_first)
{
    size_t nn = ld->nnodes;
    if (nn > MAX_NODES)
        return vtr_bad(ld, "%zu nodes: at most %d are drawn", nn, MAX_NODES);
    struct walk w = {ld, NULL, 0, 0, 0, calloc(nn + 1, 1), {0}, 0};
    if (!w.on_path)
        return vt_fail_nomem(ld->err);
    const cJSON *scenes = cJSON_GetObjectItemCaseSensitive(ld->root, "scenes");
    long long si = int_of(ld->root, "scene", 0);
    const cJSON *scene = si >= 0 && si < INT32_MAX ? cJSON_GetArrayItem(scenes, (int)si) : NULL;
    scene_lights(s, scene);
    enum vt_status st = walk_roots(&w, scene);
    free(w.on_path);
    if (st == VT_OK && w.count)
        qsort(w.refs, w.count, sizeof *w.refs, ref_order);
    if (st == VT_OK)
        st = load_overrides(ld, s, &w);
    if (st == VT_OK)
        st = make_items(ld, s, &w, prim_first);
    if (st == VT_OK) {
        scene_bounds(ld, s, &w, prim_first);
        st = instance_texture(ld, s, &w);
    }
    free(w.refs);
    return st;
}

static enum vt_status load(struct loader *ld, struct vtr_scene *s)
{
    enum vt_status st = vtr_read_gltf(ld);
    if (st != VT_OK)
        return st;
    size_t *prim_first;
    if ((st = vtr_load_resources(ld, s, &prim_first)) != VT_OK)
        return st;
    st = build_items(ld, s, prim_first);
    free(prim_first);
    return st;
}

enum vt_status vtr_load(struct vtr_renderer *r, const char *gltf_path, struct vtr_scene **out,
                        struct vt_error *err)
{
    return vtr_load_within(r, gltf_path, NULL, out, err);
}

enum vt_status vtr_load_within(struct vtr_renderer *r, const char *gltf_path, const char *root,
                               struct vtr_scene **out, struct vt_error *err)
{
    *out = NULL;
    struct vtr_scene *s = calloc(1, sizeof *s);
    if (!s)
        return vt_fail_nomem(err);
    char *dir = strdup(gltf_path);
    if (!dir) {
        free(s);
        return vt_fail_nomem(err);
    }
    char *slash = strrchr(dir, '/');
    if (slash)
        slash[slash == dir ? 1 : 0] = 0;
    struct loader ld = {.path = gltf_path, .err = err};
    ld.dir = open(slash ? dir : ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    snprintf(ld.dir_path, sizeof ld.dir_path, "%s", slash ? dir : ".");
    free(dir);
    if (root && !realpath(root, ld.fs_root)) {
        if (ld.dir >= 0)
            close(ld.dir);
        free(s);
        return vt_fail(err, VT_ERR_IO, root, 0, 0, "cannot resolve: %s", strerror(errno));
    }
    enum vt_status st;
    if (ld.dir < 0)
        st = vt_fail(err, VT_ERR_IO, gltf_path, 0, 0, "cannot open its directory: %s",
                     strerror(errno));
    else
        st = load(&ld, s);
    vtr_loader_destroy(&ld);
    while (glGetError() != GL_NO_ERROR)
        st = st == VT_OK ? vt_fail(err, VT_ERR_NOMEM, gltf_path, 0, 0, "GL failed loading it") : st;
    if (st != VT_OK) {
        vtr_scene_destroy(r, s);
        return st;
    }
    *out = s;
    return VT_OK;
}

size_t vtr_scene_bytes(const struct vtr_scene *s)
{
    return s->bytes;
}

void vtr_scene_destroy(struct vtr_renderer *r, struct vtr_scene *s)
{
    (void)r;
    if (!s)
        return;
    for (size_t i = 0; i < s->nprims; i++)
        if (s->prims[i].vao)
            glDeleteVertexArrays(1, &s->prims[i].vao);
    for (size_t i = 0; i < s->nviews; i++)
        if (s->buffers && s->buffers[i])
            glDeleteBuffers(1, &s->buffers[i]);
    for (size_t i = 0; i < s->ntextures; i++) {
        if (s->textures[i].tex)
            glDeleteTextures(1, &s->textures[i].tex);
        if (s->textures[i].sampler)
            glDeleteSamplers(1, &s->textures[i].sampler);
    }
    for (size_t i = 0; i < s->noverrides; i++) {
        if (s->overrides[i].tex)
            glDeleteTextures(1, &s->overrides[i].tex);
        if (s->overrides[i].sampler)
            glDeleteSamplers(1, &s->overrides[i].sampler);
    }
    free(s->overrides);
    if (s->instances)
        glDeleteTextures(1, &s->instances);
    free(s->buffers);
    free(s->prims);
    free(s->items);
    free(s->materials);
    free(s->textures);
    free(s);
}
