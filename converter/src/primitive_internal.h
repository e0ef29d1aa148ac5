/* What primitive.c (parameters, the API, glTF) and primitive_shapes.c (the builders) share.
 * Private to libvitrine. */
#ifndef VITRINE_PRIMITIVE_INTERNAL_H
#define VITRINE_PRIMITIVE_INTERNAL_H

#include "internal.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define MAX_VERTICES (4u << 20)
#define MAX_SEGMENTS 4096
#define MAX_LINES    1000000
#define MAX_TEXT     200

struct vt_primitive_mesh {
    char type[16];
    float *v;     /* 8 floats a vertex */
    uint32_t *ix; /* 3 a triangle */
    size_t nv, nt, cap_v, cap_t;
    size_t max_v; /* vertices at most (vt_primitive_create_limited) */
    float color[3];
    bool flat; /* double-sided */
    char *query;
    size_t query_len, query_cap;
};

/* A builder's parameters: read through get(user, name), failures into err. */
struct args {
    struct vt_primitive_mesh *p;
    vt_param_fn get;
    void *user;
    struct vt_error *err;
};

/* The parameter readers (primitive.c): each adds what it read to the canonical query. A
 * missing parameter is def; a bad one VT_ERR_INVALID naming it. */
enum vt_status vt_prim_bad(struct args *a, const char *fmt, ...) VT_PRINTF(2, 3);
enum vt_status vt_prim_number(struct args *a, const char *name, double def, double lo, double hi,
                              bool positive, double *out);
enum vt_status vt_prim_integer(struct args *a, const char *name, long def, long lo, long hi,
                               long *out);
enum vt_status vt_prim_numbers(struct args *a, const char *name, const char *def, double *out,
                               int n);
bool vt_prim_query_add(struct vt_primitive_mesh *p, const char *name, const char *value);

/* The builders (primitive_shapes.c), one a type. */
enum vt_status vt_prim_build_box(struct args *a);
enum vt_status vt_prim_build_rectangle(struct args *a);
enum vt_status vt_prim_build_corners(struct args *a, int n);
enum vt_status vt_prim_build_circle(struct args *a);
enum vt_status vt_prim_build_cylinder(struct args *a);
enum vt_status vt_prim_build_sphere(struct args *a);
enum vt_status vt_prim_build_line(struct args *a);
enum vt_status vt_prim_build_polyline(struct args *a);
enum vt_status vt_prim_build_slab(struct args *a);
enum vt_status vt_prim_build_text(struct args *a);

#endif
