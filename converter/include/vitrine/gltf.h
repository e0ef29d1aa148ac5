/*
 * One glTF 2.0 document, written and read through the same object: the converter's manifest,
 * a primitive's, a scene's composition and the thumbnail renderer's input all go through it.
 *
 * Writing: each vt_gltf_add_* appends one element to its array (made on first use) and returns
 * its index, or -1 once memory has run out (the document remembers; vt_gltf_doc_print then
 * fails). Keys are written in glTF's usual order, optional ones only when set.
 *
 *     struct vt_gltf_doc *d = vt_gltf_doc_create("Vitrine " VT_VERSION_STRING);
 *     int b = vt_gltf_add_buffer(d, "model.bin", 36);
 *     int v = vt_gltf_add_view(d, b, 0, 36, 0, VT_GLTF_ARRAY_BUFFER);
 *     double mn[3] = {0, 0, 0}, mx[3] = {1, 1, 0};
 *     int a = vt_gltf_add_accessor(d, &(struct vt_gltf_accessor_desc){
 *         .view = v, .component_type = VT_GLTF_FLOAT, .count = 3, .type = "VEC3",
 *         .min = mn, .max = mx});
 *     int m = vt_gltf_add_mesh(d, "tri");
 *     struct vt_gltf_attribute pos = {"POSITION", a};
 *     vt_gltf_add_primitive(d, m, &(struct vt_gltf_primitive_desc){
 *         .attributes = &pos, .attribute_count = 1, .mode = 4});
 *     char *text = vt_gltf_doc_print(d, NULL, &err);     // caller frees
 *     vt_gltf_doc_destroy(d);
 *
 * Reading: vt_gltf_doc_parse (or vt_gltf_doc_adopt on a cJSON tree) indexes the arrays once
 * (cJSON's lists are walked from the head on every cJSON_GetArrayItem), and the vt_gltf_read_*
 * functions hand out typed elements after checking them: integers where glTF wants integers,
 * indices that name existing elements, a view inside its buffer's byteLength, an accessor's
 * every element inside its view. A failure is VT_ERR_PARSE with err->file the JSON path of the
 * offending member ("accessors[3].byteOffset", as file:line:col are for OBJ) and a message that
 * names the element ("accessor 3 runs past the end of bufferView 1"). Nothing past a checked
 * byteLength is ever read through these.
 *
 * Not thread-safe per document; distinct documents are independent. The library never prints.
 */
#ifndef VITRINE_GLTF_H
#define VITRINE_GLTF_H

#include <vitrine/vitrine.h>

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

struct cJSON; /* <cjson/cJSON.h>: the document's tree, for members this module has no call for */

enum {
    VT_GLTF_BYTE = 5120,
    VT_GLTF_UNSIGNED_BYTE = 5121,
    VT_GLTF_SHORT = 5122,
    VT_GLTF_UNSIGNED_SHORT = 5123,
    VT_GLTF_UNSIGNED_INT = 5125,
    VT_GLTF_FLOAT = 5126,
    VT_GLTF_ARRAY_BUFFER = 34962,
    VT_GLTF_ELEMENT_ARRAY_BUFFER = 34963,
};

/* The document's top-level arrays. */
enum vt_gltf_array {
    VT_GLTF_SCENES,
    VT_GLTF_NODES,
    VT_GLTF_MESHES,
    VT_GLTF_ACCESSORS,
    VT_GLTF_VIEWS, /* "bufferViews" */
    VT_GLTF_BUFFERS,
    VT_GLTF_MATERIALS,
    VT_GLTF_TEXTURES,
    VT_GLTF_IMAGES,
    VT_GLTF_SAMPLERS,
    VT_GLTF_ARRAY_COUNT
};

struct vt_gltf_doc;

/* ---- the document ---- */

/* A new document holding asset {"version": "2.0", "generator": generator (NULL: none)}; NULL
 * when out of memory. Caller owns: vt_gltf_doc_destroy. */
struct vt_gltf_doc *vt_gltf_doc_create(const char *generator);
/* Accepts NULL. */
void vt_gltf_doc_destroy(struct vt_gltf_doc *doc);

/* The document's tree (owned by doc, valid until it is destroyed): for extras and members this
 * module does not write. Elements added to the arrays behind the module's back are not seen by
 * it; change elements in place instead (vt_gltf_element). */
struct cJSON *vt_gltf_doc_root(struct vt_gltf_doc *doc);
/* Element index of array a (NULL when out of range), owned by doc. */
struct cJSON *vt_gltf_element(const struct vt_gltf_doc *doc, enum vt_gltf_array a, int64_t index);
/* How many elements array a has. */
size_t vt_gltf_count(const struct vt_gltf_doc *doc, enum vt_gltf_array a);

/* The document as compact JSON (caller frees), its top-level members in the order of `order`
 * (a NULL-terminated list of keys; NULL: asset, scene, scenes, nodes, meshes, accessors,
 * bufferViews, materials, samplers, images, textures, extensionsUsed, extensionsRequired,
 * buffers), those it does not name after them as they were made. Empty top-level arrays (glTF
 * allows none) are left out. NULL with VT_ERR_NOMEM when memory ran out here or while building. */
char *vt_gltf_doc_print(struct vt_gltf_doc *doc, const char *const *order, struct vt_error *err);

/* ---- writing ---- */

/* {byteLength, uri}: uri NULL for none (a .glb's binary chunk). */
int vt_gltf_add_buffer(struct vt_gltf_doc *doc, const char *uri, uint64_t byte_length);
/* Sets (or replaces) buffer's byteLength: for a buffer whose bytes are known only at the end. */
void vt_gltf_set_buffer_length(struct vt_gltf_doc *doc, int buffer, uint64_t byte_length);
/* {buffer, byteOffset, byteLength, byteStride, target}: offset, stride and target written only
 * when not 0. */
int vt_gltf_add_view(struct vt_gltf_doc *doc, int buffer, uint64_t offset, uint64_t length,
                     uint32_t stride, uint32_t target);

struct vt_gltf_accessor_desc {
    int view;
    uint64_t offset; /* within the view; written when not 0 */
    uint32_t component_type;
    uint64_t count;
    const char *type;        /* "SCALAR", "VEC2", "VEC3", "VEC4", "MAT4"... */
    bool normalized;         /* written when true */
    const double *min, *max; /* one per component, both or neither (NULL: not written) */
};
int vt_gltf_add_accessor(struct vt_gltf_doc *doc, const struct vt_gltf_accessor_desc *a);
/* Per-component bounds of count elements of comps floats, stride bytes apart (as accessors'
 * min and max want them); +inf / -inf for count 0. */
void vt_gltf_float_bounds(const void *data, size_t count, size_t stride, int comps, double *min,
                          double *max);

int vt_gltf_add_mesh(struct vt_gltf_doc *doc, const char *name);

struct vt_gltf_attribute {
    const char *name; /* "POSITION", "NORMAL", "TEXCOORD_0"... */
    int accessor;
};
struct vt_gltf_primitive_desc {
    const struct vt_gltf_attribute *attributes;
    size_t attribute_count;
    bool has_indices, has_material;
    int indices, material;
    int mode;             /* written always: 4 for triangles, 0 is POINTS */
    struct cJSON *extras; /* taken (freed with the document); NULL: none */
};
/* Appends a primitive to mesh's "primitives"; returns its index within the mesh. */
int vt_gltf_add_primitive(struct vt_gltf_doc *doc, int mesh,
                          const struct vt_gltf_primitive_desc *p);

struct vt_gltf_node_desc {
    const char *name; /* NULL: none */
    bool has_mesh;
    int mesh;
    const double *translation, *rotation, *scale; /* 3, 4 (x, y, z, w), 3; NULL: not written */
    const double *matrix;                         /* 16, column-major; NULL: not written */
    struct cJSON *extensions, *extras;            /* taken; NULL: none */
};
/* {name, mesh, translation, rotation, scale, matrix, extensions, extras}. */
int vt_gltf_add_node(struct vt_gltf_doc *doc, const struct vt_gltf_node_desc *n);
/* Appends child to node's "children" (made on first use). */
void vt_gltf_add_child(struct vt_gltf_doc *doc, int node, int child);

/* {name, nodes: []}; the first scene added also becomes the document's "scene". */
int vt_gltf_add_scene(struct vt_gltf_doc *doc, const char *name);
void vt_gltf_add_root(struct vt_gltf_doc *doc, int scene, int node);

/* A material's reference to a texture, as glTF's textureInfo. */
struct vt_gltf_texture_ref {
    bool present;
    int index;
    bool transform; /* KHR_texture_transform with offset and scale (the caller declares the
                       extension: vt_gltf_use_extension) */
    double offset[2], scale[2];
    bool has_scale; /* a normal texture's "scale", written after the rest */
    double normal_scale;
};
enum vt_gltf_sides {
    VT_GLTF_SIDES_UNSAID, /* doubleSided not written (glTF's default: one-sided) */
    VT_GLTF_SIDES_ONE,    /* "doubleSided": false */
    VT_GLTF_SIDES_TWO,    /* "doubleSided": true */
};
struct vt_gltf_material_desc {
    const char *name;
    double base_color[4]; /* written always, as metallic and roughness */
    struct vt_gltf_texture_ref base_color_texture;
    double metallic, roughness;
    struct vt_gltf_texture_ref normal_texture;
    bool has_emissive;
    double emissive[3];
    struct vt_gltf_texture_ref emissive_texture;
    const char *alpha_mode; /* NULL: not written (OPAQUE) */
    enum vt_gltf_sides sides;
    struct cJSON *extras; /* taken; NULL: none */
};
/* {name, pbrMetallicRoughness {baseColorFactor, baseColorTexture, metallicFactor,
 * roughnessFactor}, normalTexture, emissiveFactor, emissiveTexture, alphaMode, doubleSided,
 * extras}. */
int vt_gltf_add_material(struct vt_gltf_doc *doc, const struct vt_gltf_material_desc *m);

int vt_gltf_add_sampler(struct vt_gltf_doc *doc, int mag_filter, int min_filter, int wrap_s,
                        int wrap_t);
/* {name, bufferView | uri, mimeType}: view >= 0 for an image inside the buffer, else uri. */
int vt_gltf_add_image(struct vt_gltf_doc *doc, const char *name, int view, const char *uri,
                      const char *mime);
int vt_gltf_add_texture(struct vt_gltf_doc *doc, int sampler, int source);

/* Lists name in extensionsUsed (once), and in extensionsRequired too when required. */
void vt_gltf_use_extension(struct vt_gltf_doc *doc, const char *name, bool required);

/* Appends e (taken, whatever happens) to array a as it is: for an element made with cJSON or
 * moved from another document (cJSON_Duplicate of a vt_gltf_element). Its index, or -1 once
 * memory has run out (as vt_gltf_add_*). */
int vt_gltf_append(struct vt_gltf_doc *doc, enum vt_gltf_array a, struct cJSON *e);

/* ---- merging ---- */

/* Where vt_gltf_merge put src's elements: src's element i of array a is dst's offset[a] + i. */
struct vt_gltf_merged {
    int offset[VT_GLTF_ARRAY_COUNT];
};

/* Moves every node, mesh, accessor, bufferView, buffer, material, texture, image and sampler of
 * src to the end of dst's arrays, renumbering the indices they hold: a node's mesh and
 * children, a primitive's attributes, indices and material, an accessor's bufferView, a view's
 * buffer, a material's texture references (pbrMetallicRoughness.baseColorTexture and
 * .metallicRoughnessTexture, normalTexture, occlusionTexture, emissiveTexture), a texture's
 * source and sampler, an image's bufferView. A relative uri of a buffer or an image (no ':',
 * not starting with '/') gets base (NULL: none) in front, so that it still names its file from
 * where dst is served.
 *
 * src is checked first, and nothing moves unless every one of those indices (and each scene's
 * nodes) is an integer naming an existing element of src, and its nodes form trees (no node
 * the child of two nodes or of itself, through any depth): VT_ERR_PARSE otherwise, err->file
 * the member's path in src ("nodes[3].children[0]"), dst untouched. VT_ERR_NOMEM when memory
 * ran out while moving (dst then holds part of src: destroy it).
 *
 * What stays in src (which the caller still destroys): its scenes (their nodes src's indices:
 * add offset[VT_GLTF_NODES]), extensionsUsed and extensionsRequired (the caller decides what dst
 * declares) and every other top-level member; morph targets, skins, cameras and animations are
 * not carried. out (may be NULL) gets the offsets. */
enum vt_status vt_gltf_merge(struct vt_gltf_doc *dst, struct vt_gltf_doc *src, const char *base,
                             struct vt_gltf_merged *out, struct vt_error *err);

/* ---- reading ---- */

/* Parses n bytes of text into *out (caller owns: vt_gltf_doc_destroy). VT_ERR_PARSE when it is
 * not JSON or not an object; VT_ERR_NOMEM. Checks nothing else: the readers below do. */
enum vt_status vt_gltf_doc_parse(struct vt_gltf_doc **out, const char *text, size_t n,
                                 struct vt_error *err);
/* The same for a tree already parsed (taken, whatever happens). */
enum vt_status vt_gltf_doc_adopt(struct vt_gltf_doc **out, struct cJSON *root,
                                 struct vt_error *err);

/* asset.version is 2.x and every extensionsRequired is one of supported (NULL-terminated). */
enum vt_status vt_gltf_check_asset(const struct vt_gltf_doc *doc, const char *const *supported,
                                   struct vt_error *err);

/* Integer member key of obj: def when absent, -1 when present but not an integer in
 * [0, 2^53] (glTF's indices, counts and offsets). */
int64_t vt_gltf_int(const struct cJSON *obj, const char *key, int64_t def);

/* n (at most 16) finite numbers of array member key of obj into out; false (out untouched)
 * when absent, of another length or not all finite numbers. */
bool vt_gltf_numbers(const struct cJSON *obj, const char *key, double *out, int n);

struct vt_gltf_buffer {
    const char *uri; /* NULL: none; owned by the document */
    uint64_t byte_length;
};
enum vt_status vt_gltf_read_buffer(const struct vt_gltf_doc *doc, int64_t index,
                                   struct vt_gltf_buffer *out, struct vt_error *err);

struct vt_gltf_view {
    int64_t buffer;
    uint64_t offset, length; /* offset + length <= the buffer's byteLength */
    uint32_t stride;         /* 0 (tightly packed), or 4..252 and a multiple of 4 */
    uint32_t target;
};
enum vt_status vt_gltf_read_view(const struct vt_gltf_doc *doc, int64_t index,
                                 struct vt_gltf_view *out, struct vt_error *err);

struct vt_gltf_accessor {
    int64_t view;
    struct vt_gltf_view v;                   /* its view, checked */
    uint64_t offset;                         /* within the view, a multiple of component_size */
    uint64_t count;                          /* at least 1 */
    uint32_t component_type, component_size; /* a glTF component type, and its 1, 2 or 4 bytes */
    int components;                          /* 1 to 4 (SCALAR to VEC4) */
    size_t element_size;                     /* component_size * components */
    size_t stride; /* the view's, or element_size; never below element_size */
    bool normalized;
    bool has_bounds; /* min and max, each `components` finite numbers */
    double min[4], max[4];
};
/* Accessor index, checked: not sparse, with a bufferView, every element's bytes (offset +
 * (count - 1) * stride + element_size) within the view, itself within its buffer. */
enum vt_status vt_gltf_read_accessor(const struct vt_gltf_doc *doc, int64_t index,
                                     struct vt_gltf_accessor *out, struct vt_error *err);

struct vt_gltf_primitive {
    const struct cJSON *attributes; /* checked: each an existing accessor (vt_gltf_attribute) */
    int64_t indices;                /* -1: none; else an existing accessor */
    int64_t material;               /* -1: none; else below the materials' count */
    int mode;                       /* 0..6, 4 when absent */
};
/* Primitive json, element index of mesh's "primitives" (walk them with cJSON_ArrayForEach on
 * vt_gltf_primitives: a lookup by index walks the list), checked: its attributes and indices
 * name existing accessors, its material an existing material, its mode is a glTF mode. Valid
 * while doc is. */
enum vt_status vt_gltf_read_primitive(const struct vt_gltf_doc *doc, const struct cJSON *json,
                                      int64_t mesh, int64_t index, struct vt_gltf_primitive *out,
                                      struct vt_error *err);
/* Mesh's "primitives" array (NULL when it has none or does not exist). */
const struct cJSON *vt_gltf_primitives(const struct vt_gltf_doc *doc, int64_t mesh);
/* The accessor of attribute name, -1 when the primitive has none. */
int64_t vt_gltf_attribute(const struct vt_gltf_primitive *p, const char *name);

#ifdef __cplusplus
}
#endif

#endif
