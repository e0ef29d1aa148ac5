/* Prints what vitrine/shading.h gives for a fixed table of glTF materials, as JSON:
 * {"cases": [{"material": {...}, "read": [r, g, b, shininess], "written": {...}}, ...]}:
 * "read" is vt_shading_read of the material as it is (none carries extras.vitrine: the
 * resolving fallback), "written" the material after vt_shading_add (the converter's
 * extras.vitrine). tests/web/shading_agree.test.mjs checks web/vitrine/gltf.js's legacyShading
 * and shadingOf against both. */
#include <vitrine/shading.h>

#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>

/* glTF's defaults, the converter's shapes (MTL Ks and Ns, Pr and Pm, Ns turned roughness), a
 * primitive's, the extremes of roughness (0 caps shininess at 1000) and numbers that cJSON
 * prints rounded. */
static const char *const materials[] = {
    "{}",
    "{\"pbrMetallicRoughness\":{}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":0.8},"
    "\"doubleSided\":true}",
    "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[0.2,0.4,0.6,0.5]},"
    "\"extras\":{\"mtl\":{\"Ks\":[0.3,0.3,0.3],\"Ns\":50}}}",
    "{\"extras\":{\"mtl\":{\"Ks\":[1,1,1]}}}",
    "{\"extras\":{\"mtl\":{\"Kd\":[0.5,0.5,0.5],\"Ns\":96}}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":0.5}}",
    "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[0.850000023841858,0.649999976158142,"
    "0.20000000298023224,1],\"metallicFactor\":1,\"roughnessFactor\":0.300000011920929},"
    "\"extras\":{\"mtl\":{\"Pr\":0.300000011920929,\"Pm\":1}}}",
    "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[1,1,1,1],\"metallicFactor\":0,"
    "\"roughnessFactor\":0.408248290463863},\"extras\":{\"mtl\":{\"Ns\":10}}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":0.0995037190209989}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":0}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0.5,\"roughnessFactor\":0.1}}",
    "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[0.1,0.7,0.3,1],\"metallicFactor\":0.25,"
    "\"roughnessFactor\":0.65}}",
    "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[0,0,0,1],\"metallicFactor\":1,"
    "\"roughnessFactor\":0.2}}",
    "{\"extras\":{\"mtl\":{\"Ks\":[0.600000023841858,0.600000023841858,0.600000023841858],"
    "\"Ns\":200}}}",
    "{\"extras\":{\"mtl\":{\"Ks\":[0,0,0],\"Ns\":0}}}",
    "{\"pbrMetallicRoughness\":{\"metallicFactor\":0,\"roughnessFactor\":0.1414213562373095}}",
};

int main(void)
{
    printf("{\"cases\": [");
    for (size_t i = 0; i < sizeof materials / sizeof *materials; i++) {
        cJSON *m = cJSON_Parse(materials[i]);
        struct vt_shading s;
        if (!m || vt_shading_read(&s, m) || !vt_shading_add(m)) {
            fprintf(stderr, "shading_dump: case %zu failed\n", i);
            return 1;
        }
        char *written = cJSON_PrintUnformatted(m);
        printf("%s\n{\"material\": %s, \"read\": [%.17g, %.17g, %.17g, %.17g], \"written\": %s}",
               i ? "," : "", materials[i], s.specular[0], s.specular[1], s.specular[2], s.shininess,
               written ? written : "null");
        free(written);
        cJSON_Delete(m);
    }
    printf("\n]}\n");
    return 0;
}
