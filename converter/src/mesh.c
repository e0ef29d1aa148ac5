/* From parsed OBJ to GPU-ready primitives: the driver.
 *
 * One primitive per (node, material, kind). This file sorts the segments into primitives,
 * runs the steps in order and owns their shared state (struct vt_build, mesh.h): positions
 * folded and vertices merged (dedup.c), normals computed where the file has none
 * (normals.c), and per node, once its primitives are built, whether it is closed (closed.c)
 * and its indices packed (indices.c). */
#include "mesh.h"

#include <stdlib.h>
#include <string.h>

bool vt_poly_grow(struct vt_poly_scratch *ps, size_t n)
{
    if (n <= ps->cap)
        return true;
    size_t cap = ps->cap ? ps->cap : 64;
    while (cap < n)
        cap *= 2;
    uint32_t *i = realloc(ps->idx, cap * sizeof *i);
    if (i)
        ps->idx = i;
    uint32_t *v = realloc(ps->vid, cap * sizeof *v);
    if (v)
        ps->vid = v;
    uint32_t *t = realloc(ps->tris, cap * 3 * sizeof *t);
    if (t)
        ps->tris = t;
    if (!i || !v || !t)
        return false;
    ps->cap = cap;
    return true;
}

void vt_poly_destroy(struct vt_poly_scratch *ps)
{
    free(ps->idx);
    free(ps->vid);
    free(ps->tris);
    memset(ps, 0, sizeof *ps);
}

static int key_cmp(const void *pa, const void *pb)
{
    const struct vt_prim_key *a = pa, *b = pb;
    if (a->node != b->node)
        return a->node < b->node ? -1 : 1;
    if (a->material != b->material)
        return a->material < b->material ? -1 : 1;
    if (a->kind != b->kind)
        return a->kind < b->kind ? -1 : 1;
    return a->seg < b->seg ? -1 : a->seg > b->seg;
}

static bool same_primitive(const struct vt_prim_key *a, const struct vt_prim_key *b)
{
    return a->node == b->node && a->material == b->material && a->kind == b->kind;
}

/* Where each segment's faces and each chunk's corners start in the file's numbering; how many
 * faces there are, whether a corner needs a computed normal, and how many corners in all. */
static enum vt_status number_elements(struct vt_build *b, uint64_t *faces, bool *need_normals,
                                      struct vt_error *err)
{
    const struct vt_obj *obj = b->obj;
    b->seg_face_base = malloc((obj->segment_count + 1) * sizeof *b->seg_face_base);
    b->chunk_base = malloc((obj->chunk_count + 1) * sizeof *b->chunk_base);
    if (b->chunk_base) {
        for (uint32_t i = 0; i < obj->chunk_count; i++) {
            b->chunk_base[i] = b->all_corners;
            b->all_corners += obj->chunks[i].corners.size / sizeof(struct vt_corner);
        }
    }
    if (!b->seg_face_base || !b->chunk_base)
        return vt_fail_nomem(err);
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        b->seg_face_base[s] = *faces;
        if (seg->kind == VT_ELEM_FACE) {
            *faces += seg->elem_count;
            *need_normals |= seg->corners_without_vn > 0;
        }
    }
    for (size_t s = 0; s < obj->segment_count; s++)
        b->corners_total += obj->segments[s].corner_count;
    return VT_OK;
}

/* The segments' keys (*keys, caller frees), sorted so that each primitive's are together, in
 * file order; the merge tables; and whether the corners can be given back as they are read. */
static enum vt_status sort_segments(struct vt_build *b, const uint32_t *material_map,
                                    struct vt_prim_key **keys, size_t *nprim, struct vt_error *err)
{
    const struct vt_obj *obj = b->obj;
    b->head = calloc(obj->position_count ? obj->position_count : 1, sizeof *b->head);
    b->clen = calloc(obj->position_count ? obj->position_count : 1, 1);
    struct vt_prim_key *k = malloc((obj->segment_count ? obj->segment_count : 1) * sizeof *k);
    *keys = k;
    if (!b->head || !b->clen || !k)
        return vt_fail_nomem(err);
    for (size_t s = 0; s < obj->segment_count; s++) {
        const struct vt_segment *seg = &obj->segments[s];
        uint32_t m = seg->material == UINT32_MAX ? UINT32_MAX : material_map[seg->material];
        k[s] = (struct vt_prim_key){seg->node, m, seg->kind, (uint32_t)s};
    }
    qsort(k, obj->segment_count, sizeof *k, key_cmp);
    *nprim = 0;
    for (size_t i = 0; i < obj->segment_count; i++) {
        if (i == 0 || !same_primitive(&k[i], &k[i - 1]))
            (*nprim)++;
    }
    /* A single primitive reads every corner exactly once, so their pages can be given back
     * as it goes (large scans and meshes: the memory peak is here). */
    b->consume = *nprim == 1;
    for (uint32_t i = 0; i < obj->chunk_count; i++)
        b->consume &= obj->chunks[i].corners.mapped;
    return VT_OK;
}

/* Room for the model's primitives, and its nodes with their names. */
static enum vt_status model_nodes(struct vt_model *model, const struct vt_obj *obj, size_t nprim,
                                  struct vt_error *err)
{
    model->prims = calloc(nprim ? nprim : 1, sizeof *model->prims);
    model->nodes = calloc(obj->nodes.count ? obj->nodes.count : 1, sizeof *model->nodes);
    if (!model->prims || !model->nodes)
        return vt_fail_nomem(err);
    for (uint32_t i = 0; i < obj->nodes.count; i++) {
        model->nodes[i].name = vt_strndup(obj->nodes.names[i], strlen(obj->nodes.names[i]));
        if (!model->nodes[i].name)
            return vt_fail_nomem(err);
    }
    model->node_count = obj->nodes.count;
    return VT_OK;
}

/* A node's primitives are all built: whether its triangles are closed (the positions they
 * were made from are no longer needed then), and their indices packed. */
static void node_done(struct vt_build *b, struct vt_model *model, const struct vt_node *nd)
{
    struct vt_primitive *prims = model->prims + nd->first_primitive;
    uint32_t n = nd->primitive_count;
    bool closed = n > 0 && vt_node_closed(b, prims, n);
    for (uint32_t i = 0; i < n; i++) {
        prims[i].closed = closed && prims[i].mode == 4;
        vt_vec_destroy(&prims[i].vpos);
        vt_pack_indices(&prims[i]);
        vt_strip_triangles(&prims[i]);
    }
}

/* Every primitive, in key order, each node finished once its last one is built. */
static enum vt_status build_primitives(struct vt_build *b, struct vt_model *model,
                                       const struct vt_prim_key *keys, struct vt_error *err)
{
    size_t count = b->obj->segment_count;
    uint32_t default_material = model->material_count - 1; /* the model adds it last */
    for (size_t i = 0; i < count;) {
        size_t j = i + 1;
        while (j < count && same_primitive(&keys[j], &keys[i]))
            j++;
        struct vt_primitive *p = &model->prims[model->prim_count];
        p->material = keys[i].material == UINT32_MAX ? default_material : keys[i].material;
        enum vt_status st = vt_build_primitive(b, p, keys + i, j - i, err);
        if (st != VT_OK) {
            vt_vec_destroy(&p->vbuf); /* not counted in prim_count yet: ours to free */
            vt_vec_destroy(&p->ibuf);
            return st;
        }
        if (p->index_count == 0) {
            /* Everything in it was degenerate. */
            vt_vec_destroy(&p->vbuf);
            vt_vec_destroy(&p->ibuf);
            vt_vec_destroy(&p->vpos);
            memset(p, 0, sizeof *p);
        } else {
            struct vt_node *nd = &model->nodes[keys[i].node];
            if (nd->primitive_count == 0)
                nd->first_primitive = model->prim_count;
            nd->primitive_count++;
            model->prim_count++;
        }
        if (j == count || keys[j].node != keys[i].node)
            node_done(b, model, &model->nodes[keys[i].node]);
        i = j;
    }
    return VT_OK;
}

static void build_finish(struct vt_build *b)
{
    free(b->canon);
    free(b->seg_face_base);
    free(b->chunk_base);
    vt_normals_destroy(&b->nc);
    free(b->head);
    free(b->volume);
    free(b->head2);
    free(b->clen);
    free(b->clen2);
    vt_poly_destroy(&b->poly);
}

enum vt_status vt_mesh_build(struct vt_model *model, const struct vt_obj *obj,
                             const uint32_t *material_map, const struct vt_convert_options *opts,
                             struct vt_error *err)
{
    struct vt_build b;
    memset(&b, 0, sizeof b);
    b.obj = obj;
    b.pos = obj->positions.data;
    b.uv = obj->texcoords.data;
    b.nrm = obj->normals.data;
    b.col = obj->has_colors ? obj->colors.data : NULL;
    b.opts = opts;
    b.threads = vt_threads_wanted(opts);
    struct vt_prim_key *keys = NULL;
    uint64_t faces = 0;
    bool need_normals = false;
    size_t nprim = 0;
    enum vt_status st = number_elements(&b, &faces, &need_normals, err);
    if (st == VT_OK)
        st = vt_fold_positions(&b, err);
    if (st == VT_OK && need_normals)
        st = vt_normals_prepare(&b, opts, faces, err);
    if (st == VT_OK)
        st = sort_segments(&b, material_map, &keys, &nprim, err);
    if (st == VT_OK)
        st = model_nodes(model, obj, nprim, err);
    if (st == VT_OK)
        st = build_primitives(&b, model, keys, err);
    if (st == VT_OK) {
        model->stats.degenerate_faces = b.degenerate;
        if (b.fanned)
            vt_warn(&model->warnings, VT_WARN_TRIANGULATION, obj->name, 0, 0,
                    "%llu polygon%s too costly to ear-clip (hundreds of thousands of corners, "
                    "many reflex) %s fan-triangulated instead; concave parts may overlap",
                    (unsigned long long)b.fanned, b.fanned == 1 ? "" : "s",
                    b.fanned == 1 ? "was" : "were");
    }
    free(keys);
    build_finish(&b);
    return st;
}
