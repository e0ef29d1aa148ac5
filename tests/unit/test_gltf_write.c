/* The glTF writer on disk: no temporary files left, the output directory created (or a clean
 * failure), textures written as read at conversion even when the source is gone, texture files
 * under unique safe names. Checked by reading back what was written. */
#include "unit_util.c"
#include "gltf_util.c"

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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(gltf_writes_leave_no_temporary_files),
        cmocka_unit_test(gltf_write_creates_the_directory_or_fails_cleanly),
        cmocka_unit_test(gltf_write_takes_textures_read_at_conversion),
        cmocka_unit_test(gltf_texture_files_get_unique_safe_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
