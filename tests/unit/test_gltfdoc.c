/* The glTF document (vitrine/gltf.h): what writing makes (indices, keys and their order,
 * bounds, the bytes printed) and every check reading makes, each failing with the JSON path of
 * the member at fault. */
#include "unit_util.c"

#include "vitrine/gltf.h"

/* A triangle: 3 float positions (36 bytes) and 3 u16 indices (6 bytes + 2 padding). */
static const char *triangle_text(void)
{
    return "{\"asset\":{\"version\":\"2.0\"},"
           "\"buffers\":[{\"byteLength\":44,\"uri\":\"t.bin\"}],"
           "\"bufferViews\":[{\"buffer\":0,\"byteLength\":36,\"target\":34962},"
           "{\"buffer\":0,\"byteOffset\":36,\"byteLength\":6,\"target\":34963}],"
           "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\","
           "\"min\":[0,0,0],\"max\":[1,1,0]},"
           "{\"bufferView\":1,\"componentType\":5123,\"count\":3,\"type\":\"SCALAR\"}],"
           "\"materials\":[{}],"
           "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1,"
           "\"material\":0}]}]}";
}

static struct vt_gltf_doc *parse_ok(const char *text)
{
    struct vt_gltf_doc *d = NULL;
    struct vt_error err = {0};
    if (vt_gltf_doc_parse(&d, text, strlen(text), &err) != VT_OK)
        fail_msg("parse: %s", err.message);
    return d;
}

/* The triangle with member path (a.b[1].c, numbers for array items) set to value (JSON). */
static struct vt_gltf_doc *edited(const char *const *path, const char *value)
{
    cJSON *root = cJSON_Parse(triangle_text()), *o = root;
    for (const char *const *k = path; k[1]; k++) {
        cJSON *next = cJSON_IsArray(o) ? cJSON_GetArrayItem(o, atoi(*k))
                                       : cJSON_GetObjectItemCaseSensitive(o, *k);
        if (!next)
            next = cJSON_AddObjectToObject(o, *k);
        o = next;
    }
    const char *last = path[0];
    for (const char *const *k = path; *k; k++)
        last = *k;
    cJSON *v = cJSON_Parse(value);
    assert_non_null(v);
    if (cJSON_IsArray(o))
        cJSON_ReplaceItemInArray(o, atoi(last), v);
    else if (cJSON_GetObjectItemCaseSensitive(o, last))
        cJSON_ReplaceItemInObjectCaseSensitive(o, last, v);
    else
        cJSON_AddItemToObject(o, last, v);
    struct vt_gltf_doc *d = NULL;
    assert_int_equal(vt_gltf_doc_adopt(&d, root, NULL), VT_OK);
    return d;
}

static void writing_returns_indices_in_order(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = vt_gltf_doc_create("test");
    assert_int_equal(vt_gltf_add_buffer(d, "a.bin", 8), 0);
    assert_int_equal(vt_gltf_add_buffer(d, NULL, 4), 1);
    assert_int_equal(vt_gltf_add_view(d, 0, 0, 8, 0, 0), 0);
    assert_int_equal(vt_gltf_add_view(d, 1, 0, 4, 0, 0), 1);
    int m = vt_gltf_add_mesh(d, "m");
    assert_int_equal(m, 0);
    struct vt_gltf_primitive_desc p = {.mode = 4};
    assert_int_equal(vt_gltf_add_primitive(d, m, &p), 0);
    assert_int_equal(vt_gltf_add_primitive(d, m, &p), 1);
    assert_int_equal(vt_gltf_add_node(d, &(struct vt_gltf_node_desc){.name = "a"}), 0);
    assert_int_equal(vt_gltf_add_node(d, &(struct vt_gltf_node_desc){.name = "b"}), 1);
    vt_gltf_add_child(d, 0, 1);
    assert_int_equal(vt_gltf_add_scene(d, NULL), 0);
    vt_gltf_add_root(d, 0, 0);
    assert_int_equal(vt_gltf_count(d, VT_GLTF_BUFFERS), 2);
    assert_int_equal(vt_gltf_count(d, VT_GLTF_NODES), 2);
    assert_null(vt_gltf_element(d, VT_GLTF_NODES, 2));
    assert_null(vt_gltf_element(d, VT_GLTF_NODES, -1));
    char *s = vt_gltf_doc_print(d, NULL, NULL);
    assert_string_equal(
        s, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"test\"},\"scene\":0,"
           "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"name\":\"a\",\"children\":[1]},"
           "{\"name\":\"b\"}],\"meshes\":[{\"name\":\"m\",\"primitives\":[{\"attributes\":{},"
           "\"mode\":4},{\"attributes\":{},\"mode\":4}]}],\"bufferViews\":[{\"buffer\":0,"
           "\"byteLength\":8},{\"buffer\":1,\"byteLength\":4}],\"buffers\":[{\"byteLength\":8,"
           "\"uri\":\"a.bin\"},{\"byteLength\":4}]}");
    free(s);
    vt_gltf_doc_destroy(d);
    vt_gltf_doc_destroy(NULL);
}

static void writing_accessor_keys_and_bounds(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = vt_gltf_doc_create(NULL);
    const float v[2][4] = {{1, -2, 3, 99}, {-1, 5, 0.5f, 99}}; /* the 4th float is padding */
    double mn[3], mx[3];
    vt_gltf_float_bounds(v, 2, sizeof v[0], 3, mn, mx);
    assert_true(mn[0] == -1 && mn[1] == -2 && mn[2] == 0.5);
    assert_true(mx[0] == 1 && mx[1] == 5 && mx[2] == 3);
    vt_gltf_add_accessor(d, &(struct vt_gltf_accessor_desc){.view = 2,
                                                            .offset = 12,
                                                            .component_type = VT_GLTF_FLOAT,
                                                            .count = 2,
                                                            .type = "VEC3",
                                                            .min = mn,
                                                            .max = mx});
    vt_gltf_add_accessor(
        d, &(struct vt_gltf_accessor_desc){
               .view = 0, .component_type = 5121, .normalized = true, .count = 7, .type = "VEC4"});
    const char *order[] = {"accessors", NULL};
    char *s = vt_gltf_doc_print(d, order, NULL);
    assert_string_equal(s, "{\"accessors\":[{\"bufferView\":2,\"byteOffset\":12,"
                           "\"componentType\":5126,\"count\":2,\"type\":\"VEC3\","
                           "\"min\":[-1,-2,0.5],\"max\":[1,5,3]},{\"bufferView\":0,"
                           "\"componentType\":5121,\"normalized\":true,\"count\":7,"
                           "\"type\":\"VEC4\"}],\"asset\":{\"version\":\"2.0\"}}");
    free(s);
    double e0[3], e1[3];
    vt_gltf_float_bounds(v, 0, 16, 3, e0, e1);
    assert_true(isinf(e0[0]) && e0[0] > 0 && isinf(e1[2]) && e1[2] < 0);
    vt_gltf_doc_destroy(d);
}

static void writing_material_texture_and_extensions(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = vt_gltf_doc_create(NULL);
    struct vt_gltf_material_desc m = {
        .name = "red",
        .base_color = {1, 0, 0, 0.5},
        .base_color_texture =
            {.present = true, .index = 0, .transform = true, .offset = {0, 0.5}, .scale = {2, 2}},
        .roughness = 0.25,
        .normal_texture = {.present = true, .index = 1, .has_scale = true, .normal_scale = 2},
        .alpha_mode = "BLEND",
        .sides = VT_GLTF_SIDES_ONE,
    };
    assert_int_equal(vt_gltf_add_material(d, &m), 0);
    vt_gltf_use_extension(d, "KHR_texture_transform", false);
    vt_gltf_use_extension(d, "KHR_texture_transform", false);
    vt_gltf_use_extension(d, "EXT_mesh_gpu_instancing", true);
    assert_int_equal(vt_gltf_add_sampler(d, 9729, 9987, 10497, 33071), 0);
    assert_int_equal(vt_gltf_add_image(d, "a", -1, "a.png", "image/png"), 0);
    assert_int_equal(vt_gltf_add_image(d, "b", 3, NULL, "image/png"), 1);
    assert_int_equal(vt_gltf_add_texture(d, 0, 1), 0);
    char *s = vt_gltf_doc_print(d, NULL, NULL);
    assert_string_equal(
        s, "{\"asset\":{\"version\":\"2.0\"},\"materials\":[{\"name\":\"red\","
           "\"pbrMetallicRoughness\":{\"baseColorFactor\":[1,0,0,0.5],\"baseColorTexture\":"
           "{\"index\":0,\"extensions\":{\"KHR_texture_transform\":{\"offset\":[0,0.5],"
           "\"scale\":[2,2]}}},\"metallicFactor\":0,\"roughnessFactor\":0.25},"
           "\"normalTexture\":{\"index\":1,\"scale\":2},\"alphaMode\":\"BLEND\","
           "\"doubleSided\":false}],\"samplers\":[{\"magFilter\":9729,\"minFilter\":9987,"
           "\"wrapS\":10497,\"wrapT\":33071}],\"images\":[{\"name\":\"a\",\"uri\":\"a.png\","
           "\"mimeType\":\"image/png\"},{\"name\":\"b\",\"bufferView\":3,\"mimeType\":"
           "\"image/png\"}],\"textures\":[{\"sampler\":0,\"source\":1}],\"extensionsUsed\":"
           "[\"KHR_texture_transform\",\"EXT_mesh_gpu_instancing\"],\"extensionsRequired\":"
           "[\"EXT_mesh_gpu_instancing\"]}");
    free(s);
    vt_gltf_doc_destroy(d);
}

static void writing_names_are_utf8_and_buffer_length_set_late(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = vt_gltf_doc_create(NULL);
    vt_gltf_add_node(d, &(struct vt_gltf_node_desc){.name = "caf\xe9"}); /* Latin-1 */
    int b = vt_gltf_add_buffer(d, "late.bin", 0);
    vt_gltf_set_buffer_length(d, b, 96);
    char *s = vt_gltf_doc_print(d, NULL, NULL);
    assert_non_null(strstr(s, "\"name\":\"caf\xc3\xa9\""));
    assert_non_null(strstr(s, "{\"byteLength\":96,\"uri\":\"late.bin\"}"));
    free(s);
    vt_gltf_doc_destroy(d);
}

static void reading_a_valid_triangle(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = parse_ok(triangle_text());
    struct vt_error err = {0};
    assert_int_equal(vt_gltf_check_asset(d, NULL, &err), VT_OK);
    struct vt_gltf_accessor a;
    assert_int_equal(vt_gltf_read_accessor(d, 0, &a, &err), VT_OK);
    assert_int_equal(a.count, 3);
    assert_int_equal(a.components, 3);
    assert_int_equal(a.element_size, 12);
    assert_int_equal(a.stride, 12);
    assert_int_equal(a.v.buffer, 0);
    assert_true(a.has_bounds && a.max[0] == 1 && a.min[2] == 0);
    assert_int_equal(vt_gltf_read_accessor(d, 1, &a, &err), VT_OK);
    assert_int_equal(a.component_size, 2);
    assert_int_equal(a.v.offset, 36);
    assert_false(a.has_bounds);
    struct vt_gltf_primitive p;
    const cJSON *prims = vt_gltf_primitives(d, 0);
    assert_non_null(prims);
    assert_int_equal(vt_gltf_read_primitive(d, prims->child, 0, 0, &p, &err), VT_OK);
    assert_int_equal(vt_gltf_attribute(&p, "POSITION"), 0);
    assert_int_equal(vt_gltf_attribute(&p, "NORMAL"), -1);
    assert_int_equal(p.indices, 1);
    assert_int_equal(p.material, 0);
    assert_int_equal(p.mode, 4);
    assert_null(vt_gltf_primitives(d, 1));
    vt_gltf_doc_destroy(d);
}

struct refusal {
    const char *path[8]; /* member to set, NULL-terminated */
    const char *value;   /* JSON */
    int accessor;        /* read: accessor, or -1 the primitive */
    const char *where, *words;
};

static void reading_refuses_each_malformed_member_with_its_path(void **state)
{
    (void)state;
    static const struct refusal cases[] = {
        {{"bufferViews", "1", "byteLength", NULL},
         "600",
         1,
         "bufferViews[1].byteLength",
         "runs past the end of buffer 0 (44 bytes)"},
        {{"bufferViews", "1", "byteOffset", NULL},
         "45",
         1,
         "bufferViews[1].byteLength",
         "past the end"},
        {{"accessors", "0", "count", NULL},
         "4",
         0,
         "accessors[0].count",
         "accessor 0 (4 elements) runs past the end of bufferView 0"},
        {{"accessors", "0", "count", NULL},
         "1099511627776",
         0,
         "accessors[0].count",
         "past the end"},
        {{"accessors", "0", "count", NULL}, "-1", 0, "accessors[0].count", "malformed"},
        {{"accessors", "0", "count", NULL}, "0", 0, "accessors[0].count", "malformed"},
        {{"accessors", "0", "count", NULL},
         "4611686018427387904",
         0,
         "accessors[0].count",
         "malformed"},
        {{"accessors", "0", "byteOffset", NULL}, "1.5", 0, "accessors[0].byteOffset", "malformed"},
        {{"accessors", "0", "byteOffset", NULL},
         "2",
         0,
         "accessors[0].byteOffset",
         "not a multiple of 4"},
        {{"accessors", "0", "componentType", NULL},
         "5124",
         0,
         "accessors[0].componentType",
         "not a glTF component type"},
        {{"accessors", "0", "type", NULL}, "\"VEC5\"", 0, "accessors[0].type", "malformed"},
        {{"accessors", "0", "bufferView", NULL},
         "-1",
         0,
         "accessors[0].bufferView",
         "not an index"},
        {{"accessors", "0", "bufferView", NULL}, "7", 0, "bufferViews[7]", "does not exist"},
        {{"accessors", "0", "sparse", NULL},
         "{\"count\":1}",
         0,
         "accessors[0].sparse",
         "sparse (not supported)"},
        {{"bufferViews", "0", "byteStride", NULL},
         "7",
         0,
         "bufferViews[0].byteStride",
         "malformed"},
        {{"bufferViews", "0", "byteStride", NULL},
         "256",
         0,
         "bufferViews[0].byteStride",
         "malformed"},
        {{"bufferViews", "0", "byteStride", NULL},
         "8",
         0,
         "bufferViews[0].byteStride",
         "does not fit"},
        {{"bufferViews", "0", "buffer", NULL},
         "1",
         0,
         "bufferViews[0].buffer",
         "buffer 1 does not exist"},
        {{"bufferViews", "0", "buffer", NULL}, "-3", 0, "bufferViews[0].buffer", "malformed"},
        {{"bufferViews", "0", "buffer", NULL}, "\"0\"", 0, "bufferViews[0].buffer", "malformed"},
        {{"buffers", "0", "byteLength", NULL}, "-44", 0, "buffers[0].byteLength", "malformed"},
        {{"meshes", "0", "primitives", "0", "attributes", NULL},
         "{\"POSITION\":2}",
         -1,
         "meshes[0].primitives[0].attributes.POSITION",
         "accessor 2 does not exist"},
        {{"meshes", "0", "primitives", "0", "attributes", NULL},
         "{\"NORMAL\":0.5}",
         -1,
         "meshes[0].primitives[0].attributes.NORMAL",
         "not an index"},
        {{"meshes", "0", "primitives", "0", "indices", NULL},
         "-1",
         -1,
         "meshes[0].primitives[0].indices",
         "not an index"},
        {{"meshes", "0", "primitives", "0", "material", NULL},
         "1",
         -1,
         "meshes[0].primitives[0].material",
         "material 1 does not exist"},
        {{"meshes", "0", "primitives", "0", "mode", NULL},
         "9",
         -1,
         "meshes[0].primitives[0].mode",
         "mode 9 is not a glTF mode"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        const struct refusal *c = &cases[i];
        struct vt_gltf_doc *d = edited(c->path, c->value);
        struct vt_error err = {0};
        enum vt_status st;
        if (c->accessor >= 0) {
            struct vt_gltf_accessor a;
            st = vt_gltf_read_accessor(d, c->accessor, &a, &err);
        } else {
            struct vt_gltf_primitive p;
            st = vt_gltf_read_primitive(d, vt_gltf_primitives(d, 0)->child, 0, 0, &p, &err);
        }
        if (st != VT_ERR_PARSE || strcmp(err.file, c->where) || !strstr(err.message, c->words))
            fail_msg("case %zu (%s = %s): status %d, '%s: %s', expected '%s: ...%s...'", i,
                     c->path[0], c->value, st, err.file, err.message, c->where, c->words);
        vt_gltf_doc_destroy(d);
    }
}

static void reading_refuses_missing_elements(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = parse_ok(triangle_text());
    struct vt_error err = {0};
    struct vt_gltf_accessor a;
    assert_int_equal(vt_gltf_read_accessor(d, 2, &a, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "accessors[2]");
    assert_non_null(strstr(err.message, "accessor 2 does not exist"));
    assert_int_equal(vt_gltf_read_accessor(d, -1, &a, &err), VT_ERR_PARSE);
    struct vt_gltf_view v;
    assert_int_equal(vt_gltf_read_view(d, 2, &v, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "bufferViews[2]");
    struct vt_gltf_buffer b;
    assert_int_equal(vt_gltf_read_buffer(d, 1, &b, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "buffers[1]");
    assert_int_equal(vt_gltf_read_buffer(d, 0, &b, &err), VT_OK);
    assert_string_equal(b.uri, "t.bin");
    assert_int_equal(b.byte_length, 44);
    vt_gltf_doc_destroy(d);

    /* A view without a buffer at all (the document has none). */
    d = parse_ok("{\"bufferViews\":[{\"buffer\":0,\"byteLength\":4}]}");
    assert_int_equal(vt_gltf_read_view(d, 0, &v, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "bufferViews[0].buffer");
    vt_gltf_doc_destroy(d);
    /* An accessor without a view. */
    d = parse_ok("{\"accessors\":[{\"componentType\":5126,\"count\":1,\"type\":\"VEC3\"}]}");
    assert_int_equal(vt_gltf_read_accessor(d, 0, &a, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "accessors[0].bufferView");
    assert_non_null(strstr(err.message, "no bufferView"));
    vt_gltf_doc_destroy(d);
}

static void reading_checks_the_document(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = NULL;
    struct vt_error err = {0};
    assert_int_equal(vt_gltf_doc_parse(&d, "{ nope", 6, &err), VT_ERR_PARSE);
    assert_null(d);
    assert_non_null(strstr(err.message, "not JSON"));
    assert_int_equal(vt_gltf_doc_parse(&d, "[1]", 3, &err), VT_ERR_PARSE);
    assert_null(d);
    d = parse_ok("{\"asset\":{\"version\":\"1.0\"}}");
    assert_int_equal(vt_gltf_check_asset(d, NULL, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "asset.version");
    vt_gltf_doc_destroy(d);
    d = parse_ok("{\"asset\":{\"version\":\"2.0\"},\"extensionsRequired\":[\"A\",\"B\"]}");
    const char *const only_a[] = {"A", NULL};
    assert_int_equal(vt_gltf_check_asset(d, only_a, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, "extensionsRequired[1]");
    assert_non_null(strstr(err.message, "needs extension B"));
    const char *const both[] = {"B", "A", NULL};
    assert_int_equal(vt_gltf_check_asset(d, both, &err), VT_OK);
    vt_gltf_doc_destroy(d);
}

static void reading_integers(void **state)
{
    (void)state;
    cJSON *o = cJSON_Parse("{\"a\":3,\"b\":-1,\"c\":1.5,\"d\":\"4\",\"e\":9007199254740992}");
    assert_int_equal(vt_gltf_int(o, "a", -2), 3);
    assert_int_equal(vt_gltf_int(o, "b", -2), -1);
    assert_int_equal(vt_gltf_int(o, "c", -2), -1);
    assert_int_equal(vt_gltf_int(o, "d", -2), -1);
    assert_int_equal(vt_gltf_int(o, "e", -2), -1);
    assert_int_equal(vt_gltf_int(o, "absent", 7), 7);
    cJSON_Delete(o);
    o = cJSON_Parse("{\"v\":[1,2.5,-3],\"s\":[1,\"2\",3],\"big\":[1e400,0,0]}");
    double out[3] = {9, 9, 9};
    assert_false(vt_gltf_numbers(o, "v", out, 2)); /* another length */
    assert_false(vt_gltf_numbers(o, "s", out, 3));
    assert_false(vt_gltf_numbers(o, "big", out, 3)); /* not finite */
    assert_true(out[0] == 9 && out[1] == 9 && out[2] == 9);
    assert_true(vt_gltf_numbers(o, "v", out, 3));
    assert_true(out[0] == 1 && out[1] == 2.5 && out[2] == -3);
    cJSON_Delete(o);
}

static void written_then_read_back(void **state)
{
    (void)state;
    struct vt_gltf_doc *w = vt_gltf_doc_create("x");
    int b = vt_gltf_add_buffer(w, "b.bin", 64);
    int v = vt_gltf_add_view(w, b, 16, 48, 16, VT_GLTF_ARRAY_BUFFER);
    int a = vt_gltf_add_accessor(w, &(struct vt_gltf_accessor_desc){
                                        .view = v,
                                        .offset = 4,
                                        .component_type = VT_GLTF_FLOAT,
                                        .count = 3,
                                        .type = "VEC3",
                                    });
    char *text = vt_gltf_doc_print(w, NULL, NULL);
    vt_gltf_doc_destroy(w);
    struct vt_gltf_doc *r = parse_ok(text);
    free(text);
    struct vt_gltf_accessor acc;
    struct vt_error err = {0};
    assert_int_equal(vt_gltf_read_accessor(r, a, &acc, &err), VT_OK);
    assert_int_equal(acc.stride, 16);
    assert_int_equal(acc.offset, 4);
    assert_int_equal(acc.v.offset, 16);
    assert_int_equal(acc.v.target, VT_GLTF_ARRAY_BUFFER);
    /* 4 + 2 * 16 + 12 = 48: the last element ends exactly at the view's end. */
    vt_gltf_doc_destroy(r);
}

/* A document with one of everything that holds an index, for merging. */
static const char *const merge_text =
    "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
    "\"nodes\":[{\"mesh\":0,\"children\":[1]},{\"name\":\"leaf\"}],"
    "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1,"
    "\"material\":0}]}],"
    "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"},"
    "{\"bufferView\":1,\"componentType\":5123,\"count\":3,\"type\":\"SCALAR\"}],"
    "\"bufferViews\":[{\"buffer\":0,\"byteLength\":36},{\"buffer\":0,\"byteOffset\":36,"
    "\"byteLength\":6},{\"buffer\":0,\"byteLength\":2}],"
    "\"buffers\":[{\"byteLength\":44,\"uri\":\"m.bin\"}],"
    "\"materials\":[{\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":0}},"
    "\"normalTexture\":{\"index\":0}}],"
    "\"textures\":[{\"source\":1,\"sampler\":0}],\"samplers\":[{}],"
    "\"images\":[{\"uri\":\"data:image/png;base64,AA\"},{\"uri\":\"t.png\"},{\"bufferView\":2}]}";

static int member(const cJSON *o, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(o, key)->valueint;
}

static void merging_renumbers_indices_and_rebases_uris(void **state)
{
    (void)state;
    struct vt_gltf_doc *dst = parse_ok(merge_text), *src = parse_ok(merge_text);
    struct vt_gltf_merged m;
    struct vt_error err = {0};
    assert_int_equal(vt_gltf_merge(dst, src, "../m/", &m, &err), VT_OK);
    assert_int_equal(m.offset[VT_GLTF_NODES], 2);
    assert_int_equal(m.offset[VT_GLTF_VIEWS], 3);
    assert_int_equal(vt_gltf_count(dst, VT_GLTF_NODES), 4);
    assert_int_equal(vt_gltf_count(dst, VT_GLTF_SCENES), 1); /* scenes stay behind */
    assert_int_equal(vt_gltf_count(src, VT_GLTF_NODES), 0);
    assert_int_equal(vt_gltf_count(src, VT_GLTF_SCENES), 1);
    const cJSON *n = vt_gltf_element(dst, VT_GLTF_NODES, 2);
    assert_int_equal(member(n, "mesh"), 1);
    assert_int_equal(cJSON_GetArrayItem(cJSON_GetObjectItem(n, "children"), 0)->valueint, 3);
    const cJSON *p = vt_gltf_primitives(dst, 1)->child;
    assert_int_equal(member(cJSON_GetObjectItem(p, "attributes"), "POSITION"), 2);
    assert_int_equal(member(p, "indices"), 3);
    assert_int_equal(member(p, "material"), 1);
    assert_int_equal(member(vt_gltf_element(dst, VT_GLTF_ACCESSORS, 3), "bufferView"), 4);
    assert_int_equal(member(vt_gltf_element(dst, VT_GLTF_VIEWS, 5), "buffer"), 1);
    const cJSON *mat = vt_gltf_element(dst, VT_GLTF_MATERIALS, 1);
    assert_int_equal(member(cJSON_GetObjectItem(cJSON_GetObjectItem(mat, "pbrMetallicRoughness"),
                                                "baseColorTexture"),
                            "index"),
                     1);
    assert_int_equal(member(cJSON_GetObjectItem(mat, "normalTexture"), "index"), 1);
    const cJSON *t = vt_gltf_element(dst, VT_GLTF_TEXTURES, 1);
    assert_int_equal(member(t, "source"), 4);
    assert_int_equal(member(t, "sampler"), 1);
    assert_int_equal(member(vt_gltf_element(dst, VT_GLTF_IMAGES, 5), "bufferView"), 5);
    assert_string_equal(
        cJSON_GetObjectItem(vt_gltf_element(dst, VT_GLTF_BUFFERS, 1), "uri")->valuestring,
        "../m/m.bin");
    assert_string_equal(
        cJSON_GetObjectItem(vt_gltf_element(dst, VT_GLTF_IMAGES, 3), "uri")->valuestring,
        "data:image/png;base64,AA");
    assert_string_equal(
        cJSON_GetObjectItem(vt_gltf_element(dst, VT_GLTF_IMAGES, 4), "uri")->valuestring,
        "../m/t.png");
    /* dst's own elements are as they were. */
    assert_int_equal(member(vt_gltf_element(dst, VT_GLTF_NODES, 0), "mesh"), 0);
    assert_string_equal(
        cJSON_GetObjectItem(vt_gltf_element(dst, VT_GLTF_BUFFERS, 0), "uri")->valuestring, "m.bin");
    vt_gltf_doc_destroy(src);
    vt_gltf_doc_destroy(dst);
}

/* merge_text with one member replaced, merged into an empty document: refused with path. */
static void merge_refused(const char *from, const char *to, const char *path)
{
    cJSON *root = cJSON_Parse(merge_text);
    char *text = cJSON_PrintUnformatted(root);
    cJSON_Delete(root);
    char *at = strstr(text, from);
    assert_non_null(at);
    size_t n = strlen(text) + strlen(to) + 1;
    char *edited_text = malloc(n);
    snprintf(edited_text, n, "%.*s%s%s", (int)(at - text), text, to, at + strlen(from));
    struct vt_gltf_doc *dst = vt_gltf_doc_create(NULL), *src = parse_ok(edited_text);
    struct vt_error err = {0};
    assert_int_equal(vt_gltf_merge(dst, src, NULL, NULL, &err), VT_ERR_PARSE);
    assert_string_equal(err.file, path);
    assert_int_equal(vt_gltf_count(dst, VT_GLTF_NODES), 0); /* untouched */
    assert_int_equal(vt_gltf_count(src, VT_GLTF_NODES), 2);
    vt_gltf_doc_destroy(src);
    vt_gltf_doc_destroy(dst);
    free(edited_text);
    free(text);
}

static void merging_refuses_bad_indices_and_cycles(void **state)
{
    (void)state;
    merge_refused("\"mesh\":0", "\"mesh\":1", "nodes[0].mesh");
    merge_refused("\"mesh\":0", "\"mesh\":0.5", "nodes[0].mesh");
    merge_refused("\"POSITION\":0", "\"POSITION\":9",
                  "meshes[0].primitives[0].attributes.POSITION");
    merge_refused("\"material\":0", "\"material\":\"x\"", "meshes[0].primitives[0].material");
    merge_refused("\"source\":1", "\"source\":3", "textures[0].source");
    merge_refused("{\"index\":0}}", "{\"index\":2}}",
                  "materials[0].pbrMetallicRoughness.baseColorTexture.index");
    merge_refused("\"scenes\":[{\"nodes\":[0]}]", "\"scenes\":[{\"nodes\":[0,7]}]",
                  "scenes[0].nodes[1]");
    merge_refused("{\"name\":\"leaf\"}", "{\"name\":\"leaf\",\"children\":[0]}",
                  "nodes[0].children");                                            /* a cycle */
    merge_refused("\"children\":[1]", "\"children\":[0]", "nodes[0].children[0]"); /* itself */
    merge_refused("{\"name\":\"leaf\"}", "{\"name\":\"leaf\",\"children\":[1]}",
                  "nodes[1].children[0]");
}

static void appending_takes_an_element(void **state)
{
    (void)state;
    struct vt_gltf_doc *d = vt_gltf_doc_create(NULL);
    assert_int_equal(vt_gltf_append(d, VT_GLTF_NODES, cJSON_CreateObject()), 0);
    assert_int_equal(vt_gltf_append(d, VT_GLTF_NODES, cJSON_Parse("{\"name\":\"b\"}")), 1);
    assert_string_equal(
        cJSON_GetObjectItem(vt_gltf_element(d, VT_GLTF_NODES, 1), "name")->valuestring, "b");
    char *s = vt_gltf_doc_print(d, NULL, NULL);
    assert_string_equal(s, "{\"asset\":{\"version\":\"2.0\"},\"nodes\":[{},{\"name\":\"b\"}]}");
    free(s);
    vt_gltf_doc_destroy(d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(writing_returns_indices_in_order),
        cmocka_unit_test(writing_accessor_keys_and_bounds),
        cmocka_unit_test(writing_material_texture_and_extensions),
        cmocka_unit_test(writing_names_are_utf8_and_buffer_length_set_late),
        cmocka_unit_test(reading_a_valid_triangle),
        cmocka_unit_test(reading_refuses_each_malformed_member_with_its_path),
        cmocka_unit_test(reading_refuses_missing_elements),
        cmocka_unit_test(reading_checks_the_document),
        cmocka_unit_test(reading_integers),
        cmocka_unit_test(written_then_read_back),
        cmocka_unit_test(merging_renumbers_indices_and_rebases_uris),
        cmocka_unit_test(merging_refuses_bad_indices_and_cycles),
        cmocka_unit_test(appending_takes_an_element),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
