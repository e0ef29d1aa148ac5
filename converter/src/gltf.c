/* glTF 2.0 output: the manifest through cJSON, one binary buffer, textures beside it (or all
 * of it in one .glb). Files are written under temporary names and renamed into place. */
#include "internal.h"
#include "vitrine/gltf.h"
#include "vitrine/shading.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

struct layout_plan {
    uint64_t *vert_off, *idx_off; /* per primitive, in the binary buffer */
    uint64_t *img_off, *img_len;  /* per texture (GLB only) */
    uint64_t total;
    uint32_t *mat_index; /* model material -> glTF material, UINT32_MAX unused */
    uint32_t mat_count;
};

static uint64_t align4(uint64_t v)
{
    return (v + 3) & ~(uint64_t)3;
}

static cJSON *num_array(const float *v, int n)
{
    cJSON *a = cJSON_CreateArray();
    for (int i = 0; a && i < n; i++)
        cJSON_AddItemToArray(a, cJSON_CreateNumber((double)v[i]));
    return a;
}

/* glTF is UTF-8; names from OBJ and MTL files may not be. */
static void add_str(cJSON *obj, const char *key, const char *value)
{
    char *u = vt_utf8_dup(value ? value : "");
    cJSON_AddStringToObject(obj, key, u ? u : "");
    free(u);
}

static void plan_free(struct layout_plan *p)
{
    free(p->vert_off);
    free(p->idx_off);
    free(p->img_off);
    free(p->img_len);
    free(p->mat_index);
}

static bool plan(const struct vt_model *m, bool glb, const size_t *img_sizes, struct layout_plan *p)
{
    memset(p, 0, sizeof *p);
    p->vert_off = calloc(m->prim_count + 1, sizeof *p->vert_off);
    p->idx_off = calloc(m->prim_count + 1, sizeof *p->idx_off);
    p->img_off = calloc(m->texture_count + 1, sizeof *p->img_off);
    p->img_len = calloc(m->texture_count + 1, sizeof *p->img_len);
    p->mat_index = malloc((m->material_count + 1) * sizeof *p->mat_index);
    if (!p->vert_off || !p->idx_off || !p->img_off || !p->img_len || !p->mat_index)
        return false;
    uint64_t off = 0;
    for (uint32_t i = 0; i < m->prim_count; i++) {
        const struct vt_primitive *pr = &m->prims[i];
        p->vert_off[i] = off;
        off = align4(off + pr->vertex_count * pr->layout.stride);
        p->idx_off[i] = off;
        off = align4(off + pr->index_count * pr->index_size);
    }
    if (glb) {
        for (uint32_t t = 0; t < m->texture_count; t++) {
            p->img_off[t] = off;
            p->img_len[t] = img_sizes[t];
            off = align4(off + img_sizes[t]);
        }
    }
    p->total = off;
    for (uint32_t i = 0; i < m->material_count; i++)
        p->mat_index[i] = UINT32_MAX;
    for (uint32_t i = 0; i < m->prim_count; i++) {
        uint32_t mi = m->prims[i].material;
        if (p->mat_index[mi] == UINT32_MAX)
            p->mat_index[mi] = 0; /* mark used; numbered below in model order */
    }
    for (uint32_t i = 0; i < m->material_count; i++) {
        if (p->mat_index[i] != UINT32_MAX)
            p->mat_index[i] = p->mat_count++;
    }
    return true;
}

static cJSON *mtl_extras(const struct vt_material *m)
{
    cJSON *x = cJSON_CreateObject();
    if (m->source)
        add_str(x, "file", m->source);
    if (m->has_ka)
        cJSON_AddItemToObject(x, "Ka", num_array(m->ka, 3));
    if (m->has_kd)
        cJSON_AddItemToObject(x, "Kd", num_array(m->kd, 3));
    if (m->has_ks)
        cJSON_AddItemToObject(x, "Ks", num_array(m->ks, 3));
    if (m->has_ke)
        cJSON_AddItemToObject(x, "Ke", num_array(m->ke, 3));
    struct {
        const char *k;
        bool has;
        float v;
    } sc[] = {
        {"Ns", m->has_ns, m->ns},
        {"Ni", m->has_ni, m->ni},
        {"d", m->has_d, m->d},
        {"Tr", m->has_tr, m->tr},
        {"Pr", m->has_pr, m->pr},
        {"Pm", m->has_pm, m->pm},
        {"Ps", m->has_ps, m->ps},
        {"Pc", m->has_pc, m->pc},
        {"Pcr", m->has_pcr, m->pcr},
        {"aniso", m->has_aniso, m->aniso},
        {"anisor", m->has_anisor, m->anisor},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(sc); i++) {
        if (sc[i].has)
            cJSON_AddNumberToObject(x, sc[i].k, (double)sc[i].v);
    }
    if (m->has_illum)
        cJSON_AddNumberToObject(x, "illum", m->illum);
    static const char *const slots[VT_TEX_SLOT_COUNT] = {
        "map_Ka", "map_Kd", "map_Ks", "map_Ns", "map_d",  "bump", "disp",
        "refl",   "map_Ke", "map_Pr", "map_Pm", "map_Ps", "norm",
    };
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++) {
        if (m->tex[s].name)
            add_str(x, slots[s], m->tex[s].name);
    }
    cJSON *e = cJSON_CreateObject();
    cJSON_AddItemToObject(e, "mtl", x);
    return e;
}

static float clamp01(float v)
{
    return v < 0 ? 0 : v > 1 ? 1 : v;
}

static struct vt_gltf_texture_ref texture_ref(const struct vt_texref *ref, uint32_t tex,
                                              bool *uses_transform)
{
    struct vt_gltf_texture_ref t = {.present = true, .index = (int)tex};
    if (ref->has_scale || ref->has_offset) {
        /* OBJ's uv' = uv * s + o, with v flipped for glTF. */
        float offset_v = 1.0f - ref->scale[1] - ref->offset[1];
        t.transform = true;
        t.offset[0] = ref->offset[0];
        t.offset[1] = offset_v;
        t.scale[0] = ref->scale[0];
        t.scale[1] = ref->scale[1];
        *uses_transform = true;
    }
    return t;
}

static int add_material(struct vt_gltf_doc *doc, const struct vt_model *m, uint32_t i,
                        bool *uses_transform)
{
    const struct vt_material *mt = &m->materials[i];
    struct vt_gltf_material_desc d = {.name = mt->name ? mt->name : ""};
    uint32_t kd_tex = m->material_texture[VT_TEX_KD][i];
    if (mt->has_kd) {
        for (int k = 0; k < 3; k++)
            d.base_color[k] = clamp01(mt->kd[k]);
    } else {
        float g = kd_tex != UINT32_MAX ? 1.0f : 0.8f;
        d.base_color[0] = d.base_color[1] = d.base_color[2] = g;
    }
    float alpha = mt->has_d ? clamp01(mt->d) : 1.0f;
    d.base_color[3] = alpha;
    if (kd_tex != UINT32_MAX)
        d.base_color_texture = texture_ref(&mt->tex[VT_TEX_KD], kd_tex, uses_transform);
    d.metallic = mt->has_pm ? clamp01(mt->pm) : 0.0;
    d.roughness = 1.0;
    if (mt->has_pr)
        d.roughness = clamp01(mt->pr);
    else if (mt->has_ns && mt->ns >= 0)
        d.roughness = sqrt(2.0 / (mt->ns + 2.0)); /* Blinn-Phong exponent to GGX roughness */

    uint32_t ntex = m->material_texture[VT_TEX_NORM][i];
    const struct vt_texref *nref = &mt->tex[VT_TEX_NORM];
    if (ntex == UINT32_MAX) {
        ntex = m->material_texture[VT_TEX_BUMP][i];
        nref = &mt->tex[VT_TEX_BUMP];
    }
    if (ntex != UINT32_MAX) {
        d.normal_texture = texture_ref(nref, ntex, uses_transform);
        d.normal_texture.has_scale = nref->has_bm;
        d.normal_texture.normal_scale = nref->bump_multiplier;
    }
    if (mt->has_ke && (mt->ke[0] > 0 || mt->ke[1] > 0 || mt->ke[2] > 0)) {
        d.has_emissive = true;
        for (int k = 0; k < 3; k++)
            d.emissive[k] = clamp01(mt->ke[k]);
    }
    uint32_t etex = m->material_texture[VT_TEX_KE][i];
    if (etex != UINT32_MAX) {
        if (!mt->has_ke) {
            d.has_emissive = true;
            d.emissive[0] = d.emissive[1] = d.emissive[2] = 1;
        }
        d.emissive_texture = texture_ref(&mt->tex[VT_TEX_KE], etex, uses_transform);
    }
    if (alpha < 1.0f)
        d.alpha_mode = "BLEND";
    /* OBJ says nothing about back faces, and exporters' winding is often inconsistent: a
     * material is double-sided unless it is opaque and all its triangles are in closed,
     * outward-wound nodes, whose back faces can never show (see vt_node_closed in closed.c);
     * culling them halves what a renderer rasterises. */
    bool one_sided = false;
    for (uint32_t k = 0; alpha >= 1.0f && k < m->prim_count; k++) { /* see-through: both sides */
        const struct vt_primitive *p = &m->prims[k];
        if (p->material != i || p->mode != 4)
            continue;
        one_sided = p->closed;
        if (!one_sided)
            break;
    }
    d.sides = one_sided ? VT_GLTF_SIDES_ONE : VT_GLTF_SIDES_TWO;
    d.extras = mtl_extras(mt);
    /* The renderers' specular terms, resolved once (vitrine/shading.h). */
    int index = vt_gltf_add_material(doc, &d);
    vt_shading_add(vt_gltf_element(doc, VT_GLTF_MATERIALS, index));
    return index;
}

static const char *const warning_codes[VT_WARN_CODE_COUNT] = {
    "unknown_statement",
    "unsupported_statement",
    "degenerate_face",
    "missing_file",
    "unknown_material",
    "material",
    "texture",
    "reference",
    "syntax",
    "index",
    "triangulation",
};

/* One node's primitives, each run of each (16-bit index windows, strips: pack_indices and
 * vt_strip_triangles in indices.c) a glTF primitive of one mesh; the mesh's index. */
static int add_node_mesh(struct vt_gltf_doc *doc, const struct vt_model *m,
                         const struct layout_plan *p, const struct vt_node *nd)
{
    int mesh = vt_gltf_add_mesh(doc, nd->name ? nd->name : "");
    for (uint32_t k = 0; k < nd->primitive_count; k++) {
        uint32_t pi = nd->first_primitive + k;
        const struct vt_primitive *pr = &m->prims[pi];
        uint32_t stride = pr->layout.stride;
        int vview = vt_gltf_add_view(doc, 0, p->vert_off[pi], pr->vertex_count * stride, stride,
                                     VT_GLTF_ARRAY_BUFFER);
        int iview = vt_gltf_add_view(doc, 0, p->idx_off[pi], pr->index_count * pr->index_size, 0,
                                     VT_GLTF_ELEMENT_ARRAY_BUFFER);
        for (uint32_t w = 0; w < vt_prim_runs(pr); w++) {
            const struct vt_window win = vt_prim_run(pr, w);
            uint64_t voff = (uint64_t)win.first_vertex * stride;
            double mn[3] = {win.min[0], win.min[1], win.min[2]};
            double mx[3] = {win.max[0], win.max[1], win.max[2]};
            struct vt_gltf_attribute attrs[4];
            size_t na = 0;
            attrs[na++] = (struct vt_gltf_attribute){
                "POSITION", vt_gltf_add_accessor(doc, &(struct vt_gltf_accessor_desc){
                                                          .view = vview,
                                                          .offset = voff,
                                                          .component_type = VT_GLTF_FLOAT,
                                                          .count = win.vertex_count,
                                                          .type = "VEC3",
                                                          .min = mn,
                                                          .max = mx,
                                                      })};
            const struct {
                const char *name;
                int32_t off;
                const char *type;
            } more[] = {
                {"NORMAL", pr->layout.normal_offset, "VEC3"},
                {"TEXCOORD_0", pr->layout.texcoord_offset, "VEC2"},
                {"COLOR_0", pr->layout.color_offset, "VEC3"},
            };
            for (size_t q = 0; q < VT_ARRAY_LEN(more); q++) {
                if (more[q].off >= 0)
                    attrs[na++] = (struct vt_gltf_attribute){
                        more[q].name,
                        vt_gltf_add_accessor(doc, &(struct vt_gltf_accessor_desc){
                                                      .view = vview,
                                                      .offset = voff + (uint64_t)more[q].off,
                                                      .component_type = VT_GLTF_FLOAT,
                                                      .count = win.vertex_count,
                                                      .type = more[q].type,
                                                  })};
            }
            int indices = vt_gltf_add_accessor(
                doc, &(struct vt_gltf_accessor_desc){
                         .view = iview,
                         .offset = win.first_index * pr->index_size,
                         .component_type =
                             pr->index_size == 2 ? VT_GLTF_UNSIGNED_SHORT : VT_GLTF_UNSIGNED_INT,
                         .count = win.index_count,
                         .type = "SCALAR",
                     });
            vt_gltf_add_primitive(doc, mesh,
                                  &(struct vt_gltf_primitive_desc){
                                      .attributes = attrs,
                                      .attribute_count = na,
                                      .has_indices = true,
                                      .indices = indices,
                                      .has_material = true,
                                      .material = (int)p->mat_index[pr->material],
                                      .mode = (int)win.mode,
                                  });
        }
    }
    return mesh;
}

/* Repeat and clamp samplers (only those in use), the images (in the buffer for a .glb) and
 * one texture per image. */
static void add_textures(struct vt_gltf_doc *doc, const struct vt_model *m,
                         const struct layout_plan *p, bool glb)
{
    int sampler_of[2] = {-1, -1}; /* repeat, clamp */
    for (uint32_t t = 0; t < m->texture_count; t++)
        sampler_of[m->textures[t].clamp] = 0;
    for (int clamp = 0; clamp < 2; clamp++) {
        if (sampler_of[clamp] < 0)
            continue;
        int wrap = clamp ? 33071 : 10497; /* CLAMP_TO_EDGE, REPEAT */
        /* LINEAR, LINEAR_MIPMAP_LINEAR */
        sampler_of[clamp] = vt_gltf_add_sampler(doc, 9729, 9987, wrap, wrap);
    }
    for (uint32_t t = 0; t < m->texture_count; t++) {
        const struct vt_texture *tx = &m->textures[t];
        int view = glb ? vt_gltf_add_view(doc, 0, p->img_off[t], p->img_len[t], 0, 0) : -1;
        int img = vt_gltf_add_image(doc, tx->name ? tx->name : "", view,
                                    tx->out_name ? tx->out_name : "", tx->mime ? tx->mime : "");
        vt_gltf_add_texture(doc, sampler_of[tx->clamp], img);
    }
}

static struct vt_gltf_doc *build_manifest(const struct vt_model *m, const struct layout_plan *p,
                                          bool glb, const char *bin_uri)
{
    struct vt_gltf_doc *doc = vt_gltf_doc_create("Vitrine " VT_VERSION_STRING);
    if (!doc)
        return NULL;
    cJSON *asset = cJSON_GetObjectItemCaseSensitive(vt_gltf_doc_root(doc), "asset");

    /* What the viewer and the API need without reading the buffers. */
    const struct vt_model_stats *s = &m->stats;
    cJSON *extras = cJSON_AddObjectToObject(asset, "extras");
    cJSON *vx = cJSON_AddObjectToObject(extras, "vitrine");
    add_str(vx, "source", m->source_name ? m->source_name : "");
    cJSON *bbox = cJSON_AddObjectToObject(vx, "bbox");
    cJSON_AddItemToObject(bbox, "min", num_array(s->bbox_min, 3));
    cJSON_AddItemToObject(bbox, "max", num_array(s->bbox_max, 3));
    cJSON *counts = cJSON_AddObjectToObject(vx, "counts");
    cJSON_AddNumberToObject(counts, "vertices", (double)s->vertices);
    cJSON_AddNumberToObject(counts, "triangles", (double)s->triangles);
    cJSON_AddNumberToObject(counts, "lines", (double)s->lines);
    cJSON_AddNumberToObject(counts, "points", (double)s->points);
    cJSON_AddNumberToObject(counts, "materials", s->materials);
    cJSON_AddNumberToObject(counts, "textures", s->textures);
    cJSON_AddNumberToObject(counts, "nodes", s->nodes);
    cJSON_AddNumberToObject(counts, "primitives", s->primitives);
    cJSON_AddNumberToObject(counts, "faces", (double)s->faces);
    cJSON_AddNumberToObject(counts, "degenerate_faces", (double)s->degenerate_faces);
    cJSON_AddNumberToObject(counts, "obj_positions", (double)s->positions);
    cJSON_AddNumberToObject(counts, "obj_texcoords", (double)s->texcoords);
    cJSON_AddNumberToObject(counts, "obj_normals", (double)s->normals);
    cJSON *warns = cJSON_AddArrayToObject(vx, "warnings");
    for (size_t i = 0; i < m->warnings.count; i++) {
        const struct vt_warning *w = &m->warnings.items[i];
        cJSON *o = cJSON_CreateObject();
        add_str(o, "code", warning_codes[w->code]);
        add_str(o, "file", w->file);
        if (w->line)
            cJSON_AddNumberToObject(o, "line", w->line);
        if (w->column)
            cJSON_AddNumberToObject(o, "column", w->column);
        add_str(o, "message", w->message);
        cJSON_AddItemToArray(warns, o);
    }
    cJSON_AddNumberToObject(vx, "warnings_total", (double)m->warnings.total);

    int scene = vt_gltf_add_scene(doc, NULL);
    for (uint32_t n = 0; n < m->node_count; n++) {
        const struct vt_node *nd = &m->nodes[n];
        struct vt_gltf_node_desc node = {.name = nd->name ? nd->name : ""};
        if (nd->primitive_count) {
            node.has_mesh = true;
            node.mesh = add_node_mesh(doc, m, p, nd);
        }
        vt_gltf_add_root(doc, scene, vt_gltf_add_node(doc, &node));
    }
    bool uses_transform = false;
    for (uint32_t i = 0; i < m->material_count; i++) {
        if (p->mat_index[i] != UINT32_MAX)
            add_material(doc, m, i, &uses_transform);
    }
    add_textures(doc, m, p, glb);
    if (uses_transform)
        vt_gltf_use_extension(doc, "KHR_texture_transform", false);
    vt_gltf_add_buffer(doc, glb ? NULL : bin_uri, p->total);
    return doc;
}

/* ---- writing ---- */

struct out_file {
    int fd;
    char *tmp, *final;
    struct vt_error *err;
    bool failed;
};

static bool out_open(struct out_file *o, const char *dir, const char *name, struct vt_error *err)
{
    memset(o, 0, sizeof *o);
    o->fd = -1;
    o->err = err;
    size_t n = strlen(dir) + strlen(name) + 32;
    o->final = malloc(n);
    o->tmp = malloc(n);
    if (!o->final || !o->tmp) {
        vt_fail_nomem(err);
        return false;
    }
    snprintf(o->final, n, "%s/%s", dir, name);
    snprintf(o->tmp, n, "%s/.%s.XXXXXX", dir, name);
    o->fd = mkstemp(o->tmp);
    if (o->fd < 0) {
        vt_fail(err, VT_ERR_IO, o->final, 0, 0, "cannot create: %s", strerror(errno));
        return false;
    }
    fchmod(o->fd, 0644);
    return true;
}

static bool out_write(struct out_file *o, const void *data, size_t n)
{
    const char *p = data;
    while (n && !o->failed) {
        ssize_t w = write(o->fd, p, n);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            vt_fail(o->err, VT_ERR_IO, o->final, 0, 0, "write failed: %s", strerror(errno));
            o->failed = true;
            break;
        }
        p += w;
        n -= (size_t)w;
    }
    return !o->failed;
}

static bool out_pad(struct out_file *o, uint64_t len, char c)
{
    static const char spaces[4] = {' ', ' ', ' ', ' '}, zeros[4] = {0, 0, 0, 0};
    uint64_t pad = align4(len) - len;
    return out_write(o, c == ' ' ? spaces : zeros, (size_t)pad);
}

static bool out_commit(struct out_file *o)
{
    bool ok = !o->failed && o->fd >= 0;
    if (o->fd >= 0 && close(o->fd) != 0 && ok) {
        vt_fail(o->err, VT_ERR_IO, o->final, 0, 0, "write failed: %s", strerror(errno));
        ok = false;
    }
    o->fd = -1;
    if (ok && rename(o->tmp, o->final) != 0) {
        vt_fail(o->err, VT_ERR_IO, o->final, 0, 0, "cannot rename into place: %s", strerror(errno));
        ok = false;
    }
    if (!ok && o->tmp)
        unlink(o->tmp);
    free(o->tmp);
    free(o->final);
    o->tmp = o->final = NULL;
    return ok;
}

static void out_abort(struct out_file *o)
{
    if (o->fd >= 0)
        close(o->fd);
    if (o->tmp)
        unlink(o->tmp);
    free(o->tmp);
    free(o->final);
    o->tmp = o->final = NULL;
    o->fd = -1;
}

/* Commits the file when ok, else removes what was written; true when it is in place. */
static bool out_finish(struct out_file *o, bool ok)
{
    if (!ok)
        out_abort(o);
    return ok && out_commit(o);
}

/* dir/name holding the n bytes at data, in place whole or not at all. */
static bool out_whole(const char *dir, const char *name, const void *data, size_t n,
                      struct vt_error *err)
{
    struct out_file o;
    return out_finish(&o, out_open(&o, dir, name, err) && out_write(&o, data, n));
}

/* Writes the buffer in the order plan() laid it out: each primitive's vertices then indices,
 * each padded to 4 bytes, then (GLB) the images. */
static bool write_buffers(const struct vt_model *m, struct out_file *o, const uint8_t **imgs,
                          const size_t *img_sizes)
{
    for (uint32_t i = 0; i < m->prim_count; i++) {
        const struct vt_primitive *pr = &m->prims[i];
        uint64_t vl = pr->vertex_count * pr->layout.stride;
        if (!out_write(o, pr->vbuf.data, vl) || !out_pad(o, vl, 0))
            return false;
        uint64_t il = pr->index_count * pr->index_size;
        if (!out_write(o, pr->ibuf.data, il) || !out_pad(o, il, 0))
            return false;
    }
    for (uint32_t t = 0; imgs && t < m->texture_count; t++) {
        if (!out_write(o, imgs[t], img_sizes[t]) || !out_pad(o, img_sizes[t], 0))
            return false;
    }
    return true;
}

static bool ensure_dir(const char *dir, struct vt_error *err)
{
    if (mkdir(dir, 0755) == 0 || errno == EEXIST)
        return true;
    vt_fail(err, VT_ERR_IO, dir, 0, 0, "cannot create directory: %s", strerror(errno));
    return false;
}

/* The manifest as a cJSON tree (what model.gltf holds), for the readers below. */
static struct vt_gltf_doc *manifest_tree(const struct vt_model *model, struct vt_error *err)
{
    if (!model) {
        vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "no model");
        return NULL;
    }
    struct layout_plan p;
    struct vt_gltf_doc *doc =
        plan(model, false, NULL, &p) ? build_manifest(model, &p, false, "model.bin") : NULL;
    plan_free(&p);
    if (!doc)
        vt_fail_nomem(err);
    return doc;
}

char *vt_gltf_manifest(const struct vt_model *model, struct vt_error *err)
{
    struct vt_gltf_doc *doc = manifest_tree(model, err);
    char *s = doc ? vt_gltf_doc_print(doc, NULL, err) : NULL;
    vt_gltf_doc_destroy(doc);
    return s;
}

char *vt_model_summary(const struct vt_model *model, struct vt_error *err)
{
    struct vt_gltf_doc *doc = manifest_tree(model, err);
    if (!doc)
        return NULL;
    cJSON *root = vt_gltf_doc_root(doc);
    cJSON *vx = cJSON_DetachItemFromObject(cJSON_GetObjectItem(root, "asset"), "extras");
    cJSON *summary = cJSON_DetachItemFromObject(vx, "vitrine");
    cJSON_Delete(vx);
    /* Names from the manifest: the materials in use, the images written (UTF-8 there). */
    cJSON *mats = summary ? cJSON_AddArrayToObject(summary, "materials") : NULL;
    cJSON *texs = summary ? cJSON_AddArrayToObject(summary, "textures") : NULL;
    cJSON *it;
    cJSON_ArrayForEach(it, cJSON_GetObjectItem(root, "materials")) {
        cJSON *n = cJSON_GetObjectItem(it, "name");
        cJSON_AddItemToArray(mats, cJSON_CreateString(cJSON_GetStringValue(n)));
    }
    cJSON *images = cJSON_GetObjectItem(root, "images");
    cJSON *files =
        summary && cJSON_GetArraySize(images) ? cJSON_AddArrayToObject(summary, "files") : NULL;
    cJSON_ArrayForEach(it, images) {
        cJSON *n = cJSON_GetObjectItem(it, "name"), *u = cJSON_GetObjectItem(it, "uri");
        cJSON_AddItemToArray(texs, cJSON_CreateString(cJSON_GetStringValue(n)));
        cJSON_AddItemToArray(files, cJSON_CreateString(cJSON_GetStringValue(u)));
    }
    char *s = summary && mats && texs ? cJSON_Print(summary) : NULL;
    cJSON_Delete(summary);
    vt_gltf_doc_destroy(doc);
    if (!s)
        vt_fail_nomem(err);
    return s;
}

enum vt_status vt_gltf_write(const struct vt_model *m, const char *dir, enum vt_gltf_layout layout,
                             struct vt_error *err)
{
    if (!m || !dir)
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "missing argument");
    if (!ensure_dir(dir, err))
        return VT_ERR_IO;
    bool glb = layout == VT_GLTF_BINARY;
    enum vt_status st = VT_OK;
    const uint8_t **imgs = calloc(m->texture_count + 1, sizeof *imgs);
    size_t *img_sizes = calloc(m->texture_count + 1, sizeof *img_sizes);
    struct layout_plan p;
    memset(&p, 0, sizeof p);
    struct vt_gltf_doc *doc = NULL;
    char *json = NULL;
    if (!imgs || !img_sizes) {
        st = vt_fail_nomem(err);
        goto done;
    }
    /* Texture bytes: as libvitrine encoded them when it read them (never the input's file). */
    for (uint32_t t = 0; t < m->texture_count; t++) {
        imgs[t] = m->textures[t].image;
        img_sizes[t] = m->textures[t].image_size;
    }
    if (!plan(m, glb, img_sizes, &p)) {
        st = vt_fail_nomem(err);
        goto done;
    }
    doc = build_manifest(m, &p, glb, "model.bin");
    json = doc ? vt_gltf_doc_print(doc, NULL, NULL) : NULL;
    if (!json) {
        st = vt_fail_nomem(err);
        goto done;
    }
    struct out_file o;
    if (glb) {
        uint64_t jl = strlen(json);
        uint64_t total = 12 + 8 + align4(jl) + 8 + p.total;
        if (total > UINT32_MAX) {
            st = vt_fail(err, VT_ERR_LIMIT, "model.glb", 0, 0,
                         "a .glb cannot hold more than 4 GiB; write .gltf + .bin instead");
            goto done;
        }
        uint32_t hdr[5] = {0x46546C67u, 2, (uint32_t)total, (uint32_t)align4(jl), 0x4E4F534Au};
        uint32_t bhdr[2] = {(uint32_t)p.total, 0x004E4942u};
        bool ok = out_open(&o, dir, "model.glb", err) && out_write(&o, hdr, sizeof hdr) &&
                  out_write(&o, json, jl) && out_pad(&o, jl, ' ') &&
                  out_write(&o, bhdr, sizeof bhdr) && write_buffers(m, &o, imgs, img_sizes);
        if (!out_finish(&o, ok))
            st = VT_ERR_IO;
    } else {
        bool ok =
            out_finish(&o, out_open(&o, dir, "model.bin", err) && write_buffers(m, &o, NULL, NULL));
        for (uint32_t t = 0; ok && t < m->texture_count; t++) {
            if (!m->textures[t].shares) /* else written once, for the texture it shares with */
                ok = out_whole(dir, m->textures[t].out_name, imgs[t], img_sizes[t], err);
        }
        /* The manifest last: once it is there, everything it names is too. */
        if (!ok || !out_whole(dir, "model.gltf", json, strlen(json), err))
            st = VT_ERR_IO;
    }
done:
    free(imgs);
    free(img_sizes);
    plan_free(&p);
    vt_gltf_doc_destroy(doc);
    free(json);
    return st;
}
