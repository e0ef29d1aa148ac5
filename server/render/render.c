/* The thumbnail renderer (vitrine/render.h): EGL surfaceless + OpenGL ES 3, the viewer's shaders.
 * This file owns the renderer: the EGL context, the program and its fingerprint, the
 * framebuffer, and drawing a loaded scene (render_load.c reads the files into GL objects,
 * render_scene.c walks the nodes into draw items; render_internal.h is what they share).
 *
 * What it draws follows web/vitrine.js: one GL buffer per glTF bufferView, a VAO per primitive,
 * node transforms in the instance texture mesh.vert reads (5 RGBA32F texels an instance), the
 * materials as shadingOf() makes them, opaque primitives first, then blended ones back to front
 * without depth writes, the viewer's default lights and its camera framing. Where the two differ,
 * the viewer is right and these files are the bug. */
#define _GNU_SOURCE
#include "render_internal.h"

#include "shaders.h" /* the shaders/ files, embedded at build time */

#include <vitrine/image.h>     /* PNG out */
#include <vitrine/transform.h> /* the daemon's one copy of the matrix functions */

#include <EGL/eglext.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define RENDER_CODE_VERSION 1    /* bump when these files change what they draw */
#define FOV_DEGREES         45.0 /* web/vitrine.js FOV */

/* ---- EGL and the program ------------------------------------------------------------------ */

static struct material default_material(void)
{
    cJSON *m = cJSON_Parse("{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":"
                           "0.8},\"doubleSided\":true}");
    struct material out;
    vtr_shading_of(m, &out);
    cJSON_Delete(m);
    return out;
}

static enum vt_status gl_fail(struct vt_error *err, const char *what)
{
    return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "%s failed (EGL error 0x%x)", what, eglGetError());
}

static GLuint compile(GLenum kind, const char *name, const char *src, struct vt_error *err)
{
    GLuint s = glCreateShader(kind);
    glShaderSource(s, 1, &src, NULL);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[400] = "";
        glGetShaderInfoLog(s, sizeof log, NULL, log);
        vt_fail(err, VT_ERR_PARSE, name, 0, 0, "shader does not compile: %s", log);
        glDeleteShader(s);
        return 0;
    }
    return s;
}

static uint64_t fnv1a(uint64_t h, const void *data, size_t n)
{
    const unsigned char *p = data;
    for (size_t i = 0; i < n; i++)
        h = (h ^ p[i]) * 0x100000001b3ull;
    return h;
}

static enum vt_status make_program(struct vtr_renderer *r, struct vt_error *err)
{
    GLuint vs = compile(GL_VERTEX_SHADER, "shaders/mesh.vert", vtr_mesh_vert, err);
    GLuint fs = vs ? compile(GL_FRAGMENT_SHADER, "shaders/mesh.frag", vtr_mesh_frag, err) : 0;
    if (!fs) {
        glDeleteShader(vs);
        return err ? err->status : VT_ERR_PARSE;
    }
    GLuint p = glCreateProgram();
    glAttachShader(p, vs);
    glAttachShader(p, fs);
    glLinkProgram(p);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[400] = "";
        glGetProgramInfoLog(p, sizeof log, NULL, log);
        glDeleteProgram(p);
        return vt_fail(err, VT_ERR_PARSE, "shaders/mesh.vert", 0, 0, "shaders do not link: %s",
                       log);
    }
    r->program = p;
#define U(field, name) r->u.field = glGetUniformLocation(p, name)
    U(instances, "u_instances");
    U(instance_base, "u_instance_base");
    U(batch_vertices, "u_batch_vertices");
    U(view, "u_view");
    U(view_normal, "u_view_normal");
    U(projection, "u_projection");
    U(uv_transform, "u_uv_transform");
    U(point_size, "u_point_size");
    U(diffuse, "u_diffuse");
    U(specular, "u_specular");
    U(shininess, "u_shininess");
    U(emissive, "u_emissive");
    U(has_texture, "u_has_texture");
    U(texture, "u_texture");
    U(has_normals, "u_has_normals");
    U(lighting, "u_lighting");
    U(ambient_light, "u_ambient_light");
    U(light_color, "u_light_color");
    U(light_direction, "u_light_direction");
    U(alpha_cutoff, "u_alpha_cutoff");
#undef U
    return VT_OK;
}

enum vt_status vtr_open(struct vtr_renderer **out, struct vt_error *err)
{
    *out = NULL;
    struct vtr_renderer *r = calloc(1, sizeof *r);
    if (!r)
        return vt_fail_nomem(err);
    PFNEGLGETPLATFORMDISPLAYEXTPROC get_display =
        (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
    if (!get_display) {
        free(r);
        return vt_fail(err, VT_ERR_IO, NULL, 0, 0,
                       "EGL has no eglGetPlatformDisplayEXT (is Mesa's libegl-mesa0 installed?)");
    }
    r->dpy = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
    EGLint major, minor;
    if (r->dpy == EGL_NO_DISPLAY || !eglInitialize(r->dpy, &major, &minor)) {
        enum vt_status st = gl_fail(err, "eglInitialize on the surfaceless platform (is "
                                         "libgl1-mesa-dri installed?)");
        free(r);
        return st;
    }
    enum vt_status st = VT_OK;
    /* Surfaceless configs have no window bit, EGL_SURFACE_TYPE's default: ask for pbuffers. */
    static const EGLint config_attrs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                          EGL_OPENGL_ES3_BIT, EGL_NONE};
    static const EGLint ctx_attrs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0,
                                       EGL_NONE};
    EGLConfig config = NULL;
    EGLint n = 0;
    if (!eglBindAPI(EGL_OPENGL_ES_API)) {
        st = gl_fail(err, "eglBindAPI(EGL_OPENGL_ES_API)");
    } else if (!eglChooseConfig(r->dpy, config_attrs, &config, 1, &n) || n < 1) {
        st = gl_fail(err, "eglChooseConfig (OpenGL ES 3)");
    } else if ((r->ctx = eglCreateContext(r->dpy, config, EGL_NO_CONTEXT, ctx_attrs)) ==
               EGL_NO_CONTEXT) {
        st = gl_fail(err, "eglCreateContext (OpenGL ES 3.0)");
    } else if (!eglMakeCurrent(r->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, r->ctx)) {
        st = gl_fail(err, "eglMakeCurrent without a surface");
    } else {
        st = make_program(r, err);
    }
    if (st != VT_OK) {
        vtr_destroy(r);
        return st;
    }
    snprintf(r->description, sizeof r->description, "%s; %s",
             (const char *)glGetString(GL_RENDERER), (const char *)glGetString(GL_VERSION));
    uint64_t h = 0xcbf29ce484222325ull;
    h = fnv1a(h, vtr_mesh_vert, strlen(vtr_mesh_vert));
    h = fnv1a(h, vtr_mesh_frag, strlen(vtr_mesh_frag));
    int version = RENDER_CODE_VERSION;
    r->fingerprint = fnv1a(h, &version, sizeof version);
    static const uint8_t white[4] = {255, 255, 255, 255};
    glGenTextures(1, &r->white);
    glBindTexture(GL_TEXTURE_2D, r->white);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, 1, 1, 0, GL_RGBA, GL_UNSIGNED_BYTE, white);
    r->fallback = default_material();
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    *out = r;
    return VT_OK;
}

const char *vtr_description(const struct vtr_renderer *r)
{
    return r->description;
}

uint64_t vtr_fingerprint(const struct vtr_renderer *r)
{
    return r->fingerprint;
}

static void free_fbo(struct vtr_renderer *r)
{
    glDeleteFramebuffers(1, &r->msaa_fbo);
    glDeleteFramebuffers(1, &r->resolve_fbo);
    glDeleteRenderbuffers(1, &r->msaa_color);
    glDeleteRenderbuffers(1, &r->msaa_depth);
    glDeleteRenderbuffers(1, &r->resolve_color);
    r->msaa_fbo = r->resolve_fbo = r->msaa_color = r->msaa_depth = r->resolve_color = 0;
    r->fbo_w = r->fbo_h = 0;
}

void vtr_destroy(struct vtr_renderer *r)
{
    if (!r)
        return;
    if (r->ctx != EGL_NO_CONTEXT && r->ctx) {
        free_fbo(r);
        glDeleteTextures(1, &r->white);
        if (r->program)
            glDeleteProgram(r->program);
        eglMakeCurrent(r->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        eglDestroyContext(r->dpy, r->ctx);
    }
    eglTerminate(r->dpy);
    free(r);
}

/* ---- Drawing -------------------------------------------------------------------------------- */

struct vtr_view vtr_view_default(void)
{
    struct vtr_view v = {VTR_DEFAULT_SIDE,
                         VTR_DEFAULT_SIDE,
                         VTR_DEFAULT_YAW,
                         VTR_DEFAULT_PITCH,
                         {0.93f, 0.94f, 0.95f}};
    return v;
}

static enum vt_status ensure_fbo(struct vtr_renderer *r, int w, int h, struct vt_error *err)
{
    if (r->fbo_w == w && r->fbo_h == h)
        return VT_OK;
    free_fbo(r);
    glGenRenderbuffers(1, &r->msaa_color);
    glBindRenderbuffer(GL_RENDERBUFFER, r->msaa_color);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_RGBA8, w, h);
    glGenRenderbuffers(1, &r->msaa_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, r->msaa_depth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_DEPTH_COMPONENT24, w, h);
    glGenFramebuffers(1, &r->msaa_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, r->msaa_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, r->msaa_color);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, r->msaa_depth);
    GLenum a = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    glGenRenderbuffers(1, &r->resolve_color);
    glBindRenderbuffer(GL_RENDERBUFFER, r->resolve_color);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
    glGenFramebuffers(1, &r->resolve_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, r->resolve_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
                              r->resolve_color);
    GLenum b = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (a != GL_FRAMEBUFFER_COMPLETE || b != GL_FRAMEBUFFER_COMPLETE) {
        free_fbo(r);
        return vt_fail(err, VT_ERR_NOMEM, NULL, 0, 0,
                       "cannot make a %dx%d 4x MSAA framebuffer (status 0x%x, 0x%x)", w, h, a, b);
    }
    r->fbo_w = w;
    r->fbo_h = h;
    return VT_OK;
}

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

struct sorted {
    double z;
    const struct item *item;
};

static int far_first(const void *a, const void *b)
{
    double x = ((const struct sorted *)a)->z, y = ((const struct sorted *)b)->z;
    return x < y ? -1 : x > y;
}

static void set_material(struct vtr_renderer *r, const struct vtr_scene *s, const struct item *it)
{
    const struct material *m =
        it->prim->material >= 0 ? &s->materials[it->prim->material] : &r->fallback;
    glUniform4fv(r->u.diffuse, 1, m->diffuse);
    glUniform3fv(r->u.specular, 1, m->specular);
    glUniform1f(r->u.shininess, m->shininess);
    glUniform3fv(r->u.emissive, 1, m->emissive);
    glUniform1f(r->u.alpha_cutoff, m->cutoff);
    glUniformMatrix3fv(r->u.uv_transform, 1, GL_FALSE, m->uv);
    const struct texture *t = NULL;
    if (it->texture >= 0 && s->overrides[it->texture].tex)
        t = &s->overrides[it->texture]; /* a scene's, as the viewer draws it */
    else if (m->texture >= 0 && s->textures[m->texture].tex)
        t = &s->textures[m->texture];
    if (!it->prim->has_uv)
        t = NULL;
    glUniform1i(r->u.has_texture, t ? 1 : 0);
    glBindTexture(GL_TEXTURE_2D, t ? t->tex : r->white);
    glBindSampler(0, t ? t->sampler : 0);
    if (m->double_sided)
        glDisable(GL_CULL_FACE);
    else
        glEnable(GL_CULL_FACE);
}

static void draw_item(struct vtr_renderer *r, const struct item *it, bool view_mirrored)
{
    const struct prim *p = it->prim;
    glFrontFace(it->mirrored != view_mirrored ? GL_CW : GL_CCW);
    glBindVertexArray(p->vao);
    glVertexAttrib4f(3, 1, 1, 1, 1); /* COLOR_0 where the primitive has none */
    glUniform1i(r->u.has_normals, p->has_normals ? 1 : 0);
    glUniform1i(r->u.instance_base, it->base);
    if (p->index_type)
        glDrawElementsInstanced(p->mode, p->count, p->index_type, (const void *)p->index_offset,
                                it->count);
    else
        glDrawArraysInstanced(p->mode, 0, p->count, it->count);
}

/* The camera: web/vitrine.js frame() with rotation Rx(pitch) Ry(-yaw), pivot at the box's
 * centre, distance framing the bounding sphere; where the image is taller than wide, the
 * horizontal field of view frames it instead. */
static void frame_camera(const struct vtr_scene *s, const struct vtr_view *v, double *view,
                         double *proj)
{
    double center[3], radius = 0, fov = FOV_DEGREES * M_PI / 180,
                      aspect = (double)v->width / v->height;
    for (int i = 0; i < 3; i++) {
        center[i] = (s->min[i] + s->max[i]) / 2;
        radius += (s->max[i] - s->min[i]) * (s->max[i] - s->min[i]);
    }
    radius = fmax(sqrt(radius) / 2, 1e-6);
    double half = fov / 2;
    if (aspect < 1)
        half = atan(tan(half) * aspect);
    double dist = radius / sin(half) * 1.05;
    double yaw = -v->yaw * M_PI / 180, pitch = v->pitch * M_PI / 180;
    double ry[16], rx[16], tc[16];
    vt_mat4_identity(ry);
    ry[0] = cos(yaw), ry[2] = -sin(yaw), ry[8] = sin(yaw), ry[10] = cos(yaw);
    vt_mat4_identity(rx);
    rx[5] = cos(pitch), rx[6] = sin(pitch), rx[9] = -sin(pitch), rx[10] = cos(pitch);
    vt_mat4_identity(tc);
    tc[12] = -center[0], tc[13] = -center[1], tc[14] = -center[2];
    vt_mat4_multiply(view, rx, ry);
    vt_mat4_multiply(view, view, tc);
    view[14] -= dist;
    double near = fmax(fmax(dist - 2 * radius, dist * 1e-3), 1e-6), far = dist + 2 * radius;
    vt_mat4_perspective(proj, fov, aspect, near, far);
}

/* The MSAA framebuffer cleared to v's background, the program with the camera's matrices, the
 * scene's lights and its instance texture. */
static void begin_frame(struct vtr_renderer *r, const struct vtr_scene *s, const struct vtr_view *v,
                        const double *view, const double *proj)
{
    float fv[16], fp[16], fn[9];
    to_float(fv, view, 16);
    to_float(fp, proj, 16);
    /* The view's upper 3x3 is a rotation: its own inverse transpose. */
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < 3; i++)
            fn[c * 3 + i] = (float)view[c * 4 + i];

    glBindFramebuffer(GL_FRAMEBUFFER, r->msaa_fbo);
    glViewport(0, 0, v->width, v->height);
    glClearColor(v->background[0], v->background[1], v->background[2], 1);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_PRIMITIVE_RESTART_FIXED_INDEX); /* always on in WebGL 2 */
    glUseProgram(r->program);
    glUniformMatrix4fv(r->u.projection, 1, GL_FALSE, fp);
    glUniformMatrix4fv(r->u.view, 1, GL_FALSE, fv);
    glUniformMatrix3fv(r->u.view_normal, 1, GL_FALSE, fn);
    glUniform1i(r->u.instances, 1);
    glUniform1i(r->u.batch_vertices, 0);
    glUniform1i(r->u.lighting, 1);
    glUniform3fv(r->u.ambient_light, 1, s->ambient);
    glUniform3fv(r->u.light_color, 1, s->light_color);
    glUniform3fv(r->u.light_direction, 1, s->light_direction);
    glUniform1f(r->u.point_size, 4); /* the viewer's at devicePixelRatio 1 */
    glUniform1i(r->u.texture, 0);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, s->instances);
    glActiveTexture(GL_TEXTURE0);
}

/* The opaque items, with depth writes; returns how many blended ones are left to draw. */
static size_t draw_opaque(struct vtr_renderer *r, const struct vtr_scene *s, bool mirrored)
{
    glDisable(GL_BLEND);
    glDepthMask(GL_TRUE);
    size_t nblend = 0;
    for (size_t i = 0; i < s->nitems; i++) {
        const struct item *it = &s->items[i];
        const struct material *m =
            it->prim->material >= 0 ? &s->materials[it->prim->material] : NULL;
        if (m && m->blend) {
            nblend++;
            continue;
        }
        set_material(r, s, it);
        draw_item(r, it, mirrored);
    }
    return nblend;
}

/* The nblend blended items back to front (their centres' depth in view), without depth writes. */
static enum vt_status draw_blended(struct vtr_renderer *r, const struct vtr_scene *s,
                                   const double *view, bool mirrored, size_t nblend,
                                   struct vt_error *err)
{
    struct sorted *order = malloc(nblend * sizeof *order);
    if (!order)
        return vt_fail_nomem(err);
    size_t k = 0;
    for (size_t i = 0; i < s->nitems; i++) {
        const struct item *it = &s->items[i];
        if (it->prim->material < 0 || !s->materials[it->prim->material].blend)
            continue;
        double c[3];
        vt_mat4_transform_point(c, view, it->center);
        order[k].z = c[2];
        order[k++].item = it;
    }
    qsort(order, nblend, sizeof *order, far_first);
    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    for (size_t i = 0; i < nblend; i++) {
        set_material(r, s, order[i].item);
        draw_item(r, order[i].item, mirrored);
    }
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    free(order);
    return VT_OK;
}

/* The drawn frame resolved and read back into *rgb (caller frees), top row first; *t1 when the
 * read began. */
static enum vt_status read_rgb(struct vtr_renderer *r, const struct vtr_view *v, uint8_t **rgb,
                               double *t1, struct vt_error *err)
{
    glBindFramebuffer(GL_READ_FRAMEBUFFER, r->msaa_fbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, r->resolve_fbo);
    glBlitFramebuffer(0, 0, v->width, v->height, 0, 0, v->width, v->height, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, r->resolve_fbo);
    size_t w = (size_t)v->width, h = (size_t)v->height;
    uint8_t *rgba = malloc(w * h * 4), *out = malloc(w * h * 3);
    if (!rgba || !out) {
        free(rgba);
        free(out);
        return vt_fail_nomem(err);
    }
    *t1 = now_ms();
    glReadPixels(0, 0, v->width, v->height, GL_RGBA, GL_UNSIGNED_BYTE, rgba);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    GLenum e = glGetError();
    if (e != GL_NO_ERROR) {
        free(rgba);
        free(out);
        return vt_fail(err, VT_ERR_IO, NULL, 0, 0, "GL error 0x%x while drawing", e);
    }
    /* GL's rows run bottom up; PNG's top down. */
    for (size_t y = 0; y < h; y++) {
        const uint8_t *src = rgba + (h - 1 - y) * w * 4;
        uint8_t *dst = out + y * w * 3;
        for (size_t x = 0; x < w; x++) {
            dst[x * 3] = src[x * 4];
            dst[x * 3 + 1] = src[x * 4 + 1];
            dst[x * 3 + 2] = src[x * 4 + 2];
        }
    }
    free(rgba);
    *rgb = out;
    return VT_OK;
}

enum vt_status vtr_render(struct vtr_renderer *r, const struct vtr_scene *s,
                          const struct vtr_view *v, uint8_t **rgb, struct vtr_timing *t,
                          struct vt_error *err)
{
    *rgb = NULL;
    if (v->width < VTR_MIN_SIDE || v->width > VTR_MAX_SIDE || v->height < VTR_MIN_SIDE ||
        v->height > VTR_MAX_SIDE || !isfinite(v->yaw) || !isfinite(v->pitch))
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "a view of %dx%d is not drawn", v->width,
                       v->height);
    double t0 = now_ms();
    enum vt_status st = ensure_fbo(r, v->width, v->height, err);
    if (st != VT_OK)
        return st;
    double view[16], proj[16];
    frame_camera(s, v, view, proj);
    begin_frame(r, s, v, view, proj);
    bool mirrored = vt_mat4_determinant3(view) < 0;
    size_t nblend = draw_opaque(r, s, mirrored);
    if (nblend && (st = draw_blended(r, s, view, mirrored, nblend, err)) != VT_OK)
        return st;
    glBindVertexArray(0);
    double t1 = 0;
    uint8_t *out = NULL;
    if ((st = read_rgb(r, v, &out, &t1, err)) != VT_OK)
        return st;
    double t2 = now_ms();
    if (t) {
        t->draw = t1 - t0;
        t->read = t2 - t1;
    }
    *rgb = out;
    return VT_OK;
}

enum vt_status vtr_render_png(struct vtr_renderer *r, const struct vtr_scene *s,
                              const struct vtr_view *v, uint8_t **png, size_t *size,
                              struct vtr_timing *t, struct vt_error *err)
{
    *png = NULL;
    uint8_t *rgb;
    struct vtr_timing local;
    if (!t)
        t = &local;
    enum vt_status st = vtr_render(r, s, v, &rgb, t, err);
    if (st != VT_OK)
        return st;
    double t0 = now_ms();
    *png = vt_png_encode(rgb, v->width, v->height, 3, v->width * 3, 1, size);
    free(rgb);
    t->encode = now_ms() - t0;
    return *png ? VT_OK : vt_fail(err, VT_ERR_NOMEM, NULL, 0, 0, "cannot encode the PNG");
}
