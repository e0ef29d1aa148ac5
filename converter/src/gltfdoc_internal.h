/* What the glTF document's files share (gltfdoc.c: the document and writing; gltfdoc_read.c:
 * reading with checks; gltfdoc_merge.c: one document into another). Private to libvitrine. */
#ifndef VITRINE_GLTFDOC_INTERNAL_H
#define VITRINE_GLTFDOC_INTERNAL_H

#include "internal.h"
#include "vitrine/gltf.h"

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stddef.h>

struct list {
    cJSON *a;   /* the array in the tree; NULL until the first element */
    cJSON **at; /* its elements by index */
    size_t n, cap;
};

struct vt_gltf_doc {
    cJSON *root;
    struct list l[VT_GLTF_ARRAY_COUNT];
    bool nomem; /* an allocation failed while building */
};

/* The top-level key of each array ("nodes", ...). */
extern const char *const vt_gltfdoc_key[VT_GLTF_ARRAY_COUNT];
/* Appends e (taken) to array a, creating the array; its index, or -1 (out of memory). */
int vt_gltfdoc_append(struct vt_gltf_doc *doc, enum vt_gltf_array a, cJSON *e);
/* Indexes the arrays of doc->root (a parsed document); false when out of memory. */
bool vt_gltfdoc_index(struct vt_gltf_doc *doc);
/* Components of an accessor type ("VEC3": 3); 0 for none. */
int vt_gltfdoc_components(const char *type);

/* VT_ERR_PARSE at the JSON path where, with the message (gltfdoc_read.c). */
enum vt_status vt_gltfdoc_bad(struct vt_error *err, const char *where, const char *fmt, ...)
    VT_PRINTF(3, 4);

#endif
