/* The thumbnail renderer (vitrine/render.h): EGL surfaceless + OpenGL ES 3, the viewer's shaders.
 *
 * What it draws follows web/vitrine.js: one GL buffer per glTF bufferView, a VAO per primitive,
 * node transforms in the instance texture mesh.vert reads (5 RGBA32F texels an instance), the
 * materials as shadingOf() makes them, opaque primitives first, then blended ones back to front
 * without depth writes, the viewer's default lights and its camera framing. Where the two differ,
 * the viewer is right and this file is the bug. */
#define _GNU_SOURCE
#include <vitrine/render.h>

#include "shaders.h" /* the shaders/ files, embedded at build time */

#include <vitrine/error.h>     /* vt_fail */
#include <vitrine/gltf.h>      /* the document and its checked accessors */
#include <vitrine/image.h>     /* the textures decoded as libvitrine decodes them; PNG out */
#include <vitrine/shading.h>   /* a material's specular terms, as the converter wrote them */
#include <vitrine/transform.h> /* the daemon's one copy of the matrix functions */

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define RENDER_CODE_VERSION 1 /* bump when this file changes what it draws */

#define INSTANCES_PER_ROW     400  /* mesh.vert */
#define FOV_DEGREES           45.0 /* web/vitrine.js FOV */
#define MAX_GLTF_BYTES        (64u << 20)
#define MAX_TEXTURE_SIDE      8192
#define MAX_NODES             1000000
#define MAX_OVERRIDE_TEXTURES 64          /* distinct texture overrides a scene's thumbnail draws */
#define MAX_OVERRIDE_PIXELS   (64u << 20) /* and their pixels, all together (256 MB decoded) */
#define MAX_DEPTH             64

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
    bool has_normals, has_uv, has_center;
    int material; /* -1: the default */
    double center[3];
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

static struct material default_material(void);

/* Matrices are vitrine/transform.h's: column-major 4x4 doubles, the viewer's web/math.js twin. */

static void to_float(float *out, const double *in, int n)
{
    for (int i = 0; i < n; i++)
        out[i] = (float)in[i];
}

/* ---- EGL and the program ------------------------------------------------------------------ */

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
        vtr_close(r);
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

void vtr_close(struct vtr_renderer *r)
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

/* ---- glTF ----------------------------------------------------------------------------------- */

struct file_map {
    void *data;
    size_t size;   /* bytes that may be read (a buffer's byteLength) */
    size_t mapped; /* bytes mapped, for munmap */
};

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

static enum vt_status bad(struct loader *ld, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
static enum vt_status bad(struct loader *ld, const char *fmt, ...)
{
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return vt_fail(ld->err, VT_ERR_PARSE, ld->path, 0, 0, "%s", msg);
}

/* A document check's failure as ours: the .gltf's path, then where in it (the JSON path). */
static enum vt_status doc_bad(struct loader *ld, const struct vt_error *e)
{
    if (e->status != VT_ERR_PARSE)
        return vt_fail(ld->err, e->status, e->file[0] ? e->file : NULL, e->line, e->column, "%s",
                       e->message);
    if (!e->file[0])
        return bad(ld, "%s", e->message);
    return bad(ld, "%s: %s", e->file, e->message);
}

/* A JSON number as a non-negative index, -1 when it is not one (or too large to be one). */
static long long index_of(const cJSON *v)
{
    return cJSON_IsNumber(v) && v->valuedouble >= 0 && v->valuedouble < 2147483648.0 &&
                   v->valuedouble == floor(v->valuedouble)
               ? (long long)v->valuedouble
               : -1;
}

/* A non-negative integer member (def when absent); -1 when present but not one. */
static long long int_of(const cJSON *o, const char *key, long long def)
{
    return (long long)vt_gltf_int(o, key, def);
}

static double number_of(const cJSON *o, const char *key, double def)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsNumber(v) && isfinite(v->valuedouble) ? v->valuedouble : def;
}

/* A relative URI naming a file under the glTF's directory: no scheme, no absolute path, no ".."
 * segment, no percent escapes we would have to decode. */
static bool uri_ok(const char *u, bool up)
{
    if (!u || !u[0] || u[0] == '/' || strchr(u, ':') || strchr(u, '%') || strchr(u, '\\') ||
        strlen(u) > 1024)
        return false;
    for (const char *s = u; *s;) {
        const char *e = strchr(s, '/');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        if (n == 0 || (n == 2 && s[0] == '.' && s[1] == '.' && !up))
            return false;
        s += n + (e ? 1 : 0);
    }
    return true;
}

/* Maps a file under the glTF's directory, read-only. */
static enum vt_status map_file(struct loader *ld, const char *uri, struct file_map *m)
{
    if (!uri_ok(uri, ld->fs_root[0] != 0))
        return bad(ld, "'%s' is not a relative file name (data: and remote URIs are not read)",
                   uri ? uri : "");
    int fd;
    if (ld->fs_root[0] && strstr(uri, "..")) {
        /* Up the tree, but never out of root: resolved first, then checked. */
        char joined[8400], real[PATH_MAX];
        snprintf(joined, sizeof joined, "%s/%s", ld->dir_path, uri);
        size_t rn = strlen(ld->fs_root);
        if (!realpath(joined, real) || strncmp(real, ld->fs_root, rn) != 0 || real[rn] != '/')
            return vt_fail(ld->err, VT_ERR_IO, uri, 0, 0,
                           "cannot open (referenced by %s): not a file under %s", ld->path,
                           ld->fs_root);
        fd = open(real, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    } else {
        fd = openat(ld->dir, uri, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    }
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        int e = fd < 0 ? errno : EINVAL;
        if (fd >= 0)
            close(fd);
        return vt_fail(ld->err, VT_ERR_IO, uri, 0, 0, "cannot open (referenced by %s): %s",
                       ld->path, strerror(e));
    }
    m->size = m->mapped = (size_t)st.st_size;
    m->data = m->size ? mmap(NULL, m->size, PROT_READ, MAP_PRIVATE, fd, 0) : NULL;
    close(fd);
    if (m->size && m->data == MAP_FAILED) {
        m->data = NULL;
        m->size = m->mapped = 0;
        return vt_fail(ld->err, VT_ERR_IO, uri, 0, 0, "cannot map: %s", strerror(errno));
    }
    return VT_OK;
}

/* The bytes of a checked view (vt_gltf_read_view: within its buffer's byteLength, which
 * load() checked the mapped file holds). */
static const uint8_t *view_data(const struct loader *ld, const struct vt_gltf_view *v)
{
    return (const uint8_t *)ld->buffers[v->buffer].data + v->offset;
}

/* bufferView i: its bytes, checked against its buffer. */
static enum vt_status view_bytes(struct loader *ld, long long i, const uint8_t **p, size_t *n)
{
    struct vt_gltf_view v;
    struct vt_error e = {0};
    if (vt_gltf_read_view(ld->doc, i, &v, &e) != VT_OK)
        return doc_bad(ld, &e);
    *p = view_data(ld, &v);
    *n = (size_t)v.length;
    return VT_OK;
}

/* Accessor i, checked: every element lies inside its bufferView, itself inside its buffer. */
static enum vt_status accessor(struct loader *ld, long long i, struct vt_gltf_accessor *a)
{
    struct vt_error e = {0};
    if (vt_gltf_read_accessor(ld->doc, i, a, &e) != VT_OK)
        return doc_bad(ld, &e);
    return VT_OK;
}

/* Every index below vertices, or the fixed primitive-restart value of its type. */
static bool indices_ok(const struct loader *ld, const struct vt_gltf_accessor *a, size_t vertices)
{
    const uint8_t *p = view_data(ld, &a->v) + a->offset;
    size_t count = a->count, bad_at = SIZE_MAX;
    if (a->component_type == GL_UNSIGNED_BYTE) {
        for (size_t i = 0; i < count && bad_at == SIZE_MAX; i++)
            if (p[i * a->stride] >= vertices && p[i * a->stride] != 0xff)
                bad_at = i;
    } else if (a->component_type == GL_UNSIGNED_SHORT) {
        for (size_t i = 0; i < count; i++) {
            uint16_t v;
            memcpy(&v, p + i * a->stride, 2);
            if (v >= vertices && v != 0xffff) {
                bad_at = i;
                break;
            }
        }
    } else {
        for (size_t i = 0; i < count; i++) {
            uint32_t v;
            memcpy(&v, p + i * a->stride, 4);
            if (v >= vertices && v != 0xffffffffu) {
                bad_at = i;
                break;
            }
        }
    }
    return bad_at == SIZE_MAX;
}

static GLuint view_buffer(struct loader *ld, struct vtr_scene *s, long long view,
                          enum vt_status *st)
{
    if (s->buffers[view])
        return s->buffers[view];
    const uint8_t *p;
    size_t n;
    *st = view_bytes(ld, view, &p, &n);
    if (*st != VT_OK)
        return 0;
    GLuint b;
    glGenBuffers(1, &b);
    glBindBuffer(GL_COPY_WRITE_BUFFER, b);
    glBufferData(GL_COPY_WRITE_BUFFER, (GLsizeiptr)n, p, GL_STATIC_DRAW);
    glBindBuffer(GL_COPY_WRITE_BUFFER, 0);
    if (glGetError() == GL_OUT_OF_MEMORY) {
        glDeleteBuffers(1, &b);
        *st = vt_fail(ld->err, VT_ERR_NOMEM, ld->path, 0, 0, "out of GL memory for bufferView %lld",
                      view);
        return 0;
    }
    s->buffers[view] = b;
    s->bytes += n;
    return b;
}

/* Sets attribute loc from accessor index idx (of at least vertices elements). */
static enum vt_status attribute(struct loader *ld, struct vtr_scene *s, GLuint loc, long long idx,
                                size_t vertices, const char *name, bool vec3_float,
                                struct vt_gltf_accessor *out)
{
    struct vt_gltf_accessor a;
    enum vt_status st = accessor(ld, idx, &a);
    if (st != VT_OK)
        return st;
    bool ok = vec3_float ? a.component_type == GL_FLOAT && a.components == 3
                         : (a.component_type == GL_FLOAT ||
                            (a.normalized && (a.component_type == GL_UNSIGNED_BYTE ||
                                              a.component_type == GL_UNSIGNED_SHORT)));
    if (!ok)
        return bad(ld, "accessor %lld: a %s of this component type is not supported", idx, name);
    if (vertices && a.count < vertices)
        return bad(ld, "accessor %lld: %s has %zu elements, POSITION %zu", idx, name, a.count,
                   vertices);
    GLuint b = view_buffer(ld, s, a.view, &st);
    if (!b)
        return st;
    glBindBuffer(GL_ARRAY_BUFFER, b);
    glEnableVertexAttribArray(loc);
    glVertexAttribPointer(loc, a.components, a.component_type, a.normalized, (GLsizei)a.stride,
                          (const void *)(uintptr_t)a.offset);
    if (out)
        *out = a;
    return VT_OK;
}

static enum vt_status load_primitive(struct loader *ld, struct vtr_scene *s, const cJSON *p,
                                     struct prim *out, long long mesh, long long index)
{
    struct vt_gltf_primitive gp;
    struct vt_error e = {0};
    if (vt_gltf_read_primitive(ld->doc, p, mesh, index, &gp, &e) != VT_OK)
        return doc_bad(ld, &e);
    long long pos = vt_gltf_attribute(&gp, "POSITION");
    if (pos < 0)
        return bad(ld, "mesh %lld has a primitive without POSITION", mesh);
    glGenVertexArrays(1, &out->vao);
    glBindVertexArray(out->vao);
    out->mode = (GLenum)gp.mode;
    struct vt_gltf_accessor a;
    enum vt_status st = attribute(ld, s, 0, pos, 0, "POSITION", true, &a);
    if (st != VT_OK)
        return st;
    size_t vertices = a.count;
    if (a.has_bounds) {
        out->has_center = true;
        for (int i = 0; i < 3; i++)
            out->center[i] = (a.min[i] + a.max[i]) / 2;
    }
    long long nrm = vt_gltf_attribute(&gp, "NORMAL"), uv = vt_gltf_attribute(&gp, "TEXCOORD_0"),
              col = vt_gltf_attribute(&gp, "COLOR_0");
    if (nrm >= 0) {
        if ((st = attribute(ld, s, 1, nrm, vertices, "NORMAL", true, NULL)) != VT_OK)
            return st;
        out->has_normals = true;
    }
    if (uv >= 0) {
        struct vt_gltf_accessor t;
        if ((st = attribute(ld, s, 2, uv, vertices, "TEXCOORD_0", false, &t)) != VT_OK)
            return st;
        if (t.components != 2)
            return bad(ld, "accessor %lld: TEXCOORD_0 is not VEC2", uv);
        out->has_uv = true;
    }
    if (col >= 0) {
        struct vt_gltf_accessor c;
        if ((st = attribute(ld, s, 3, col, vertices, "COLOR_0", false, &c)) != VT_OK)
            return st;
        if (c.components < 3)
            return bad(ld, "accessor %lld: COLOR_0 is not VEC3 or VEC4", col);
    }
    long long idx = gp.indices;
    if (idx < 0) {
        out->count = (GLsizei)(vertices > INT32_MAX ? INT32_MAX : vertices);
    } else {
        struct vt_gltf_accessor ia;
        if ((st = accessor(ld, idx, &ia)) != VT_OK)
            return st;
        if (ia.components != 1 ||
            (ia.component_type != GL_UNSIGNED_BYTE && ia.component_type != GL_UNSIGNED_SHORT &&
             ia.component_type != GL_UNSIGNED_INT) ||
            ia.stride != ia.element_size)
            return bad(ld, "accessor %lld: indices must be tightly packed unsigned integers", idx);
        if (ia.count > INT32_MAX)
            return bad(ld, "accessor %lld: too many indices", idx);
        if (!indices_ok(ld, &ia, vertices))
            return bad(ld, "accessor %lld: an index is not below the %zu vertices", idx, vertices);
        GLuint b = view_buffer(ld, s, ia.view, &st);
        if (!b)
            return st;
        glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, b);
        out->index_type = ia.component_type;
        out->index_offset = ia.offset;
        out->count = (GLsizei)ia.count;
    }
    out->material = (int)gp.material; /* -1: none; checked against the materials */
    glBindVertexArray(0);
    return VT_OK;
}

/* A glTF material as the shaders take it (web/vitrine/gltf.js shadingOf()): the specular terms
 * the converter wrote into its extras.vitrine, or, where it has none, resolved as the converter
 * would have (vitrine/shading.h). */
static void shading_of(const cJSON *m, struct material *out)
{
    const cJSON *pbr = cJSON_GetObjectItemCaseSensitive(m, "pbrMetallicRoughness");
    double base[4] = {1, 1, 1, 1};
    vt_gltf_numbers(pbr, "baseColorFactor", base, 4);
    struct vt_shading sh;
    vt_shading_read(&sh, m);
    to_float(out->specular, sh.specular, 3);
    out->shininess = (float)sh.shininess;
    to_float(out->diffuse, base, 4);
    double e[3] = {0, 0, 0};
    vt_gltf_numbers(m, "emissiveFactor", e, 3);
    to_float(out->emissive, e, 3);
    const cJSON *tex = cJSON_GetObjectItemCaseSensitive(pbr, "baseColorTexture");
    out->texture = tex ? (int)int_of(tex, "index", -1) : -1;
    const cJSON *ext = cJSON_GetObjectItemCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(tex, "extensions"), "KHR_texture_transform");
    double off[2] = {0, 0}, sc[2] = {1, 1};
    vt_gltf_numbers(ext, "offset", off, 2);
    vt_gltf_numbers(ext, "scale", sc, 2);
    double rot = number_of(ext, "rotation", 0), c = cos(rot), s = sin(rot);
    double uv[9] = {c * sc[0], -s * sc[0], 0, s * sc[1], c * sc[1], 0, off[0], off[1], 1};
    to_float(out->uv, uv, 9);
    const char *mode = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(m, "alphaMode"));
    out->blend = mode && !strcmp(mode, "BLEND");
    out->cutoff = mode && !strcmp(mode, "MASK") ? (float)number_of(m, "alphaCutoff", 0.5) : -1;
    out->double_sided = cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(m, "doubleSided"));
}

static struct material default_material(void)
{
    cJSON *m = cJSON_Parse("{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":"
                           "0.8},\"doubleSided\":true}");
    struct material out;
    shading_of(m, &out);
    cJSON_Delete(m);
    return out;
}

static bool filter_ok(long long f, bool min)
{
    return f == GL_NEAREST || f == GL_LINEAR ||
           (min && (f == GL_NEAREST_MIPMAP_NEAREST || f == GL_LINEAR_MIPMAP_NEAREST ||
                    f == GL_NEAREST_MIPMAP_LINEAR || f == GL_LINEAR_MIPMAP_LINEAR));
}

static bool wrap_ok(long long w)
{
    return w == GL_REPEAT || w == GL_CLAMP_TO_EDGE || w == GL_MIRRORED_REPEAT;
}

/* tx's sampler as the glTF sampler sm says (NULL: the defaults, trilinear and repeating). */
static void make_sampler(struct texture *tx, const cJSON *sm)
{
    long long mag = int_of(sm, "magFilter", GL_LINEAR),
              min = int_of(sm, "minFilter", GL_LINEAR_MIPMAP_LINEAR);
    long long ws = int_of(sm, "wrapS", GL_REPEAT), wt = int_of(sm, "wrapT", GL_REPEAT);
    glGenSamplers(1, &tx->sampler);
    glSamplerParameteri(tx->sampler, GL_TEXTURE_MAG_FILTER,
                        filter_ok(mag, false) ? (GLint)mag : GL_LINEAR);
    glSamplerParameteri(tx->sampler, GL_TEXTURE_MIN_FILTER,
                        filter_ok(min, true) ? (GLint)min : GL_LINEAR_MIPMAP_LINEAR);
    glSamplerParameteri(tx->sampler, GL_TEXTURE_WRAP_S, wrap_ok(ws) ? (GLint)ws : GL_REPEAT);
    glSamplerParameteri(tx->sampler, GL_TEXTURE_WRAP_T, wrap_ok(wt) ? (GLint)wt : GL_REPEAT);
}

/* An image (bytes: NULL when it could not be read) decoded into tx->tex with mipmaps; false (and
 * *warning) when it is not drawn. */
static bool upload_image(struct vtr_scene *s, struct texture *tx, const uint8_t *bytes, size_t n,
                         size_t *budget, const char **warning)
{
    int w = 0, h = 0, comp;
    uint8_t *px = NULL;
    if (!bytes) {
        *warning = "an image could not be read";
    } else if (vt_image_kind(bytes, n) == VT_IMAGE_OTHER) {
        /* The converter writes PNG and JPEG only: stb's BMP and TGA readers are never run. */
        *warning = "an image is neither a PNG nor a JPEG";
    } else if (!vt_image_info(bytes, n, &w, &h, &comp) || w > MAX_TEXTURE_SIDE ||
               h > MAX_TEXTURE_SIDE) {
        *warning = "an image is not a PNG, JPEG, BMP or TGA of at most 8192x8192";
    } else if (budget && (size_t)w * (size_t)h > *budget) {
        *warning = "the scene's texture overrides are more pixels than a thumbnail draws";
    } else if (!(px = vt_image_decode_rgba(bytes, n, &w, &h))) {
        *warning = "an image could not be decoded";
    }
    if (!px)
        return false;
    glGenTextures(1, &tx->tex);
    glBindTexture(GL_TEXTURE_2D, tx->tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, px);
    glGenerateMipmap(GL_TEXTURE_2D);
    free(px);
    s->bytes += (size_t)w * (size_t)h * 4 * 4 / 3;
    if (budget)
        *budget -= (size_t)w * (size_t)h;
    return true;
}

/* A scene's texture override: the file at uri (relative to the document, within its root),
 * with the sampler the viewer gives one (trilinear, repeating). Unreadable: none (the
 * geometry keeps its own texture, as in the viewer when the override fails to load). */
static void load_override(struct loader *ld, struct vtr_scene *s, struct texture *tx,
                          const char *uri, size_t *budget, const char **warning)
{
    /* Only a texture the converter wrote (NAME.png or NAME.jpg beside a model.gltf), never
     * another of the model's files (model.bin holds bytes an upload chose) read as an image. */
    size_t ul = strlen(uri);
    if (ul < 5 || (strcmp(uri + ul - 4, ".png") != 0 && strcmp(uri + ul - 4, ".jpg") != 0)) {
        *warning = "a texture override names no texture of a model";
        return;
    }
    struct file_map m = {0};
    struct vt_error quiet = {0};
    struct vt_error *keep = ld->err;
    ld->err = &quiet;
    bool mapped = map_file(ld, uri, &m) == VT_OK;
    ld->err = keep;
    bool ok = upload_image(s, tx, mapped ? m.data : NULL, m.size, budget, warning);
    if (m.data)
        munmap(m.data, m.mapped);
    if (!ok)
        return;
    make_sampler(tx, NULL);
}

/* Texture i: its image decoded and uploaded with mipmaps, its sampler. An image that cannot be
 * read leaves the texture empty (drawn without it, as the viewer does), not the model unread. */
static void load_texture(struct loader *ld, struct vtr_scene *s, size_t i, const cJSON *t,
                         const char **warning)
{
    const cJSON *images = cJSON_GetObjectItemCaseSensitive(ld->root, "images");
    long long source = int_of(t, "source", -1);
    const cJSON *img =
        source >= 0 && source < INT32_MAX ? cJSON_GetArrayItem(images, (int)source) : NULL;
    if (!img)
        return;
    const uint8_t *bytes = NULL;
    size_t n = 0;
    struct file_map m = {0};
    struct vt_error quiet = {0};
    struct vt_error *keep = ld->err;
    ld->err = &quiet;
    const char *uri = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(img, "uri"));
    long long view = int_of(img, "bufferView", -2);
    if (uri && map_file(ld, uri, &m) == VT_OK) {
        bytes = m.data;
        n = m.size;
    } else if (!uri && view >= 0) {
        view_bytes(ld, view, &bytes, &n);
    }
    ld->err = keep;
    struct texture *tx = &s->textures[i];
    bool ok = upload_image(s, tx, bytes, n, NULL, warning);
    if (m.data)
        munmap(m.data, m.mapped);
    if (!ok)
        return;
    const cJSON *samplers = cJSON_GetObjectItemCaseSensitive(ld->root, "samplers");
    long long si = int_of(t, "sampler", -1);
    const cJSON *sm = si >= 0 && si < INT32_MAX ? cJSON_GetArrayItem(samplers, (int)si) : NULL;
    make_sampler(tx, sm);
}

struct node_ref {
    long long mesh;
    bool mirrored;
    double matrix[16];
    float tint[4]; /* a = 1: drawn in rgb (a scene's colour override) */
    int texture;   /* a scene's texture override (index into walk.uris), or -1 */
};

struct walk {
    struct loader *ld;
    struct node_ref *refs;
    size_t count, cap, visits;
    unsigned char *on_path; /* nodes between the root and the one walked: a cycle if seen */
    const char *uris[MAX_OVERRIDE_TEXTURES]; /* texture overrides' files (in ld->root) */
    size_t nuris;
};

/* "RRGGBB" (or "#RRGGBB", the string under key in o) into rgb; false when there is none. */
static bool rgb_of(const cJSON *o, const char *key, float *rgb)
{
    const char *c = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(o, key));
    if (c && c[0] == '#')
        c++;
    if (!c || strlen(c) != 6 || strspn(c, "0123456789abcdefABCDEF") != 6)
        return false;
    unsigned long v = strtoul(c, NULL, 16);
    for (int i = 0; i < 3; i++)
        rgb[i] = (float)((v >> (16 - 8 * i)) & 0xff) / 255.0f;
    return true;
}

/* The colour of a scene's override into tint (a = 1); false when there is none. */
static bool tint_of(const cJSON *o, float *tint)
{
    if (!rgb_of(o, "color", tint))
        return false;
    tint[3] = 1;
    return true;
}

static bool hidden(const cJSON *o)
{
    return cJSON_IsFalse(cJSON_GetObjectItemCaseSensitive(o, "visible"));
}

static enum vt_status add_ref(struct walk *w, long long mesh, const double *m, const float *tint,
                              int texture)
{
    if (w->count == w->cap) {
        size_t cap = w->cap ? w->cap * 2 : 64;
        struct node_ref *r = realloc(w->refs, cap * sizeof *r);
        if (!r)
            return vt_fail_nomem(w->ld->err);
        w->refs = r;
        w->cap = cap;
    }
    struct node_ref *r = &w->refs[w->count++];
    r->mesh = mesh;
    r->mirrored = vt_mat4_determinant3(m) < 0;
    memcpy(r->matrix, m, sizeof r->matrix);
    memcpy(r->tint, tint, sizeof r->tint);
    r->texture = texture;
    return VT_OK;
}

/* An EXT_mesh_gpu_instancing attribute: count elements of comps floats, malloc'd. */
static float *instance_floats(struct loader *ld, const cJSON *attrs, const char *name, int comps,
                              size_t *count, enum vt_status *st)
{
    *st = VT_OK;
    long long idx = int_of(attrs, name, -2);
    if (idx == -2)
        return NULL;
    struct vt_gltf_accessor a;
    if ((*st = accessor(ld, idx, &a)) != VT_OK)
        return NULL;
    if (a.component_type != GL_FLOAT || a.components != comps) {
        *st = bad(ld, "accessor %lld: EXT_mesh_gpu_instancing %s must be float VEC%d", idx, name,
                  comps);
        return NULL;
    }
    const uint8_t *p = view_data(ld, &a.v);
    float *out = malloc(a.count * (size_t)comps * sizeof *out);
    if (!out) {
        *st = vt_fail_nomem(ld->err);
        return NULL;
    }
    for (size_t i = 0; i < a.count; i++)
        memcpy(out + i * (size_t)comps, p + a.offset + i * a.stride, (size_t)comps * sizeof *out);
    *count = a.count;
    return out;
}

/* The texture override of node under overrides ({name: {texture, uri}}: the uri, relative to the
 * document, scene.c adds for a stored model's file) as an index into w->uris, or -1. */
static int override_texture(struct walk *w, const cJSON *overrides, const cJSON *node)
{
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
    if (!name || !cJSON_IsObject(overrides))
        return -1;
    const char *uri = cJSON_GetStringValue(
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(overrides, name), "uri"));
    if (!uri)
        return -1;
    for (size_t i = 0; i < w->nuris; i++)
        if (!strcmp(w->uris[i], uri))
            return (int)i;
    if (w->nuris == MAX_OVERRIDE_TEXTURES)
        return -1; /* drawn with its own texture */
    w->uris[w->nuris] = uri;
    return (int)w->nuris++;
}

/* The tint of the node named name under overrides ({name: {color}}), else tint. */
static void override_tint(const cJSON *overrides, const cJSON *node, const float *tint, float *out)
{
    memcpy(out, tint, 4 * sizeof *out);
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(node, "name"));
    if (name && cJSON_IsObject(overrides))
        tint_of(cJSON_GetObjectItemCaseSensitive(overrides, name), out);
}

/* Node index and its subtree under parent's matrix. A scene's extras (vitrine: visible,
 * color, overrides per geometry and per-copy instances for instanced nodes) hide or tint what
 * they say: a geometry's own colour before its instance's, as in the viewer. */
static enum vt_status walk_node(struct walk *w, long long index, const double *parent, int depth,
                                const cJSON *copies, const float *tint_in, const cJSON *overrides)
{
    const cJSON *n = vt_gltf_element(w->ld->doc, VT_GLTF_NODES, index);
    if (!cJSON_IsObject(n))
        return bad(w->ld, "node %lld does not exist", index);
    if (depth > MAX_DEPTH || w->on_path[index])
        return bad(w->ld, "node %lld is part of a cycle or nested deeper than %d", index,
                   MAX_DEPTH);
    /* A node reached twice (listed twice, or the child of two) is drawn twice, as the viewer
     * does; a bound on visits keeps such sharing from exploding. */
    if (++w->visits > MAX_NODES)
        return bad(w->ld, "more than %d node instances", MAX_NODES);
    const cJSON *vx =
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(n, "extras"), "vitrine");
    if (hidden(vx))
        return VT_OK;
    float tint[4];
    memcpy(tint, tint_in, sizeof tint);
    tint_of(vx, tint);
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(vx, "instances");
    if (cJSON_IsArray(list))
        copies = list;
    const cJSON *own = cJSON_GetObjectItemCaseSensitive(vx, "overrides");
    if (cJSON_IsObject(own))
        overrides = own;
    double local[16];
    if (!vt_gltf_numbers(n, "matrix", local, 16)) {
        double t[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, sc[3] = {1, 1, 1};
        vt_gltf_numbers(n, "translation", t, 3);
        vt_gltf_numbers(n, "rotation", q, 4);
        vt_gltf_numbers(n, "scale", sc, 3);
        vt_mat4_compose(local, t, q, sc);
    }
    double m[16];
    if (parent)
        vt_mat4_multiply(m, parent, local);
    else
        memcpy(m, local, sizeof m);
    long long mesh = int_of(n, "mesh", -2);
    enum vt_status st = VT_OK;
    if (mesh != -2) {
        if (mesh < 0 || (size_t)mesh >= w->ld->nmeshes)
            return bad(w->ld, "node %lld: mesh %lld does not exist", index, mesh);
        const cJSON *attrs = cJSON_GetObjectItemCaseSensitive(
            cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(n, "extensions"),
                                             "EXT_mesh_gpu_instancing"),
            "attributes");
        if (attrs) {
            size_t nt = 0, nr = 0, ns = 0;
            enum vt_status s1, s2, s3;
            float *t = instance_floats(w->ld, attrs, "TRANSLATION", 3, &nt, &s1);
            float *r = instance_floats(w->ld, attrs, "ROTATION", 4, &nr, &s2);
            float *sc = instance_floats(w->ld, attrs, "SCALE", 3, &ns, &s3);
            size_t count = t ? nt : r ? nr : ns;
            st = s1 ? s1 : s2 ? s2 : s3;
            if (!st && ((t && nt != count) || (r && nr != count) || (sc && ns != count)))
                st = bad(w->ld, "node %lld: its instancing attributes differ in count", index);
            if (!st && w->count + count > MAX_NODES)
                st = bad(w->ld, "more than %d instances", MAX_NODES);
            for (size_t i = 0; !st && i < count; i++) {
                const cJSON *copy = cJSON_GetArrayItem(copies, (int)i);
                if (hidden(copy))
                    continue;
                float ti[4], tc[4];
                memcpy(tc, tint, sizeof tc);
                tint_of(copy, tc);
                const cJSON *co = cJSON_GetObjectItemCaseSensitive(copy, "overrides");
                override_tint(co, n, tc, ti);
                double tt[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, ss[3] = {1, 1, 1}, im[16], mm[16];
                for (int k = 0; k < 3; k++) {
                    if (t)
                        tt[k] = t[i * 3 + k];
                    if (sc)
                        ss[k] = sc[i * 3 + k];
                }
                if (r)
                    for (int k = 0; k < 4; k++)
                        q[k] = r[i * 4 + k];
                vt_mat4_compose(im, tt, q, ss);
                vt_mat4_multiply(mm, m, im);
                st = add_ref(w, mesh, mm, ti, override_texture(w, co, n));
            }
            free(t);
            free(r);
            free(sc);
        } else {
            float tn[4];
            override_tint(overrides, n, tint, tn);
            st = add_ref(w, mesh, m, tn, override_texture(w, overrides, n));
        }
        if (st)
            return st;
    }
    const cJSON *c;
    w->on_path[index] = 1;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(n, "children")) {
        st = walk_node(w, index_of(c), m, depth + 1, copies, tint, overrides);
        if (st != VT_OK)
            return st;
    }
    w->on_path[index] = 0;
    return VT_OK;
}

static int ref_order(const void *a, const void *b)
{
    const struct node_ref *x = a, *y = b;
    if (x->mesh != y->mesh)
        return x->mesh < y->mesh ? -1 : 1;
    if (x->mirrored != y->mirrored)
        return (int)x->mirrored - (int)y->mirrored;
    return x->texture - y->texture;
}

/* The viewer's lights (vitrine.js: ambient 0.35, a light of 0.85 from (0.4, 0.7, 0.6) in view
 * space), or those a scene's extras.vitrine give (ambient RRGGBB, light {direction, color}). */
static void scene_lights(struct vtr_scene *s, const cJSON *scene)
{
    static const double dir[3] = {0.4, 0.7, 0.6};
    double d[3];
    memcpy(d, dir, sizeof d);
    for (int i = 0; i < 3; i++)
        s->ambient[i] = 0.35f, s->light_color[i] = 0.85f;
    const cJSON *vx = cJSON_GetObjectItemCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(scene, "extras"), "vitrine");
    const cJSON *light = cJSON_GetObjectItemCaseSensitive(vx, "light");
    rgb_of(vx, "ambient", s->ambient);
    rgb_of(light, "color", s->light_color);
    double q[3];
    if (vt_gltf_numbers(light, "direction", q, 3) && (q[0] || q[1] || q[2]))
        memcpy(d, q, sizeof d);
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(l > 1e-150) || !isfinite(l)) { /* too short to have a direction (1e-200, 0, 0) */
        memcpy(d, dir, sizeof d);
        l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    for (int i = 0; i < 3; i++)
        s->light_direction[i] = (float)(d[i] / l);
}

/* Nodes with meshes, sorted by mesh (then mirrored last), are the instances: consecutive ids
 * per mesh, so each primitive draws all its copies in one instanced call per handedness. */
static enum vt_status build_items(struct loader *ld, struct vtr_scene *s, size_t *prim_first)
{
    static const float no_tint[4] = {0, 0, 0, 0};
    size_t nn = ld->nnodes;
    if (nn > MAX_NODES)
        return bad(ld, "%zu nodes: at most %d are drawn", nn, MAX_NODES);
    struct walk w = {ld, NULL, 0, 0, 0, calloc(nn + 1, 1), {0}, 0};
    if (!w.on_path)
        return vt_fail_nomem(ld->err);
    enum vt_status st = VT_OK;
    const cJSON *scenes = cJSON_GetObjectItemCaseSensitive(ld->root, "scenes");
    long long si = int_of(ld->root, "scene", 0);
    const cJSON *scene = si >= 0 && si < INT32_MAX ? cJSON_GetArrayItem(scenes, (int)si) : NULL;
    scene_lights(s, scene);
    if (scene) {
        const cJSON *r;
        cJSON_ArrayForEach(r, cJSON_GetObjectItemCaseSensitive(scene, "nodes")) {
            if ((st = walk_node(&w, index_of(r), NULL, 0, NULL, no_tint, NULL)) != VT_OK)
                break;
        }
    } else {
        /* No scene: every node that is no other's child is a root. */
        unsigned char *child = calloc(nn + 1, 1);
        if (!child) {
            free(w.on_path);
            return vt_fail_nomem(ld->err);
        }
        for (size_t i = 0; i < nn; i++) {
            const cJSON *c;
            cJSON_ArrayForEach(
                c, cJSON_GetObjectItemCaseSensitive(
                       vt_gltf_element(ld->doc, VT_GLTF_NODES, (int64_t)i), "children")) {
                long long ci = index_of(c);
                if (ci >= 0 && (size_t)ci < nn)
                    child[ci] = 1;
            }
        }
        for (size_t i = 0; i < nn && st == VT_OK; i++)
            if (!child[i])
                st = walk_node(&w, (long long)i, NULL, 0, NULL, no_tint, NULL);
        free(child);
    }
    free(w.on_path);
    if (st != VT_OK) {
        free(w.refs);
        return st;
    }
    if (w.count)
        qsort(w.refs, w.count, sizeof *w.refs, ref_order);
    if (w.nuris) {
        s->overrides = calloc(w.nuris, sizeof *s->overrides);
        if (!s->overrides) {
            free(w.refs);
            return vt_fail_nomem(ld->err);
        }
        s->noverrides = w.nuris;
        const char *warning = NULL;
        size_t budget = MAX_OVERRIDE_PIXELS;
        for (size_t i = 0; i < w.nuris; i++)
            load_override(ld, s, &s->overrides[i], w.uris[i], &budget, &warning);
    }
    /* The instance texture: the node's matrix, then no tint. */
    size_t rows = (w.count + INSTANCES_PER_ROW - 1) / INSTANCES_PER_ROW;
    if (!rows)
        rows = 1;
    float *tex = calloc(rows * INSTANCES_PER_ROW * 20, sizeof *tex);
    size_t items_cap = 16, nitems = 0;
    struct item *items = malloc(items_cap * sizeof *items);
    if (!tex || !items) {
        free(tex);
        free(items);
        free(w.refs);
        return vt_fail_nomem(ld->err);
    }
    for (int i = 0; i < 3; i++) {
        s->min[i] = INFINITY;
        s->max[i] = -INFINITY;
    }
    for (size_t i = 0; i < w.count; i++) {
        to_float(tex + i * 20, w.refs[i].matrix, 16);
        memcpy(tex + i * 20 + 16, w.refs[i].tint, 4 * sizeof *tex);
    }
    for (size_t i = 0; i < w.count;) {
        size_t j = i;
        while (j < w.count && w.refs[j].mesh == w.refs[i].mesh &&
               w.refs[j].mirrored == w.refs[i].mirrored && w.refs[j].texture == w.refs[i].texture)
            j++;
        size_t first = prim_first[w.refs[i].mesh], last = prim_first[w.refs[i].mesh + 1];
        for (size_t k = first; k < last; k++) {
            if (nitems == items_cap) {
                items_cap *= 2;
                struct item *grown = realloc(items, items_cap * sizeof *items);
                if (!grown) {
                    free(tex);
                    free(items);
                    free(w.refs);
                    return vt_fail_nomem(ld->err);
                }
                items = grown;
            }
            struct item *it = &items[nitems++];
            it->prim = &s->prims[k];
            it->base = (int)i;
            it->count = (int)(j - i);
            it->texture = w.refs[i].texture;
            it->mirrored = w.refs[i].mirrored;
            double c[3] = {0, 0, 0};
            if (it->prim->has_center)
                memcpy(c, it->prim->center, sizeof c);
            vt_mat4_transform_point(it->center, w.refs[i].matrix, c);
        }
        i = j;
    }
    /* Bounds, as the viewer's computeBounds: every instance's primitive boxes. */
    for (size_t i = 0; i < w.count; i++) {
        const struct node_ref *r = &w.refs[i];
        const cJSON *p;
        cJSON_ArrayForEach(p, vt_gltf_primitives(ld->doc, r->mesh)) {
            struct vt_gltf_accessor a;
            long long pos =
                int_of(cJSON_GetObjectItemCaseSensitive(p, "attributes"), "POSITION", -1);
            struct vt_error quiet;
            struct vt_error *keep = ld->err;
            ld->err = &quiet;
            bool ok = accessor(ld, pos, &a) == VT_OK && a.has_bounds && a.components == 3;
            ld->err = keep;
            if (!ok)
                continue;
            for (int c = 0; c < 8; c++) {
                double q[3] = {c & 1 ? a.max[0] : a.min[0], c & 2 ? a.max[1] : a.min[1],
                               c & 4 ? a.max[2] : a.min[2]};
                vt_mat4_transform_point(q, r->matrix, q);
                for (int d = 0; d < 3; d++) {
                    s->min[d] = fmin(s->min[d], q[d]);
                    s->max[d] = fmax(s->max[d], q[d]);
                }
            }
        }
    }
    if (!(s->min[0] <= s->max[0]))
        for (int i = 0; i < 3; i++)
            s->min[i] = s->max[i] = 0;
    /* A blended primitive without POSITION bounds sorts by the file's centre, untransformed
     * (the viewer's itemCenter). */
    for (size_t i = 0; i < nitems; i++)
        if (!items[i].prim->has_center)
            for (int k = 0; k < 3; k++)
                items[i].center[k] = (s->min[k] + s->max[k]) / 2;
    free(w.refs);
    glGenTextures(1, &s->instances);
    glBindTexture(GL_TEXTURE_2D, s->instances);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, INSTANCES_PER_ROW * 5, (GLsizei)rows, 0, GL_RGBA,
                 GL_FLOAT, tex);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    free(tex);
    s->items = items;
    s->nitems = nitems;
    return VT_OK;
}

static enum vt_status load(struct loader *ld, struct vtr_scene *s)
{
    struct file_map json = {0};
    const char *slash = strrchr(ld->path, '/');
    const char *name = slash ? slash + 1 : ld->path;
    enum vt_status st = map_file(ld, name, &json);
    if (st != VT_OK)
        return st;
    if (json.size > MAX_GLTF_BYTES) {
        munmap(json.data, json.mapped);
        return bad(ld, "the manifest is larger than %u MiB", MAX_GLTF_BYTES >> 20);
    }
    if (json.size >= 4 && !memcmp(json.data, "glTF", 4)) {
        munmap(json.data, json.mapped);
        return bad(ld, "a binary .glb: give the .gltf (vitrine convert writes both)");
    }
    struct vt_error e = {0};
    st = vt_gltf_doc_parse(&ld->doc, json.data, json.size, &e);
    if (json.data)
        munmap(json.data, json.mapped);
    static const char *const supported[] = {"KHR_texture_transform", "EXT_mesh_gpu_instancing",
                                            NULL};
    if (st == VT_OK)
        st = vt_gltf_check_asset(ld->doc, supported, &e);
    if (st != VT_OK)
        return doc_bad(ld, &e);
    ld->root = vt_gltf_doc_root(ld->doc);
    ld->nnodes = vt_gltf_count(ld->doc, VT_GLTF_NODES);
    ld->nmeshes = (size_t)cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(ld->root, "meshes"));
    size_t nb = vt_gltf_count(ld->doc, VT_GLTF_BUFFERS);
    ld->buffers = calloc(nb + 1, sizeof *ld->buffers);
    if (!ld->buffers)
        return vt_fail_nomem(ld->err);
    ld->nbuffers = nb;
    for (size_t i = 0; i < nb; i++) {
        struct vt_gltf_buffer b;
        if (vt_gltf_read_buffer(ld->doc, (int64_t)i, &b, &e) != VT_OK)
            return doc_bad(ld, &e);
        if (!b.uri)
            return bad(ld, "buffer %zu has no uri (.glb is not read here)", i);
        if ((st = map_file(ld, b.uri, &ld->buffers[i])) != VT_OK)
            return st;
        if (b.byte_length > ld->buffers[i].size)
            return bad(ld, "buffer %zu (%s) is shorter than its byteLength", i, b.uri);
        ld->buffers[i].size = (size_t)b.byte_length; /* nothing past byteLength is read */
    }
    s->nviews = vt_gltf_count(ld->doc, VT_GLTF_VIEWS);
    s->buffers = calloc(s->nviews + 1, sizeof *s->buffers);
    const cJSON *mats = cJSON_GetObjectItemCaseSensitive(ld->root, "materials");
    s->nmaterials = (size_t)cJSON_GetArraySize(mats);
    s->materials = calloc(s->nmaterials + 1, sizeof *s->materials);
    const cJSON *texs = cJSON_GetObjectItemCaseSensitive(ld->root, "textures");
    s->ntextures = (size_t)cJSON_GetArraySize(texs);
    s->textures = calloc(s->ntextures + 1, sizeof *s->textures);
    const cJSON *meshes = cJSON_GetObjectItemCaseSensitive(ld->root, "meshes");
    size_t nmeshes = (size_t)cJSON_GetArraySize(meshes);
    size_t *prim_first = calloc(nmeshes + 1, sizeof *prim_first);
    if (!s->buffers || !s->materials || !s->textures || !prim_first) {
        free(prim_first);
        return vt_fail_nomem(ld->err);
    }
    size_t i = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, mats) {
        shading_of(m, &s->materials[i]);
        if (s->materials[i].texture >= (int)s->ntextures)
            s->materials[i].texture = -1;
        i++;
    }
    const char *warning = NULL;
    i = 0;
    cJSON_ArrayForEach(m, texs) {
        load_texture(ld, s, i++, m, &warning);
    }
    (void)warning;
    size_t nprims = 0;
    i = 0;
    cJSON_ArrayForEach(m, meshes) {
        prim_first[i++] = nprims;
        nprims += (size_t)cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(m, "primitives"));
    }
    prim_first[nmeshes] = nprims;
    s->prims = calloc(nprims + 1, sizeof *s->prims);
    if (!s->prims) {
        free(prim_first);
        return vt_fail_nomem(ld->err);
    }
    s->nprims = nprims;
    i = 0;
    long long mi = 0;
    cJSON_ArrayForEach(m, meshes) {
        const cJSON *p;
        long long pi = 0;
        cJSON_ArrayForEach(p, cJSON_GetObjectItemCaseSensitive(m, "primitives")) {
            if ((st = load_primitive(ld, s, p, &s->prims[i++], mi, pi++)) != VT_OK) {
                glBindVertexArray(0);
                free(prim_first);
                return st;
            }
        }
        mi++;
    }
    st = build_items(ld, s, prim_first);
    free(prim_first);
    return st;
}

enum vt_status vtr_load(struct vtr_renderer *r, const char *gltf_path, struct vtr_scene **out,
                        struct vt_error *err)
{
    return vtr_load_within(r, gltf_path, NULL, out, err);
}

enum vt_status vtr_load_within(struct vtr_renderer *r, const char *gltf_path, const char *root,
                               struct vtr_scene **out, struct vt_error *err)
{
    *out = NULL;
    struct vtr_scene *s = calloc(1, sizeof *s);
    if (!s)
        return vt_fail_nomem(err);
    char *dir = strdup(gltf_path);
    if (!dir) {
        free(s);
        return vt_fail_nomem(err);
    }
    char *slash = strrchr(dir, '/');
    if (slash)
        slash[slash == dir ? 1 : 0] = 0;
    struct loader ld = {.path = gltf_path, .err = err};
    ld.dir = open(slash ? dir : ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    snprintf(ld.dir_path, sizeof ld.dir_path, "%s", slash ? dir : ".");
    free(dir);
    if (root && !realpath(root, ld.fs_root)) {
        if (ld.dir >= 0)
            close(ld.dir);
        free(s);
        return vt_fail(err, VT_ERR_IO, root, 0, 0, "cannot resolve: %s", strerror(errno));
    }
    enum vt_status st;
    if (ld.dir < 0)
        st = vt_fail(err, VT_ERR_IO, gltf_path, 0, 0, "cannot open its directory: %s",
                     strerror(errno));
    else
        st = load(&ld, s);
    for (size_t i = 0; i < ld.nbuffers; i++)
        if (ld.buffers[i].data)
            munmap(ld.buffers[i].data, ld.buffers[i].mapped);
    free(ld.buffers);
    vt_gltf_doc_destroy(ld.doc);
    if (ld.dir >= 0)
        close(ld.dir);
    while (glGetError() != GL_NO_ERROR)
        st = st == VT_OK ? vt_fail(err, VT_ERR_NOMEM, gltf_path, 0, 0, "GL failed loading it") : st;
    if (st != VT_OK) {
        vtr_scene_free(r, s);
        return st;
    }
    *out = s;
    return VT_OK;
}

size_t vtr_scene_bytes(const struct vtr_scene *s)
{
    return s->bytes;
}

void vtr_scene_free(struct vtr_renderer *r, struct vtr_scene *s)
{
    (void)r;
    if (!s)
        return;
    for (size_t i = 0; i < s->nprims; i++)
        if (s->prims[i].vao)
            glDeleteVertexArrays(1, &s->prims[i].vao);
    for (size_t i = 0; i < s->nviews; i++)
        if (s->buffers && s->buffers[i])
            glDeleteBuffers(1, &s->buffers[i]);
    for (size_t i = 0; i < s->ntextures; i++) {
        if (s->textures[i].tex)
            glDeleteTextures(1, &s->textures[i].tex);
        if (s->textures[i].sampler)
            glDeleteSamplers(1, &s->textures[i].sampler);
    }
    for (size_t i = 0; i < s->noverrides; i++) {
        if (s->overrides[i].tex)
            glDeleteTextures(1, &s->overrides[i].tex);
        if (s->overrides[i].sampler)
            glDeleteSamplers(1, &s->overrides[i].sampler);
    }
    free(s->overrides);
    if (s->instances)
        glDeleteTextures(1, &s->instances);
    free(s->buffers);
    free(s->prims);
    free(s->items);
    free(s->materials);
    free(s->textures);
    free(s);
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
    /* The camera: web/vitrine.js frame() with rotation Rx(pitch) Ry(-yaw), pivot at the box's
     * centre, distance framing the bounding sphere; where the image is taller than wide, the
     * horizontal field of view frames it instead. */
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
    double ry[16], rx[16], tc[16], view[16];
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
    double proj[16];
    vt_mat4_perspective(proj, fov, aspect, near, far);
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
    bool mirrored = vt_mat4_determinant3(view) < 0;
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
    if (nblend) {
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
    }
    glBindVertexArray(0);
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
    double t1 = now_ms();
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
