/* Built primitives (primcache.h): a short LRU list under one mutex (entries are few and large:
 * a linear search over them costs less than building one). */
#define _GNU_SOURCE
#include "primcache.h"

#include <pthread.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_ENTRIES 512

struct entry {
    struct vtd_prim prim; /* first: the pointer handed out */
    struct vtd_primcache *cache;
    char *key, *alias;
    size_t bytes;
    unsigned refs; /* the cache's own (while listed) and each user's */
    bool listed;
    struct entry *prev, *next;
};

struct vtd_primcache {
    pthread_mutex_t lock;
    struct entry *head, *tail; /* most recently used first */
    uint64_t bytes, max_bytes;
    size_t count;
    atomic_ullong *held;
    unsigned live; /* entries not yet freed, the cache's own included */
    bool closing;
};

struct vtd_primcache *vtd_primcache_create(uint64_t max_bytes, atomic_ullong *held)
{
    struct vtd_primcache *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    pthread_mutex_init(&c->lock, NULL);
    c->max_bytes = max_bytes;
    c->held = held;
    return c;
}

static void unlink_entry(struct vtd_primcache *c, struct entry *e)
{
    if (e->prev)
        e->prev->next = e->next;
    else
        c->head = e->next;
    if (e->next)
        e->next->prev = e->prev;
    else
        c->tail = e->prev;
    e->prev = e->next = NULL;
    c->bytes -= e->bytes;
    c->count--;
    e->listed = false;
}

static void push_front(struct vtd_primcache *c, struct entry *e)
{
    e->prev = NULL;
    e->next = c->head;
    if (c->head)
        c->head->prev = e;
    c->head = e;
    if (!c->tail)
        c->tail = e;
}

/* Frees e (its last reference gone); the cache lock is held. True when the cache itself should
 * be freed now (closing, and this was its last entry). */
static bool destroy_entry(struct vtd_primcache *c, struct entry *e)
{
    if (c->held)
        atomic_fetch_sub(c->held, e->bytes);
    free(e->prim.json);
    free(e->prim.bin);
    free(e->key);
    free(e->alias);
    free(e);
    c->live--;
    return c->closing && c->live == 0;
}

static void finish(struct vtd_primcache *c)
{
    pthread_mutex_unlock(&c->lock);
    pthread_mutex_destroy(&c->lock);
    free(c);
}

/* Drops one reference; the lock is held and released here. */
static void unref_locked(struct vtd_primcache *c, struct entry *e)
{
    bool gone = --e->refs == 0 && destroy_entry(c, e);
    if (gone)
        finish(c);
    else
        pthread_mutex_unlock(&c->lock);
}

const struct vtd_prim *vtd_primcache_get(struct vtd_primcache *c, const char *key)
{
    if (!c)
        return NULL;
    pthread_mutex_lock(&c->lock);
    struct entry *e = c->head;
    while (e && strcmp(e->key, key) != 0 && (!e->alias || strcmp(e->alias, key) != 0))
        e = e->next;
    if (e) {
        e->refs++;
        if (e != c->head) {
            uint64_t b = e->bytes;
            unlink_entry(c, e);
            push_front(c, e);
            c->bytes += b;
            c->count++;
            e->listed = true;
        }
    }
    pthread_mutex_unlock(&c->lock);
    return e ? &e->prim : NULL;
}

static void etag_of(const char *key, char out[40])
{
    uint64_t h = 0xcbf29ce484222325ull; /* FNV-1a */
    for (const char *s = key; *s; s++)
        h = (h ^ (unsigned char)*s) * 0x100000001b3ull;
    snprintf(out, 40, "\"p%016llx", (unsigned long long)h);
}

const struct vtd_prim *vtd_primcache_put(struct vtd_primcache *c, const char *key,
                                         const char *alias, char *json, uint8_t *bin, size_t bin_n)
{
    const struct vtd_prim *had = vtd_primcache_get(c, key);
    if (had) {
        free(json);
        free(bin);
        return had;
    }
    struct entry *e = calloc(1, sizeof *e);
    if (e) {
        e->key = strdup(key);
        e->alias = alias && strcmp(alias, key) ? strdup(alias) : NULL;
    }
    if (!e || !e->key || (alias && strcmp(alias, key) && !e->alias)) {
        if (e) {
            free(e->key);
            free(e->alias);
        }
        free(e);
        free(json);
        free(bin);
        return NULL;
    }
    e->prim.json = json;
    e->prim.json_n = strlen(json);
    e->prim.bin = bin;
    e->prim.bin_n = bin_n;
    etag_of(key, e->prim.etag);
    e->cache = c;
    e->bytes = e->prim.json_n + bin_n + strlen(key) + sizeof *e;
    if (c->held)
        atomic_fetch_add(c->held, e->bytes);
    pthread_mutex_lock(&c->lock);
    c->live++;
    e->refs = 1; /* the caller's */
    if (e->bytes <= c->max_bytes / 4) {
        /* Kept (what is larger than a quarter of the cache would only push the rest out). */
        e->refs++;
        e->listed = true;
        push_front(c, e);
        c->bytes += e->bytes;
        c->count++;
        while (c->tail && (c->bytes > c->max_bytes || c->count > MAX_ENTRIES)) {
            struct entry *old = c->tail;
            unlink_entry(c, old);
            if (--old->refs == 0)
                destroy_entry(c, old); /* not the last live entry: e is */
        }
    }
    pthread_mutex_unlock(&c->lock);
    return &e->prim;
}

void vtd_primcache_release(void *prim)
{
    if (!prim)
        return;
    struct entry *e = prim;
    struct vtd_primcache *c = e->cache;
    pthread_mutex_lock(&c->lock);
    unref_locked(c, e);
}

void vtd_primcache_destroy(struct vtd_primcache *c)
{
    if (!c)
        return;
    pthread_mutex_lock(&c->lock);
    c->closing = true;
    while (c->head) {
        struct entry *e = c->head;
        unlink_entry(c, e);
        if (--e->refs == 0 && destroy_entry(c, e)) {
            finish(c);
            return;
        }
    }
    if (c->live == 0) {
        finish(c);
        return;
    }
    pthread_mutex_unlock(&c->lock); /* the last release frees it */
}
