/* What scene_check.c and scene_compose.c share, private to the two: the key table that groups
 * instances by what they place, a scene's primitive budget and the building of one primitive
 * within it (the same limits at check and at compose). */
#ifndef VITRINE_SERVER_SCENE_INTERNAL_H
#define VITRINE_SERVER_SCENE_INTERNAL_H

#include "scene.h"

/* String keys to indices by open addressing, for grouping instances by a model's id, a
 * primitive's JSON or its canonical TYPE?QUERY in one pass (a linear search over earlier
 * instances made a scene of 20,000 distinct boxes take minutes). Keys are borrowed: they
 * outlive the table. Zeroed is empty. */
struct vtd_table_slot {
    uint64_t hash;
    const char *key; /* NULL: empty */
    int value;
};

struct vtd_table {
    struct vtd_table_slot *slots;
    size_t cap, count; /* cap a power of two, at most half full */
};

/* The value of key, or -1 when absent. */
int vtd_table_get(const struct vtd_table *t, const char *key);
/* Adds key (absent) with value; false when memory runs out. */
bool vtd_table_put(struct vtd_table *t, const char *key, int value);
void vtd_table_destroy(struct vtd_table *t);

/* What a scene's distinct primitives have cost so far (check and compose alike). */
struct vtd_scene_budget {
    size_t primitives, vertices;
};

/* Instance where's primitive prim built into *out (caller owns: vt_primitive_destroy) with at
 * most max_vertices vertices. VT_ERR_INVALID (the document's fault), VT_ERR_LIMIT or
 * VT_ERR_NOMEM, with err at "WHERE.primitive...". */
enum vt_status vtd_scene_build_primitive(struct vt_primitive_mesh **out, const cJSON *prim,
                                         const char *where, size_t max_vertices,
                                         struct vt_error *err);
/* The same for a primitive not built before for this scene, within b (VTD_SCENE_MAX_PRIMITIVES
 * and VTD_SCENE_MAX_VERTICES: VT_ERR_LIMIT past either), which it then charges. */
enum vt_status vtd_scene_build_budgeted(struct vt_primitive_mesh **out, const cJSON *prim,
                                        const char *where, struct vtd_scene_budget *b,
                                        struct vt_error *err);

#endif
