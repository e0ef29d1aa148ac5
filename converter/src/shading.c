/* A material's Blinn-Phong terms (vitrine/shading.h). The derivation is the one the thumbnail
 * renderer and the viewer have always made, operation for operation, so the values written now
 * are the bits both computed before. */
#include "vitrine/shading.h"

#include <vitrine/gltf.h> /* vt_gltf_numbers */

#include <cjson/cJSON.h>
#include <math.h>
#include <stdlib.h>

void vt_shading_resolve(struct vt_shading *out, const struct vt_shading_source *src)
{
    if (src->has_ks) {
        for (int i = 0; i < 3; i++)
            out->specular[i] = src->ks[i];
        out->shininess = src->has_ns ? src->ns : 10;
        return;
    }
    double rough = src->roughness, f = (1 - rough) * (1 - rough);
    for (int i = 0; i < 3; i++)
        out->specular[i] = (0.04 + (src->base_color[i] - 0.04) * src->metallic) * f;
    out->shininess = fmin(1000, 2 / fmax(pow(rough, 4), 1e-4) - 2);
}

/* v as the shaders take it (32 bits). Written so, a number read back gives the same float
 * however its decimal digits were rounded: cJSON prints 15 significant digits wherever they
 * read back within a unit in the last place, so a double is not always read back exactly. */
static double shader_precision(double v)
{
    return (double)(float)v;
}

bool vt_shading_add(cJSON *material)
{
    /* The material's numbers as a reader of the printed document gets them (cJSON's printing
     * rounds, see above): the terms resolved from them are then the bits a reader resolves. */
    char *text = cJSON_IsObject(material) ? cJSON_PrintUnformatted(material) : NULL;
    cJSON *copy = text ? cJSON_Parse(text) : NULL;
    free(text);
    if (!copy)
        return false;
    struct vt_shading s;
    vt_shading_read(&s, copy);
    cJSON_Delete(copy);
    for (int i = 0; i < 3; i++)
        s.specular[i] = shader_precision(s.specular[i]);
    s.shininess = shader_precision(s.shininess);
    cJSON *extras = cJSON_GetObjectItemCaseSensitive(material, "extras");
    if (!extras && !(extras = cJSON_AddObjectToObject(material, "extras")))
        return false;
    cJSON *o = cJSON_CreateObject(), *spec = cJSON_CreateDoubleArray(s.specular, 3);
    if (!o || !spec || !cJSON_AddItemToObject(o, "specular", spec)) {
        cJSON_Delete(spec); /* not in o */
        cJSON_Delete(o);
        return false;
    }
    if (!cJSON_AddNumberToObject(o, "shininess", s.shininess) ||
        !cJSON_AddItemToObject(extras, "vitrine", o)) {
        cJSON_Delete(o);
        return false;
    }
    return true;
}

/* *out = member key of o where it is a finite number (true); else *out is untouched. */
static bool finite_number(const cJSON *o, const char *key, double *out)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble))
        return false;
    *out = v->valuedouble;
    return true;
}

bool vt_shading_read(struct vt_shading *out, const cJSON *material)
{
    const cJSON *extras = cJSON_GetObjectItemCaseSensitive(material, "extras");
    const cJSON *vx = cJSON_GetObjectItemCaseSensitive(extras, "vitrine");
    struct vt_shading s;
    if (vt_gltf_numbers(vx, "specular", s.specular, 3) &&
        finite_number(vx, "shininess", &s.shininess)) {
        *out = s;
        return true;
    }
    /* Written by an earlier Vitrine or by someone else: resolved as the converter would. */
    const cJSON *pbr = cJSON_GetObjectItemCaseSensitive(material, "pbrMetallicRoughness");
    const cJSON *mtl = cJSON_GetObjectItemCaseSensitive(extras, "mtl");
    struct vt_shading_source src = {.base_color = {1, 1, 1}, .metallic = 1, .roughness = 1};
    double base[4];
    if (vt_gltf_numbers(pbr, "baseColorFactor", base, 4))
        for (int i = 0; i < 3; i++)
            src.base_color[i] = base[i];
    finite_number(pbr, "metallicFactor", &src.metallic);
    finite_number(pbr, "roughnessFactor", &src.roughness);
    src.has_ks = vt_gltf_numbers(mtl, "Ks", src.ks, 3);
    src.has_ns = finite_number(mtl, "Ns", &src.ns);
    vt_shading_resolve(out, &src);
    return false;
}
