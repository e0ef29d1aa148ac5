/* The catalog: what GET /api/models lists, kept in memory (newest first) and rebuilt from the
 * store's meta.json files at start-up. Thread-safe. */
#ifndef VITRINE_SERVER_CATALOG_H
#define VITRINE_SERVER_CATALOG_H

#include "store.h"

#include <cjson/cJSON.h>

struct vtd_catalog;

/* Reads every published model's meta.json. Models without a readable one are skipped (and
 * named on stderr). */
struct vtd_catalog *vtd_catalog_load(struct vtd_store *store);
void vtd_catalog_destroy(struct vtd_catalog *cat);

/* Adds a model from its meta.json object (borrowed). */
bool vtd_catalog_add(struct vtd_catalog *cat, const cJSON *meta);
/* Removes id; false when it is not listed. */
bool vtd_catalog_remove(struct vtd_catalog *cat, const char *id);
size_t vtd_catalog_count(struct vtd_catalog *cat);

/* The list entry of a model, as the API shows it: id, name, created, counts, bbox, urls. */
cJSON *vtd_model_entry(const cJSON *meta);
/* Appends entries [offset, offset + limit) to arr; returns the total count. */
size_t vtd_catalog_page(struct vtd_catalog *cat, size_t offset, size_t limit, cJSON *arr);

#endif
