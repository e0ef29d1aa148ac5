/* Small shared pieces: errors, arrays, string tables, warnings. */
#define _GNU_SOURCE /* mremap */
#include "internal.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

const char *vt_status_name(enum vt_status status)
{
    switch (status) {
    case VT_OK: return "ok";
    case VT_ERR_INVALID: return "invalid";
    case VT_ERR_NOMEM: return "nomem";
    case VT_ERR_IO: return "io";
    case VT_ERR_PARSE: return "parse";
    case VT_ERR_LIMIT: return "limit";
    case VT_ERR_EMPTY: return "empty";
    case VT_ERR_CANCELLED: return "cancelled";
    }
    return "unknown";
}

enum vt_status vt_failv(struct vt_error *err, enum vt_status status, const char *file,
                        uint32_t line, uint32_t column, const char *fmt, va_list ap)
{
    if (!err)
        return status;
    err->status = status;
    snprintf(err->file, sizeof err->file, "%s", file ? file : "");
    err->line = line;
    err->column = column;
    vsnprintf(err->message, sizeof err->message, fmt, ap);
    return status;
}

enum vt_status vt_fail(struct vt_error *err, enum vt_status status, const char *file, uint32_t line,
                       uint32_t column, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vt_failv(err, status, file, line, column, fmt, ap);
    va_end(ap);
    return status;
}

enum vt_status vt_fail_nomem(struct vt_error *err)
{
    return vt_fail(err, VT_ERR_NOMEM, NULL, 0, 0, "out of memory");
}

const char *vt_error_string(const struct vt_error *err, char *buf, size_t size)
{
    if (!buf || size == 0)
        return "";
    if (!err) {
        snprintf(buf, size, "unknown error");
        return buf;
    }
    if (err->file[0] && err->line && err->column)
        snprintf(buf, size, "%s:%u:%u: %s", err->file, err->line, err->column, err->message);
    else if (err->file[0] && err->line)
        snprintf(buf, size, "%s:%u: %s", err->file, err->line, err->message);
    else if (err->file[0])
        snprintf(buf, size, "%s: %s", err->file, err->message);
    else
        snprintf(buf, size, "%s", err->message);
    return buf;
}

/* ---- vec ---- */

#define VT_HUGE (2u << 20)

bool vt_vec_reserve(struct vt_vec *v, size_t bytes)
{
    if (bytes <= v->capacity)
        return true;
    size_t cap = v->capacity ? v->capacity : 256;
    while (cap < bytes) {
        if (cap > SIZE_MAX / 2)
            return false;
        cap *= 2;
    }
    if (cap < VT_HUGE) {
        /* Small arrays (a model has many) stay on the heap. */
        void *p = realloc(v->data, cap);
        if (!p)
            return false;
        v->data = p;
        v->capacity = cap;
        return true;
    }
    void *p;
    if (v->mapped) {
        p = mremap(v->data, v->capacity, cap, MREMAP_MAYMOVE);
    } else {
        p = mmap(NULL, cap, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (p != MAP_FAILED && v->data) {
            memcpy(p, v->data, v->size);
            free(v->data);
        }
    }
    if (p == MAP_FAILED)
        return false;
    /* First-touch page faults dominate the parser's time on these machines; huge pages cut
     * their number by 512. */
    madvise(p, cap, MADV_HUGEPAGE);
    v->data = p;
    v->capacity = cap;
    v->mapped = true;
    return true;
}

void vt_vec_destroy(struct vt_vec *v)
{
    if (v->mapped)
        munmap(v->data, v->capacity);
    else
        free(v->data);
    v->data = NULL;
    v->size = v->capacity = 0;
    v->mapped = false;
}

bool vt_grow(void **items, size_t *cap, size_t need, size_t item_size)
{
    if (need <= *cap)
        return true;
    size_t n = *cap ? *cap : 8;
    while (n < need) {
        if (n > SIZE_MAX / 2 / item_size)
            return false;
        n *= 2;
    }
    void *p = realloc(*items, n * item_size);
    if (!p)
        return false;
    *items = p;
    *cap = n;
    return true;
}

char *vt_strndup(const char *s, size_t n)
{
    char *p = malloc(n + 1);
    if (!p)
        return NULL;
    memcpy(p, s, n);
    p[n] = 0;
    return p;
}

uint64_t vt_hash_bytes(const void *data, size_t len)
{
    /* FNV-1a, then a final mix so low bits are usable for table indexing. */
    const uint8_t *p = data;
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < len; i++) {
        h ^= p[i];
        h *= 1099511628211ull;
    }
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    return h;
}

/* ---- strtab ---- */

static bool strtab_rehash(struct vt_strtab *t, uint32_t slots)
{
    uint32_t *s = calloc(slots, sizeof *s);
    if (!s)
        return false;
    for (uint32_t i = 0; i < t->count; i++) {
        uint64_t h = vt_hash_bytes(t->names[i], strlen(t->names[i]));
        uint32_t j = (uint32_t)h & (slots - 1);
        while (s[j])
            j = (j + 1) & (slots - 1);
        s[j] = i + 1;
    }
    free(t->slots);
    t->slots = s;
    t->slot_count = slots;
    return true;
}

uint32_t vt_strtab_find(const struct vt_strtab *t, const char *name, size_t len)
{
    if (!t->slot_count)
        return UINT32_MAX;
    uint64_t h = vt_hash_bytes(name, len);
    uint32_t j = (uint32_t)h & (t->slot_count - 1);
    while (t->slots[j]) {
        const char *s = t->names[t->slots[j] - 1];
        if (strlen(s) == len && memcmp(s, name, len) == 0)
            return t->slots[j] - 1;
        j = (j + 1) & (t->slot_count - 1);
    }
    return UINT32_MAX;
}

uint32_t vt_strtab_intern(struct vt_strtab *t, const char *name, size_t len)
{
    uint32_t id = vt_strtab_find(t, name, len);
    if (id != UINT32_MAX)
        return id;
    if (t->count >= UINT32_MAX / 4)
        return UINT32_MAX;
    if ((uint64_t)(t->count + 1) * 2 > t->slot_count &&
        !strtab_rehash(t, t->slot_count ? t->slot_count * 2 : 16))
        return UINT32_MAX;
    if (t->count == t->cap) {
        size_t cap = t->cap;
        if (!vt_grow((void **)&t->names, &cap, t->count + 1, sizeof *t->names))
            return UINT32_MAX;
        t->cap = (uint32_t)cap;
    }
    char *s = vt_strndup(name, len);
    if (!s)
        return UINT32_MAX;
    t->names[t->count] = s;
    uint64_t h = vt_hash_bytes(name, len);
    uint32_t j = (uint32_t)h & (t->slot_count - 1);
    while (t->slots[j])
        j = (j + 1) & (t->slot_count - 1);
    t->slots[j] = t->count + 1;
    return t->count++;
}

void vt_strtab_destroy(struct vt_strtab *t)
{
    for (uint32_t i = 0; i < t->count; i++)
        free(t->names[i]);
    free(t->names);
    free(t->slots);
    memset(t, 0, sizeof *t);
}

/* ---- warnings ---- */

void vt_warn(struct vt_warnings *w, enum vt_warning_code code, const char *file, uint32_t line,
             uint32_t column, const char *fmt, ...)
{
    w->total++;
    w->per_code[code]++;
    if (w->per_code[code] > VT_WARN_KEEP_PER_CODE || w->count >= VT_WARN_KEEP_TOTAL)
        return;
    if (!vt_grow((void **)&w->items, &w->cap, w->count + 1, sizeof *w->items)) {
        w->nomem = true;
        return;
    }
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    char *msg = vt_strndup(buf, strlen(buf));
    char *f = vt_strndup(file ? file : "", file ? strlen(file) : 0);
    if (!msg || !f) {
        free(msg);
        free(f);
        w->nomem = true;
        return;
    }
    w->items[w->count++] = (struct vt_warning){code, f, line, column, msg};
}

void vt_warnings_append(struct vt_warnings *dst, struct vt_warnings *src, uint32_t line_offset)
{
    uint64_t seen[VT_WARN_CODE_COUNT];
    memcpy(seen, dst->per_code, sizeof seen);
    for (size_t i = 0; i < src->count; i++) {
        struct vt_warning *it = &src->items[i];
        seen[it->code]++;
        bool keep = seen[it->code] <= VT_WARN_KEEP_PER_CODE && dst->count < VT_WARN_KEEP_TOTAL &&
                    vt_grow((void **)&dst->items, &dst->cap, dst->count + 1, sizeof *dst->items);
        if (keep) {
            it->line += it->line ? line_offset : 0;
            dst->items[dst->count++] = *it;
        } else {
            free((char *)it->file);
            free((char *)it->message);
        }
    }
    for (int c = 0; c < VT_WARN_CODE_COUNT; c++)
        dst->per_code[c] += src->per_code[c];
    dst->total += src->total;
    dst->nomem |= src->nomem;
    free(src->items);
    memset(src, 0, sizeof *src);
}

void vt_warnings_destroy(struct vt_warnings *w)
{
    for (size_t i = 0; i < w->count; i++) {
        free((char *)w->items[i].file);
        free((char *)w->items[i].message);
    }
    free(w->items);
    memset(w, 0, sizeof *w);
}

struct vt_limits vt_limits_effective(const struct vt_convert_options *opts)
{
    struct vt_limits lim = vt_limits_default();
    if (!opts)
        return lim;
    const struct vt_limits *l = &opts->limits;
#define TAKE(f)                                                                                    \
    if (l->f)                                                                                      \
        lim.f = l->f;
    TAKE(max_input_bytes)
    TAKE(max_vertices)
    TAKE(max_triangles)
    TAKE(max_face_vertices)
    TAKE(max_materials)
    TAKE(max_line_length)
    TAKE(max_texture_pixels)
    TAKE(max_groups)
#undef TAKE
    return lim;
}

/* Trims and drops an inline " #comment" (a '#' at the start or after a blank). */
void vt_text_rest(const char *p, const char *end, const char **s, size_t *n)
{
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\f' || *p == '\v'))
        p++;
    const char *e = p;
    for (const char *q = p; q < end; q++) {
        bool ws = *q == ' ' || *q == '\t' || *q == '\r' || *q == '\f' || *q == '\v';
        if (*q == '#' && (q == p || q[-1] == ' ' || q[-1] == '\t'))
            break;
        if (!ws)
            e = q + 1;
    }
    *s = p;
    *n = (size_t)(e - p);
}

struct vt_limits vt_limits_default(void)
{
    return (struct vt_limits){
        .max_input_bytes = 4ull << 30,
        .max_vertices = 100000000,
        .max_triangles = 100000000,
        .max_face_vertices = 10000,
        .max_materials = 10000,
        .max_line_length = 1u << 20,
        .max_texture_pixels = 8192ull * 8192ull,
        .max_groups = 65536,
    };
}

/* Length of the valid UTF-8 sequence at p (1-4), or 0. */
static size_t utf8_seq(const unsigned char *p)
{
    unsigned c = p[0];
    if (c < 0x80)
        return 1;
    size_t n = c >= 0xc2 && c <= 0xdf   ? 2
               : c >= 0xe0 && c <= 0xef ? 3
               : c >= 0xf0 && c <= 0xf4 ? 4
                                        : 0;
    for (size_t i = 1; i < n; i++) {
        if ((p[i] & 0xc0) != 0x80)
            return 0;
    }
    if (n == 3 && ((c == 0xe0 && p[1] < 0xa0) || (c == 0xed && p[1] >= 0xa0)))
        return 0; /* overlong, surrogate */
    if (n == 4 && ((c == 0xf0 && p[1] < 0x90) || (c == 0xf4 && p[1] >= 0x90)))
        return 0; /* overlong, past U+10FFFF */
    return n;
}

char *vt_utf8_dup(const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t n = strlen(s);
    char *out = malloc(2 * n + 1);
    if (!out)
        return NULL;
    size_t o = 0;
    while (*p) {
        size_t k = utf8_seq(p);
        if (k) {
            memcpy(out + o, p, k);
            o += k;
            p += k;
        } else {
            /* Not UTF-8: old exporters write Latin-1, so read the byte as that. */
            out[o++] = (char)(0xc0 | (*p >> 6));
            out[o++] = (char)(0x80 | (*p & 0x3f));
            p++;
        }
    }
    out[o] = 0;
    return out;
}
