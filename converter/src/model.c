/* The conversion pipeline: OBJ, its MTL files and textures, to a model ready to write. */
#include "internal.h"
#include "stb_impl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#define MTL_MAX_BYTES   (64u << 20)
#define IMAGE_MAX_BYTES (256u << 20)

static void material_free(struct vt_material *m)
{
    free(m->name);
    free(m->source);
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++)
        free(m->tex[s].name);
}

/* Copies src into dst, duplicating its strings. */
static bool material_copy(struct vt_material *dst, const struct vt_material *src)
{
    *dst = *src;
    dst->name = vt_strndup(src->name, strlen(src->name));
    dst->source = src->source ? vt_strndup(src->source, strlen(src->source)) : NULL;
    bool ok = dst->name && (!src->source || dst->source);
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++) {
        dst->tex[s].name = NULL;
        if (src->tex[s].name) {
            dst->tex[s].name = vt_strndup(src->tex[s].name, strlen(src->tex[s].name));
            ok &= dst->tex[s].name != NULL;
        }
    }
    return ok;
}

static bool default_material(struct vt_material *m, const char *name)
{
    memset(m, 0, sizeof *m);
    m->name = vt_strndup(name, strlen(name));
    m->illum = -1;
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++)
        m->tex[s].file = -1;
    return m->name != NULL;
}

static void check_material(struct vt_model *model, struct vt_material *m)
{
    const char *f = m->source ? m->source : "";
    if (m->has_kd && m->kd[0] == 0 && m->kd[1] == 0 && m->kd[2] == 0 && m->tex[VT_TEX_KD].name) {
        vt_warn(&model->warnings, VT_WARN_MATERIAL, f, m->line, 0,
                "material '%.200s': Kd 0 0 0 would blacken its map_Kd texture; using Kd 1 1 1",
                m->name);
        m->kd[0] = m->kd[1] = m->kd[2] = 1.0f;
    }
    /* The Tr rule: `d` is opacity and wins when both are present. Alone, `Tr` is transparency
     * (1 - d) as most exporters write it; but `Tr 1` alone would make the material invisible,
     * which is what the exporters that write Tr as opacity mean by opaque, so it is read so. */
    if (!m->has_d && m->has_tr) {
        if (m->tr >= 1.0f) {
            vt_warn(&model->warnings, VT_WARN_MATERIAL, f, m->line, 0,
                    "material '%.200s': 'Tr 1' alone would make it fully transparent; read as "
                    "opaque (Tr written as opacity)",
                    m->name);
            m->d = 1.0f;
        } else {
            m->d = 1.0f - m->tr;
        }
        m->has_d = true;
    }
    if (m->has_d && m->d <= 0.0f)
        vt_warn(&model->warnings, VT_WARN_MATERIAL, f, m->line, 0,
                "material '%.200s' is fully transparent (d 0)", m->name);
}

static enum vt_status load_materials(struct vt_model *model, const struct vt_obj *obj,
                                     const struct vt_fileset *files, const struct vt_limits *lim,
                                     uint32_t **map_out, struct vt_error *err)
{
    struct vt_mtl mtl = {0};
    enum vt_status st = VT_OK;
    for (uint32_t i = 0; i < obj->mtllibs.count; i++) {
        const char *ref = obj->mtllibs.names[i];
        enum vt_resolve_how how;
        long fi = vt_fileset_resolve_how(files, obj->name, ref, &how);
        if (fi >= 0 && how == VT_RESOLVED_BASENAME)
            vt_warn(&model->warnings, VT_WARN_REFERENCE, obj->name, obj->mtllib_lines[i], 0,
                    "material library '%.200s' is not a path inside the model's files; using '%s', "
                    "found by its name",
                    ref, vt_fileset_name(files, (size_t)fi));
        if (fi < 0) {
            vt_warn(&model->warnings, VT_WARN_MISSING_FILE, obj->name, obj->mtllib_lines[i], 0,
                    "material library '%.200s' not found among the model's files", ref);
            continue;
        }
        uint8_t *data;
        size_t size;
        struct vt_error rerr = {0};
        if (vt_fileset_read(files, (size_t)fi, &data, &size, MTL_MAX_BYTES, &rerr) != VT_OK) {
            vt_warn(&model->warnings, VT_WARN_MISSING_FILE, obj->name, obj->mtllib_lines[i], 0,
                    "material library '%.200s' could not be read: %s", ref, rerr.message);
            continue;
        }
        st = vt_mtl_parse(&mtl, vt_fileset_name(files, (size_t)fi), data, size, files, lim,
                          &model->warnings, err);
        free(data);
        if (st != VT_OK)
            goto fail;
    }

    uint32_t n = obj->materials.count;
    uint32_t *map = malloc((n ? n : 1) * sizeof *map);
    model->materials = calloc((size_t)n + 1, sizeof *model->materials);
    if (!map || !model->materials) {
        free(map);
        st = vt_fail_nomem(err);
        goto fail;
    }
    for (uint32_t i = 0; i < n; i++) {
        const char *name = obj->materials.names[i];
        const struct vt_material *found = NULL;
        for (size_t k = 0; k < mtl.count; k++) {
            if (strcmp(mtl.items[k].name, name) == 0)
                found = &mtl.items[k]; /* a later definition replaces an earlier one */
        }
        struct vt_material *m = &model->materials[model->material_count];
        bool ok;
        if (found) {
            ok = material_copy(m, found);
        } else {
            ok = default_material(m, name);
            vt_warn(&model->warnings, VT_WARN_UNKNOWN_MATERIAL, obj->name, 0, 0,
                    "material '%.200s' is used but not defined%s; using a default material", name,
                    obj->mtllibs.count ? " in the material libraries" : " (no mtllib)");
        }
        if (!ok) {
            free(map);
            st = vt_fail_nomem(err);
            goto fail;
        }
        model->material_count++;
        if (found)
            check_material(model, m);
        map[i] = model->material_count - 1;
    }
    if (!default_material(&model->materials[model->material_count], "default")) {
        free(map);
        st = vt_fail_nomem(err);
        goto fail;
    }
    model->material_count++;
    *map_out = map;
fail:
    vt_mtl_destroy(&mtl);
    return st;
}

static bool is_png(const uint8_t *d, size_t n)
{
    return n >= 8 && memcmp(d, "\x89PNG\r\n\x1a\n", 8) == 0;
}

static bool is_jpeg(const uint8_t *d, size_t n)
{
    return n >= 3 && d[0] == 0xff && d[1] == 0xd8 && d[2] == 0xff;
}

static uint32_t be32(const uint8_t *p)
{
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

/* Width and height as an image's header states them (PNG, JPEG, BMP); false if unknown. */
static bool header_size(const uint8_t *d, size_t n, uint64_t *w, uint64_t *h)
{
    if (n >= 24 && is_png(d, n)) {
        *w = be32(d + 16);
        *h = be32(d + 20);
        return true;
    }
    if (n >= 26 && d[0] == 'B' && d[1] == 'M') {
        int32_t bw, bh;
        memcpy(&bw, d + 18, 4);
        memcpy(&bh, d + 22, 4);
        *w = (uint64_t)(bw < 0 ? -(int64_t)bw : bw);
        *h = (uint64_t)(bh < 0 ? -(int64_t)bh : bh);
        return true;
    }
    if (is_jpeg(d, n)) {
        /* Walk the markers to the first start-of-frame. */
        size_t i = 2;
        while (i + 9 < n) {
            if (d[i] != 0xff) {
                i++;
                continue;
            }
            uint8_t m = d[i + 1];
            if (m == 0xff) {
                i++;
                continue;
            }
            if (m == 0xd8 || (m >= 0xd0 && m <= 0xd7) || m == 0x01) {
                i += 2;
                continue;
            }
            size_t len = (size_t)d[i + 2] << 8 | d[i + 3];
            if (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc) {
                *h = (uint64_t)d[i + 5] << 8 | d[i + 6];
                *w = (uint64_t)d[i + 7] << 8 | d[i + 8];
                return true;
            }
            if (len < 2)
                return false;
            i += 2 + len;
        }
    }
    return false;
}

/* What stb_image's header check cannot see: a PNG whose chunks, CRCs or compressed pixels
 * are broken, a JPEG cut short, a BMP whose pixels are missing. stb_image decodes some of these
 * into garbage (or zeroed) pixels rather than failing; found here, the texture is dropped with
 * the reason. NULL if none is found. */
static const char *png_problem(const uint8_t *d, size_t n)
{
    size_t i = 8;
    uint32_t w = 0, h = 0;
    unsigned depth = 0, ctype = 0, interlace = 0;
    bool ihdr = false, idat = false, ended = false;
    uint64_t expect = 0, got = 0;
    z_stream zs;
    memset(&zs, 0, sizeof zs);
    if (inflateInit(&zs) != Z_OK)
        return "out of memory";
    const char *why = NULL;
    uint8_t out[16384];
    int zr = Z_OK;
    while (!why && !ended) {
        if (n - i < 12) {
            why = "truncated (no IEND chunk)";
            break;
        }
        uint32_t len = be32(d + i);
        const uint8_t *type = d + i + 4;
        if (len > n - i - 12) {
            why = "truncated inside a chunk";
            break;
        }
        if ((uint32_t)crc32(0, type, len + 4) != be32(d + i + 8 + len)) {
            why = "a chunk's CRC is wrong";
            break;
        }
        const uint8_t *data = d + i + 8;
        if (!ihdr) {
            if (memcmp(type, "IHDR", 4) != 0 || len != 13) {
                why = "does not start with IHDR";
                break;
            }
            ihdr = true;
            w = be32(data);
            h = be32(data + 4);
            depth = data[8];
            ctype = data[9];
            interlace = data[12];
            static const unsigned ch[7] = {1, 0, 3, 1, 2, 0, 4};
            unsigned channels = ctype < 7 ? ch[ctype] : 0;
            if (!channels || !w || !h || interlace > 1) {
                why = "bad IHDR";
                break;
            }
            uint64_t bits = (uint64_t)depth * channels;
            static const unsigned x0[7] = {0, 4, 0, 2, 0, 1, 0}, y0[7] = {0, 0, 4, 0, 2, 0, 1},
                                  dx[7] = {8, 8, 4, 4, 2, 2, 1}, dy[7] = {8, 8, 8, 4, 4, 2, 2};
            for (int pass = 0; pass < (interlace ? 7 : 1); pass++) {
                uint64_t pw =
                    interlace ? (w > x0[pass] ? (w - x0[pass] + dx[pass] - 1) / dx[pass] : 0) : w;
                uint64_t ph =
                    interlace ? (h > y0[pass] ? (h - y0[pass] + dy[pass] - 1) / dy[pass] : 0) : h;
                if (pw && ph)
                    expect += ph * (1 + (pw * bits + 7) / 8);
            }
        } else if (memcmp(type, "IDAT", 4) == 0) {
            idat = true;
            zs.next_in = (Bytef *)data;
            zs.avail_in = len;
            while (zs.avail_in && zr == Z_OK) {
                zs.next_out = out;
                zs.avail_out = sizeof out;
                zr = inflate(&zs, Z_NO_FLUSH);
                got += sizeof out - zs.avail_out;
                if (got > expect) {
                    why = "more pixel data than its size";
                    break;
                }
            }
            if (!why && zr != Z_OK && zr != Z_STREAM_END)
                why = "its compressed pixels are corrupt";
        } else if (memcmp(type, "IEND", 4) == 0) {
            ended = true;
        }
        i += 12 + (size_t)len;
    }
    if (!why && zr == Z_OK && idat) {
        /* Flush what inflate holds back. */
        do {
            zs.next_out = out;
            zs.avail_out = sizeof out;
            zr = inflate(&zs, Z_FINISH);
            got += sizeof out - zs.avail_out;
        } while (zr == Z_OK && got <= expect);
    }
    if (!why && !idat)
        why = "has no pixel data (IDAT)";
    if (!why && (zr != Z_STREAM_END || got != expect))
        why = "its pixel data is incomplete";
    inflateEnd(&zs);
    return why;
}

static const char *image_problem(const uint8_t *d, size_t n, int w, int h)
{
    if (is_png(d, n))
        return png_problem(d, n);
    if (is_jpeg(d, n)) {
        /* An end-of-image marker near the end (exporters may append a few bytes after it). */
        size_t from = n > 65536 ? n - 65536 : 0;
        for (size_t i = n - 1; i > from; i--) {
            if (d[i - 1] == 0xff && d[i] == 0xd9)
                return NULL;
        }
        return "truncated (no end-of-image marker)";
    }
    if (n >= 34 && d[0] == 'B' && d[1] == 'M') {
        uint32_t off =
            (uint32_t)d[10] | (uint32_t)d[11] << 8 | (uint32_t)d[12] << 16 | (uint32_t)d[13] << 24;
        unsigned bpp = d[28] | d[29] << 8;
        uint32_t compression =
            (uint32_t)d[30] | (uint32_t)d[31] << 8 | (uint32_t)d[32] << 16 | (uint32_t)d[33] << 24;
        uint64_t row = ((uint64_t)w * bpp + 31) / 32 * 4;
        if (compression == 0 && (uint64_t)off + row * (uint64_t)h > n)
            return "truncated (its pixels are missing)";
    }
    return NULL;
}

static const char *base_of(const char *s)
{
    const char *b = strrchr(s, '/');
    return b ? b + 1 : s;
}

/* A file name for the texture next to the model: its basename, made unique and safe. */
static char *output_name(const struct vt_model *model, const char *name, const char *ext)
{
    char stem[128];
    const char *b = base_of(name);
    size_t n = 0;
    for (const char *p = b; *p && n + 1 < sizeof stem; p++) {
        unsigned char c = (unsigned char)*p;
        stem[n++] = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                            c == '-' || c == '_' || c == '.'
                        ? (char)c
                        : '_';
    }
    stem[n] = 0;
    char *dot = strrchr(stem, '.');
    if (dot && dot != stem)
        *dot = 0;
    if (!stem[0] || strcmp(stem, "model") == 0)
        snprintf(stem, sizeof stem, "texture");
    char buf[160];
    for (unsigned k = 0;; k++) {
        if (k == 0)
            snprintf(buf, sizeof buf, "%s.%s", stem, ext);
        else
            snprintf(buf, sizeof buf, "%s-%u.%s", stem, k, ext);
        bool taken = false;
        for (uint32_t i = 0; i < model->texture_count && !taken; i++)
            taken = strcmp(model->textures[i].out_name, buf) == 0;
        if (!taken)
            return vt_strndup(buf, strlen(buf));
    }
}

static const char *const slot_names[VT_TEX_SLOT_COUNT] = {
    "map_Ka", "map_Kd", "map_Ks", "map_Ns", "map_d",  "bump", "disp",
    "refl",   "map_Ke", "map_Pr", "map_Pm", "map_Ps", "norm",
};

/* Textures that glTF can show: base colour, normal (norm or bump), emissive. */
static bool slot_used(int s)
{
    return s == VT_TEX_KD || s == VT_TEX_NORM || s == VT_TEX_BUMP || s == VT_TEX_KE;
}

/* Appends tx (room already made) if all its strings were allocated; else frees them. */
static bool add_texture(struct vt_model *model, struct vt_texture *tx, bool ok)
{
    if (!ok || !tx->name || !tx->mime || !tx->out_name) {
        free(tx->name);
        free(tx->mime);
        free(tx->out_name);
        free(tx->image);
        return false;
    }
    model->textures[model->texture_count++] = *tx;
    return true;
}

/* The texture of ref's file and wrap mode, if the model has it; UINT32_MAX when not. */
static uint32_t texture_of(const struct vt_model *model, const struct vt_texref *ref, bool any_wrap)
{
    uint32_t found = UINT32_MAX;
    for (uint32_t t = 0; t < model->texture_count; t++) {
        if (model->textures[t].file == ref->file &&
            (any_wrap || model->textures[t].clamp == ref->clamp))
            found = t;
    }
    return found;
}

/* The same image as texture same_file with ref's wrap mode: another texture, the same file. */
static enum vt_status texture_rewrapped(struct vt_model *model, size_t *cap, uint32_t same_file,
                                        const struct vt_texref *ref, struct vt_error *err)
{
    if (!vt_grow((void **)&model->textures, cap, model->texture_count + 1, sizeof *model->textures))
        return vt_fail_nomem(err);
    const struct vt_texture *o = &model->textures[same_file];
    struct vt_texture tx;
    memset(&tx, 0, sizeof tx);
    tx.file = o->file;
    tx.clamp = ref->clamp;
    tx.shares = same_file + 1;
    tx.name = vt_strndup(o->name, strlen(o->name));
    tx.mime = vt_strndup(o->mime, strlen(o->mime));
    tx.out_name = vt_strndup(o->out_name, strlen(o->out_name));
    if (o->image) {
        tx.image = malloc(o->image_size);
        if (tx.image)
            memcpy(tx.image, o->image, o->image_size);
        tx.image_size = o->image_size;
    }
    return add_texture(model, &tx, !o->image || tx.image) ? VT_OK : vt_fail_nomem(err);
}

/* Texture slot s of material mat read from its file, checked and re-encoded into a new
 * texture. An image that cannot be used is a warning, the slot emptied (ref->file -1) and
 * VT_OK with nothing added; one over the limits an error. */
static enum vt_status texture_load(struct vt_model *model, size_t *cap, const struct vt_limits *lim,
                                   struct vt_material *mat, int s, struct vt_error *err)
{
    struct vt_texref *ref = &mat->tex[s];
    uint8_t *data;
    size_t size;
    struct vt_error rerr = {0};
    const char *fname = vt_fileset_name(model->files, (size_t)ref->file);
    if (vt_fileset_read(model->files, (size_t)ref->file, &data, &size, IMAGE_MAX_BYTES, &rerr) !=
        VT_OK) {
        vt_warn(&model->warnings, VT_WARN_TEXTURE, mat->source, mat->line, 0,
                "texture '%.200s' could not be read: %s", fname, rerr.message);
        ref->file = -1;
        return VT_OK;
    }
    int w = 0, h = 0, comp = 0;
    uint64_t hw = 0, hh = 0;
    /* The header's claim, before any decoder sees the bytes. */
    if (header_size(data, size, &hw, &hh) &&
        (hw * hh > lim->max_texture_pixels || hw > VT_IMAGE_MAX_SIDE || hh > VT_IMAGE_MAX_SIDE)) {
        free(data);
        return vt_fail(err, VT_ERR_LIMIT, fname, 0, 0,
                       "texture is %llux%llu, over max_texture_pixels (%llu) or %d "
                       "pixels on a side",
                       (unsigned long long)hw, (unsigned long long)hh,
                       (unsigned long long)lim->max_texture_pixels, VT_IMAGE_MAX_SIDE);
    }
    const char *why = NULL;
    if (vt_image_info(data, size, &w, &h, &comp) &&
        (why = image_problem(data, size, w, h)) != NULL) {
        vt_warn(&model->warnings, VT_WARN_TEXTURE, mat->source, mat->line, 0,
                "texture '%.200s' (%s of material '%.200s') is %s; ignored", fname, slot_names[s],
                mat->name, why);
        free(data);
        ref->file = -1;
        return VT_OK;
    }
    if (!vt_image_info(data, size, &w, &h, &comp)) {
        vt_warn(&model->warnings, VT_WARN_TEXTURE, mat->source, mat->line, 0,
                "texture '%.200s' (%s of material '%.200s') is not a PNG, JPEG, BMP or TGA "
                "image stb_image can read (%s); ignored",
                fname, slot_names[s], mat->name, vt_image_failure());
        free(data);
        ref->file = -1;
        return VT_OK;
    }
    if ((uint64_t)w * (uint64_t)h > lim->max_texture_pixels) {
        free(data);
        return vt_fail(err, VT_ERR_LIMIT, fname, 0, 0,
                       "texture is %dx%d, more than %llu pixels; raise "
                       "max_texture_pixels",
                       w, h, (unsigned long long)lim->max_texture_pixels);
    }
    if (!vt_grow((void **)&model->textures, cap, model->texture_count + 1,
                 sizeof *model->textures)) {
        free(data);
        return vt_fail_nomem(err);
    }
    struct vt_texture tx;
    memset(&tx, 0, sizeof tx);
    tx.file = ref->file;
    tx.clamp = ref->clamp;
    /* Every image is decoded here and written as we encode it (JPEG as JPEG, the rest as PNG):
     * what a viewer or the thumbnail renderer reads later is never the uploader's bytes, only
     * pixels that one full decode accepted. */
    enum vt_image_kind kind = VT_IMAGE_OTHER;
    tx.image = vt_image_reencode(data, size, &kind, &tx.image_size);
    free(data);
    if (!tx.image) {
        vt_warn(&model->warnings, VT_WARN_TEXTURE, mat->source, mat->line, 0,
                "texture '%.200s' (%s of material '%.200s') could not be decoded "
                "(%s); ignored",
                fname, slot_names[s], mat->name, vt_image_failure());
        ref->file = -1;
        return VT_OK;
    }
    bool jpeg = kind == VT_IMAGE_JPEG;
    tx.name = vt_strndup(fname, strlen(fname));
    tx.mime = vt_strndup(jpeg ? "image/jpeg" : "image/png", jpeg ? 10 : 9);
    tx.out_name = output_name(model, fname, jpeg ? "jpg" : "png");
    return add_texture(model, &tx, true) ? VT_OK : vt_fail_nomem(err);
}

enum vt_status vt_textures_prepare(struct vt_model *model, const struct vt_limits *lim,
                                   struct vt_error *err)
{
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++) {
        model->material_texture[s] = malloc((model->material_count + 1) * sizeof(uint32_t));
        if (!model->material_texture[s])
            return vt_fail_nomem(err);
        for (uint32_t m = 0; m < model->material_count; m++)
            model->material_texture[s][m] = UINT32_MAX;
    }
    size_t cap = 0;
    for (uint32_t m = 0; m < model->material_count; m++) {
        struct vt_material *mat = &model->materials[m];
        for (int s = 0; s < VT_TEX_SLOT_COUNT; s++) {
            struct vt_texref *ref = &mat->tex[s];
            if (ref->file < 0 || !slot_used(s))
                continue;
            if (s == VT_TEX_BUMP && mat->tex[VT_TEX_NORM].file >= 0)
                continue; /* a real normal map wins over a bump map */
            uint32_t found = texture_of(model, ref, false);
            if (found == UINT32_MAX) {
                uint32_t same_file = texture_of(model, ref, true);
                enum vt_status st = same_file != UINT32_MAX
                                        ? texture_rewrapped(model, &cap, same_file, ref, err)
                                        : texture_load(model, &cap, lim, mat, s, err);
                if (st != VT_OK)
                    return st;
                if (ref->file < 0)
                    continue; /* unusable: warned, the slot emptied */
                found = model->texture_count - 1;
            }
            model->material_texture[s][m] = found;
        }
    }
    return VT_OK;
}

/* One progress bar over the stages: reading the OBJ is the first 60 %, building the rest. */
struct stage_progress {
    const struct vt_convert_options *user;
    double from, span;
};

static int stage_report(void *p, uint64_t done, uint64_t total)
{
    const struct stage_progress *sp = p;
    double f = total ? (double)done / (double)total : 1.0;
    uint64_t scale = 1000000;
    return sp->user->progress(sp->user->progress_user,
                              (uint64_t)((sp->from + sp->span * f) * (double)scale), scale);
}

/* The model's counts and bounds once it is built (degenerate faces dropped while building
 * are warned about here). */
static void model_stats(struct vt_model *model, const struct vt_obj *obj)
{
    struct vt_model_stats *s = &model->stats;
    s->positions = obj->position_count;
    s->texcoords = obj->texcoord_count;
    s->normals = obj->normal_count;
    s->colors = obj->has_colors ? obj->position_count : 0;
    s->faces = obj->faces;
    s->degenerate_faces += obj->degenerate;
    if (s->degenerate_faces > obj->degenerate)
        vt_warn(&model->warnings, VT_WARN_DEGENERATE_FACE, obj->name, 0, 0,
                "%llu faces with no area dropped",
                (unsigned long long)(s->degenerate_faces - obj->degenerate));
    for (int a = 0; a < 3; a++) {
        s->bbox_min[a] = model->prims[0].min[a];
        s->bbox_max[a] = model->prims[0].max[a];
    }
    for (uint32_t i = 0; i < model->prim_count; i++) {
        const struct vt_primitive *p = &model->prims[i];
        s->vertices += p->vertex_count;
        if (p->mode == 4)
            s->triangles += p->list_count / 3;
        else if (p->mode == 1)
            s->lines += p->list_count / 2;
        else
            s->points += p->list_count;
        for (int a = 0; a < 3; a++) {
            if (p->min[a] < s->bbox_min[a])
                s->bbox_min[a] = p->min[a];
            if (p->max[a] > s->bbox_max[a])
                s->bbox_max[a] = p->max[a];
        }
    }
    s->nodes = model->node_count;
    s->primitives = model->prim_count;
    bool *used = calloc(model->material_count, 1);
    if (used) {
        for (uint32_t i = 0; i < model->prim_count; i++)
            used[model->prims[i].material] = true;
        for (uint32_t i = 0; i < model->material_count; i++)
            s->materials += used[i];
        free(used);
    }
    s->textures = model->texture_count;
    s->warnings = model->warnings.total;
}

enum vt_status vt_model_convert(struct vt_model **out, const struct vt_fileset *files,
                                const char *obj_name, const struct vt_convert_options *opts,
                                struct vt_error *err)
{
    if (err)
        memset(err, 0, sizeof *err);
    if (!out || !files || !obj_name)
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "missing argument");
    *out = NULL;
    long idx = -1;
    for (size_t i = 0; i < files->count && idx < 0; i++) {
        if (strcmp(files->entries[i].name, obj_name) == 0)
            idx = (long)i;
    }
    if (idx < 0)
        return vt_fail(err, VT_ERR_IO, obj_name, 0, 0, "no such file in the model's files");
    struct vt_limits lim = vt_limits_effective(opts);

    struct vt_model *model = calloc(1, sizeof *model);
    if (!model)
        return vt_fail_nomem(err);
    model->files = files;
    model->source_name = vt_strndup(obj_name, strlen(obj_name));
    struct vt_obj obj;
    uint32_t *map = NULL;
    struct vt_convert_options staged;
    struct stage_progress sp = {opts, 0.0, 0.6};
    if (opts && opts->progress) {
        staged = *opts;
        staged.progress = stage_report;
        staged.progress_user = &sp;
        opts = &staged;
    }
    enum vt_status st = vt_obj_parse(&obj, files, (size_t)idx, opts, err);
    if (st != VT_OK) {
        vt_model_destroy(model);
        return st;
    }
    vt_warnings_append(&model->warnings, &obj.warnings, 0);
    if ((st = load_materials(model, &obj, files, &lim, &map, err)) != VT_OK)
        goto fail;
    sp.from = 0.6;
    sp.span = 0.4;
    if ((st = vt_mesh_build(model, &obj, map, opts, err)) != VT_OK)
        goto fail;
    if (opts && opts->progress && sp.user->progress(sp.user->progress_user, 1, 1)) {
        st = vt_fail(err, VT_ERR_CANCELLED, obj.name, 0, 0, "cancelled");
        goto fail;
    }
    if (model->prim_count == 0) {
        st = vt_fail(err, VT_ERR_EMPTY, obj.name, 0, 0,
                     "no faces, lines or points to convert (%llu v, %llu faces of which %llu "
                     "degenerate)",
                     (unsigned long long)obj.position_count, (unsigned long long)obj.faces,
                     (unsigned long long)(obj.degenerate + model->stats.degenerate_faces));
        goto fail;
    }
    if ((st = vt_textures_prepare(model, &lim, err)) != VT_OK)
        goto fail;

    model_stats(model, &obj);
    free(map);
    vt_obj_destroy(&obj);
    *out = model;
    return VT_OK;
fail:
    free(map);
    vt_obj_destroy(&obj);
    vt_model_destroy(model);
    return st;
}

void vt_model_stats(const struct vt_model *model, struct vt_model_stats *stats)
{
    if (model && stats)
        *stats = model->stats;
}

size_t vt_model_warning_count(const struct vt_model *model)
{
    return model ? model->warnings.count : 0;
}

const struct vt_warning *vt_model_warning(const struct vt_model *model, size_t index)
{
    return model && index < model->warnings.count ? &model->warnings.items[index] : NULL;
}

size_t vt_model_material_count(const struct vt_model *model)
{
    return model ? model->material_count : 0;
}

const char *vt_model_material_name(const struct vt_model *model, size_t index)
{
    return model && index < model->material_count ? model->materials[index].name : NULL;
}

size_t vt_model_texture_count(const struct vt_model *model)
{
    return model ? model->texture_count : 0;
}

const char *vt_model_texture_name(const struct vt_model *model, size_t index)
{
    return model && index < model->texture_count ? model->textures[index].name : NULL;
}

void vt_model_destroy(struct vt_model *model)
{
    if (!model)
        return;
    for (uint32_t i = 0; i < model->node_count; i++)
        free(model->nodes[i].name);
    free(model->nodes);
    for (uint32_t i = 0; i < model->prim_count; i++) {
        vt_vec_destroy(&model->prims[i].vbuf);
        vt_vec_destroy(&model->prims[i].ibuf);
        vt_vec_destroy(&model->prims[i].vpos);
        free(model->prims[i].windows);
    }
    free(model->prims);
    for (uint32_t i = 0; i < model->material_count; i++)
        material_free(&model->materials[i]);
    free(model->materials);
    for (int s = 0; s < VT_TEX_SLOT_COUNT; s++)
        free(model->material_texture[s]);
    for (uint32_t i = 0; i < model->texture_count; i++) {
        free(model->textures[i].name);
        free(model->textures[i].out_name);
        free(model->textures[i].mime);
        free(model->textures[i].image);
    }
    free(model->textures);
    vt_warnings_destroy(&model->warnings);
    free(model->source_name);
    free(model);
}
