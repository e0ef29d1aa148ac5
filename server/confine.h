/* Confinement of vitrined's children (vitrined-worker, vitrined-render): Landlock rulesets,
 * resource limits, and the number arguments vitrined passes them. Each program keeps its own
 * policy (which paths, which rights, when); this module only carries it out.
 *
 *     struct vtd_confine_rules rs = {.n = 0};
 *     vtd_confine_add(&rs, stage, rights);
 *     vtd_confine_add_sanitizer(&rs);        // nothing outside sanitizer builds
 *     int abi = vtd_confine_abi();           // 0: this kernel has no Landlock
 *     if (abi && !vtd_confine_restrict(&rs, abi, 0))
 *         fail(errno);
 *
 * Landlock binds the calling thread and the threads it makes afterwards (not threads that
 * already run); every file-system right of the ABI is handled, so what the rules do not grant is
 * denied. The kernel is told the ruleset's size, so a kernel of an older ABI than this header's
 * struct gets the part it knows. */
#ifndef VITRINE_SERVER_CONFINE_H
#define VITRINE_SERVER_CONFINE_H

#include <linux/landlock.h>
#include <stdbool.h>
#include <stdint.h>

#if defined(__SANITIZE_ADDRESS__)
#define VTD_CONFINE_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VTD_CONFINE_ASAN 1
#endif
#endif

/* Rights of ABI 2 and 3 that Debian's headers do not name. */
#define VTD_FS_TRUNCATE (1ull << 14) /* LANDLOCK_ACCESS_FS_TRUNCATE, ABI 3 */
#define VTD_FS_READ     (LANDLOCK_ACCESS_FS_READ_FILE | LANDLOCK_ACCESS_FS_READ_DIR)

#define VTD_CONFINE_MAX_RULES 48

/* Rules in caller storage; zeroed is empty. */
struct vtd_confine_rules {
    struct {
        const char *path; /* valid until vtd_confine_restrict returns */
        uint64_t access;  /* of a directory (LANDLOCK_ACCESS_FS_*) */
    } rule[VTD_CONFINE_MAX_RULES];
    int n;
};

enum vtd_confine_flags {
    /* ABI 6: no signals and no abstract UNIX sockets beyond the domain. */
    VTD_CONFINE_SCOPED = 1 << 0,
    /* A rule's path may be a file (it keeps only the rights a file has: execute, read, write,
     * truncate) or missing (the rule is skipped). Without it every path must be a directory. */
    VTD_CONFINE_ANY_PATH = 1 << 1,
};

/* The kernel's Landlock ABI version; 0 when it has no Landlock. */
int vtd_confine_abi(void);

/* Every file-system right of ABI abi (1 and later). */
uint64_t vtd_confine_fs_rights(int abi);

/* Adds a rule; a NULL path (an optional directory that is not set) adds nothing, and so does a
 * rule past VTD_CONFINE_MAX_RULES. */
void vtd_confine_add(struct vtd_confine_rules *rs, const char *path, uint64_t access);

/* Adds what a sanitizer's report reads: /proc (read), /usr (read, execute: the symbolizer) and
 * the program's own directory (read). Adds nothing outside AddressSanitizer builds. */
void vtd_confine_add_sanitizer(struct vtd_confine_rules *rs);

/* Restricts the calling thread (and those it makes) to rs under ABI abi (> 0): the file
 * system's rights of that ABI (each rule's access is limited to them), TCP bind and connect
 * (ABI 4: none allowed), and with VTD_CONFINE_SCOPED signals and abstract sockets (ABI 6).
 * flags: enum vtd_confine_flags. Returns false with errno set. */
bool vtd_confine_restrict(const struct vtd_confine_rules *rs, int abi, unsigned flags);

/* setrlimit(resource) to soft and hard; false with errno set. */
bool vtd_confine_limit(int resource, uint64_t soft, uint64_t hard);

/* A decimal number argument, the whole string (no sign, no spaces); false leaves *out. */
bool vtd_parse_u64(const char *s, uint64_t *out);

#endif
