/*
 * libvitrine: Wavefront OBJ/MTL to glTF 2.0.
 *
 * The library parses an OBJ file and its MTL files, triangulates polygons (ear clipping in the
 * polygon's best-fit plane), computes missing normals (smoothing groups, or a crease angle when
 * the file has none), merges identical vertices and writes glTF 2.0 (.gltf + .bin, or .glb).
 * It never prints and never exits: everything is reported through `enum vt_status`, an optional
 * `struct vt_error` with file, line and column, and the model's warning list.
 *
 * Every file the model refers to (mtllib, map_Kd, ...) is looked up in a `struct vt_fileset`:
 * the model's own set of files. Names never reach the filesystem directly, so an upload cannot
 * name /etc/passwd or ../../secret.
 *
 *     struct vt_fileset *files = NULL;
 *     struct vt_error err = {0};
 *     struct vt_model *model = NULL;
 *     struct vt_convert_options opts = {0};          // zero means defaults
 *     if (vt_fileset_open_dir(&files, "models/chair", &err) == VT_OK &&
 *         vt_model_convert(&model, files, "chair.obj", &opts, &err) == VT_OK &&
 *         vt_gltf_write(model, "out", VT_GLTF_SEPARATE, &err) == VT_OK)
 *         ...;                                         // out/model.gltf + out/model.bin
 *     else
 *         fprintf(stderr, "%s\n", vt_error_string(&err, buf, sizeof buf));
 *     vt_model_destroy(model);
 *     vt_fileset_destroy(files);
 */
#ifndef VITRINE_VITRINE_H
#define VITRINE_VITRINE_H

#include <stddef.h>
#include <stdint.h>

#include <vitrine/version.h> /* VT_VERSION_STRING, _MAJOR, _MINOR, _PATCH: from meson.build */

#ifdef __cplusplus
extern "C" {
#endif

enum vt_status {
    VT_OK = 0,
    VT_ERR_INVALID, /* bad argument from the caller */
    VT_ERR_NOMEM,   /* allocation failed */
    VT_ERR_IO,      /* a file could not be read or written */
    VT_ERR_PARSE,   /* the input is malformed; the error has file, line and column */
    VT_ERR_LIMIT,   /* the input exceeds one of `struct vt_limits`; the message names it */
    VT_ERR_EMPTY,   /* the input has no faces, lines or points */
    VT_ERR_CANCELLED,
};

/* Short stable name of a status: "ok", "invalid", "nomem", "io", "parse", "limit", "empty". */
const char *vt_status_name(enum vt_status status);

/* Where and why something failed. `line` and `column` are 1-based; 0 means unknown. */
struct vt_error {
    enum vt_status status;
    char file[256];
    uint32_t line;
    uint32_t column;
    char message[512];
};

/* Formats "file:line:col: message" (omitting unknown parts) into buf; returns buf. */
const char *vt_error_string(const struct vt_error *err, char *buf, size_t size);

/* Limits on hostile input. Zero in any field means its default (in brackets). */
struct vt_limits {
    uint64_t max_input_bytes;    /* bytes of the OBJ file [4 GiB] */
    uint64_t max_vertices;       /* v + vt + vn records together [100,000,000] */
    uint64_t max_triangles;      /* triangles after triangulation, plus line segments and points
                                    [100,000,000] */
    uint32_t max_face_vertices;  /* corners of one face or polyline [10,000] */
    uint32_t max_materials;      /* newmtl records over all MTL files [10,000] */
    uint32_t max_line_length;    /* bytes of one logical line (continuations joined) [1 MiB] */
    uint64_t max_texture_pixels; /* width * height of one texture [8192 * 8192] */
    uint32_t max_groups;         /* distinct objects/groups, each a glTF node [65,536] */
};

/* The defaults as one struct, for printing. */
struct vt_limits vt_limits_default(void);

/* A copy of the NUL-terminated s that is valid UTF-8: bytes that are not are read as Latin-1,
 * as old exporters wrote them. NULL when out of memory; the caller frees. */
char *vt_utf8_dup(const char *s);

/* ---- File sets -------------------------------------------------------------------------- */

/* Read access to the files of one model. Names are relative, '/'-separated. */
struct vt_fileset;

/* A file set over a directory tree (regular files only, symbolic links to directories are not
 * followed, at most 8 levels and 100,000 files). Caller owns *out (vt_fileset_destroy). */
enum vt_status vt_fileset_open_dir(struct vt_fileset **out, const char *dir, struct vt_error *err);

/* An empty in-memory file set; add files with vt_fileset_add_memory. */
enum vt_status vt_fileset_create(struct vt_fileset **out);

/* Adds `name` with `size` bytes at `data`. With copy == 0 the bytes must stay valid until the
 * set is destroyed; otherwise they are copied. Names are normalised ('\' to '/', "./" dropped);
 * names that are absolute or contain ".." are refused with VT_ERR_INVALID. */
enum vt_status vt_fileset_add_memory(struct vt_fileset *set, const char *name, const void *data,
                                     size_t size, int copy);

size_t vt_fileset_count(const struct vt_fileset *set);
const char *vt_fileset_name(const struct vt_fileset *set, size_t index);

/* Resolves a reference written in a file (`from`, e.g. "materials/a.mtl") the way the model's
 * author meant it: relative to `from`'s directory, then to the set's root; '\' as '/', "./"
 * dropped; then case-insensitively; then by basename. Absolute paths, "..", URLs and drive
 * letters never match. Returns the index or -1. */
long vt_fileset_resolve(const struct vt_fileset *set, const char *from, const char *ref);

/* Reads a whole file of the set. *data is owned by the caller (free()). */
enum vt_status vt_fileset_read(const struct vt_fileset *set, size_t index, uint8_t **data,
                               size_t *size, uint64_t max_bytes, struct vt_error *err);

void vt_fileset_destroy(struct vt_fileset *set); /* accepts NULL */

/* ---- Conversion ------------------------------------------------------------------------- */

typedef int (*vt_progress_fn)(void *user, uint64_t done, uint64_t total); /* non-zero cancels */

struct vt_convert_options {
    double crease_angle_deg; /* for files without `s`: smooth across edges whose dihedral angle is
                                below this [60]; negative means all faces flat */
    struct vt_limits limits;
    unsigned threads;        /* parser threads [0 = one per online CPU, at most 8] */
    vt_progress_fn progress; /* optional, called from the calling thread */
    void *progress_user;
};

enum vt_warning_code {
    VT_WARN_UNKNOWN_STATEMENT,
    VT_WARN_UNSUPPORTED_STATEMENT, /* call, csh, free-form geometry: never acted on */
    VT_WARN_DEGENERATE_FACE,
    VT_WARN_MISSING_FILE,
    VT_WARN_UNKNOWN_MATERIAL,
    VT_WARN_MATERIAL,      /* suspicious material values */
    VT_WARN_TEXTURE,       /* texture unreadable or not an image */
    VT_WARN_REFERENCE,     /* a path that may not leave the model's files */
    VT_WARN_SYNTAX,        /* tolerated oddities (extra values, ...) */
    VT_WARN_INDEX,         /* a vt or vn index with no such record: ignored */
    VT_WARN_TRIANGULATION, /* a polygon too costly to ear-clip was fanned */
    VT_WARN_CODE_COUNT
};

struct vt_warning {
    enum vt_warning_code code;
    const char *file;
    uint32_t line;
    uint32_t column;
    const char *message;
};

/* The converted model. Opaque; read it through the accessors below. */
struct vt_model;

struct vt_model_stats {
    uint64_t positions, texcoords, normals, colors; /* records in the OBJ */
    uint64_t faces;                                 /* polygons as written */
    uint64_t vertices;                              /* output vertices after merging */
    uint64_t triangles;
    uint64_t lines; /* line segments */
    uint64_t points;
    uint64_t degenerate_faces;
    uint32_t nodes, primitives, materials, textures;
    float bbox_min[3], bbox_max[3]; /* over the positions that faces, lines and points use */
    uint64_t warnings;              /* all warnings, including those not kept in the list */
};

/* Parses `obj_name` from `files` and everything it references, and builds the model.
 * Caller owns *out (vt_model_destroy). Warnings do not fail a conversion. */
enum vt_status vt_model_convert(struct vt_model **out, const struct vt_fileset *files,
                                const char *obj_name, const struct vt_convert_options *opts,
                                struct vt_error *err);

void vt_model_stats(const struct vt_model *model, struct vt_model_stats *stats);
size_t vt_model_warning_count(const struct vt_model *model); /* kept warnings (at most 1000) */
const struct vt_warning *vt_model_warning(const struct vt_model *model, size_t index);
size_t vt_model_material_count(const struct vt_model *model);
const char *vt_model_material_name(const struct vt_model *model, size_t index);
size_t vt_model_texture_count(const struct vt_model *model);
const char *vt_model_texture_name(const struct vt_model *model, size_t index); /* in the set */

void vt_model_destroy(struct vt_model *model); /* accepts NULL */

/* ---- Output ----------------------------------------------------------------------------- */

enum vt_gltf_layout {
    VT_GLTF_SEPARATE, /* DIR/model.gltf + DIR/model.bin + textures */
    VT_GLTF_BINARY,   /* DIR/model.glb with textures embedded */
};

/* Writes the model into `dir` (created if missing). Files are written under temporary names and
 * renamed into place, so a reader never sees half a file. */
enum vt_status vt_gltf_write(const struct vt_model *model, const char *dir,
                             enum vt_gltf_layout layout, struct vt_error *err);

/* The manifest alone (what model.gltf holds, without writing anything), as a NUL-terminated
 * JSON string the caller frees; for tests and tools. */
char *vt_gltf_manifest(const struct vt_model *model, struct vt_error *err);

/* A summary of the model as a NUL-terminated JSON object the caller frees: source, bbox, counts,
 * warnings (with file, line, column, code) and warnings_total as in the manifest's
 * asset.extras.vitrine, plus "materials" (names in use), "textures" (image names) and "files"
 * (the image files vt_gltf_write writes beside model.gltf, absent when none). */
char *vt_model_summary(const struct vt_model *model, struct vt_error *err);

/* ---- Primitives ------------------------------------------------------------------------ */

/* Meshes built from parameters (the 2012 library's primitives), written as glTF: one node, one
 * mesh, one primitive with POSITION, NORMAL, TEXCOORD_0 and indices, one material. Y is up;
 * sizes are in the model's units. Flat shapes lie in the XY plane facing +Z (double-sided).
 *
 *   box        w h d                 centred; 24 vertices, flat faces
 *   rectangle  w h                   centred in XY
 *   quad       p = 12 numbers        4 corners (convex, planar), p0 p1 p2 counter-clockwise
 *   triangle   p = 9 numbers         3 corners, counter-clockwise
 *   circle     r segments            a disc: a polygon inscribed in the circle
 *   cylinder   r h segments capped   axis Y, centred; capped 1 or 0
 *   sphere     r segments            UV sphere, segments round, segments/2 from pole to pole
 *   line       a = x,y  b = x,y  width  z  segments  side     a thick line in XY with round
 *              caps (segments per half circle); side "top" faces +Z, "bottom" -Z
 *   polyline   lines = x1,y1,x2,y2[,width[,z]];...  or  points = x,y;x,y;...  width z segments
 *              side: many thick lines in one mesh (a batch: one draw call); a line's own width
 *              and height z where given
 *   slab       points = x,y;...  h   a simple polygon (either winding) extruded from z 0 to h
 *   text       text size width z segments side    a label in Vitrine's stroke font (see
 *              vt_text_strokes), cap height size, strokes width thick, centred on the origin in
 *              XY, reading along +X; side "bottom" mirrors it to read from below
 *
 * Every type also takes color = RRGGBB. Parameters come through a lookup (a query string,
 * command-line options): get(user, name) returns the text or NULL when absent. */
typedef const char *(*vt_param_fn)(void *user, const char *name);

struct vt_primitive_mesh;

/* The parameter names a type takes (NULL-terminated), or NULL for an unknown type. */
const char *const *vt_primitive_params(const char *type);
/* Builds one. VT_ERR_INVALID names the parameter and why (e.g. "box: w must be a positive
 * number, not 'abc'"); VT_ERR_LIMIT when it would be too big (over 4M vertices). */
enum vt_status vt_primitive_create(struct vt_primitive_mesh **out, const char *type,
                                   vt_param_fn get, void *user, struct vt_error *err);
/* The same with a lower vertex limit (at most the 4M above): VT_ERR_LIMIT, "sphere: more than N
 * vertices", before the mesh is allocated when the parameters say its size (every type but
 * polyline and text, which stop as they pass it). A server's GET routes use it. */
enum vt_status vt_primitive_create_limited(struct vt_primitive_mesh **out, const char *type,
                                           vt_param_fn get, void *user, size_t max_vertices,
                                           struct vt_error *err);
/* The parameters as a canonical query string ("w=1&h=2&d=3&color=cccccc"): every parameter,
 * defaults filled in, numbers in shortest round-trip form, values percent-encoded where a URL
 * needs it (a text's spaces). Equal strings mean equal output. */
const char *vt_primitive_query(const struct vt_primitive_mesh *p);
size_t vt_primitive_vertex_count(const struct vt_primitive_mesh *p);
size_t vt_primitive_triangle_count(const struct vt_primitive_mesh *p);
/* The glTF: the manifest (NUL-terminated JSON; its one buffer's uri is bin_uri) and the buffer,
 * both malloc'd for the caller. */
enum vt_status vt_primitive_gltf(const struct vt_primitive_mesh *p, const char *bin_uri,
                                 char **json, uint8_t **bin, size_t *bin_size,
                                 struct vt_error *err);
void vt_primitive_destroy(struct vt_primitive_mesh *p); /* accepts NULL */

/* Text in Vitrine's stroke font: capitals, digits and - _ . , + / ( ) * : # = ? (lower case is
 * drawn in capitals, any other character, a UTF-8 sequence counting as one, as ?). Its strokes
 * as line segments {x1, y1, x2, y2} for a cap height of 1: left to right along +X from x = 0,
 * the baseline on y = 0; a dot is a segment of no length. Writes up to max of them to seg (NULL
 * to count), the text's width to *width (may be NULL); returns how many there are. */
size_t vt_text_strokes(const char *text, double (*seg)[4], size_t max, double *width);

#ifdef __cplusplus
}
#endif

#endif
