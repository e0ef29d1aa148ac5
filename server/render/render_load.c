/* Reading a glTF file into GL objects (vitrine/render.h's vtr_load): the files it names, mapped
 * read-only beneath its directory (or, for a scene, its root); one GL buffer per bufferView used,
 * a vertex array per primitive, the materials as the shaders take them, the textures with their
 * images and samplers, and a scene's texture overrides. Everything is checked through
 * vitrine/gltf.h before GL sees it. The node walk that decides what is drawn is render_scene.c's.
 */
#define _GNU_SOURCE
#include "render_internal.h"

#include <vitrine/image.h>   /* the textures decoded as libvitrine decodes them */
#include <vitrine/shading.h> /* a material's specular terms, as the converter wrote them */

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_GLTF_BYTES   (64u << 20)
#define MAX_TEXTURE_SIDE 8192

enum vt_status vtr_bad(struct loader *ld, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    enum vt_status st = vt_failv(ld->err, VT_ERR_PARSE, ld->path, 0, 0, fmt, ap);
    va_end(ap);
    return st;
}

/* A document check's failure as ours: the .gltf's path, then where in it (the JSON path). */
static enum vt_status doc_bad(struct loader *ld, const struct vt_error *e)
{
    if (e->status != VT_ERR_PARSE)
        return vt_fail(ld->err, e->status, e->file[0] ? e->file : NULL, e->line, e->column, "%s",
                       e->message);
    if (!e->file[0])
        return vtr_bad(ld, "%s", e->message);
    return vtr_bad(ld, "%s: %s", e->file, e->message);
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
        return vtr_bad(ld, "'%s' is not a relative file name (data: and remote URIs are not read)",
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
enum vt_status vtr_accessor(struct loader *ld, long long i, struct vt_gltf_accessor *a)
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
    enum vt_status st = vtr_accessor(ld, idx, &a);
    if (st != VT_OK)
        return st;
    bool ok = vec3_float ? a.component_type == GL_FLOAT && a.components == 3
                         : (a.component_type == GL_FLOAT ||
                            (a.normalized && (a.component_type == GL_UNSIGNED_BYTE ||
                                              a.component_type == GL_UNSIGNED_SHORT)));
    if (!ok)
        return vtr_bad(ld, "accessor %lld: a %s of this component type is not supported", idx,
                       name);
    if (vertices && a.count < vertices)
        return vtr_bad(ld, "accessor %lld: %s has %zu elements, POSITION %zu", idx, name, a.count,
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
        return vtr_bad(ld, "mesh %lld has a primitive without POSITION", mesh);
    glGenVertexArrays(1, &out->vao);
    glBindVertexArray(out->vao);
    out->mode = (GLenum)gp.mode;
    struct vt_gltf_accessor a;
    enum vt_status st = attribute(ld, s, 0, pos, 0, "POSITION", true, &a);
    if (st != VT_OK)
        return st;
    size_t vertices = a.count;
    if (a.has_bounds) {
        out->has_bounds = true;
        memcpy(out->min, a.min, sizeof out->min);
        memcpy(out->max, a.max, sizeof out->max);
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
            return vtr_bad(ld, "accessor %lld: TEXCOORD_0 is not VEC2", uv);
        out->has_uv = true;
    }
    if (col >= 0) {
        struct vt_gltf_accessor c;
        if ((st = attribute(ld, s, 3, col, vertices, "COLOR_0", false, &c)) != VT_OK)
            return st;
        if (c.components < 3)
            return vtr_bad(ld, "accessor %lld: COLOR_0 is not VEC3 or VEC4", col);
    }
    long long idx = gp.indices;
    if (idx < 0) {
        out->count = (GLsizei)(vertices > INT32_MAX ? INT32_MAX : vertices);
    } else {
        struct vt_gltf_accessor ia;
        if ((st = vtr_accessor(ld, idx, &ia)) != VT_OK)
            return st;
        if (ia.components != 1 ||
            (ia.component_type != GL_UNSIGNED_BYTE && ia.component_type != GL_UNSIGNED_SHORT &&
             ia.component_type != GL_UNSIGNED_INT) ||
            ia.stride != ia.element_size)
            return vtr_bad(ld, "accessor %lld: indices must be tightly packed unsigned integers",
                           idx);
        if (ia.count > INT32_MAX)
            return vtr_bad(ld, "accessor %lld: too many indices", idx);
        if (!indices_ok(ld, &ia, vertices))
            return vtr_bad(ld, "accessor %lld: an index is not below the %zu vertices", idx,
                           vertices);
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
void vtr_shading_of(const cJSON *m, struct material *out)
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
void vtr_load_override(struct loader *ld, struct vtr_scene *s, struct texture *tx, const char *uri,
                       size_t *budget, const char **warning)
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

/* The manifest into ld->doc: mapped, parsed and its asset and extensions checked. */
static enum vt_status read_manifest(struct loader *ld)
{
    struct file_map json = {0};
    const char *slash = strrchr(ld->path, '/');
    const char *name = slash ? slash + 1 : ld->path;
    enum vt_status st = map_file(ld, name, &json);
    if (st != VT_OK)
        return st;
    if (json.size > MAX_GLTF_BYTES) {
        munmap(json.data, json.mapped);
        return vtr_bad(ld, "the manifest is larger than %u MiB", MAX_GLTF_BYTES >> 20);
    }
    if (json.size >= 4 && !memcmp(json.data, "glTF", 4)) {
        munmap(json.data, json.mapped);
        return vtr_bad(ld, "a binary .glb: give the .gltf (vitrine convert writes both)");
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
    return VT_OK;
}

/* Every buffer's file mapped into ld->buffers, each at least its byteLength long. */
static enum vt_status map_buffers(struct loader *ld)
{
    size_t nb = vt_gltf_count(ld->doc, VT_GLTF_BUFFERS);
    ld->buffers = calloc(nb + 1, sizeof *ld->buffers);
    if (!ld->buffers)
        return vt_fail_nomem(ld->err);
    ld->nbuffers = nb;
    struct vt_error e = {0};
    enum vt_status st;
    for (size_t i = 0; i < nb; i++) {
        struct vt_gltf_buffer b;
        if (vt_gltf_read_buffer(ld->doc, (int64_t)i, &b, &e) != VT_OK)
            return doc_bad(ld, &e);
        if (!b.uri)
            return vtr_bad(ld, "buffer %zu has no uri (.glb is not read here)", i);
        if ((st = map_file(ld, b.uri, &ld->buffers[i])) != VT_OK)
            return st;
        if (b.byte_length > ld->buffers[i].size)
            return vtr_bad(ld, "buffer %zu (%s) is shorter than its byteLength", i, b.uri);
        ld->buffers[i].size = (size_t)b.byte_length; /* nothing past byteLength is read */
    }
    return VT_OK;
}

enum vt_status vtr_read_gltf(struct loader *ld)
{
    enum vt_status st = read_manifest(ld);
    if (st != VT_OK)
        return st;
    ld->root = vt_gltf_doc_root(ld->doc);
    ld->nnodes = vt_gltf_count(ld->doc, VT_GLTF_NODES);
    ld->nmeshes = (size_t)cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(ld->root, "meshes"));
    return map_buffers(ld);
}

/* The materials as the shaders take them, the textures with their images. */
static void load_materials(struct loader *ld, struct vtr_scene *s, const cJSON *mats,
                           const cJSON *texs)
{
    size_t i = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, mats) {
        vtr_shading_of(m, &s->materials[i]);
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
}

/* Every mesh's primitives into s->prims, prim_first[mesh] the first of each. */
static enum vt_status load_meshes(struct loader *ld, struct vtr_scene *s, const cJSON *meshes,
                                  size_t *prim_first)
{
    size_t nprims = 0, i = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, meshes) {
        prim_first[i++] = nprims;
        nprims += (size_t)cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(m, "primitives"));
    }
    prim_first[i] = nprims;
    s->prims = calloc(nprims + 1, sizeof *s->prims);
    if (!s->prims)
        return vt_fail_nomem(ld->err);
    s->nprims = nprims;
    i = 0;
    long long mi = 0;
    cJSON_ArrayForEach(m, meshes) {
        const cJSON *p;
        long long pi = 0;
        cJSON_ArrayForEach(p, cJSON_GetObjectItemCaseSensitive(m, "primitives")) {
            enum vt_status st = load_primitive(ld, s, p, &s->prims[i++], mi, pi++);
            if (st != VT_OK) {
                glBindVertexArray(0);
                return st;
            }
        }
        mi++;
    }
    return VT_OK;
}

enum vt_status vtr_load_resources(struct loader *ld, struct vtr_scene *s, size_t **prim_first)
{
    *prim_first = NULL;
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
    size_t *first = calloc(nmeshes + 1, sizeof *first);
    if (!s->buffers || !s->materials || !s->textures || !first) {
        free(first);
        return vt_fail_nomem(ld->err);
    }
    load_materials(ld, s, mats, texs);
    enum vt_status st = load_meshes(ld, s, meshes, first);
    if (st != VT_OK) {
        free(first);
        return st;
    }
    *prim_first = first;
    return VT_OK;
}

void vtr_loader_destroy(struct loader *ld)
{
    for (size_t i = 0; i < ld->nbuffers; i++)
        if (ld->buffers[i].data)
            munmap(ld->buffers[i].data, ld->buffers[i].mapped);
    free(ld->buffers);
    vt_gltf_doc_destroy(ld->doc);
    if (ld->dir >= 0)
        close(ld->dir);
}
