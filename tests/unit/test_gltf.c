/* The glTF writer: .gltf + .bin and .glb, checked by reading back what was written. */
#include "unit_util.c"

#include "stb_impl.h" /* vt_image_decode_rgba */

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- files ---- */

static uint8_t *read_all(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s", path);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *d = malloc((size_t)n + 1);
    assert_non_null(d);
    assert_int_equal(fread(d, 1, (size_t)n, f), (size_t)n);
    d[n] = 0;
    fclose(f);
    *size = (size_t)n;
    return d;
}

static uint8_t *read_in(const char *dir, const char *name, size_t *size)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return read_all(p, size);
}

/* The names in dir, sorted, joined by ' '. */
static char *list_dir(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    char *names[64];
    size_t n = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        assert_true(n < 64);
        names[n++] = strdup(e->d_name);
    }
    closedir(d);
    for (size_t i = 0; i < n; i++) { /* insertion sort */
        for (size_t j = i; j > 0 && strcmp(names[j - 1], names[j]) > 0; j--) {
            char *t = names[j];
            names[j] = names[j - 1];
            names[j - 1] = t;
        }
    }
    struct sbuf b = {0};
    sb_puts(&b, "");
    for (size_t i = 0; i < n; i++) {
        if (i)
            sb_puts(&b, " ");
        sb_puts(&b, names[i]);
        free(names[i]);
    }
    return b.p;
}

static void remove_dir(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        char p[512];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

/* Asserts that png (n bytes) is a PNG other than make_png(w, h)'s bytes (the converter
 * encodes every texture anew) holding the same pixels. */
static void assert_reencoded_png(const uint8_t *png, size_t n, uint32_t w, uint32_t h)
{
    size_t orig_n;
    uint8_t *orig = make_png(w, h, &orig_n);
    assert_true(n >= 8 && memcmp(png, "\x89PNG\r\n\x1a\n", 8) == 0);
    assert_false(n == orig_n && memcmp(png, orig, n) == 0);
    int aw, ah, bw, bh;
    uint8_t *a = vt_image_decode_rgba(png, n, &aw, &ah);
    uint8_t *b = vt_image_decode_rgba(orig, orig_n, &bw, &bh);
    assert_non_null(a);
    assert_non_null(b);
    assert_int_equal(aw, (int)w);
    assert_int_equal(ah, (int)h);
    assert_int_equal(bw, aw);
    assert_int_equal(bh, ah);
    assert_memory_equal(a, b, (size_t)w * h * 4);
    free(a);
    free(b);
    free(orig);
}

/* ---- models ---- */

static const char *const textured_obj = "mtllib m.mtl\n"
                                        "v 0 0 0\nv 2 0 0\nv 2 1 -1\nv 0 1 -1\nv 3 5 7\n"
                                        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0.25 0.75\n"
                                        "usemtl wood\n"
                                        "f 1/1 2/2 3/3 4/4\n"
                                        "usemtl plain\n"
                                        "f 2 5 3\n"
                                        "unknown_statement\n";

/* A model with a texture; `mtl` is the MTL text. */
static void conv_textured(struct conv *c, const char *mtl)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", textured_obj);
    fs_add(fs, "m.mtl", mtl);
    fs_add_png(fs, "tex/wood.png", 4, 2);
    conv_set(c, fs, "m.obj", NULL);
    if (c->st != VT_OK)
        fail_msg("%s", conv_errstr(c));
}

static const char *const plain_mtl =
    "newmtl wood\nKd 1 1 1\nmap_Kd tex/wood.png\nnewmtl plain\nKd 0.5 0.5 0.5\n";

static char *temp_dir(void)
{
    char *d = strdup("/tmp/vt_unit_gltf_XXXXXX");
    assert_non_null(d);
    assert_non_null(mkdtemp(d));
    return d;
}

static cJSON *get_index(const cJSON *root, const char *array, int i)
{
    const cJSON *a = json_get(root, array);
    assert_true(cJSON_IsArray(a));
    cJSON *x = cJSON_GetArrayItem(a, i);
    if (!x)
        fail_msg("%s[%d] does not exist", array, i);
    return x;
}

static double num_or(const cJSON *o, const char *key, double dflt)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsNumber(v) ? v->valuedouble : dflt;
}

/* Checks every accessor of the document against the binary buffer `bin` and returns the
 * number of POSITION accessors checked. */
static int check_accessors(const cJSON *j, const uint8_t *bin, size_t bin_len)
{
    const cJSON *buffers = json_get(j, "buffers");
    assert_int_equal(cJSON_GetArraySize(buffers), 1);
    assert_int_equal((size_t)json_num(cJSON_GetArrayItem(buffers, 0), "byteLength"), bin_len);
    int positions = 0;
    const cJSON *mesh;
    cJSON_ArrayForEach(mesh, json_get(j, "meshes")) {
        const cJSON *prim;
        cJSON_ArrayForEach(prim, json_get(mesh, "primitives")) {
            const cJSON *attrs = json_get(prim, "attributes");
            const cJSON *pa = json_get(attrs, "POSITION");
            const cJSON *acc = get_index(j, "accessors", (int)pa->valuedouble);
            uint64_t count = (uint64_t)json_num(acc, "count");
            assert_true(count > 0);
            const cJSON *view = get_index(j, "bufferViews", (int)json_num(acc, "bufferView"));
            uint64_t voff = (uint64_t)num_or(view, "byteOffset", 0);
            uint64_t vlen = (uint64_t)json_num(view, "byteLength");
            uint64_t stride = (uint64_t)num_or(view, "byteStride", 12);
            /* Where POSITION starts: 0, or a window's first vertex (several primitives share
             * one view then). */
            uint64_t base = (uint64_t)num_or(acc, "byteOffset", 0);
            assert_true(voff % 4 == 0);
            assert_true(voff + vlen <= bin_len);
            assert_true(stride >= 4 && stride <= 252 && stride % 4 == 0);
            assert_int_equal(json_num(view, "target"), 34962);
            assert_int_equal(base % stride, 0);
            assert_true(base + count * stride <= vlen);
            voff += base;
            /* every attribute lies inside its view */
            const cJSON *attr;
            cJSON_ArrayForEach(attr, attrs) {
                const cJSON *a = get_index(j, "accessors", (int)attr->valuedouble);
                assert_int_equal(json_num(a, "componentType"), 5126);
                assert_int_equal((uint64_t)json_num(a, "count"), count);
                assert_int_equal((int)json_num(a, "bufferView"), (int)json_num(acc, "bufferView"));
                const char *type = json_get(a, "type")->valuestring;
                uint64_t comps = strcmp(type, "VEC2") == 0 ? 2 : 3;
                uint64_t off = (uint64_t)num_or(a, "byteOffset", 0);
                assert_true(off % 4 == 0 && off >= base);
                off -= base;
                assert_true(off + comps * 4 <= stride);
                if (strcmp(attr->string, "NORMAL") == 0) {
                    for (uint64_t i = 0; i < count; i++) {
                        float n[3];
                        memcpy(n, bin + voff + i * stride + off, 12);
                        double l =
                            sqrt((double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2]);
                        assert_true(near(l, 1, 1e-5));
                    }
                }
            }
            /* min and max are exactly those of the data */
            const cJSON *mn = json_get(acc, "min"), *mx = json_get(acc, "max");
            assert_int_equal(cJSON_GetArraySize(mn), 3);
            assert_int_equal(cJSON_GetArraySize(mx), 3);
            for (int k = 0; k < 3; k++) {
                float lo = INFINITY, hi = -INFINITY;
                for (uint64_t i = 0; i < count; i++) {
                    float v;
                    memcpy(&v, bin + voff + i * stride + 4 * (uint64_t)k, 4);
                    lo = v < lo ? v : lo;
                    hi = v > hi ? v : hi;
                }
                if ((float)cJSON_GetArrayItem(mn, k)->valuedouble != lo ||
                    (float)cJSON_GetArrayItem(mx, k)->valuedouble != hi)
                    fail_msg("POSITION min/max[%d] = %.9g/%.9g, data has %.9g/%.9g", k,
                             cJSON_GetArrayItem(mn, k)->valuedouble,
                             cJSON_GetArrayItem(mx, k)->valuedouble, (double)lo, (double)hi);
            }
            positions++;
            /* indices */
            const cJSON *ia = get_index(j, "accessors", (int)json_num(prim, "indices"));
            const cJSON *iv = get_index(j, "bufferViews", (int)json_num(ia, "bufferView"));
            assert_null(cJSON_GetObjectItemCaseSensitive(iv, "byteStride"));
            assert_int_equal(json_num(iv, "target"), 34963);
            int ct = (int)json_num(ia, "componentType");
            assert_true(ct == 5123 || ct == 5125);
            uint64_t isz = ct == 5123 ? 2 : 4;
            assert_int_equal(ct == 5123, count <= 65535);
            uint64_t icount = (uint64_t)json_num(ia, "count");
            uint64_t ioff =
                (uint64_t)num_or(iv, "byteOffset", 0) + (uint64_t)num_or(ia, "byteOffset", 0);
            assert_true(ioff % isz == 0);
            assert_true(ioff + icount * isz <= bin_len);
            assert_true(icount * isz <= (uint64_t)json_num(iv, "byteLength"));
            int mode = (int)num_or(prim, "mode", 4);
            if (mode == 4)
                assert_int_equal(icount % 3, 0);
            else if (mode == 1)
                assert_int_equal(icount % 2, 0);
            for (uint64_t i = 0; i < icount; i++) {
                uint32_t v = 0;
                memcpy(&v, bin + ioff + i * isz, isz);
                if (v >= count)
                    fail_msg("index %u of %llu vertices", v, (unsigned long long)count);
            }
            int mat = (int)json_num(prim, "material");
            assert_non_null(get_index(j, "materials", mat));
        }
    }
    return positions;
}

/* ---- tests ---- */

static void gltf_separate_layout_writes_valid_files(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    char *dir = temp_dir();
    struct vt_error err;
    memset(&err, 0, sizeof err);
    assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_SEPARATE, &err), VT_OK);
    char *names = list_dir(dir);
    assert_string_equal(names, "model.bin model.gltf wood.png"); /* and no temporary files */
    free(names);

    size_t jl, bl, pl;
    uint8_t *js = read_in(dir, "model.gltf", &jl);
    uint8_t *bin = read_in(dir, "model.bin", &bl);
    uint8_t *png = read_in(dir, "wood.png", &pl);
    char *manifest = vt_gltf_manifest(c.m, &err);
    assert_string_equal((const char *)js, manifest); /* the manifest is what was written */
    free(manifest);
    cJSON *j = cJSON_Parse((const char *)js);
    assert_non_null(j);
    assert_string_equal(json_get(json_get(j, "asset"), "version")->valuestring, "2.0");
    assert_string_equal(json_get(cJSON_GetArrayItem(json_get(j, "buffers"), 0), "uri")->valuestring,
                        "model.bin");
    assert_int_equal(check_accessors(j, bin, bl), 2);

    /* the image is the texture re-encoded, named in the manifest */
    const cJSON *img = get_index(j, "images", 0);
    assert_string_equal(json_get(img, "uri")->valuestring, "wood.png");
    assert_string_equal(json_get(img, "mimeType")->valuestring, "image/png");
    assert_reencoded_png(png, pl, 4, 2);
    const cJSON *tex = get_index(j, "textures", 0);
    assert_int_equal(json_num(tex, "source"), 0);
    assert_non_null(get_index(j, "samplers", (int)json_num(tex, "sampler")));

    /* nodes, meshes and the scene agree */
    const cJSON *scene = get_index(j, "scenes", (int)json_num(j, "scene"));
    const cJSON *sn;
    cJSON_ArrayForEach(sn, json_get(scene, "nodes")) {
        const cJSON *node = get_index(j, "nodes", (int)sn->valuedouble);
        if (cJSON_GetObjectItemCaseSensitive(node, "mesh"))
            assert_non_null(get_index(j, "meshes", (int)json_num(node, "mesh")));
    }
    /* only used materials: wood and plain, no default */
    assert_int_equal(cJSON_GetArraySize(json_get(j, "materials")), 2);

    cJSON_Delete(j);
    free(js);
    free(bin);
    free(png);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

static void gltf_texcoords_are_flipped_in_the_buffer(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    char *dir = temp_dir();
    struct vt_error err;
    assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_SEPARATE, &err), VT_OK);
    size_t jl, bl;
    uint8_t *js = read_in(dir, "model.gltf", &jl), *bin = read_in(dir, "model.bin", &bl);
    cJSON *j = cJSON_Parse((const char *)js);
    /* find the primitive with TEXCOORD_0, and its vertex at (0, 1, -1): vt 0.25 0.75 */
    bool found = false;
    const cJSON *mesh;
    cJSON_ArrayForEach(mesh, json_get(j, "meshes")) {
        const cJSON *prim;
        cJSON_ArrayForEach(prim, json_get(mesh, "primitives")) {
            const cJSON *attrs = json_get(prim, "attributes");
            const cJSON *tc = cJSON_GetObjectItemCaseSensitive(attrs, "TEXCOORD_0");
            if (!tc)
                continue;
            const cJSON *pa =
                get_index(j, "accessors", (int)json_get(attrs, "POSITION")->valuedouble);
            const cJSON *ta = get_index(j, "accessors", (int)tc->valuedouble);
            const cJSON *view = get_index(j, "bufferViews", (int)json_num(pa, "bufferView"));
            uint64_t off = (uint64_t)num_or(view, "byteOffset", 0),
                     stride = (uint64_t)json_num(view, "byteStride"),
                     toff = (uint64_t)num_or(ta, "byteOffset", 0);
            for (uint64_t i = 0; i < (uint64_t)json_num(pa, "count"); i++) {
                float p[3], t[2];
                memcpy(p, bin + off + i * stride, 12);
                memcpy(t, bin + off + i * stride + toff, 8);
                if (p[0] == 0 && p[1] == 1 && p[2] == -1) {
                    assert_true(t[0] == 0.25f && t[1] == 0.25f);
                    found = true;
                }
            }
        }
    }
    assert_true(found);
    cJSON_Delete(j);
    free(js);
    free(bin);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

static void gltf_glb_layout_is_valid(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    char *dir = temp_dir();
    struct vt_error err;
    assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_BINARY, &err), VT_OK);
    char *names = list_dir(dir);
    assert_string_equal(names, "model.glb");
    free(names);
    size_t n;
    uint8_t *g = read_in(dir, "model.glb", &n);
    assert_true(n >= 28);
    uint32_t h[5];
    memcpy(h, g, 20);
    assert_int_equal(h[0], 0x46546C67u); /* "glTF" */
    assert_int_equal(h[1], 2);
    assert_int_equal(h[2], n);
    uint32_t jlen = h[3];
    assert_int_equal(h[4], 0x4E4F534Au); /* "JSON" */
    assert_int_equal(jlen % 4, 0);
    assert_true(20 + (size_t)jlen + 8 <= n);
    cJSON *j = cJSON_ParseWithLength((const char *)g + 20, jlen); /* padded with spaces */
    assert_non_null(j);
    for (uint32_t i = 0; i < jlen; i++)
        assert_true(g[20 + i] != 0);
    uint32_t b[2];
    memcpy(b, g + 20 + jlen, 8);
    uint32_t blen = b[0];
    assert_int_equal(b[1], 0x004E4942u); /* "BIN\0" */
    assert_int_equal(blen % 4, 0);
    assert_int_equal(28 + (size_t)jlen + blen, n);
    const uint8_t *bin = g + 28 + jlen;
    const cJSON *buf = cJSON_GetArrayItem(json_get(j, "buffers"), 0);
    assert_null(cJSON_GetObjectItemCaseSensitive(buf, "uri"));
    assert_int_equal(check_accessors(j, bin, blen), 2);
    /* the image is embedded through a buffer view */
    const cJSON *img = get_index(j, "images", 0);
    assert_null(cJSON_GetObjectItemCaseSensitive(img, "uri"));
    assert_string_equal(json_get(img, "mimeType")->valuestring, "image/png");
    const cJSON *iv = get_index(j, "bufferViews", (int)json_num(img, "bufferView"));
    uint64_t ioff = (uint64_t)num_or(iv, "byteOffset", 0),
             ilen = (uint64_t)json_num(iv, "byteLength");
    assert_true(ioff + ilen <= blen);
    assert_reencoded_png(bin + ioff, (size_t)ilen, 4, 2);
    cJSON_Delete(j);
    free(g);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

static void gltf_writes_leave_no_temporary_files(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    char *dir = temp_dir();
    struct vt_error err;
    for (int k = 0; k < 2; k++) { /* twice: replacing files in place */
        assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_SEPARATE, &err), VT_OK);
        assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_BINARY, &err), VT_OK);
    }
    char *names = list_dir(dir);
    assert_string_equal(names, "model.bin model.glb model.gltf wood.png");
    free(names);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

static void gltf_write_creates_the_directory_or_fails_cleanly(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    char *dir = temp_dir();
    char sub[512];
    snprintf(sub, sizeof sub, "%s/out", dir);
    struct vt_error err;
    assert_int_equal(vt_gltf_write(c.m, sub, VT_GLTF_SEPARATE, &err), VT_OK);
    char *names = list_dir(sub);
    assert_string_equal(names, "model.bin model.gltf wood.png");
    free(names);
    remove_dir(sub);
    /* a file where the directory should be */
    char file[512];
    snprintf(file, sizeof file, "%s/file", dir);
    FILE *f = fopen(file, "w");
    assert_non_null(f);
    fclose(f);
    memset(&err, 0, sizeof err);
    assert_int_equal(vt_gltf_write(c.m, file, VT_GLTF_BINARY, &err), VT_ERR_IO);
    assert_true(err.message[0] != 0);
    names = list_dir(dir);
    assert_string_equal(names, "file");
    free(names);
    assert_int_equal(vt_gltf_write(NULL, dir, VT_GLTF_BINARY, &err), VT_ERR_INVALID);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

/* A texture that disappears between conversion and writing: it was decoded and encoded anew
 * at conversion, and the write takes those bytes (no file is read twice). */
static void gltf_write_takes_textures_read_at_conversion(void **state)
{
    (void)state;
    char *src = temp_dir();
    char p[512];
    snprintf(p, sizeof p, "%s/m.obj", src);
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs(textured_obj, f);
    fclose(f);
    snprintf(p, sizeof p, "%s/m.mtl", src);
    f = fopen(p, "w");
    assert_non_null(f);
    fputs(plain_mtl, f);
    fclose(f);
    snprintf(p, sizeof p, "%s/tex", src);
    assert_int_equal(mkdir(p, 0755), 0);
    size_t n;
    uint8_t *png = make_png(4, 2, &n);
    snprintf(p, sizeof p, "%s/tex/wood.png", src);
    f = fopen(p, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(png, 1, n, f), n);
    fclose(f);
    free(png);

    struct vt_fileset *fs = NULL;
    struct vt_error err;
    assert_int_equal(vt_fileset_open_dir(&fs, src, &err), VT_OK);
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    assert_int_equal(vt_model_texture_count(c.m), 1);
    unlink(p); /* the texture goes away */
    char *out = temp_dir();
    for (int layout = 0; layout < 2; layout++) {
        memset(&err, 0, sizeof err);
        enum vt_status st =
            vt_gltf_write(c.m, out, layout ? VT_GLTF_BINARY : VT_GLTF_SEPARATE, &err);
        assert_int_equal(st, VT_OK);
    }
    char *names = list_dir(out);
    assert_string_equal(names, "model.bin model.glb model.gltf wood.png");
    free(names);
    size_t pl;
    uint8_t *written = read_in(out, "wood.png", &pl);
    assert_reencoded_png(written, pl, 4, 2);
    free(written);
    remove_dir(out);
    free(out);
    conv_free(&c);
    snprintf(p, sizeof p, "%s/tex", src);
    rmdir(p);
    remove_dir(src);
    free(src);
}

static const cJSON *base_color_texture(const cJSON *j, const char *material)
{
    const cJSON *m;
    cJSON_ArrayForEach(m, json_get(j, "materials")) {
        if (strcmp(json_get(m, "name")->valuestring, material) == 0)
            return cJSON_GetObjectItemCaseSensitive(json_get(m, "pbrMetallicRoughness"),
                                                    "baseColorTexture");
    }
    fail_msg("no material %s", material);
    return NULL;
}

static bool extension_used(const cJSON *j, const char *name)
{
    const cJSON *used = cJSON_GetObjectItemCaseSensitive(j, "extensionsUsed"), *e;
    cJSON_ArrayForEach(e, used) {
        if (strcmp(e->valuestring, name) == 0)
            return true;
    }
    return false;
}

static void gltf_texture_transform_for_scale_and_offset(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, "newmtl wood\nmap_Kd -s 2 3 1 -o 0.25 0.5 0 tex/wood.png\n"
                      "newmtl plain\nKd 1 1 1\n");
    cJSON *j = manifest_json(c.m);
    const cJSON *ti = base_color_texture(j, "wood");
    assert_non_null(ti);
    const cJSON *tt = json_get(json_get(ti, "extensions"), "KHR_texture_transform");
    const cJSON *scale = json_get(tt, "scale"), *offset = json_get(tt, "offset");
    assert_true(cJSON_GetArrayItem(scale, 0)->valuedouble == 2);
    assert_true(cJSON_GetArrayItem(scale, 1)->valuedouble == 3);
    /* u' = 2u + 0.25; v is flipped: t' = 3t + (1 - 3 - 0.5) */
    assert_true(cJSON_GetArrayItem(offset, 0)->valuedouble == 0.25);
    assert_true(cJSON_GetArrayItem(offset, 1)->valuedouble == -2.5);
    assert_true(extension_used(j, "KHR_texture_transform"));
    cJSON_Delete(j);
    conv_free(&c);
    /* Scale only: offset keeps the image anchored at OBJ's v = 0. */
    conv_textured(&c, "newmtl wood\nmap_Kd -s 4 4 tex/wood.png\nnewmtl plain\n");
    j = manifest_json(c.m);
    tt = json_get(json_get(base_color_texture(j, "wood"), "extensions"), "KHR_texture_transform");
    assert_true(cJSON_GetArrayItem(json_get(tt, "offset"), 0)->valuedouble == 0);
    assert_true(cJSON_GetArrayItem(json_get(tt, "offset"), 1)->valuedouble == -3);
    cJSON_Delete(j);
    conv_free(&c);
    /* No options: no extension. */
    conv_textured(&c, plain_mtl);
    j = manifest_json(c.m);
    assert_null(cJSON_GetObjectItemCaseSensitive(base_color_texture(j, "wood"), "extensions"));
    assert_false(extension_used(j, "KHR_texture_transform"));
    cJSON_Delete(j);
    conv_free(&c);
}

static int sampler_wrap_of(const cJSON *j, const char *material)
{
    const cJSON *ti = base_color_texture(j, material);
    assert_non_null(ti);
    const cJSON *tex = get_index(j, "textures", (int)json_num(ti, "index"));
    const cJSON *s = get_index(j, "samplers", (int)json_num(tex, "sampler"));
    int ws = (int)num_or(s, "wrapS", 10497), wt = (int)num_or(s, "wrapT", 10497);
    assert_int_equal(ws, wt);
    return ws;
}

static void gltf_clamp_sets_sampler_wrap(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, "newmtl wood\nmap_Kd -clamp on tex/wood.png\n"
                      "newmtl plain\nmap_Kd tex/wood.png\n");
    cJSON *j = manifest_json(c.m);
    assert_int_equal(sampler_wrap_of(j, "wood"), 33071);  /* CLAMP_TO_EDGE */
    assert_int_equal(sampler_wrap_of(j, "plain"), 10497); /* REPEAT */
    assert_int_equal(cJSON_GetArraySize(json_get(j, "samplers")), 2);
    cJSON_Delete(j);
    conv_free(&c);
    conv_textured(&c, "newmtl wood\nmap_Kd -clamp on tex/wood.png\nnewmtl plain\n");
    j = manifest_json(c.m);
    assert_int_equal(sampler_wrap_of(j, "wood"), 33071);
    assert_int_equal(cJSON_GetArraySize(json_get(j, "samplers")), 1);
    cJSON_Delete(j);
    conv_free(&c);
    conv_textured(&c, "newmtl wood\nmap_Kd -clamp off tex/wood.png\nnewmtl plain\n");
    j = manifest_json(c.m);
    assert_int_equal(sampler_wrap_of(j, "wood"), 10497);
    cJSON_Delete(j);
    conv_free(&c);
}

static void gltf_bump_multiplier_is_normal_texture_scale(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, "newmtl wood\nbump -bm 0.25 tex/wood.png\nnewmtl plain\n");
    cJSON *j = manifest_json(c.m);
    const cJSON *m;
    bool seen = false;
    cJSON_ArrayForEach(m, json_get(j, "materials")) {
        if (strcmp(json_get(m, "name")->valuestring, "wood") != 0)
            continue;
        const cJSON *nt = json_get(m, "normalTexture");
        assert_true(json_num(nt, "scale") == 0.25);
        assert_non_null(get_index(j, "textures", (int)json_num(nt, "index")));
        seen = true;
    }
    assert_true(seen);
    cJSON_Delete(j);
    conv_free(&c);
}

static void gltf_manifest_counts_and_warnings(void **state)
{
    (void)state;
    struct conv c;
    conv_textured(&c, plain_mtl);
    struct vt_model_stats s = conv_stats(&c);
    cJSON *j = manifest_json(c.m);
    const cJSON *vx = json_get(json_get(json_get(j, "asset"), "extras"), "vitrine");
    assert_string_equal(json_get(vx, "source")->valuestring, "m.obj");
    const cJSON *counts = json_get(vx, "counts");
    assert_int_equal(json_num(counts, "vertices"), s.vertices);
    assert_int_equal(json_num(counts, "triangles"), 3);
    assert_int_equal(json_num(counts, "faces"), 2);
    assert_int_equal(json_num(counts, "obj_positions"), 5);
    assert_int_equal(json_num(counts, "textures"), 1);
    assert_int_equal(json_num(counts, "materials"), 2);
    const cJSON *bbox = json_get(vx, "bbox");
    assert_true(cJSON_GetArrayItem(json_get(bbox, "min"), 2)->valuedouble == -1);
    assert_true(cJSON_GetArrayItem(json_get(bbox, "max"), 0)->valuedouble == 3);
    assert_true(cJSON_GetArrayItem(json_get(bbox, "max"), 2)->valuedouble == 7);
    const cJSON *w = cJSON_GetArrayItem(json_get(vx, "warnings"), 0);
    assert_non_null(w);
    assert_string_equal(json_get(w, "code")->valuestring, "unknown_statement");
    assert_string_equal(json_get(w, "file")->valuestring, "m.obj");
    assert_int_equal(json_num(w, "line"), 15);
    assert_int_equal(json_num(vx, "warnings_total"), 1);
    cJSON_Delete(j);
    conv_free(&c);
}

static void gltf_16_bit_index_windows_for_many_vertices(void **state)
{
    (void)state;
    struct sbuf b = {0};
    for (int i = 0; i < 70000; i++)
        sb_printf(&b, "v %d %d 0\n", i % 300, i / 300);
    for (int i = 1; i <= 70000; i++)
        sb_printf(&b, "p %d\n", i);
    struct conv c;
    conv_ok(&c, b.p, NULL);
    sb_free(&b);
    char *dir = temp_dir();
    struct vt_error err;
    assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_SEPARATE, &err), VT_OK);
    size_t jl, bl;
    uint8_t *js = read_in(dir, "model.gltf", &jl), *bin = read_in(dir, "model.bin", &bl);
    cJSON *j = cJSON_Parse((const char *)js);
    /* 70,000 points: two windows of 16-bit indices, two glTF primitives over one vertex and
     * one index bufferView, every accessor in bounds and each POSITION min/max exact. */
    assert_int_equal(check_accessors(j, bin, bl), 2);
    const cJSON *prims = json_get(cJSON_GetArrayItem(json_get(j, "meshes"), 0), "primitives");
    assert_int_equal(cJSON_GetArraySize(prims), 2);
    uint64_t points = 0;
    double first_x_max = -1;
    for (int k = 0; k < 2; k++) {
        const cJSON *prim = cJSON_GetArrayItem(prims, k);
        assert_int_equal(json_num(prim, "mode"), 0);
        const cJSON *ia = get_index(j, "accessors", (int)json_num(prim, "indices"));
        assert_int_equal(json_num(ia, "componentType"), 5123);
        const cJSON *pa =
            get_index(j, "accessors", (int)json_num(json_get(prim, "attributes"), "POSITION"));
        assert_true(json_num(pa, "count") <= 65535);
        if (k == 0)
            first_x_max = cJSON_GetArrayItem(json_get(pa, "max"), 1)->valuedouble;
        points += (uint64_t)json_num(ia, "count");
    }
    assert_int_equal(points, 70000);
    assert_true(first_x_max < 233); /* y = i / 300: the first 65,535 points reach y 218 */
    cJSON_Delete(j);
    free(js);
    free(bin);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

/* Is s well-formed UTF-8 (no overlongs, no surrogates)? */
static bool valid_utf8(const unsigned char *s)
{
    while (*s) {
        unsigned c = *s, n = c < 0x80             ? 0
                             : (c & 0xe0) == 0xc0 ? 1
                             : (c & 0xf0) == 0xe0 ? 2
                             : (c & 0xf8) == 0xf0 ? 3
                                                  : 9;
        if (n == 9 || (n == 1 && c < 0xc2))
            return false;
        uint32_t cp = n == 0 ? c : c & (0x3f >> n);
        for (unsigned k = 1; k <= n; k++) {
            if ((s[k] & 0xc0) != 0x80)
                return false;
            cp = cp << 6 | (s[k] & 0x3f);
        }
        if ((n == 2 && cp < 0x800) || (n == 3 && (cp < 0x10000 || cp > 0x10ffff)) ||
            (cp >= 0xd800 && cp <= 0xdfff))
            return false;
        s += n + 1;
    }
    return true;
}

static void gltf_utf8_names_are_kept(void **state)
{
    (void)state;
    struct conv c;
    conv_ok(&c, "o Caf\xc3\xa9\ng \xe6\xa4\x85\xe5\xad\x90\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            NULL);
    struct vt_error err;
    char *m = vt_gltf_manifest(c.m, &err);
    assert_true(valid_utf8((const unsigned char *)m));
    assert_non_null(strstr(m, "\"Caf\xc3\xa9/\xe6\xa4\x85\xe5\xad\x90\""));
    free(m);
    conv_free(&c);
}

/* Old exporters write names in Latin-1 or a Windows code page; glTF's JSON must be UTF-8. */
static void gltf_manifest_is_utf8_whatever_the_names(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj",
           "mtllib m.mtl\no caf\xe9\ng gr\xfcn \xff\xfe\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
           "usemtl m\xe4t\nf 1 2 3\n# \xc0\xaf in a comment is fine\n");
    fs_add(fs, "m.mtl", "newmtl m\xe4t\nKd 1 0 0\nmap_Kd t\xe9.png\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    assert_int_equal(c.st, VT_OK);
    struct vt_error err;
    char *m = vt_gltf_manifest(c.m, &err);
    assert_non_null(m);
    if (!valid_utf8((const unsigned char *)m))
        fail_msg("manifest is not UTF-8");
    free(m);
    conv_free(&c);
}

/* A w x h 24-bit BMP. */
static uint8_t *make_bmp(uint32_t w, uint32_t h, size_t *size)
{
    uint32_t row = (3 * w + 3) & ~3u, data = row * h, total = 54 + data;
    uint8_t *b = calloc(total, 1);
    assert_non_null(b);
    uint32_t hdr[13] = {total, 0, 54, 40, w, h, 1 | (24u << 16), 0, data, 2835, 2835, 0, 0};
    b[0] = 'B';
    b[1] = 'M';
    memcpy(b + 2, hdr, sizeof hdr);
    for (uint32_t i = 0; i < data; i++)
        b[54 + i] = (uint8_t)(i * 13);
    *size = total;
    return b;
}

static void gltf_texture_files_get_unique_safe_names(void **state)
{
    (void)state;
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj",
           "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\n"
           "usemtl a\nf 1/1 2/1 3/1\nusemtl b\nf 1/1 2/1 3/1\nusemtl c\nf 1/1 2/1 3/1\n"
           "usemtl d\nf 1/1 2/1 3/1\nusemtl e\nf 1/1 2/1 3/1\n");
    fs_add(fs, "m.mtl",
           "newmtl a\nmap_Kd a/wood.png\nnewmtl b\nmap_Kd b/wood.png\n"
           "newmtl c\nmap_Kd c/odd name!.bmp\nnewmtl d\nmap_Kd d/model.png\n"
           "newmtl e\nmap_Kd a/wood.png\n");
    fs_add_png(fs, "a/wood.png", 1, 1);
    fs_add_png(fs, "b/wood.png", 2, 1);
    fs_add_png(fs, "d/model.png", 1, 2);
    size_t bn;
    uint8_t *bmp = make_bmp(3, 2, &bn);
    fs_add_bytes(fs, "c/odd name!.bmp", bmp, bn);
    free(bmp);
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    if (c.st != VT_OK)
        fail_msg("%s", conv_errstr(&c));
    assert_int_equal(vt_model_texture_count(c.m), 4); /* a/wood.png once for a and e */
    char *dir = temp_dir();
    struct vt_error err;
    assert_int_equal(vt_gltf_write(c.m, dir, VT_GLTF_SEPARATE, &err), VT_OK);
    char *names = list_dir(dir);
    assert_string_equal(names,
                        "model.bin model.gltf odd_name_.png texture.png wood-1.png wood.png");
    free(names);
    size_t jl;
    uint8_t *js = read_in(dir, "model.gltf", &jl);
    cJSON *j = cJSON_Parse((const char *)js);
    const cJSON *img;
    cJSON_ArrayForEach(img, json_get(j, "images")) {
        const char *uri = json_get(img, "uri")->valuestring;
        size_t n;
        uint8_t *d = read_in(dir, uri, &n);
        assert_true(n > 8 && memcmp(d, "\x89PNG\r\n\x1a\n", 8) == 0); /* BMP converted */
        assert_string_equal(json_get(img, "mimeType")->valuestring, "image/png");
        free(d);
    }
    cJSON_Delete(j);
    free(js);
    remove_dir(dir);
    free(dir);
    conv_free(&c);
}

/* A cube's corners and its six faces wound outward (counter-clockwise seen from outside), each
 * face with its own normal and texcoords, so that every corner splits into three vertices:
 * closedness goes by position, not by vertex. */
#define CUBE_V                                                                                     \
    "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"         \
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"                                                             \
    "vn 0 0 -1\nvn 0 0 1\nvn 0 -1 0\nvn 0 1 0\nvn -1 0 0\nvn 1 0 0\n"
#define CUBE_F1 "f 1/1/1 4/2/1 3/3/1 2/4/1\nf 5/1/2 6/2/2 7/3/2 8/4/2\nf 1/1/3 2/2/3 6/3/3 5/4/3\n"
#define CUBE_F2 "f 4/1/4 8/2/4 7/3/4 3/4/4\nf 1/1/5 5/2/5 8/3/5 4/4/5\nf 2/1/6 3/2/6 7/3/6 6/4/6\n"

/* Converts obj (with two materials a and b in m.mtl) and says whether `material` came out
 * double-sided. */
static bool double_sided(const char *obj, const char *material)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", obj);
    fs_add(fs, "m.mtl", "newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\nnewmtl glass\nKd 1 1 1\nd 0.5\n");
    struct conv c;
    conv_set(&c, fs, "m.obj", NULL);
    if (c.st != VT_OK)
        fail_msg("conversion failed: %s", conv_errstr(&c));
    cJSON *j = manifest_json(c.m);
    const cJSON *m;
    int found = -1;
    cJSON_ArrayForEach(m, json_get(j, "materials")) {
        if (strcmp(json_get(m, "name")->valuestring, material) == 0)
            found = cJSON_IsTrue(json_get(m, "doubleSided"));
    }
    cJSON_Delete(j);
    conv_free(&c);
    if (found < 0)
        fail_msg("no material %s", material);
    return found;
}

static void gltf_closed_outward_surfaces_are_single_sided(void **state)
{
    (void)state;
    /* Closed and outward: back faces can never show. Split between two materials, too. */
    assert_false(double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\n" CUBE_F1 CUBE_F2, "a"));
    const char *two = "mtllib m.mtl\n" CUBE_V "usemtl a\n" CUBE_F1 "usemtl b\n" CUBE_F2;
    assert_false(double_sided(two, "a"));
    assert_false(double_sided(two, "b"));
    /* Each face with positions of its own, equal in value: welded, so closed as well. */
    assert_false(double_sided("mtllib m.mtl\nusemtl a\n"
                              "v -1 -1 -1\nv -1 1 -1\nv 1 1 -1\nv 1 -1 -1\nf 1 2 3 4\n"
                              "v -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\nf 5 6 7 8\n"
                              "v -1 -1 -1\nv 1 -1 -1\nv 1 -1 1\nv -1 -1 1\nf 9 10 11 12\n"
                              "v -1 1 -1\nv -1 1 1\nv 1 1 1\nv 1 1 -1\nf 13 14 15 16\n"
                              "v -1 -1 -1\nv -1 -1 1\nv -1 1 1\nv -1 1 -1\nf 17 18 19 20\n"
                              "v 1 -1 -1\nv 1 1 -1\nv 1 1 1\nv 1 -1 1\nf 21 22 23 24\n",
                              "a"));
    /* Open (a face missing), wound inward, one face flipped: double-sided. */
    assert_true(double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\n" CUBE_F1
                             "f 4/1/4 8/2/4 7/3/4 3/4/4\nf 1/1/5 5/2/5 8/3/5 4/4/5\n",
                             "a"));
    assert_true(double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\n"
                             "f 2 3 4 1\nf 8 7 6 5\nf 5 6 2 1\nf 3 7 8 4\nf 4 8 5 1\nf 6 7 3 2\n",
                             "a"));
    assert_true(double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\n"
                             "f 2 3 4 1\n" /* flipped */ "f 5/1/2 6/2/2 7/3/2 8/4/2\n"
                             "f 1/1/3 2/2/3 6/3/3 5/4/3\n" CUBE_F2,
                             "a"));
    /* Closedness is per object: a cube split between two objects is two open halves, and a
     * material used by a closed object and an open one stays double-sided. */
    assert_true(
        double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\no one\n" CUBE_F1 "o two\n" CUBE_F2, "a"));
    const char *mixed = "mtllib m.mtl\n" CUBE_V "o cube\nusemtl a\n" CUBE_F1 CUBE_F2
                        "o pane\nusemtl b\nf 1 2 3\no cube2\nusemtl a\nf 1 2 4\n";
    assert_true(double_sided(mixed, "a"));
    assert_true(double_sided(mixed, "b"));
    const char *apart =
        "mtllib m.mtl\n" CUBE_V "o cube\nusemtl a\n" CUBE_F1 CUBE_F2 "o pane\nusemtl b\nf 1 2 3\n";
    assert_false(double_sided(apart, "a"));
    assert_true(double_sided(apart, "b"));
    /* Lines and points in the object do not open it. */
    assert_false(
        double_sided("mtllib m.mtl\n" CUBE_V "usemtl a\n" CUBE_F1 CUBE_F2 "l 1 7\np 2\n", "a"));
    /* A second, inside-out cube in the same object (apart from the first, smaller): the sum of
     * the volumes is still positive, but that part would show its inside. */
    assert_true(double_sided("mtllib m.mtl\n" CUBE_V "v 4 0 0\nv 4.5 0 0\nv 4.5 0.5 0\nv 4 0.5 0\n"
                             "v 4 0 0.5\nv 4.5 0 0.5\nv 4.5 0.5 0.5\nv 4 0.5 0.5\n"
                             "usemtl a\n" CUBE_F1 CUBE_F2
                             "f 10 11 12 9\nf 16 15 14 13\nf 13 14 10 9\n"
                             "f 11 15 16 12\nf 12 16 13 9\nf 14 15 11 10\n",
                             "a"));
    /* The same two cubes both outward: single-sided. */
    assert_false(double_sided("mtllib m.mtl\n" CUBE_V "v 4 0 0\nv 4.5 0 0\nv 4.5 0.5 0\nv 4 0.5 0\n"
                              "v 4 0 0.5\nv 4.5 0 0.5\nv 4.5 0.5 0.5\nv 4 0.5 0.5\n"
                              "usemtl a\n" CUBE_F1 CUBE_F2
                              "f 9 12 11 10\nf 13 14 15 16\nf 9 10 14 13\n"
                              "f 12 16 15 11\nf 9 13 16 12\nf 10 11 15 14\n",
                              "a"));
    /* See-through: its far side shows through the near one, so both sides are drawn. */
    assert_true(double_sided("mtllib m.mtl\n" CUBE_V "usemtl glass\n" CUBE_F1 CUBE_F2, "glass"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(gltf_separate_layout_writes_valid_files),
        cmocka_unit_test(gltf_texcoords_are_flipped_in_the_buffer),
        cmocka_unit_test(gltf_glb_layout_is_valid),
        cmocka_unit_test(gltf_writes_leave_no_temporary_files),
        cmocka_unit_test(gltf_write_creates_the_directory_or_fails_cleanly),
        cmocka_unit_test(gltf_write_takes_textures_read_at_conversion),
        cmocka_unit_test(gltf_texture_transform_for_scale_and_offset),
        cmocka_unit_test(gltf_clamp_sets_sampler_wrap),
        cmocka_unit_test(gltf_bump_multiplier_is_normal_texture_scale),
        cmocka_unit_test(gltf_manifest_counts_and_warnings),
        cmocka_unit_test(gltf_16_bit_index_windows_for_many_vertices),
        cmocka_unit_test(gltf_texture_files_get_unique_safe_names),
        cmocka_unit_test(gltf_utf8_names_are_kept),
        cmocka_unit_test(gltf_manifest_is_utf8_whatever_the_names),
        cmocka_unit_test(gltf_closed_outward_surfaces_are_single_sided),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
