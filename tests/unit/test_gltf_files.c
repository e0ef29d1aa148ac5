/* The glTF writer's documents and buffers: the .gltf + .bin layout and .glb valid (every
 * accessor checked against the buffer), texcoords flipped in the buffer, 16-bit index windows
 * for many vertices, the manifest's counts and warnings, names kept as UTF-8 whatever the
 * encoding of the OBJ. Checked by reading back what was written. */
#include "unit_util.c"
#include "gltf_util.c"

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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(gltf_separate_layout_writes_valid_files),
        cmocka_unit_test(gltf_texcoords_are_flipped_in_the_buffer),
        cmocka_unit_test(gltf_glb_layout_is_valid),
        cmocka_unit_test(gltf_manifest_counts_and_warnings),
        cmocka_unit_test(gltf_16_bit_index_windows_for_many_vertices),
        cmocka_unit_test(gltf_utf8_names_are_kept),
        cmocka_unit_test(gltf_manifest_is_utf8_whatever_the_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
