/*
 * A material's Blinn-Phong terms, resolved once. The viewer and the thumbnail renderer draw with
 * the same shaders (shaders/mesh.frag): a diffuse colour from glTF's baseColorFactor, and a
 * specular colour and shininess that glTF does not have. The converter resolves those two here
 * and writes them into each material it makes, so that both renderers only read them:
 *
 *     "materials": [{"name": "red", "pbrMetallicRoughness": {...},
 *                    "extras": {"mtl": {"Kd": [...], "Ks": [0.5, 0.5, 0.5], "Ns": 96},
 *                               "vitrine": {"specular": [0.5, 0.5, 0.5], "shininess": 96}}}]
 *
 *     int m = vt_gltf_add_material(doc, &desc);                // writing (the converter)
 *     vt_shading_add(vt_gltf_element(doc, VT_GLTF_MATERIALS, m));
 *
 *     struct vt_shading s;                                     // reading (a renderer)
 *     vt_shading_read(&s, material);  // its extras.vitrine, or resolved where there is none
 *
 * extras.vitrine of a material: {"specular": [r, g, b], "shininess": s}, numbers as the
 * shaders take them (32-bit floats; specular not clamped, shininess the Blinn-Phong exponent).
 * Where a material has none (models stored before the converter wrote them, any glTF `vitrine
 * thumbnail` is given), vt_shading_read resolves it from what the material has, exactly as the
 * converter would have: a renderer draws with the same 32-bit floats either way.
 * web/vitrine/gltf.js (shadingOf, its legacy fallback) derives them the same way in JavaScript;
 * tests/web/shading_agree.test.mjs checks it against this file (tests/unit/shading_dump.c).
 *
 * Only vt_shading_add allocates (and can fail); nothing prints or keeps state: any function
 * may be called from any thread.
 */
#ifndef VITRINE_SHADING_H
#define VITRINE_SHADING_H

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

struct cJSON; /* <cjson/cJSON.h> */

/* What a material's specular terms come from. No defaults: every field is read as it is (a
 * reader supplies glTF's: base colour 1, metallic 1, roughness 1). */
struct vt_shading_source {
    double base_color[3];       /* pbrMetallicRoughness.baseColorFactor's red, green, blue */
    double metallic, roughness; /* metallicFactor, roughnessFactor */
    bool has_ks;                /* the MTL's Ks (extras.mtl.Ks): then it is the specular colour */
    double ks[3];
    bool has_ns; /* the MTL's Ns (extras.mtl.Ns): the shininess where Ks is (10 without it) */
    double ns;
};

struct vt_shading {
    double specular[3];
    double shininess;
};

/* out = the Blinn-Phong terms of src: Ks and Ns where the MTL had Ks; otherwise derived from
 * metallic-roughness (specular = mix(0.04, base, metallic) * (1 - roughness)^2, shininess =
 * 2 / roughness^4 - 2, at most 1000). */
void vt_shading_resolve(struct vt_shading *out, const struct vt_shading_source *src);

/* Adds material's terms to it as extras.vitrine: {"specular": [r, g, b], "shininess": s}
 * (making extras where it has none). They are what vt_shading_read resolves from the material
 * as it will be printed and read back (cJSON rounds a number's last digit), rounded to the
 * shaders' 32-bit floats: a renderer that reads them draws with the very floats it would have
 * resolved itself. For the converter, once a material is complete: material is a glTF material
 * object (a vt_gltf_element of VT_GLTF_MATERIALS) without extras.vitrine. false (nothing added)
 * when material is NULL or not an object, or memory ran out. */
bool vt_shading_add(struct cJSON *material);

/* out = glTF material's terms: its extras.vitrine where that holds three finite numbers of
 * specular and a finite shininess (true), else resolved from the material's baseColorFactor,
 * metallicFactor, roughnessFactor and extras.mtl Ks and Ns (false). material may be NULL (glTF's
 * defaults: a white, fully metallic, fully rough material). */
bool vt_shading_read(struct vt_shading *out, const struct cJSON *material);

#ifdef __cplusplus
}
#endif

#endif
