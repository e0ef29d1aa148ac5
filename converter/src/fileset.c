/* The files of one model, and resolving the names that OBJ and MTL files write.
 *
 * References are matched against the set only; nothing a file writes is ever opened as a path.
 * That is what makes "mtllib ../../etc/passwd" harmless. */
#include "internal.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define DIR_MAX_DEPTH 8
#define DIR_MAX_FILES 100000

enum vt_status vt_fileset_create(struct vt_fileset **out)
{
    if (!out)
        return VT_ERR_INVALID;
    *out = calloc(1, sizeof **out);
    return *out ? VT_OK : VT_ERR_NOMEM;
}

void vt_fileset_destroy(struct vt_fileset *set)
{
    if (!set)
        return;
    for (size_t i = 0; i < set->count; i++) {
        free(set->entries[i].name);
        free(set->entries[i].path);
        if (set->entries[i].owned)
            free((void *)set->entries[i].data);
    }
    free(set->entries);
    free(set);
}

size_t vt_fileset_count(const struct vt_fileset *set)
{
    return set ? set->count : 0;
}

const char *vt_fileset_name(const struct vt_fileset *set, size_t index)
{
    return set && index < set->count ? set->entries[index].name : NULL;
}

static bool is_sep(char c)
{
    return c == '/' || c == '\\';
}

/* Lexically normalises `in` (already '/'-separated) into out: drops "." and empty segments,
 * resolves ".." against earlier segments. Returns false if ".." climbs above the root. */
static bool normalise_segments(const char *in, char *out)
{
    size_t o = 0;
    const char *p = in;
    while (*p) {
        while (*p == '/')
            p++;
        if (!*p)
            break;
        const char *s = p;
        while (*p && *p != '/')
            p++;
        size_t n = (size_t)(p - s);
        if (n == 1 && s[0] == '.')
            continue;
        if (n == 2 && s[0] == '.' && s[1] == '.') {
            if (o == 0)
                return false;
            while (o > 0 && out[o - 1] != '/')
                o--;
            if (o > 0)
                o--; /* the '/' */
            continue;
        }
        if (o > 0)
            out[o++] = '/';
        memcpy(out + o, s, n);
        o += n;
    }
    out[o] = 0;
    return o > 0;
}

static bool looks_absolute(const char *s)
{
    if (is_sep(s[0]))
        return true; /* /etc/passwd, \\server\share, \dir */
    if (isalpha((unsigned char)s[0]) && s[1] == ':')
        return true; /* C:\ or C:foo */
    if (strstr(s, "://") || strncmp(s, "file:", 5) == 0)
        return true; /* URLs */
    return false;
}

bool vt_path_normalise(const char *ref, char *out)
{
    size_t n = strlen(ref);
    char *tmp = malloc(n + 1);
    if (!tmp)
        return false;
    for (size_t i = 0; i <= n; i++)
        tmp[i] = ref[i] == '\\' ? '/' : ref[i];
    bool ok = !looks_absolute(ref) && normalise_segments(tmp, out);
    free(tmp);
    return ok;
}

static const char *base_name(const char *s)
{
    const char *b = s;
    for (const char *p = s; *p; p++) {
        if (is_sep(*p))
            b = p + 1;
    }
    return b;
}

static long find_exact(const struct vt_fileset *set, const char *name, bool nocase)
{
    for (size_t i = 0; i < set->count; i++) {
        if (nocase ? strcasecmp(set->entries[i].name, name) == 0
                   : strcmp(set->entries[i].name, name) == 0)
            return (long)i;
    }
    return -1;
}

long vt_fileset_resolve(const struct vt_fileset *set, const char *from, const char *ref)
{
    return vt_fileset_resolve_how(set, from, ref, NULL);
}

long vt_fileset_resolve_how(const struct vt_fileset *set, const char *from, const char *ref,
                            enum vt_resolve_how *how)
{
    if (how)
        *how = VT_RESOLVED_EXACT;
    if (!set || !ref || !*ref)
        return -1;
    size_t rn = strlen(ref), fn = from ? strlen(from) : 0;
    char *joined = malloc(fn + rn + 2), *norm = malloc(fn + rn + 2);
    long hit = -1;
    if (!joined || !norm)
        goto done;

    bool absolute = looks_absolute(ref);
    if (!absolute) {
        /* Relative to the referring file's directory, then to the root. */
        size_t dn = 0;
        if (from) {
            const char *b = base_name(from);
            dn = (size_t)(b - from);
            memcpy(joined, from, dn);
        }
        for (size_t i = 0; i <= rn; i++)
            joined[dn + i] = ref[i] == '\\' ? '/' : ref[i];
        bool rel_ok = normalise_segments(joined, norm);
        for (int nocase = 0; nocase < 2 && hit < 0; nocase++) {
            if (rel_ok)
                hit = find_exact(set, norm, nocase);
            if (hit < 0 && dn > 0 && vt_path_normalise(ref, joined))
                hit = find_exact(set, joined, nocase);
            if (hit >= 0 && nocase && how)
                *how = VT_RESOLVED_NOCASE;
        }
    }
    if (hit < 0) {
        /* Exporters write absolute paths from the author's disk (C:\Users\me\tex\a.png): the
         * basename is what they meant. Prefer a file in the referring file's directory. */
        const char *b = base_name(ref);
        if (*b && strcmp(b, ".") != 0 && strcmp(b, "..") != 0) {
            size_t dn = from ? (size_t)(base_name(from) - from) : 0;
            for (int pass = 0; pass < 2 && hit < 0; pass++) {
                for (size_t i = 0; i < set->count && hit < 0; i++) {
                    const char *name = set->entries[i].name;
                    const char *nb = base_name(name);
                    bool here = (size_t)(nb - name) == dn && strncmp(name, from, dn) == 0;
                    if ((pass == 1 || here) && strcasecmp(nb, b) == 0)
                        hit = (long)i;
                }
            }
            if (hit >= 0 && how)
                *how = VT_RESOLVED_BASENAME;
        }
    }
done:
    free(joined);
    free(norm);
    return hit;
}

static enum vt_status add_entry(struct vt_fileset *set, const char *name, char *path,
                                const void *data, size_t size, bool owned)
{
    if (!vt_grow((void **)&set->entries, &set->cap, set->count + 1, sizeof *set->entries))
        return VT_ERR_NOMEM;
    char *n = vt_strndup(name, strlen(name));
    if (!n)
        return VT_ERR_NOMEM;
    set->entries[set->count++] =
        (struct vt_fileset_entry){n, path, (const uint8_t *)data, size, owned};
    return VT_OK;
}

enum vt_status vt_fileset_add_memory(struct vt_fileset *set, const char *name, const void *data,
                                     size_t size, int copy)
{
    if (!set || !name || (!data && size))
        return VT_ERR_INVALID;
    char *norm = malloc(strlen(name) + 1);
    if (!norm)
        return VT_ERR_NOMEM;
    /* Upload names are the set's own: refuse any ".." rather than resolve it. */
    bool dotdot = false;
    for (const char *q = name; *q; q++) {
        if (q[0] == '.' && q[1] == '.' && (q == name || is_sep(q[-1])) &&
            (q[2] == 0 || is_sep(q[2])))
            dotdot = true;
    }
    if (dotdot || !vt_path_normalise(name, norm)) {
        free(norm);
        return VT_ERR_INVALID;
    }
    const void *d = data;
    if (copy) {
        void *c = malloc(size ? size : 1);
        if (!c) {
            free(norm);
            return VT_ERR_NOMEM;
        }
        if (size)
            memcpy(c, data, size);
        d = c;
    }
    enum vt_status st = add_entry(set, norm, NULL, d, size, copy != 0);
    if (st != VT_OK && copy)
        free((void *)d);
    free(norm);
    return st;
}

static enum vt_status scan_dir(struct vt_fileset *set, int dfd, const char *root_path,
                               const char *rel, int depth, struct vt_error *err)
{
    DIR *d = fdopendir(dfd);
    if (!d) {
        close(dfd);
        return vt_fail(err, VT_ERR_IO, root_path, 0, 0, "cannot read directory: %s",
                       strerror(errno));
    }
    enum vt_status st = VT_OK;
    struct dirent *e;
    while (st == VT_OK && (e = readdir(d))) {
        if (e->d_name[0] == '.' && (!e->d_name[1] || (e->d_name[1] == '.' && !e->d_name[2])))
            continue;
        /* Symbolic links are left out: one could name any file on the machine (l.mtl ->
         * /etc/passwd), and a model's own files are never links in an upload. */
        struct stat sb;
        if (fstatat(dirfd(d), e->d_name, &sb, AT_SYMLINK_NOFOLLOW) != 0 || S_ISLNK(sb.st_mode))
            continue;
        size_t rl = strlen(rel), nl = strlen(e->d_name);
        char *name = malloc(rl + nl + 2);
        if (!name) {
            st = vt_fail_nomem(err);
            break;
        }
        if (rl)
            snprintf(name, rl + nl + 2, "%s/%s", rel, e->d_name);
        else
            memcpy(name, e->d_name, nl + 1);
        if (S_ISDIR(sb.st_mode)) {
            if (depth < DIR_MAX_DEPTH) {
                int sub = openat(dirfd(d), e->d_name, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
                if (sub >= 0)
                    st = scan_dir(set, sub, root_path, name, depth + 1, err);
            }
        } else if (S_ISREG(sb.st_mode)) {
            if (set->count >= DIR_MAX_FILES) {
                free(name);
                break;
            }
            size_t pl = strlen(root_path) + strlen(name) + 2;
            char *path = malloc(pl);
            if (!path) {
                free(name);
                st = vt_fail_nomem(err);
                break;
            }
            snprintf(path, pl, "%s/%s", root_path, name);
            if (add_entry(set, name, path, NULL, (size_t)sb.st_size, false) != VT_OK) {
                free(path);
                st = vt_fail_nomem(err);
            }
        }
        free(name);
    }
    closedir(d);
    return st;
}

static int entry_cmp(const void *a, const void *b)
{
    return strcmp(((const struct vt_fileset_entry *)a)->name,
                  ((const struct vt_fileset_entry *)b)->name);
}

enum vt_status vt_fileset_open_dir(struct vt_fileset **out, const char *dir, struct vt_error *err)
{
    if (!out || !dir)
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "no directory given");
    *out = NULL;
    int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return vt_fail(err, VT_ERR_IO, dir, 0, 0, "cannot open directory: %s", strerror(errno));
    struct vt_fileset *set = calloc(1, sizeof *set);
    if (!set) {
        close(fd);
        return vt_fail_nomem(err);
    }
    enum vt_status st = scan_dir(set, fd, dir, "", 0, err);
    if (st != VT_OK) {
        vt_fileset_destroy(set);
        return st;
    }
    /* Sorted so that basename fallbacks pick the same file on every machine. */
    qsort(set->entries, set->count, sizeof *set->entries, entry_cmp);
    *out = set;
    return VT_OK;
}

enum vt_status vt_fileset_source(const struct vt_fileset *set, size_t index, struct vt_source *src,
                                 struct vt_error *err)
{
    const struct vt_fileset_entry *e = &set->entries[index];
    memset(src, 0, sizeof *src);
    src->fd = -1;
    src->name = e->name;
    if (!e->path) {
        src->data = e->data;
        src->size = e->size;
        return VT_OK;
    }
    /* O_NOFOLLOW: a file swapped for a link after the listing is still not followed. */
    int fd = open(e->path, O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
    if (fd < 0)
        return vt_fail(err, VT_ERR_IO, e->name, 0, 0, "cannot open: %s", strerror(errno));
    struct stat sb;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        close(fd);
        return vt_fail(err, VT_ERR_IO, e->name, 0, 0, "not a regular file");
    }
    src->fd = fd;
    src->size = (uint64_t)sb.st_size;
    return VT_OK;
}

void vt_source_destroy(struct vt_source *src)
{
    if (src->fd >= 0)
        close(src->fd);
    src->fd = -1;
}

long vt_source_pread(const struct vt_source *src, void *buf, size_t n, uint64_t offset)
{
    if (offset >= src->size)
        return 0;
    if (n > src->size - offset)
        n = (size_t)(src->size - offset);
    if (src->fd < 0) {
        memcpy(buf, src->data + offset, n);
        return (long)n;
    }
    size_t got = 0;
    while (got < n) {
        ssize_t r = pread(src->fd, (char *)buf + got, n - got, (off_t)(offset + got));
        if (r < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        if (r == 0)
            break;
        got += (size_t)r;
    }
    return (long)got;
}

enum vt_status vt_fileset_read(const struct vt_fileset *set, size_t index, uint8_t **data,
                               size_t *size, uint64_t max_bytes, struct vt_error *err)
{
    if (!set || index >= set->count || !data || !size)
        return vt_fail(err, VT_ERR_INVALID, NULL, 0, 0, "bad file index");
    struct vt_source src;
    enum vt_status st = vt_fileset_source(set, index, &src, err);
    if (st != VT_OK)
        return st;
    if (max_bytes && src.size > max_bytes) {
        vt_source_destroy(&src);
        return vt_fail(err, VT_ERR_LIMIT, src.name, 0, 0,
                       "file is %llu bytes, over the limit of %llu", (unsigned long long)src.size,
                       (unsigned long long)max_bytes);
    }
    uint8_t *buf = malloc(src.size + 1);
    if (!buf) {
        vt_source_destroy(&src);
        return vt_fail_nomem(err);
    }
    long got = vt_source_pread(&src, buf, src.size, 0);
    vt_source_destroy(&src);
    if (got < 0 || (uint64_t)got != src.size) {
        free(buf);
        return vt_fail(err, VT_ERR_IO, set->entries[index].name, 0, 0, "read failed");
    }
    buf[src.size] = 0;
    *data = buf;
    *size = (size_t)src.size;
    return VT_OK;
}
