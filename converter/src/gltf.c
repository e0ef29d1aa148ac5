/* glTF 2.0 output: the manifest through cJSON, one binary buffer, textures beside it (or all
 * of it in one .glb). Files are written under temporary names and renamed into place. */
#include "internal.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define GL_FLOAT          5126
#define GL_UNSIGNED_SHORT 5123
#define GL_UNSIGNED_INT   5125
#define GL_ARRAY_BUFFER   34962
#define GL_ELEMENT_ARRAY  34963

struct layout_plan {
    uint64_t *vert_off, *idx_off; /* per primitive, in the binary buffer */
    uint64_t *img_off, *img_len;  /* per texture (GLB only) */
    uint64_t total;
    uint32_t *mat_index; /* model material -> glTF material, UINT32_MAX unused */
    uint32_t mat_count;
};

/* glTF is UTF-8; names from OBJ and MTL files may not be. */
static void add_str(cJSON *obj, const char *key, const char *value)
{
    char *u = vt_utf8_dup(value ? value : "");
    cJSON_AddStringToObject(obj, key, u ? u : "");
    free(u);
}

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

/* cJSON arrays are lists: their size is counted, not stored. Keep our own counts. */
struct counts {
    int views, accessors, meshes;
};

static int add_view(cJSON *views, struct counts *n, uint64_t off, uint64_t len, uint32_t stride,
                    int target)
{
    cJSON *v = cJSON_CreateObject();
    cJSON_AddNumberToObject(v, "buffer", 0);
    if (off)
        cJSON_AddNumberToObject(v, "byteOffset", (double)off);
    cJSON_AddNumberToObject(v, "byteLength", (double)len);
    if (stride)
        cJSON_AddNumberToObject(v, "byteStride", stride);
    if (target)
        cJSON_AddNumberToObject(v, "target", target);
    cJSON_AddItemToArray(views, v);
    return n->views++;
}

static int add_accessor(cJSON *accs, struct counts *n, int view, uint64_t off, int ctype,
                        uint64_t count, const char *type, cJSON **item)
{
    cJSON *a = cJSON_CreateObject();
    cJSON_AddNumberToObject(a, "bufferView", view);
    if (off)
        cJSON_AddNumberToObject(a, "byteOffset", (double)off);
    cJSON_AddNumberToObject(a, "componentType", ctype);
    cJSON_AddNumberToObject(a, "count", (double)count);
    add_str(a, "type", type);
    cJSON_AddItemToArray(accs, a);
    if (item)
        *item = a;
    return n->accessors++;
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

static cJSON *texture_info(const struct vt_texref *ref, uint32_t tex, bool *uses_transform)
{
    cJSON *ti = cJSON_CreateObject();
    cJSON_AddNumberToObject(ti, "index", tex);
    if (ref->has_scale || ref->has_offset) {
        /* OBJ's uv' = uv * s + o, with v flipped for glTF. */
        float scale[2] = {ref->scale[0], ref->scale[1]};
        float offset[2] = {ref->offset[0], 1.0f - ref->scale[1] - ref->offset[1]};
        cJSON *tt = cJSON_CreateObject();
        cJSON_AddItemToObject(tt, "offset", num_array(offset, 2));
        cJSON_AddItemToObject(tt, "scale", num_array(scale, 2));
        cJSON *ext = cJSON_CreateObject();
        cJSON_AddItemToObject(ext, "KHR_texture_transform", tt);
        cJSON_AddItemToObject(ti, "extensions", ext);
        *uses_transform = true;
    }
    return ti;
}

static cJSON *material_json(const struct vt_model *m, uint32_t i, bool *uses_transform)
{
    const struct vt_material *mt = &m->materials[i];
    cJSON *j = cJSON_CreateObject();
    add_str(j, "name", mt->name);
    cJSON *pbr = cJSON_CreateObject();
    uint32_t kd_tex = m->material_texture[VT_TEX_KD][i];
    float base[4];
    if (mt->has_kd) {
        base[0] = clamp01(mt->kd[0]);
        base[1] = clamp01(mt->kd[1]);
        base[2] = clamp01(mt->kd[2]);
    } else {
        float d = kd_tex != UINT32_MAX ? 1.0f : 0.8f;
        base[0] = base[1] = base[2] = d;
    }
    float alpha = mt->has_d ? clamp01(mt->d) : 1.0f;
    base[3] = alpha;
    cJSON_AddItemToObject(pbr, "baseColorFactor", num_array(base, 4));
    if (kd_tex != UINT32_MAX)
        cJSON_AddItemToObject(pbr, "baseColorTexture",
                              texture_info(&mt->tex[VT_TEX_KD], kd_tex, uses_transform));
    cJSON_AddNumberToObject(pbr, "metallicFactor", mt->has_pm ? clamp01(mt->pm) : 0.0);
    double rough = 1.0;
    if (mt->has_pr)
        rough = clamp01(mt->pr);
    else if (mt->has_ns && mt->ns >= 0)
        rough = sqrt(2.0 / (mt->ns + 2.0)); /* Blinn-Phong exponent to GGX roughness */
    cJSON_AddNumberToObject(pbr, "roughnessFactor", rough);
    cJSON_AddItemToObject(j, "pbrMetallicRoughness", pbr);

    uint32_t ntex = m->material_texture[VT_TEX_NORM][i];
    const struct vt_texref *nref = &mt->tex[VT_TEX_NORM];
    if (ntex == UINT32_MAX) {
        ntex = m->material_texture[VT_TEX_BUMP][i];
        nref = &mt->tex[VT_TEX_BUMP];
    }
    if (ntex != UINT32_MAX) {
        cJSON *ti = texture_info(nref, ntex, uses_transform);
        if (nref->has_bm)
            cJSON_AddNumberToObject(ti, "scale", nref->bump_multiplier);
        cJSON_AddItemToObject(j, "normalTexture", ti);
    }
    if (mt->has_ke && (mt->ke[0] > 0 || mt->ke[1] > 0 || mt->ke[2] > 0)) {
        float e[3] = {clamp01(mt->ke[0]), clamp01(mt->ke[1]), clamp01(mt->ke[2])};
        cJSON_AddItemToObject(j, "emissiveFactor", num_array(e, 3));
    }
    uint32_t etex = m->material_texture[VT_TEX_KE][i];
    if (etex != UINT32_MAX) {
        if (!mt->has_ke) {
            float e[3] = {1, 1, 1};
            cJSON_AddItemToObject(j, "emissiveFactor", num_array(e, 3));
        }
        cJSON_AddItemToObject(j, "emissiveTexture",
                              texture_info(&mt->tex[VT_TEX_KE], etex, uses_transform));
    }
    if (alpha < 1.0f)
        add_str(j, "alphaMode", "BLEND");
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
    cJSON_AddBoolToObject(j, "doubleSided", !one_sided);
    cJSON_AddItemToObject(j, "extras", mtl_extras(mt));
    return j;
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

static cJSON *build_manifest(const struct vt_model *m, const struct layout_plan *p, bool glb,
                             const char *bin_uri)
{
    cJSON *root = cJSON_CreateObject();
    cJSON *asset = cJSON_AddObjectToObject(root, "asset");
    add_str(asset, "version", "2.0");
    add_str(asset, "generator", "Vitrine " VT_VERSION_STRING);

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

    cJSON_AddNumberToObject(root, "scene", 0);
    cJSON *scenes = cJSON_AddArrayToObject(root, "scenes");
    cJSON *scene = cJSON_CreateObject();
    cJSON_AddItemToArray(scenes, scene);
    cJSON *scene_nodes = cJSON_AddArrayToObject(scene, "nodes");
    cJSON *nodes = cJSON_AddArrayToObject(root, "nodes");
    cJSON *meshes = cJSON_AddArrayToObject(root, "meshes");
    cJSON *accs = cJSON_AddArrayToObject(root, "accessors");
    cJSON *views = cJSON_AddArrayToObject(root, "bufferViews");
    struct counts cnt = {0, 0, 0};

    for (uint32_t n = 0; n < m->node_count; n++) {
        const struct vt_node *nd = &m->nodes[n];
        cJSON *node = cJSON_CreateObject();
        add_str(node, "name", nd->name);
        if (nd->primitive_count) {
            cJSON *mesh = cJSON_CreateObject();
            add_str(mesh, "name", nd->name);
            cJSON *prims = cJSON_AddArrayToObject(mesh, "primitives");
            for (uint32_t k = 0; k < nd->primitive_count; k++) {
                uint32_t pi = nd->first_primitive + k;
                const struct vt_primitive *pr = &m->prims[pi];
                int vview =
                    add_view(views, &cnt, p->vert_off[pi], pr->vertex_count * pr->layout.stride,
                             pr->layout.stride, GL_ARRAY_BUFFER);
                int iview = add_view(views, &cnt, p->idx_off[pi], pr->index_count * pr->index_size,
                                     0, GL_ELEMENT_ARRAY);
                /* One glTF primitive per run: 16-bit index windows, strips (pack_indices and
                 * vt_strip_triangles in indices.c). */
                for (uint32_t w = 0; w < vt_prim_runs(pr); w++) {
                    const struct vt_window run = vt_prim_run(pr, w), *win = &run;
                    uint64_t voff = (uint64_t)win->first_vertex * pr->layout.stride;
                    cJSON *prim = cJSON_CreateObject();
                    cJSON *attrs = cJSON_AddObjectToObject(prim, "attributes");
                    cJSON *pacc = NULL;
                    int pa = add_accessor(accs, &cnt, vview, voff, GL_FLOAT, win->vertex_count,
                                          "VEC3", &pacc);
                    cJSON_AddItemToObject(pacc, "min", num_array(win->min, 3));
                    cJSON_AddItemToObject(pacc, "max", num_array(win->max, 3));
                    cJSON_AddNumberToObject(attrs, "POSITION", pa);
                    struct {
                        const char *name;
                        int32_t off;
                        const char *type;
                    } attr[] = {
                        {"NORMAL", pr->layout.normal_offset, "VEC3"},
                        {"TEXCOORD_0", pr->layout.texcoord_offset, "VEC2"},
                        {"COLOR_0", pr->layout.color_offset, "VEC3"},
                    };
                    for (size_t q = 0; q < VT_ARRAY_LEN(attr); q++) {
                        if (attr[q].off >= 0)
                            cJSON_AddNumberToObject(
                                attrs, attr[q].name,
                                add_accessor(accs, &cnt, vview, voff + (uint64_t)attr[q].off,
                                             GL_FLOAT, win->vertex_count, attr[q].type, NULL));
                    }
                    cJSON_AddNumberToObject(
                        prim, "indices",
                        add_accessor(accs, &cnt, iview, win->first_index * pr->index_size,
                                     pr->index_size == 2 ? GL_UNSIGNED_SHORT : GL_UNSIGNED_INT,
                                     win->index_count, "SCALAR", NULL));
                    cJSON_AddNumberToObject(prim, "material", p->mat_index[pr->material]);
                    cJSON_AddNumberToObject(prim, "mode", win->mode);
                    cJSON_AddItemToArray(prims, prim);
                }
            }
            cJSON_AddNumberToObject(node, "mesh", cnt.meshes++);
            cJSON_AddItemToArray(meshes, mesh);
        }
        cJSON_AddItemToArray(scene_nodes, cJSON_CreateNumber(n));
        cJSON_AddItemToArray(nodes, node);
    }

    bool uses_transform = false;
    cJSON *mats = cJSON_AddArrayToObject(root, "materials");
    for (uint32_t i = 0; i < m->material_count; i++) {
        if (p->mat_index[i] != UINT32_MAX)
            cJSON_AddItemToArray(mats, material_json(m, i, &uses_transform));
    }
    if (m->texture_count) {
        cJSON *samplers = cJSON_AddArrayToObject(root, "samplers");
        int sampler_of[2] = {-1, -1}; /* repeat, clamp: only those in use */
        for (uint32_t t = 0; t < m->texture_count; t++)
            sampler_of[m->textures[t].clamp] = 0;
        for (int clamp = 0; clamp < 2; clamp++) {
            if (sampler_of[clamp] < 0)
                continue;
            sampler_of[clamp] = clamp && sampler_of[0] >= 0 ? 1 : 0;
            cJSON *sm = cJSON_CreateObject();
            cJSON_AddNumberToObject(sm, "magFilter", 9729); /* LINEAR */
            cJSON_AddNumberToObject(sm, "minFilter", 9987); /* LINEAR_MIPMAP_LINEAR */
            cJSON_AddNumberToObject(sm, "wrapS", clamp ? 33071 : 10497);
            cJSON_AddNumberToObject(sm, "wrapT", clamp ? 33071 : 10497);
            cJSON_AddItemToArray(samplers, sm);
        }
        cJSON *images = cJSON_AddArrayToObject(root, "images");
        cJSON *textures = cJSON_AddArrayToObject(root, "textures");
        for (uint32_t t = 0; t < m->texture_count; t++) {
            const struct vt_texture *tx = &m->textures[t];
            cJSON *img = cJSON_CreateObject();
            add_str(img, "name", tx->name);
            if (glb) {
                cJSON_AddNumberToObject(img, "bufferView",
                                        add_view(views, &cnt, p->img_off[t], p->img_len[t], 0, 0));
                add_str(img, "mimeType", tx->mime);
            } else {
                add_str(img, "uri", tx->out_name);
                add_str(img, "mimeType", tx->mime);
            }
            cJSON_AddItemToArray(images, img);
            cJSON *tex = cJSON_CreateObject();
            cJSON_AddNumberToObject(tex, "sampler", sampler_of[tx->clamp]);
            cJSON_AddNumberToObject(tex, "source", t);
            cJSON_AddItemToArray(textures, tex);
        }
    }
    if (uses_transform) {
        cJSON *used = cJSON_AddArrayToObject(root, "extensionsUsed");
        cJSON_AddItemToArray(used, cJSON_CreateString("KHR_texture_transform"));
    }
    cJSON *buffers = cJSON_AddArrayToObject(root, "buffers");
    cJSON *buf = cJSON_CreateObject();
    cJSON_AddNumberToObject(buf, "byteLength", (double)p->total);
    if (!glb)
        add_str(buf, "uri", bin_uri);
    cJSON_AddItemToArray(buffers, buf);
    return root;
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
static cJSON *manifest_tree(const struct vt_model *model, struct vt_error *err)
{
    if (!model) {
        vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "no model");
        return NULL;
    }
    struct layout_plan p;
    cJSON *root =
        plan(model, false, NULL, &p) ? build_manifest(model, &p, false, "model.bin") : NULL;
    plan_free(&p);
    if (!root)
        vt_fail_nomem(err);
    return root;
}

char *vt_gltf_manifest(const struct vt_model *model, struct vt_error *err)
{
    cJSON *root = manifest_tree(model, err);
    if (!root)
        return NULL;
    char *s = cJSON_PrintUnformatted(root);
    cJSON_Delete(root);
    if (!s)
        vt_fail_nomem(err);
    return s;
}

char *vt_model_summary(const struct vt_model *model, struct vt_error *err)
{
    cJSON *root = manifest_tree(model, err);
    if (!root)
        return NULL;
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
    cJSON_Delete(root);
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
    cJSON *root = NULL;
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
    root = build_manifest(m, &p, glb, "model.bin");
    json = root ? cJSON_PrintUnformatted(root) : NULL;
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
        if (!out_open(&o, dir, "model.glb", err)) {
            out_abort(&o);
            st = VT_ERR_IO;
            goto done;
        }
        uint32_t hdr[5] = {0x46546C67u, 2, (uint32_t)total, (uint32_t)align4(jl), 0x4E4F534Au};
        uint32_t bhdr[2] = {(uint32_t)p.total, 0x004E4942u};
        bool ok = out_write(&o, hdr, sizeof hdr) && out_write(&o, json, jl) &&
                  out_pad(&o, jl, ' ') && out_write(&o, bhdr, sizeof bhdr) &&
                  write_buffers(m, &o, imgs, img_sizes);
        if (!ok || !out_commit(&o)) {
            if (!ok)
                out_abort(&o);
            st = VT_ERR_IO;
            goto done;
        }
    } else {
        if (!out_open(&o, dir, "model.bin", err)) {
            out_abort(&o);
            st = VT_ERR_IO;
            goto done;
        }
        if (!write_buffers(m, &o, NULL, NULL)) {
            out_abort(&o);
            st = VT_ERR_IO;
            goto done;
        }
        if (!out_commit(&o)) {
            st = VT_ERR_IO;
            goto done;
        }
        for (uint32_t t = 0; t < m->texture_count; t++) {
            if (m->textures[t].shares)
                continue; /* written once, for the texture it shares the file with */
            if (!out_open(&o, dir, m->textures[t].out_name, err) ||
                !out_write(&o, imgs[t], img_sizes[t])) {
                out_abort(&o);
                st = VT_ERR_IO;
                goto done;
            }
            if (!out_commit(&o)) {
                st = VT_ERR_IO;
                goto done;
            }
        }
        /* The manifest last: once it is there, everything it names is too. */
        if (!out_open(&o, dir, "model.gltf", err) || !out_write(&o, json, strlen(json))) {
            out_abort(&o);
            st = VT_ERR_IO;
            goto done;
        }
        if (!out_commit(&o)) {
            st = VT_ERR_IO;
            goto done;
        }
    }
done:
    free(imgs);
    free(img_sizes);
    plan_free(&p);
    cJSON_Delete(root);
    free(json);
    return st;
}
