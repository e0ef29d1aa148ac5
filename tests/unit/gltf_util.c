/* Helpers of the glTF writer's tests (test_gltf_*.c), included after unit_util.c: reading and
 * listing what was written, a textured model, a PNG checked as encoded anew, cJSON lookups, and
 * every accessor checked against the binary buffer. As in unit_util.c everything is static and
 * marked unused. */
#include "stb_impl.h" /* vt_image_decode_rgba */

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- files ---- */

UNUSED static uint8_t *read_all(const char *path, size_t *size)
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

UNUSED static uint8_t *read_in(const char *dir, const char *name, size_t *size)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return read_all(p, size);
}

/* The names in dir, sorted, joined by ' '. */
UNUSED static char *list_dir(const char *dir)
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

UNUSED static void remove_dir(const char *dir)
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
UNUSED static void assert_reencoded_png(const uint8_t *png, size_t n, uint32_t w, uint32_t h)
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

UNUSED static const char *const textured_obj = "mtllib m.mtl\n"
                                               "v 0 0 0\nv 2 0 0\nv 2 1 -1\nv 0 1 -1\nv 3 5 7\n"
                                               "vt 0 0\nvt 1 0\nvt 1 1\nvt 0.25 0.75\n"
                                               "usemtl wood\n"
                                               "f 1/1 2/2 3/3 4/4\n"
                                               "usemtl plain\n"
                                               "f 2 5 3\n"
                                               "unknown_statement\n";

/* A model with a texture; `mtl` is the MTL text. */
UNUSED static void conv_textured(struct conv *c, const char *mtl)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, "m.obj", textured_obj);
    fs_add(fs, "m.mtl", mtl);
    fs_add_png(fs, "tex/wood.png", 4, 2);
    conv_set(c, fs, "m.obj", NULL);
    if (c->st != VT_OK)
        fail_msg("%s", conv_errstr(c));
}

UNUSED static const char *const plain_mtl =
    "newmtl wood\nKd 1 1 1\nmap_Kd tex/wood.png\nnewmtl plain\nKd 0.5 0.5 0.5\n";

UNUSED static char *temp_dir(void)
{
    char *d = strdup("/tmp/vt_unit_gltf_XXXXXX");
    assert_non_null(d);
    assert_non_null(mkdtemp(d));
    return d;
}

UNUSED static cJSON *get_index(const cJSON *root, const char *array, int i)
{
    const cJSON *a = json_get(root, array);
    assert_true(cJSON_IsArray(a));
    cJSON *x = cJSON_GetArrayItem(a, i);
    if (!x)
        fail_msg("%s[%d] does not exist", array, i);
    return x;
}

UNUSED static double num_or(const cJSON *o, const char *key, double dflt)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsNumber(v) ? v->valuedouble : dflt;
}

/* Checks every accessor of the document against the binary buffer `bin` and returns the
 * number of POSITION accessors checked. */
UNUSED static int check_accessors(const cJSON *j, const uint8_t *bin, size_t bin_len)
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
