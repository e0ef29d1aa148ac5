/* Built primitives kept for the next GET of the same one: GET /api/primitives/TYPE.gltf|.bin and
 * a scene's primitive/INDEX.gltf|.bin build the same mesh for the same canonical parameters, and
 * many clients ask for the same few. Entries are keyed by the canonical key (the buffer's URI in
 * the manifest and vt_primitive_query) and may carry one alias (the query as a client spelled
 * it, so a repeat is answered without building anything). Bounded by bytes, least recently used
 * first out; an entry a response still sends survives its eviction until released.
 *
 * Every byte an entry holds is also counted in *held (the daemon's count of response bytes held
 * in memory), from when it is made until it is freed. Thread-safe. */
#ifndef VITRINE_SERVER_PRIMCACHE_H
#define VITRINE_SERVER_PRIMCACHE_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

struct vtd_prim {
    char *json; /* the manifest (NUL-terminated) */
    size_t json_n;
    uint8_t *bin; /* its buffer */
    size_t bin_n;
    char etag[40]; /* "\"pHASH\"" without the g/b suffix: from the canonical key */
};

struct vtd_primcache;

struct vtd_primcache *vtd_primcache_create(uint64_t max_bytes, atomic_ullong *held);
void vtd_primcache_destroy(struct vtd_primcache *c); /* accepts NULL; entries still sent live on */

/* The entry for key or alias key, referenced (release it), or NULL. */
const struct vtd_prim *vtd_primcache_get(struct vtd_primcache *c, const char *key);
/* Adds what was built (json and bin are taken, freed with the entry) under key and alias (may
 * be NULL or equal to key); returns it referenced. Where another thread added key first, that
 * entry is returned and these buffers freed. NULL only when memory runs out (buffers freed). */
const struct vtd_prim *vtd_primcache_put(struct vtd_primcache *c, const char *key,
                                         const char *alias, char *json, uint8_t *bin, size_t bin_n);
/* Drops a reference; takes (void *) so that it can be a libmicrohttpd free callback. */
void vtd_primcache_release(void *prim);

#endif
