/* The thumbnail renderer: draws a glTF model (as vitrine writes it, or any glTF 2.0 file with
 * separate or embedded buffers) with OpenGL ES 3 on EGL's surfaceless platform, no display and
 * no GPU needed (Mesa's llvmpipe; a hardware driver where there is one).
 *
 * It draws with the browser viewer's shaders (shaders/mesh.vert, mesh.frag, compiled into the
 * program), the viewer's materials, lights and camera, at 4x MSAA, and encodes PNG with zlib.
 *
 *     struct vtr_renderer *r;   struct vtr_scene *s;   struct vt_error err = {0};
 *     vtr_open(&r, &err);
 *     vtr_load(r, "out/model.gltf", &s, &err);
 *     struct vtr_view v = vtr_view_default();
 *     vtr_render_png(r, s, &v, &png, &png_size, NULL, &err);
 *     vtr_scene_destroy(r, s);   vtr_destroy(r);
 *
 * The library is vitrine_render (server/render/, vitrine_render_dep in meson), built only where
 * EGL and OpenGL ES are found (have_thumbnails). It is built on libvitrine's public headers
 * alone (vitrine/image.h reads textures as the conversion did) and links EGL and GLES: the
 * vitrine CLI and vitrined-render use it, vitrined never does.
 *
 * A renderer is used by one thread at a time (its GL context is current in the thread that
 * opened it). Everything read from files is checked before GL sees it: a bad file is an error,
 * never a read out of bounds. */
#ifndef VITRINE_RENDER_H
#define VITRINE_RENDER_H

#include <vitrine/vitrine.h>

#include <stddef.h>
#include <stdint.h>

#define VTR_MIN_SIDE      16
#define VTR_MAX_SIDE      2048
#define VTR_DEFAULT_SIDE  512
#define VTR_DEFAULT_YAW   35.0 /* the viewer's start: the camera 35 degrees round to +X ... */
#define VTR_DEFAULT_PITCH 25.0 /* ... and 25 degrees above */

struct vtr_view {
    int width, height; /* VTR_MIN_SIDE .. VTR_MAX_SIDE */
    double yaw;   /* degrees: the camera's turn about the model's +Y axis, from +Z towards +X */
    double pitch; /* degrees: the camera's height above the model's XZ plane */
    float background[3];
};

/* 512 x 512, the viewer's default angle and background. */
struct vtr_view vtr_view_default(void);

struct vtr_renderer;
struct vtr_scene;

/* Starts EGL (surfaceless), makes an ES 3 context current on the calling thread and compiles
 * the shaders. Caller owns *out (vtr_destroy). */
enum vt_status vtr_open(struct vtr_renderer **out, struct vt_error *err);
/* "llvmpipe (LLVM 15.0.6, 256 bits); OpenGL ES 3.2 Mesa 22.3.6". */
const char *vtr_description(const struct vtr_renderer *r);
/* A hash of the shaders and the renderer's code version: thumbnails made by a different one
 * may differ. */
uint64_t vtr_fingerprint(const struct vtr_renderer *r);
void vtr_destroy(struct vtr_renderer *r); /* accepts NULL */

/* Reads a .gltf file, its buffers and images (relative URIs, no "..") into GL objects. Caller
 * owns *out (vtr_scene_destroy). VT_ERR_PARSE names the file and what is wrong. */
enum vt_status vtr_load(struct vtr_renderer *r, const char *gltf_path, struct vtr_scene **out,
                        struct vt_error *err);
/* vtr_load, but the file's URIs may go up the tree ("../../models/ID/model.bin", as scene.gltf
 * has them) as long as what they name is under root. EXT_mesh_gpu_instancing is read, and a
 * scene's extras (vitrine: visible, color, per-copy instances) hide and tint. */
enum vt_status vtr_load_within(struct vtr_renderer *r, const char *gltf_path, const char *root,
                               struct vtr_scene **out, struct vt_error *err);
/* Bytes of GL memory the scene holds (buffers and textures), for caches. */
size_t vtr_scene_bytes(const struct vtr_scene *s);
void vtr_scene_destroy(struct vtr_renderer *r, struct vtr_scene *s); /* accepts NULL */

/* Timings of one render, milliseconds. */
struct vtr_timing {
    double draw, read, encode;
};

/* Renders view v of s: width * height * 3 bytes of RGB, top row first, into *rgb (caller frees). */
enum vt_status vtr_render(struct vtr_renderer *r, const struct vtr_scene *s,
                          const struct vtr_view *v, uint8_t **rgb, struct vtr_timing *t,
                          struct vt_error *err);
/* vtr_render, then PNG: *png (caller frees) of *size bytes. t may be NULL. */
enum vt_status vtr_render_png(struct vtr_renderer *r, const struct vtr_scene *s,
                              const struct vtr_view *v, uint8_t **png, size_t *size,
                              struct vtr_timing *t, struct vt_error *err);

#endif
