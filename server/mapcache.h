/* Read-only mappings of served files, shared between requests and kept while they are hot.
 *
 * libmicrohttpd 0.9.75 sends a file from a descriptor at most 128 KiB per sendfile call in its
 * polling threads, one epoll round each; from memory it hands the kernel as much as the socket
 * takes. Mapping a file for every request costs a populate and an munmap (a TLB shootdown
 * across threads) each time, so mappings are cached: keyed by device, inode, size and mtime, so
 * a replaced file is never answered from its old mapping, and bounded in bytes. Stored files
 * are never rewritten or truncated in place (publishing renames a finished directory), which
 * is what makes mapping them safe. Thread-safe. */
#ifndef VITRINE_SERVER_MAPCACHE_H
#define VITRINE_SERVER_MAPCACHE_H

#include <stddef.h>
#include <stdint.h>
#include <sys/stat.h>

struct vtd_mapcache;

/* budget: the most bytes kept mapped between requests (mappings in use are never dropped);
 * max_file: the largest file mapped (at most a quarter of the budget is used). Larger files
 * are left to sendfile: sent from memory, an answer of several megabytes goes to the socket in
 * writes large enough to keep the thread's other connections waiting (with 32 connections,
 * wrk's 99th percentile rose from 66 ms to 308 ms for 4 MB files and from 0.3 s to 1 s for
 * 10 MB ones), while sendfile's 128 KiB turns are fair and nearly as fast at those sizes. */
struct vtd_mapcache *vtd_mapcache_create(size_t budget, size_t max_file);
/* Unmaps everything; every vtd_mapcache_get must have been released. */
void vtd_mapcache_destroy(struct vtd_mapcache *mc);

/* The whole of fd (whose stat is st) mapped read-only, or NULL (the caller falls back to
 * sendfile). *ref is what to pass to vtd_mapcache_release when the bytes are no longer read. */
const unsigned char *vtd_mapcache_get(struct vtd_mapcache *mc, int fd, const struct stat *st,
                                      void **ref);
void vtd_mapcache_release(void *ref);

/* Unmaps every mapping no request is reading (after a delete: mapped files keep their disk
 * blocks). NULL is accepted. */
void vtd_mapcache_trim(struct vtd_mapcache *mc);

/* Bytes kept mapped between requests now; *files (when not NULL) gets how many files. */
size_t vtd_mapcache_bytes(struct vtd_mapcache *mc, size_t *files);

#endif
