/* Confinement of vitrined's children: see confine.h. */
#define _GNU_SOURCE
#include "confine.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

/* struct landlock_ruleset_attr as of ABI 6 (newer than Debian's headers); the kernel is given
 * the size of the part its ABI and the caller's flags use. */
struct ruleset_attr {
    uint64_t handled_access_fs, handled_access_net, scoped;
};

int vtd_confine_abi(void)
{
    int abi = (int)syscall(SYS_landlock_create_ruleset, NULL, 0, LANDLOCK_CREATE_RULESET_VERSION);
    return abi > 0 ? abi : 0;
}

uint64_t vtd_confine_fs_rights(int abi)
{
    uint64_t fs = (LANDLOCK_ACCESS_FS_MAKE_SYM << 1) - 1; /* every right of ABI 1 */
    if (abi >= 2)
        fs |= LANDLOCK_ACCESS_FS_REFER;
    if (abi >= 3)
        fs |= VTD_FS_TRUNCATE;
    return fs;
}

void vtd_confine_add(struct vtd_confine_rules *rs, const char *path, uint64_t access)
{
    if (path && rs->n < VTD_CONFINE_MAX_RULES) {
        rs->rule[rs->n].path = path;
        rs->rule[rs->n].access = access;
        rs->n++;
    }
}

void vtd_confine_add_sanitizer(struct vtd_confine_rules *rs)
{
#ifdef VTD_CONFINE_ASAN
    static char self_dir[4096];
    ssize_t sn = readlink("/proc/self/exe", self_dir, sizeof self_dir - 1);
    self_dir[sn > 0 ? sn : 0] = 0;
    char *slash = strrchr(self_dir, '/');
    if (slash)
        *slash = 0;
    vtd_confine_add(rs, "/proc", VTD_FS_READ);
    vtd_confine_add(rs, "/usr", VTD_FS_READ | LANDLOCK_ACCESS_FS_EXECUTE);
    vtd_confine_add(rs, self_dir, VTD_FS_READ);
#else
    (void)rs;
#endif
}

/* One rule into ruleset. With VTD_CONFINE_ANY_PATH a missing path is skipped and a file keeps
 * only a file's rights; without it the path must be a directory. */
static bool add_rule(int ruleset, const char *path, uint64_t access, unsigned flags)
{
    const uint64_t file_rights = LANDLOCK_ACCESS_FS_EXECUTE | LANDLOCK_ACCESS_FS_WRITE_FILE |
                                 LANDLOCK_ACCESS_FS_READ_FILE | VTD_FS_TRUNCATE;
    bool any = flags & VTD_CONFINE_ANY_PATH;
    struct landlock_path_beneath_attr pb = {access, -1};
    pb.parent_fd = open(path, O_PATH | O_CLOEXEC | (any ? 0 : O_DIRECTORY));
    bool ok;
    struct stat st;
    if (pb.parent_fd < 0) {
        ok = any && (errno == ENOENT || errno == ENOTDIR);
    } else if (any && fstat(pb.parent_fd, &st) != 0) {
        ok = errno == ENOENT || errno == ENOTDIR;
    } else {
        if (any && !S_ISDIR(st.st_mode))
            pb.allowed_access &= file_rights;
        ok = syscall(SYS_landlock_add_rule, ruleset, LANDLOCK_RULE_PATH_BENEATH, &pb, 0) == 0;
    }
    if (pb.parent_fd >= 0) {
        int e = errno;
        close(pb.parent_fd);
        errno = e;
    }
    return ok;
}

bool vtd_confine_restrict(const struct vtd_confine_rules *rs, int abi, unsigned flags)
{
    uint64_t fs = vtd_confine_fs_rights(abi);
    struct ruleset_attr attr = {fs, 0, 0};
    size_t attr_size = sizeof attr.handled_access_fs;
    if (abi >= 4) {
        attr.handled_access_net = 3; /* BIND_TCP | CONNECT_TCP: none allowed */
        attr_size = 2 * sizeof(uint64_t);
    }
    if (abi >= 6 && (flags & VTD_CONFINE_SCOPED)) {
        attr.scoped = 3; /* ABSTRACT_UNIX_SOCKET | SIGNAL */
        attr_size = sizeof attr;
    }
    int ruleset = (int)syscall(SYS_landlock_create_ruleset, &attr, attr_size, 0);
    if (ruleset < 0)
        return false;
    bool ok = true;
    for (int i = 0; ok && i < rs->n; i++)
        ok = add_rule(ruleset, rs->rule[i].path, rs->rule[i].access & fs, flags);
    ok = ok && syscall(SYS_landlock_restrict_self, ruleset, 0) == 0;
    int e = errno;
    close(ruleset);
    errno = e;
    return ok;
}

bool vtd_confine_limit(int resource, uint64_t soft, uint64_t hard)
{
    struct rlimit rl = {(rlim_t)soft, (rlim_t)hard};
    return setrlimit(resource, &rl) == 0;
}

bool vtd_parse_u64(const char *s, uint64_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || end == s || *end || s[0] == '-')
        return false;
    *out = v;
    return true;
}
