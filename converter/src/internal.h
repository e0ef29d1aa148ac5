/* Internal interfaces of libvitrine. Not installed. */
#ifndef VITRINE_INTERNAL_H
#define VITRINE_INTERNAL_H

#include "vitrine/vitrine.h"

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define VT_ARRAY_LEN(a) (sizeof(a) / sizeof((a)[0]))

#if defined(__GNUC__)
#define VT_PRINTF(f, a) __attribute__((format(printf, f, a)))
#define VT_LIKELY(x)    __builtin_expect(!!(x), 1)
#define VT_UNLIKELY(x)  __builtin_expect(!!(x), 0)
#else
#define VT_PRINTF(f, a)
#define VT_LIKELY(x)   (x)
#define VT_UNLIKELY(x) (x)
#endif

/* ---- options ---- */

/* The caller's limits with zero fields replaced by the defaults. */
struct vt_limits vt_limits_effective(const struct vt_convert_options *opts);

/* The rest of a line [p, end) as a name: blanks trimmed, an inline " #comment" dropped. */
void vt_text_rest(const char *p, const char *end, const char **s, size_t *n);

/* Blanks within an OBJ or MTL line (inline: the parsers test every byte). */
static inline bool vt_is_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

static inline const char *vt_skip_blanks(const char *p, const char *end)
{
    while (p < end && vt_is_blank(*p))
        p++;
    return p;
}

/* ---- threads (threads.c) ---- */

/* How many threads a conversion may use: opts->threads, else one per online CPU. */
unsigned vt_threads_wanted(const struct vt_convert_options *opts);
/* Runs fn(a) on the calling thread and fn(b) on a second one, or after a on the calling
 * thread when none can start; either may be NULL. Returns when both are done. */
void vt_run_pair(void *(*fn)(void *), void *a, void *b);

/* ---- errors ---- */

/* vt_fail, vt_failv, vt_fail_nomem: the public vitrine/error.h. */
#include "vitrine/error.h"

/* ---- big growable arrays: mmap-backed, grown with mremap (no copy), huge-page friendly ---- */

struct vt_vec {
    void *data;
    size_t size;     /* bytes used */
    size_t capacity; /* bytes allocated */
    bool mapped;     /* large: mmap'd; small: malloc'd */
};

bool vt_vec_reserve(struct vt_vec *v, size_t bytes); /* capacity >= bytes */
void vt_vec_destroy(struct vt_vec *v);
/* Makes room for `bytes` more and returns a pointer to them (size grows); NULL on failure. */
static inline void *vt_vec_push(struct vt_vec *v, size_t bytes)
{
    if (VT_UNLIKELY(v->size + bytes > v->capacity) && !vt_vec_reserve(v, v->size + bytes))
        return NULL;
    void *p = (char *)v->data + v->size;
    v->size += bytes;
    return p;
}

/* Small growable arrays on malloc. */
bool vt_grow(void **items, size_t *cap, size_t need, size_t item_size);

/* ---- string interning: name -> dense id ---- */

struct vt_strtab {
    char **names;
    uint32_t count, cap;
    uint32_t *slots; /* open addressing; id + 1, 0 empty */
    uint32_t slot_count;
};

/* Returns the id of name[0..len), adding it; UINT32_MAX on allocation failure. */
uint32_t vt_strtab_intern(struct vt_strtab *t, const char *name, size_t len);
/* Returns the id or UINT32_MAX. */
uint32_t vt_strtab_find(const struct vt_strtab *t, const char *name, size_t len);
void vt_strtab_destroy(struct vt_strtab *t);

char *vt_strndup(const char *s, size_t n);
uint64_t vt_hash_bytes(const void *data, size_t len);

/* ---- warnings ---- */

#define VT_WARN_KEEP_PER_CODE 100
#define VT_WARN_KEEP_TOTAL    1000

struct vt_warnings {
    struct vt_warning *items;
    size_t count, cap;
    uint64_t total;
    uint64_t per_code[VT_WARN_CODE_COUNT];
    bool nomem;
};

void vt_warn(struct vt_warnings *w, enum vt_warning_code code, const char *file, uint32_t line,
             uint32_t column, const char *fmt, ...) VT_PRINTF(6, 7);
/* Moves src's entries (with `line_offset` added to their lines) to the end of dst. */
void vt_warnings_append(struct vt_warnings *dst, struct vt_warnings *src, uint32_t line_offset);
void vt_warnings_destroy(struct vt_warnings *w);

/* ---- numbers ---- */

/* Parses a decimal float at *p (stops at the first character that cannot continue it). Returns
 * 0 on success, 1 if malformed, 2 if not finite (nan, inf, overflow). Accepts what OBJ writers
 * emit: [+-]digits[.digits][(e|E)[+-]digits], also ".5" and "5.". */
int vt_parse_float(const char **p, const char *end, float *out);

/* ---- file sets ---- */

struct vt_fileset_entry {
    char *name; /* normalised relative name */
    char *path; /* on disk, or NULL for memory */
    const uint8_t *data;
    size_t size;
    bool owned; /* data is ours to free */
};

struct vt_fileset {
    struct vt_fileset_entry *entries;
    size_t count, cap;
};

/* Normalises a reference written in a file. Returns false if it may never match (absolute, URL,
 * drive letter, ".."). out must hold strlen(ref) + 1 bytes. */
bool vt_path_normalise(const char *ref, char *out);

enum vt_resolve_how { VT_RESOLVED_EXACT, VT_RESOLVED_NOCASE, VT_RESOLVED_BASENAME };
/* vt_fileset_resolve, also saying which rule matched. */
long vt_fileset_resolve_how(const struct vt_fileset *set, const char *from, const char *ref,
                            enum vt_resolve_how *how);

/* Opens an entry for streaming: fills fd (-1 for memory entries). */
struct vt_source {
    int fd;
    const uint8_t *data;
    uint64_t size;
    const char *name;
};
enum vt_status vt_fileset_source(const struct vt_fileset *set, size_t index, struct vt_source *src,
                                 struct vt_error *err);
void vt_source_destroy(struct vt_source *src);
/* Reads up to n bytes at offset; returns bytes read, or -1 on error. */
long vt_source_pread(const struct vt_source *src, void *buf, size_t n, uint64_t offset);

/* ---- OBJ parse result ---- */

enum vt_elem_kind { VT_ELEM_FACE = 0, VT_ELEM_LINE = 1, VT_ELEM_POINT = 2 };

struct vt_corner {
    uint32_t v, vt, vn; /* 1-based, 0 = absent */
};

/* A run of elements with the same state. */
struct vt_segment {
    uint32_t chunk;
    uint8_t kind;
    uint32_t node;                       /* index into obj->nodes */
    uint32_t material;                   /* index into obj->usemtl names, UINT32_MAX = none */
    uint32_t smooth;                     /* smoothing group, 0 = off */
    uint64_t first_elem, elem_count;     /* in the chunk's element array */
    uint64_t first_corner, corner_count; /* in the chunk's corner array */
    uint64_t prims;                      /* triangles (upper bound), segments or points */
    uint64_t corners_without_vt, corners_without_vn;
};

struct vt_obj_chunk {
    struct vt_vec corners; /* struct vt_corner */
    struct vt_vec sizes;   /* uint32_t corners per element */
};

struct vt_obj {
    const char *name;        /* file name in the set */
    struct vt_vec positions; /* float[3] */
    struct vt_vec colors;    /* float[3], empty unless some v has colour */
    struct vt_vec texcoords; /* float[2] */
    struct vt_vec normals;   /* float[3], unit length (0 0 0 where the file's was not) */
    uint64_t position_count, texcoord_count, normal_count;
    bool has_colors;
    bool has_smoothing; /* any `s` statement */
    struct vt_obj_chunk *chunks;
    uint32_t chunk_count;
    struct vt_segment *segments;
    size_t segment_count;
    struct vt_strtab nodes;     /* "object" or "object/group" display names */
    struct vt_strtab materials; /* usemtl names */
    struct vt_strtab mtllibs;   /* mtllib references, in order */
    uint32_t *mtllib_lines;     /* line of the first mention of each */
    uint64_t faces, lines, points, degenerate;
    uint64_t total_lines;
    struct vt_warnings warnings;
};

enum vt_status vt_obj_parse(struct vt_obj *obj, const struct vt_fileset *files, size_t index,
                            const struct vt_convert_options *opts, struct vt_error *err);
void vt_obj_destroy(struct vt_obj *obj);

/* ---- MTL ---- */

enum vt_tex_slot {
    VT_TEX_KA,
    VT_TEX_KD,
    VT_TEX_KS,
    VT_TEX_NS,
    VT_TEX_D,
    VT_TEX_BUMP,
    VT_TEX_DISP,
    VT_TEX_REFL,
    VT_TEX_KE,
    VT_TEX_PR,
    VT_TEX_PM,
    VT_TEX_PS,
    VT_TEX_NORM,
    VT_TEX_SLOT_COUNT
};

struct vt_texref {
    char *name; /* as written (after options) */
    long file;  /* index in the file set, -1 if missing */
    float scale[3], offset[3];
    bool has_scale, has_offset;
    bool clamp;
    float bump_multiplier;
    bool has_bm;
};

struct vt_material {
    char *name;
    char *source; /* MTL file name */
    uint32_t line;
    float ka[3], kd[3], ks[3], ke[3];
    float ns, ni, d, tr;
    float pr, pm, ps, pc, pcr, aniso, anisor;
    int illum;
    bool has_ka, has_kd, has_ks, has_ke, has_ns, has_ni, has_d, has_tr, has_illum;
    bool has_pr, has_pm, has_ps, has_pc, has_pcr, has_aniso, has_anisor;
    struct vt_texref tex[VT_TEX_SLOT_COUNT];
};

struct vt_mtl {
    struct vt_material *items;
    size_t count, cap;
};

/* Parses MTL text into mtl (appending). Errors are fatal only for limits. */
enum vt_status vt_mtl_parse(struct vt_mtl *mtl, const char *name, const uint8_t *data, size_t size,
                            const struct vt_fileset *files, const struct vt_limits *limits,
                            struct vt_warnings *warnings, struct vt_error *err);
void vt_mtl_destroy(struct vt_mtl *mtl);
/* Parses texture options and the file name from a map_* argument string. */
bool vt_texref_parse(struct vt_texref *ref, const char *args, size_t len);

/* ---- triangulation ---- */

struct vt_tri_scratch {
    float *xy; /* projected 2D points */
    uint32_t *next, *prev;
    uint8_t *reflex;
    uint32_t *rl; /* reflex corners */
    uint32_t cap;
    bool over_budget; /* set when a polygon was too costly to ear-clip and was fanned */
};

/* Triangulates a polygon of n points (xyz, given by index into pos with stride 3 via idx[]).
 * Writes up to n-2 triangles as local corner indices into tris (3 per triangle); returns the
 * number written. Degenerate (zero area) polygons give 0. */
uint32_t vt_triangulate(const float *pos, const uint32_t *idx, uint32_t n, uint32_t *tris,
                        struct vt_tri_scratch *s);
void vt_tri_scratch_destroy(struct vt_tri_scratch *s);
/* Newell normal (not normalised) of the polygon. */
void vt_polygon_normal(const float *pos, const uint32_t *idx, uint32_t n, float out[3]);

/* ---- the model ---- */

struct vt_attr_layout {
    uint32_t stride;
    int32_t normal_offset, texcoord_offset, color_offset; /* -1 = absent */
};

struct vt_primitive {
    uint32_t material; /* index into model->materials */
    uint8_t mode;      /* glTF mode: 0 points, 1 lines, 4 triangles */
    struct vt_attr_layout layout;
    struct vt_vec vbuf; /* vertex_count * layout.stride bytes */
    uint64_t vertex_count;
    struct vt_vec ibuf; /* index_count * index_size bytes */
    uint32_t index_size;
    uint64_t index_count;
    uint64_t list_count; /* index_count as a list of its mode (before strips): for the counts */
    float min[3], max[3];
    /* Triangles whose node is a closed surface, wound consistently and outward: their back
     * faces can never be seen from outside, so their material need not be double-sided. */
    bool closed;
    struct vt_vec vpos; /* while its node is built: canonical position index per vertex */
    /* Runs of elements written as glTF primitives of their own: over 65,535 vertices with
     * 16-bit indices, each using at most 65,535 consecutive vertices (indices relative to the
     * run's first vertex); and big triangle runs as strips. NULL: one run, all, as a list. */
    struct vt_window *windows;
    uint32_t window_count;
};

struct vt_window {
    uint32_t first_vertex, vertex_count;
    uint64_t first_index, index_count;
    float min[3], max[3];
    uint8_t mode; /* the primitive's, or 5 (a triangle strip) */
};

/* p's runs (see windows): how many, and run i (the whole primitive, as a list of its mode,
 * when it has no windows). */
static inline uint32_t vt_prim_runs(const struct vt_primitive *p)
{
    return p->window_count ? p->window_count : 1;
}

static inline struct vt_window vt_prim_run(const struct vt_primitive *p, uint32_t i)
{
    if (p->window_count)
        return p->windows[i];
    struct vt_window w = {0, (uint32_t)p->vertex_count, 0, p->index_count, {0}, {0}, p->mode};
    memcpy(w.min, p->min, sizeof w.min);
    memcpy(w.max, p->max, sizeof w.max);
    return w;
}

struct vt_node {
    char *name;
    uint32_t first_primitive, primitive_count;
};

struct vt_texture {
    char *name; /* name in the file set */
    long file;
    char *out_name; /* name written next to the model */
    char *mime;
    uint8_t *image; /* the file's bytes as libvitrine encoded them (JPEG for a JPEG, else PNG):
                       never the input's own */
    size_t image_size;
    bool clamp;
    uint32_t shares; /* 1 + index of the texture whose file this one reuses, or 0 */
};

struct vt_model {
    const struct vt_fileset *files;
    struct vt_node *nodes;
    uint32_t node_count;
    struct vt_primitive *prims;
    uint32_t prim_count;
    struct vt_material *materials; /* model's materials: used MTL ones plus a default */
    uint32_t material_count;
    uint32_t *material_texture[VT_TEX_SLOT_COUNT]; /* per material: texture index or UINT32_MAX */
    struct vt_texture *textures;
    uint32_t texture_count;
    struct vt_model_stats stats;
    struct vt_warnings warnings;
    char *source_name;
};

enum vt_status vt_mesh_build(struct vt_model *model, const struct vt_obj *obj,
                             const uint32_t *material_map, const struct vt_convert_options *opts,
                             struct vt_error *err);

enum vt_status vt_textures_prepare(struct vt_model *model, const struct vt_limits *limits,
                                   struct vt_error *err);

#endif
