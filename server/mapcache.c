/* Cached read-only mappings of served files; see mapcache.h. */
#include "mapcache.h"

#include <pthread.h>
#include <stdbool.h>
#include <stdlib.h>
#include <sys/mman.h>

#define MAP_SLOTS 256

struct vtd_map {
    struct vtd_mapcache *mc;
    dev_t dev;
    ino_t ino;
    off_t size;
    struct timespec mtim;
    unsigned char *base;
    unsigned refs;      /* requests reading it; guarded by mc->lock */
    bool cached;        /* in mc->slots, or a one-off that goes when its last reader does */
    unsigned long used; /* mc->tick when last handed out, for least-recently-used eviction */
};

struct vtd_mapcache {
    pthread_mutex_t lock;
    size_t budget, bytes; /* bytes: the sum of cached mappings' sizes */
    size_t max_file;
    unsigned long tick;
    struct vtd_map *slots[MAP_SLOTS];
    size_t n;
};

struct vtd_mapcache *vtd_mapcache_create(size_t budget, size_t max_file)
{
    struct vtd_mapcache *mc = calloc(1, sizeof *mc);
    if (!mc)
        return NULL;
    pthread_mutex_init(&mc->lock, NULL);
    mc->budget = budget;
    mc->max_file = max_file < budget / 4 ? max_file : budget / 4;
    return mc;
}

static void unmap(struct vtd_map *m)
{
    munmap(m->base, (size_t)m->size);
    free(m);
}

void vtd_mapcache_destroy(struct vtd_mapcache *mc)
{
    if (!mc)
        return;
    for (size_t i = 0; i < mc->n; i++)
        unmap(mc->slots[i]);
    pthread_mutex_destroy(&mc->lock);
    free(mc);
}

static bool same_file(const struct vtd_map *m, const struct stat *st)
{
    return m->dev == st->st_dev && m->ino == st->st_ino && m->size == st->st_size &&
           m->mtim.tv_sec == st->st_mtim.tv_sec && m->mtim.tv_nsec == st->st_mtim.tv_nsec;
}

static struct vtd_map *find(struct vtd_mapcache *mc, const struct stat *st)
{
    for (size_t i = 0; i < mc->n; i++)
        if (same_file(mc->slots[i], st))
            return mc->slots[i];
    return NULL;
}

/* Drops the least recently used mapping nobody is reading; false when every one is in use. */
static bool evict_one(struct vtd_mapcache *mc)
{
    size_t best = mc->n;
    for (size_t i = 0; i < mc->n; i++)
        if (mc->slots[i]->refs == 0 &&
            (best == mc->n || mc->slots[i]->used < mc->slots[best]->used))
            best = i;
    if (best == mc->n)
        return false;
    struct vtd_map *m = mc->slots[best];
    mc->slots[best] = mc->slots[--mc->n];
    mc->bytes -= (size_t)m->size;
    unmap(m);
    return true;
}

static const unsigned char *hand_out(struct vtd_mapcache *mc, struct vtd_map *m, void **ref)
{
    m->refs++;
    m->used = ++mc->tick;
    *ref = m;
    return m->base;
}

const unsigned char *vtd_mapcache_get(struct vtd_mapcache *mc, int fd, const struct stat *st,
                                      void **ref)
{
    /* Empty files have nothing to map; large ones go by sendfile (see mapcache.h). */
    if (!mc || st->st_size <= 0 || (uint64_t)st->st_size > mc->max_file)
        return NULL;
    pthread_mutex_lock(&mc->lock);
    struct vtd_map *m = find(mc, st);
    if (m) {
        const unsigned char *p = hand_out(mc, m, ref);
        pthread_mutex_unlock(&mc->lock);
        return p;
    }
    pthread_mutex_unlock(&mc->lock);

    /* Map and fault in outside the lock: other requests go on meanwhile. */
    void *base = mmap(NULL, (size_t)st->st_size, PROT_READ, MAP_SHARED | MAP_POPULATE, fd, 0);
    if (base == MAP_FAILED)
        return NULL;
    m = calloc(1, sizeof *m);
    if (!m) {
        munmap(base, (size_t)st->st_size);
        return NULL;
    }
    *m = (struct vtd_map){.mc = mc,
                          .dev = st->st_dev,
                          .ino = st->st_ino,
                          .size = st->st_size,
                          .mtim = st->st_mtim,
                          .base = base};

    pthread_mutex_lock(&mc->lock);
    struct vtd_map *raced = find(mc, st);
    if (raced) { /* another request mapped it first */
        const unsigned char *p = hand_out(mc, raced, ref);
        pthread_mutex_unlock(&mc->lock);
        unmap(m);
        return p;
    }
    while ((mc->bytes + (size_t)m->size > mc->budget || mc->n == MAP_SLOTS) && evict_one(mc))
        ;
    if (mc->bytes + (size_t)m->size <= mc->budget && mc->n < MAP_SLOTS) {
        m->cached = true;
        mc->slots[mc->n++] = m;
        mc->bytes += (size_t)m->size;
    }
    const unsigned char *p = hand_out(mc, m, ref);
    pthread_mutex_unlock(&mc->lock);
    return p;
}

void vtd_mapcache_release(void *ref)
{
    struct vtd_map *m = ref;
    struct vtd_mapcache *mc = m->mc;
    pthread_mutex_lock(&mc->lock);
    bool last = --m->refs == 0 && !m->cached;
    pthread_mutex_unlock(&mc->lock);
    if (last)
        unmap(m);
}

size_t vtd_mapcache_bytes(struct vtd_mapcache *mc, size_t *files)
{
    pthread_mutex_lock(&mc->lock);
    size_t b = mc->bytes;
    if (files)
        *files = mc->n;
    pthread_mutex_unlock(&mc->lock);
    return b;
}

void vtd_mapcache_trim(struct vtd_mapcache *mc)
{
    if (!mc)
        return;
    pthread_mutex_lock(&mc->lock);
    while (evict_one(mc))
        ;
    pthread_mutex_unlock(&mc->lock);
}
