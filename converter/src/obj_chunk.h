/* The OBJ parser's shared state, private to its files: obj.c (the driver: chunks on threads,
 * merged into one struct vt_obj), obj_read.c (one chunk's bytes into lines), obj_statements.c
 * (vertex records, state, mtllib, what is ignored) and obj_faces.c (faces, lines, points and
 * their segments). */
#ifndef VITRINE_OBJ_CHUNK_H
#define VITRINE_OBJ_CHUNK_H

#include "internal.h"

#include <stdatomic.h>

#define ST_INHERIT UINT32_MAX       /* state set by an earlier chunk */
#define ST_NONE    (UINT32_MAX - 1) /* no name */
#define NEG_FLAG   0x80000000u      /* relative index waiting for the chunk's base count */
#define NEG_BIAS   0x40000000u

/* One byte range of the file, parsed on its own thread (or a sequential rescan of it all). */
struct vt_chunk {
    /* input */
    const struct vt_source *src;
    const char *file;
    uint64_t begin, end;
    bool base_known; /* counts before this chunk are zero: chunk 0 or a locating rescan */
    bool locate;     /* rescan: totals below are final, check every index against them */
    uint64_t tot_v, tot_vt, tot_vn;
    const struct vt_limits *lim;
    atomic_int *cancel;
    atomic_uint_fast64_t *progress;
    vt_progress_fn report; /* set on the chunk the calling thread runs */
    void *report_user;
    uint64_t report_total;

    char *buf;
    size_t bufcap;
    char *join;
    size_t join_len, join_cap;
    uint32_t join_line;
    /* where each physical line starts in the joined one, to report errors where they are */
    size_t *join_off;
    uint32_t *join_lines;
    size_t join_segs, join_segcap;

    /* output */
    struct vt_vec positions, colors, texcoords, normals;
    uint64_t nv, nvt, nvn;
    bool has_colors, has_smoothing, has_negative;
    uint64_t max_v, max_vt, max_vn;
    uint64_t bad_attr; /* vt/vn indices dropped for pointing at nothing */
    uint32_t warned_line;
    bool relative_unknown; /* failed on a relative index whose base only a rescan knows */
    struct vt_obj_chunk out;
    struct vt_segment *segs;
    size_t seg_count, seg_cap;
    struct vt_strtab names;
    struct vt_strtab node_keys; /* distinct (o, g) pairs, to enforce max_groups */
    struct vt_strtab mtllibs;
    uint32_t *mtllib_lines;
    size_t mtllib_lines_cap;
    uint64_t faces, lines, points, degenerate, prims;
    uint32_t line; /* current local line number */
    struct vt_warnings warnings;
    struct vt_error err;
    enum vt_status status;

    /* state */
    uint32_t st_obj, st_grp, st_mtl, st_smooth;
    bool dirty;
};

/* End of the data on a line: at '#' (an inline comment) or the end. */
static inline bool at_eol(const char *p, const char *end)
{
    return p >= end || *p == '#';
}

/* ---- obj_read.c ---- */

/* Fails the chunk (the first failure stays): the message at line_start's line, column of at
 * (both may be NULL: no column), mapped back to the physical line in a joined one. Returns the
 * chunk's status. */
enum vt_status vt_chunk_fail(struct vt_chunk *c, enum vt_status st, const char *line_start,
                             const char *at, const char *fmt, ...) VT_PRINTF(5, 6);
/* A printable copy of the token at p for messages, cut short with "..." to fit cap. */
void vt_token_text(char *dst, size_t cap, const char *p, const char *end);

void vt_chunk_init(struct vt_chunk *c, const struct vt_source *src, const char *file,
                   const struct vt_limits *lim, uint64_t begin, uint64_t end);
/* Parses the chunk (a pthread start routine); the outcome is in c->status and c->err. */
void *vt_chunk_run(void *arg);
void vt_chunk_destroy(struct vt_chunk *c);
/* Where a chunk may start at or after `at`: just past a '\n' that does not end a continued
 * line; `limit` if there is none before it. */
uint64_t vt_chunk_find_split(const struct vt_source *src, uint64_t at, uint64_t limit);

/* ---- obj_statements.c ---- */

/* One statement: the logical line [ls, end) (continuations joined, without its '\n'). */
enum vt_status vt_obj_statement(struct vt_chunk *c, const char *ls, const char *end);

/* ---- obj_faces.c ---- */

/* An f, l or p statement (kind VT_ELEM_*) with its arguments at p. */
enum vt_status vt_obj_element(struct vt_chunk *c, const char *ls, const char *p, const char *end,
                              uint8_t kind);

#endif
