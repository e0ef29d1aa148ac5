/* What render.c, render_load.c and render_scene.c share, private to the three: the renderer and
 * the scene they build and draw, the loader that reads one glTF file into a scene, and the
 * steps one file calls in another. render.c owns the GL context, the program and drawing;
 * render_load.c the files and what GL makes of them (buffers, vertex arrays, textures);
 * render_scene.c the node walk, the lights and the draw items, and the loading that runs it
 * all. Everything here is internal to vitrine_render: vitrine/render.h is its interface. */
#ifndef VITRINE_RENDER_INTERNAL_H
#define VITRINE_RENDER_INTERNAL_H

#include <vitrine/render.h>

#include <vitrine/error.h> /* vt_fail */
#include <vitrine/gltf.h>  /* the document and its checked accessors */

#include <EGL/egl.h>
#include <GLES3/gl3.h>
#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define INSTANCES_PER_ROW     400 /* mesh.vert */
#define MAX_NODES             1000000
#define MAX_OVERRIDE_TEXTURES 64          /* distinct texture overrides a scene's thumbnail draws */
#define MAX_OVERRIDE_PIXELS   (64u << 20) /* and their pixels, all together (256 MB decoded) */

struct material {
    float diffuse[4], specular[3], shininess, emissive[3], uv[9], cutoff;
    int texture; /* glTF texture index, -1: none */
    bool blend, double_sided;
};

struct vtr_renderer {
    EGLDisplay dpy;
    EGLContext ctx;
    GLuint program;
    struct {
        GLint instances, instance_base, batch_vertices, view, view_normal, projection, uv_transform,
            point_size, diffuse, specular, shininess, emissive, has_texture, texture, has_normals,
            lighting, ambient_light, light_color, light_direction, alpha_cutoff;
    } u;
    GLuint msaa_fbo, msaa_color, msaa_depth, resolve_fbo, resolve_color;
    int fbo_w, fbo_h;
    GLuint white;             /* 1x1 texture bound where a primitive has none */
    struct material fallback; /* for primitives without a material */
    char description[256];
    uint64_t fingerprint;
};

struct prim {
    GLuint vao;
    GLenum mode, index_type; /* index_type 0: drawArrays */
    GLsizei count;
    uintptr_t index_offset;
    bool has_normals, has_uv, has_bounds;
    int material;          /* -1: the default */
    double min[3], max[3]; /* its POSITION accessor's, where has_bounds */
};

struct item { /* one draw: a primitive for a run of instances */
    const struct prim *prim;
    int base, count;
    int texture; /* a scene's texture override (vtr_scene.overrides), or -1 */
    bool mirrored;
    double center[3]; /* scene space, first instance */
};

struct texture {
    GLuint tex, sampler;
};

struct vtr_scene {
    GLuint *buffers; /* per bufferView, 0 where unused */
    size_t nviews;
    struct prim *prims;
    size_t nprims;
    struct item *items;
    size_t nitems;
    struct material *materials;
    size_t nmaterials;
    struct texture *textures; /* per glTF texture; tex 0 where the image failed */
    size_t ntextures;
    GLuint instances;
    double min[3], max[3];
    size_t bytes;
    /* The lights: the viewer's defaults, or a scene's (extras.vitrine ambient and light). */
    float ambient[3], light_color[3], light_direction[3];
    struct texture *overrides; /* a scene's texture overrides (tex 0 where unreadable) */
    size_t noverrides;
};

struct file_map {
    void *data;
    size_t size;   /* bytes that may be read (a buffer's byteLength) */
    size_t mapped; /* bytes mapped, for munmap */
};

/* One glTF file being read into a scene: zeroed but for path, dir, dir_path, fs_root and err;
 * vtr_loader_destroy releases what reading it took. */
struct loader {
    const char *path; /* the .gltf, for messages */
    int dir;          /* its directory */
    char dir_path[4096];
    char fs_root[4096];      /* "": URIs stay under dir; else they may go up ("..") within it */
    struct vt_gltf_doc *doc; /* its arrays indexed (vitrine/gltf.h) */
    cJSON *root;             /* doc's tree */
    size_t nnodes, nmeshes;
    struct file_map *buffers;
    size_t nbuffers;
    struct vt_error *err;
};

/* Matrices are vitrine/transform.h's: column-major 4x4 doubles, the viewer's web/math.js twin. */
static inline void to_float(float *out, const double *in, int n)
{
    for (int i = 0; i < n; i++)
        out[i] = (float)in[i];
}

/* A non-negative integer member (def when absent); -1 when present but not one. */
static inline long long int_of(const cJSON *o, const char *key, long long def)
{
    return (long long)vt_gltf_int(o, key, def);
}

/* The bytes of a checked view (vt_gltf_read_view: within its buffer's byteLength, which
 * vtr_read_gltf checked the mapped file holds). */
static inline const uint8_t *view_data(const struct loader *ld, const struct vt_gltf_view *v)
{
    return (const uint8_t *)ld->buffers[v->buffer].data + v->offset;
}

/* ---- render_load.c ---- */

/* VT_ERR_PARSE at the .gltf's path, with the message fmt makes. */
enum vt_status vtr_bad(struct loader *ld, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
/* Accessor i, checked: every element lies inside its bufferView, itself inside its buffer. */
enum vt_status vtr_accessor(struct loader *ld, long long i, struct vt_gltf_accessor *a);
/* A glTF material as the shaders take it (web/vitrine/gltf.js shadingOf()). */
void vtr_shading_of(const cJSON *m, struct material *out);
/* Maps the .gltf (ld->path, in ld->dir), parses and checks it into ld->doc and maps its
 * buffers. */
enum vt_status vtr_read_gltf(struct loader *ld);
/* The document's bufferViews, materials, textures and meshes' primitives into s: *prim_first
 * (caller frees) holds, for each mesh and one past the last, its first primitive in s->prims. */
enum vt_status vtr_load_resources(struct loader *ld, struct vtr_scene *s, size_t **prim_first);
/* A scene's texture override: the file at uri (relative to the document, within its root) into
 * *tx, or none; *budget is what pixels overrides may still take. */
void vtr_load_override(struct loader *ld, struct vtr_scene *s, struct texture *tx, const char *uri,
                       size_t *budget, const char **warning);
/* Unmaps ld's files, frees its document and closes its directory. */
void vtr_loader_destroy(struct loader *ld);

#endif
