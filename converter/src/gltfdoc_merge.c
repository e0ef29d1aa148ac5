/* Merging one glTF document into another (vitrine/gltf.h, vt_gltf_merge): every index
 * renumbered, relative URIs rebased, the source checked first. */
#include "gltfdoc_internal.h"

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    snprintf(where, sizeof where, "%s[%zu]%s.%s%s%.80s%s", vt_gltfdoc_key[r->a], r->i, prim, key,
             sub ? "." : "", sub ? sub : "", item);
    if (integer)
        vt_gltfdoc_bad(r->err, where, "%s %zu names %s %.0f, which does not exist",
                       element_name[r->a], r->i, element_name[to], n);
    else
        vt_gltfdoc_bad(r->err, where, "%s %zu is malformed: %s is not an index", element_name[r->a],
                       r->i, key);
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
                st = ch == i ? vt_gltfdoc_bad(err, where, "node %zu is its own child", i)
                             : vt_gltfdoc_bad(err, where,
                                              "node %zu is the child of node %" PRId64
                                              " and of node %zu",
                                              ch, parent[ch], i);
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
            st = vt_gltfdoc_bad(err, where, "node %zu is in or below a cycle of children", i);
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
            vt_gltfdoc_append(dst, (enum vt_gltf_array)a,
                              cJSON_DetachItemViaPointer(l->a, l->at[i]));
        l->n = 0;
    }
    if (out)
        *out = m;
    return r.nomem || dst->nomem ? vt_fail_nomem(err) : VT_OK;
}
