/* Reading one chunk of an OBJ file: its byte range streamed through a small reused buffer
 * (reading it whole into one new allocation costs more in page faults than the parse), cut
 * into lines (LF, CRLF or a lone CR), '\' continuations joined, a BOM skipped; UTF-16, NUL
 * bytes and over-long lines refused. Each line goes to vt_obj_statement. Also where chunks
 * may start, and how a chunk fails: with the place in the file. */
#include "obj_chunk.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BUF_MIN (4u << 20)

enum vt_status vt_chunk_fail(struct vt_chunk *c, enum vt_status st, const char *line_start,
                             const char *at, const char *fmt, ...)
{
    if (c->status != VT_OK)
        return c->status;
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    uint32_t col = line_start && at ? (uint32_t)(at - line_start) + 1 : 0;
    uint32_t line = c->line;
    if (line_start && line_start == c->join && at && c->join_segs) {
        /* In a line joined from '\' continuations: back to the physical line. */
        size_t off = (size_t)(at - line_start), k = 0;
        while (k + 1 < c->join_segs && c->join_off[k + 1] <= off)
            k++;
        line = c->join_lines[k];
        col = (uint32_t)(off - c->join_off[k]) + 1;
    }
    vt_fail(&c->err, st, c->file, line, col, "%s", msg);
    c->status = st;
    return st;
}

/* A printable copy of a token for messages. */
void vt_token_text(char *dst, size_t cap, const char *p, const char *end)
{
    size_t n = 0;
    while (p < end && !vt_is_blank(*p) && n + 1 < cap) {
        unsigned char ch = (unsigned char)*p++;
        dst[n++] = (ch >= 0x20 && ch < 0x7f) ? (char)ch : '?';
    }
    if (p < end && !vt_is_blank(*p) && n >= 4) {
        dst[n - 3] = dst[n - 2] = dst[n - 1] = '.';
    }
    dst[n] = 0;
}

/* ---- lines ---- */

/* Parses the joined line, if any, at the line it started on. Also for a '\' on the file's last
 * line, which continues into nothing. */
static enum vt_status flush_join(struct vt_chunk *c)
{
    if (c->join_len == 0)
        return VT_OK;
    uint32_t line = c->line;
    c->line = c->join_line;
    enum vt_status st = vt_obj_statement(c, c->join, c->join + c->join_len);
    c->line = line;
    c->join_len = 0;
    return st;
}

/* Handles one physical line [ls, le) (without its '\n'); joins '\' continuations. */
static enum vt_status handle_line(struct vt_chunk *c, const char *ls, const char *le)
{
    c->line++;
    if (VT_UNLIKELY((size_t)(le - ls) > c->lim->max_line_length))
        return vt_chunk_fail(c, VT_ERR_LIMIT, ls, ls + c->lim->max_line_length,
                             "line longer than %u bytes; raise max_line_length",
                             c->lim->max_line_length);
    const char *e = le;
    if (e > ls && e[-1] == '\r')
        e--;
    bool cont = e > ls && e[-1] == '\\';
    if (VT_LIKELY(!cont && c->join_len == 0))
        return vt_obj_statement(c, ls, e);
    size_t add = (size_t)(e - ls) - (cont ? 1 : 0);
    if (c->join_len == 0)
        c->join_line = c->line;
    if (c->join_len + add + 1 > c->lim->max_line_length) {
        c->line = c->join_len ? c->join_line : c->line; /* where the statement starts */
        return vt_chunk_fail(
            c, VT_ERR_LIMIT, ls, ls,
            "line longer than %u bytes (with continuations); raise max_line_length",
            c->lim->max_line_length);
    }
    if (c->join_len == 0)
        c->join_segs = 0;
    size_t segcap = c->join_segcap;
    if (!vt_grow((void **)&c->join, &c->join_cap, c->join_len + add + 1, 1) ||
        !vt_grow((void **)&c->join_off, &c->join_segcap, c->join_segs + 1, sizeof *c->join_off) ||
        !vt_grow((void **)&c->join_lines, &segcap, c->join_segs + 1, sizeof *c->join_lines))
        return vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
    c->join_off[c->join_segs] = c->join_len;
    c->join_lines[c->join_segs++] = c->line;
    memcpy(c->join + c->join_len, ls, add);
    c->join_len += add;
    c->join[c->join_len++] = ' ';
    return cont ? VT_OK : flush_join(c);
}

/* Reads what fits in the buffer after its first keep bytes, at *off: *got bytes, 0 at the
 * end. Fails on a cancel (from another chunk or the progress callback) or a read error. */
static enum vt_status read_more(struct vt_chunk *c, uint64_t *off, size_t keep, size_t *got)
{
    if (c->cancel && atomic_load(c->cancel))
        return vt_chunk_fail(c, VT_ERR_CANCELLED, NULL, NULL, "cancelled");
    size_t want = c->bufcap - keep;
    if (want > c->end - *off)
        want = (size_t)(c->end - *off);
    long n = want ? vt_source_pread(c->src, c->buf + keep, want, *off) : 0;
    if (n < 0)
        return vt_chunk_fail(c, VT_ERR_IO, NULL, NULL, "read failed");
    *off += (uint64_t)n;
    if (c->progress)
        atomic_fetch_add(c->progress, (uint64_t)n);
    if (c->report && c->report(c->report_user, atomic_load(c->progress), c->report_total))
        atomic_store(c->cancel, 1);
    *got = (size_t)n;
    return VT_OK;
}

/* The file's first bytes, b[0..avail): UTF-16 is refused, a UTF-8 BOM skipped (*skip). */
static enum vt_status text_start(struct vt_chunk *c, char *b, size_t avail, size_t *skip)
{
    if (avail >= 2 && (((unsigned char)b[0] == 0xff && (unsigned char)b[1] == 0xfe) ||
                       ((unsigned char)b[0] == 0xfe && (unsigned char)b[1] == 0xff))) {
        c->line = 1;
        return vt_chunk_fail(c, VT_ERR_PARSE, b, b,
                             "UTF-16 text is not supported; save the file as UTF-8");
    }
    if (avail >= 3 && (unsigned char)b[0] == 0xef && (unsigned char)b[1] == 0xbb &&
        (unsigned char)b[2] == 0xbf)
        *skip = 3;
    return VT_OK;
}

/* A lone CR ends a line (old Mac files): turn it into LF. A CR as the last byte may still be
 * followed by LF in the next read, unless this is the end. */
static void lone_cr_to_lf(char *b, size_t avail, bool eof)
{
    for (char *q = memchr(b, '\r', avail); q;
         q = memchr(q + 1, '\r', (size_t)(b + avail - q - 1))) {
        if (q + 1 < b + avail) {
            if (q[1] != '\n')
                *q = '\n';
        } else {
            if (eof)
                *q = '\n';
            break;
        }
    }
}

/* Parses the complete lines in [*pp, end), leaving *pp at the unfinished one; at the end of the
 * chunk (eof), that one too and a pending continuation. */
static enum vt_status parse_lines(struct vt_chunk *c, char **pp, char *end, bool eof)
{
    char *p = *pp;
    /* Text has no NUL bytes; one in a line would cut names and numbers short. */
    char *nul = memchr(p, 0, (size_t)(end - p));
    for (;;) {
        char *nl = memchr(p, '\n', (size_t)(end - p));
        if (!nl)
            break;
        if (VT_UNLIKELY(nul && nul < nl)) {
            c->line++;
            return vt_chunk_fail(c, VT_ERR_PARSE, p, nul,
                                 "NUL byte in text (is this a binary file?)");
        }
        enum vt_status st = handle_line(c, p, nl);
        if (st != VT_OK)
            return st;
        p = nl + 1;
    }
    *pp = p;
    if (!eof)
        return VT_OK;
    if (VT_UNLIKELY(nul && nul >= p)) {
        c->line++;
        return vt_chunk_fail(c, VT_ERR_PARSE, p, nul, "NUL byte in text (is this a binary file?)");
    }
    enum vt_status st = p < end ? handle_line(c, p, end) : VT_OK;
    if (st == VT_OK)
        flush_join(c);
    return st;
}

void *vt_chunk_run(void *arg)
{
    struct vt_chunk *c = arg;
    size_t bufcap = BUF_MIN;
    while (bufcap < (size_t)c->lim->max_line_length + 4096)
        bufcap *= 2;
    if (c->end - c->begin < bufcap)
        bufcap = (size_t)(c->end - c->begin) + 16; /* small input: one read holds it all */
    c->buf = malloc(bufcap);
    if (!c->buf) {
        vt_chunk_fail(c, VT_ERR_NOMEM, NULL, NULL, "out of memory");
        return NULL;
    }
    c->bufcap = bufcap;
    uint64_t off = c->begin;
    size_t keep = 0;
    bool first = c->begin == 0;
    for (;;) {
        size_t got = 0;
        if (read_more(c, &off, keep, &got) != VT_OK)
            break;
        bool eof = off >= c->end || got == 0;
        size_t avail = keep + got;
        char *b = c->buf;
        char *p = b;
        if (first) {
            size_t skip = 0;
            first = false;
            if (text_start(c, b, avail, &skip) != VT_OK)
                break;
            p += skip;
        }
        lone_cr_to_lf(b, avail, eof);
        char *end = b + avail;
        if (parse_lines(c, &p, end, eof) != VT_OK || eof)
            break;
        keep = (size_t)(end - p);
        if (keep > c->lim->max_line_length) {
            c->line++;
            vt_chunk_fail(c, VT_ERR_LIMIT, p, p + c->lim->max_line_length,
                          "line longer than %u bytes; raise max_line_length",
                          c->lim->max_line_length);
            break;
        }
        memmove(b, p, keep);
    }
    free(c->buf);
    c->buf = NULL;
    free(c->join);
    c->join = NULL;
    free(c->join_off);
    free(c->join_lines);
    c->join_off = NULL;
    c->join_lines = NULL;
    c->join_segcap = 0;
    return NULL;
}

void vt_chunk_destroy(struct vt_chunk *c)
{
    vt_vec_destroy(&c->positions);
    vt_vec_destroy(&c->colors);
    vt_vec_destroy(&c->texcoords);
    vt_vec_destroy(&c->normals);
    vt_vec_destroy(&c->out.corners);
    vt_vec_destroy(&c->out.sizes);
    free(c->segs);
    vt_strtab_destroy(&c->names);
    vt_strtab_destroy(&c->node_keys);
    vt_strtab_destroy(&c->mtllibs);
    free(c->mtllib_lines);
    vt_warnings_destroy(&c->warnings);
    free(c->buf);
    free(c->join);
    free(c->join_off);
    free(c->join_lines);
}

void vt_chunk_init(struct vt_chunk *c, const struct vt_source *src, const char *file,
                   const struct vt_limits *lim, uint64_t begin, uint64_t end)
{
    memset(c, 0, sizeof *c);
    c->src = src;
    c->file = file;
    c->lim = lim;
    c->begin = begin;
    c->end = end;
    c->base_known = begin == 0;
    bool inherit = begin != 0;
    c->st_obj = inherit ? ST_INHERIT : ST_NONE;
    c->st_grp = inherit ? ST_INHERIT : ST_NONE;
    c->st_mtl = inherit ? ST_INHERIT : ST_NONE;
    c->st_smooth = inherit ? ST_INHERIT : 0;
}

/* Finds where a chunk may start at or after `at`: just past a '\n' that does not end a
 * continued line. Returns `limit` if there is none before it. */
uint64_t vt_chunk_find_split(const struct vt_source *src, uint64_t at, uint64_t limit)
{
    char buf[65536];
    uint64_t off = at > 2 ? at - 2 : 0;
    while (off < limit) {
        long got = vt_source_pread(src, buf, sizeof buf, off);
        if (got <= 0)
            return limit;
        for (long i = 2; i < got; i++) {
            if (buf[i] != '\n')
                continue;
            bool cont = buf[i - 1] == '\\' || (buf[i - 1] == '\r' && buf[i - 2] == '\\');
            uint64_t pos = off + (uint64_t)i + 1;
            if (!cont && pos >= at)
                return pos < limit ? pos : limit;
        }
        if ((size_t)got < sizeof buf)
            return limit;
        off += (uint64_t)got - 2;
    }
    return limit;
}
