/* The catalog: see catalog.h. */
#define _GNU_SOURCE
#include "catalog.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct entry {
    char id[VTD_ID_LEN + 1];
    char *created;  /* ISO 8601 UTC, sorts as text */
    cJSON *summary; /* what the list shows */
};

struct vtd_catalog {
    pthread_mutex_t lock;
    struct entry *v; /* newest first */
    size_t n, cap;
};

static cJSON *copy_item(const cJSON *from, const char *key)
{
    const cJSON *it = cJSON_GetObjectItemCaseSensitive(from, key);
    return it ? cJSON_Duplicate(it, 1) : cJSON_CreateNull();
}

cJSON *vtd_model_entry(const cJSON *meta)
{
    const char *id = cJSON_GetStringValue(cJSON_GetObjectItem(meta, "id"));
    if (!id || !vtd_id_valid(id))
        return NULL;
    cJSON *e = cJSON_CreateObject();
    cJSON_AddStringToObject(e, "id", id);
    cJSON_AddItemToObject(e, "name", copy_item(meta, "name"));
    cJSON_AddItemToObject(e, "created", copy_item(meta, "created"));
    cJSON_AddItemToObject(e, "counts", copy_item(meta, "counts"));
    cJSON_AddItemToObject(e, "bbox", copy_item(meta, "bbox"));
    cJSON_AddItemToObject(e, "warnings_total", copy_item(meta, "warnings_total"));
    cJSON *urls = cJSON_AddObjectToObject(e, "urls");
    char buf[128];
    snprintf(buf, sizeof buf, "/api/models/%s", id);
    cJSON_AddStringToObject(urls, "self", buf);
    snprintf(buf, sizeof buf, "/view/%s", id);
    cJSON_AddStringToObject(urls, "viewer", buf);
    static const char *const files[][2] = {{"gltf", "model.gltf"},
                                           {"bin", "model.bin"},
                                           {"glb", "model.glb"},
                                           {"thumbnail", "thumbnail.png"}};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(buf, sizeof buf, "/api/models/%s/%s", id, files[i][1]);
        cJSON_AddStringToObject(urls, files[i][0], buf);
    }
    return e;
}

static int newest_first(const void *a, const void *b)
{
    const struct entry *x = a, *y = b;
    int c = strcmp(y->created, x->created);
    return c ? c : strcmp(x->id, y->id);
}

static bool add_locked(struct vtd_catalog *cat, const cJSON *meta)
{
    cJSON *summary = vtd_model_entry(meta);
    const char *created = cJSON_GetStringValue(cJSON_GetObjectItem(meta, "created"));
    if (!summary)
        return false;
    if (cat->n == cat->cap) {
        size_t cap = cat->cap ? cat->cap * 2 : 64;
        struct entry *v = realloc(cat->v, cap * sizeof *v);
        if (!v) {
            cJSON_Delete(summary);
            return false;
        }
        cat->v = v;
        cat->cap = cap;
    }
    struct entry e;
    memset(&e, 0, sizeof e);
    snprintf(e.id, sizeof e.id, "%s", cJSON_GetStringValue(cJSON_GetObjectItem(summary, "id")));
    e.created = strdup(created ? created : "");
    e.summary = summary;
    if (!e.created) {
        cJSON_Delete(summary);
        return false;
    }
    /* Insert in order (uploads arrive newest, so this is near the front). */
    size_t at = 0;
    while (at < cat->n && newest_first(&cat->v[at], &e) < 0)
        at++;
    memmove(cat->v + at + 1, cat->v + at, (cat->n - at) * sizeof *cat->v);
    cat->v[at] = e;
    cat->n++;
    return true;
}

struct vtd_catalog *vtd_catalog_load(struct vtd_store *store)
{
    struct vtd_catalog *cat = calloc(1, sizeof *cat);
    if (!cat)
        return NULL;
    pthread_mutex_init(&cat->lock, NULL);
    char **ids = NULL;
    size_t n = 0;
    struct vt_error err;
    if (vtd_store_list(store, &ids, &n, &err) != VT_OK) {
        fprintf(stderr, "vitrined: %s: %s\n", err.file, err.message);
        vtd_catalog_destroy(cat);
        return NULL;
    }
    for (size_t i = 0; i < n; i++) {
        char *text = NULL;
        size_t len = 0;
        cJSON *meta = NULL;
        if (vtd_store_read_file(store, ids[i], "meta.json", &text, &len, 1 << 24, &err) == VT_OK)
            meta = cJSON_ParseWithLength(text, len);
        const char *mid = cJSON_GetStringValue(cJSON_GetObjectItem(meta, "id"));
        if (!meta || !mid || strcmp(mid, ids[i]) != 0 || !add_locked(cat, meta))
            fprintf(stderr, "vitrined: models/%s: no readable meta.json; not listed\n", ids[i]);
        cJSON_Delete(meta);
        free(text);
        free(ids[i]);
    }
    free(ids);
    if (cat->n)
        qsort(cat->v, cat->n, sizeof *cat->v, newest_first);
    return cat;
}

void vtd_catalog_destroy(struct vtd_catalog *cat)
{
    if (!cat)
        return;
    for (size_t i = 0; i < cat->n; i++) {
        free(cat->v[i].created);
        cJSON_Delete(cat->v[i].summary);
    }
    free(cat->v);
    pthread_mutex_destroy(&cat->lock);
    free(cat);
}

bool vtd_catalog_add(struct vtd_catalog *cat, const cJSON *meta)
{
    pthread_mutex_lock(&cat->lock);
    bool ok = add_locked(cat, meta);
    pthread_mutex_unlock(&cat->lock);
    return ok;
}

bool vtd_catalog_remove(struct vtd_catalog *cat, const char *id)
{
    pthread_mutex_lock(&cat->lock);
    bool found = false;
    for (size_t i = 0; i < cat->n && !found; i++) {
        if (strcmp(cat->v[i].id, id) == 0) {
            free(cat->v[i].created);
            cJSON_Delete(cat->v[i].summary);
            memmove(cat->v + i, cat->v + i + 1, (cat->n - i - 1) * sizeof *cat->v);
            cat->n--;
            found = true;
        }
    }
    pthread_mutex_unlock(&cat->lock);
    return found;
}

size_t vtd_catalog_count(struct vtd_catalog *cat)
{
    pthread_mutex_lock(&cat->lock);
    size_t n = cat->n;
    pthread_mutex_unlock(&cat->lock);
    return n;
}

size_t vtd_catalog_page(struct vtd_catalog *cat, size_t offset, size_t limit, cJSON *arr)
{
    pthread_mutex_lock(&cat->lock);
    size_t total = cat->n;
    for (size_t i = offset; i < cat->n && i - offset < limit; i++)
        cJSON_AddItemToArray(arr, cJSON_Duplicate(cat->v[i].summary, 1));
    pthread_mutex_unlock(&cat->lock);
    return total;
}
