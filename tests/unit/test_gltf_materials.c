/* The glTF writer's materials: KHR_texture_transform for a map's scale and offset, clamp as
 * the sampler's wrap, the bump multiplier as the normal texture's scale, and closed surfaces
 * wound outward written single-sided (others double-sided). Checked by reading back what was
 * written. */
#include "unit_util.c"
#include "gltf_util.c"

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
        cmocka_unit_test(gltf_texture_transform_for_scale_and_offset),
        cmocka_unit_test(gltf_clamp_sets_sampler_wrap),
        cmocka_unit_test(gltf_bump_multiplier_is_normal_texture_scale),
        cmocka_unit_test(gltf_closed_outward_surfaces_are_single_sided),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
