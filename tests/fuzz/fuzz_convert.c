/* libFuzzer target: the whole conversion pipeline from memory.
 *
 * The input is split at lines "#--mtl--" and "#--png--" into an OBJ, an MTL (m.mtl) and a
 * texture (t.png), so one input reaches the OBJ parser, the MTL parser, reference resolution,
 * the image checks, triangulation, normals, merging and the manifest writer. */
#include <vitrine/vitrine.h>

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static const uint8_t *find(const uint8_t *p, size_t n, const char *needle)
{
    size_t k = strlen(needle);
    for (size_t i = 0; i + k <= n; i++) {
        if (memcmp(p + i, needle, k) == 0)
            return p + i;
    }
    return NULL;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const uint8_t *end = data + size;
    const uint8_t *mtl = find(data, size, "#--mtl--\n");
    const uint8_t *png = find(data, size, "#--png--\n");
    const uint8_t *obj_end = mtl ? mtl : png ? png : end;
    if (png && mtl && png < mtl)
        obj_end = png;

    struct vt_fileset *files = NULL;
    if (vt_fileset_create(&files) != VT_OK)
        return 0;
    vt_fileset_add_memory(files, "m.obj", data, (size_t)(obj_end - data), 0);
    if (mtl) {
        const uint8_t *s = mtl + 9;
        const uint8_t *e = png && png > mtl ? png : end;
        vt_fileset_add_memory(files, "m.mtl", s, (size_t)(e - s), 0);
    }
    if (png) {
        const uint8_t *s = png + 9;
        const uint8_t *e = mtl && mtl > png ? mtl : end;
        vt_fileset_add_memory(files, "t.png", s, (size_t)(e - s), 0);
    }

    struct vt_convert_options opts;
    memset(&opts, 0, sizeof opts);
    /* Small limits: the fuzzer looks for crashes, not for how big a model can get. */
    opts.limits.max_vertices = 100000;
    opts.limits.max_triangles = 100000;
    opts.limits.max_face_vertices = 2000;
    opts.limits.max_materials = 200;
    opts.limits.max_line_length = 65536;
    opts.limits.max_texture_pixels = 1 << 20;
    opts.threads = 1;
    opts.crease_angle_deg = size % 3 == 0 ? 30 : size % 3 == 1 ? -1 : 0;

    struct vt_error err;
    struct vt_model *model = NULL;
    if (vt_model_convert(&model, files, "m.obj", &opts, &err) == VT_OK) {
        char *json = vt_gltf_manifest(model, &err);
        free(json);
        struct vt_model_stats st;
        vt_model_stats(model, &st);
        for (size_t i = 0; i < vt_model_warning_count(model); i++)
            (void)vt_model_warning(model, i)->message[0];
    } else {
        char buf[1024];
        vt_error_string(&err, buf, sizeof buf);
    }
    vt_model_destroy(model);
    vt_fileset_destroy(files);
    return 0;
}
