/* Scenes: JSON documents placing stored models and primitives, checked, and composed into one
 * glTF 2.0 document that references the models' own buffers by URL (see docs/api.md, Scenes).
 *
 *     {"name": "desk", "background": "ffffff", "ambient": "595959",
 *      "light": {"direction": [0.4, 0.7, 0.6], "color": "d9d9d9"},
 *      "camera": {"yaw": 35, "pitch": 25},
 *      "instances": [
 *        {"name": "chair 1", "model": "ID", "translation": [1, 0, 0], "rotation": [0, 90, 0],
 *         "scale": 1, "visible": true, "color": "ff0000",
 *         "overrides": {"seat": {"color": "00ff00"}}, "texture_filter": "nearest",
 *         "info": {"reference": "R1"}},
 *        {"primitive": {"type": "box", "params": {"w": 2}}, "translation": [0, -0.5, 0]}]}
 *
 * Rotations are degrees about X, then Y, then Z (vitrine.js setRotation). */
#ifndef VITRINE_SERVER_SCENE_H
#define VITRINE_SERVER_SCENE_H

#include "store.h"

#include <vitrine/error.h>

#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>

/* What one scene may ask of the server. vtd_scene_check_ex enforces each (and compose again, for
 * documents stored before a limit was lowered); the verdict says which kind was passed:
 *   VTD_SCENE_MAX_BYTES       the document's size                        VTD_SCENE_TOO_LARGE
 *   VTD_SCENE_MAX_INSTANCES   instances in the document                  VTD_SCENE_TOO_LARGE
 *   VTD_SCENE_MAX_PRIMITIVES  distinct primitives (told apart by their   VTD_SCENE_TOO_MUCH_WORK
 *                             JSON: type and params as written)
 *   VTD_SCENE_MAX_VERTICES    vertices of all distinct primitives        VTD_SCENE_TOO_MUCH_WORK
 *                             together (each one also at most libvitrine's 4M)
 * The board bench (1,000 parts from 20 models, 5,000 trace segments) builds 55,000 vertices
 * from 3 primitives; with every part a labelled placeholder, 248,000 from 6.
 * Each distinct primitive is built once per check and once per compose, stopping as soon as the
 * total passes VTD_SCENE_MAX_VERTICES (a type whose size its parameters say is refused before
 * its mesh is allocated: vt_primitive_create_limited). */
#define VTD_SCENE_MAX_BYTES      (16u << 20)
#define VTD_SCENE_MAX_INSTANCES  100000
#define VTD_SCENE_MAX_PRIMITIVES 10000
#define VTD_SCENE_MAX_VERTICES   (4u << 20)

/* What vtd_scene_check_ex found; the daemon maps it to HTTP (the numbers in the comments). */
enum vtd_scene_verdict {
    VTD_SCENE_OK = 0,
    VTD_SCENE_INVALID,       /* 400: not a scene document, or a model it names is not stored */
    VTD_SCENE_TOO_LARGE,     /* 413: over VTD_SCENE_MAX_BYTES or VTD_SCENE_MAX_INSTANCES */
    VTD_SCENE_TOO_MUCH_WORK, /* 422: over VTD_SCENE_MAX_PRIMITIVES or VTD_SCENE_MAX_VERTICES (or
                                one primitive over libvitrine's own limits) */
    VTD_SCENE_NOMEM,         /* 500: memory ran out while checking */
};

/* Errors. Every function here returns VT_OK or fills err (may be NULL) the way libvitrine does
 * for OBJ, with the JSON path as the place: err->file "instances[3].scale" ("" when the whole
 * document is meant), line and column 0, err->message what is wrong. vt_error_string(err)
 * then gives "instances[3].scale: a number or 3 numbers, none of them 0", what the HTTP API
 * answers. */

/* Fills *err (when not NULL) with status, the path WHERE.FIELD (either may be NULL or "";
 * the '.' only between two) and the printf-formatted message; returns status. */
enum vt_status vtd_json_fail(struct vt_error *err, enum vt_status status, const char *where,
                             const char *field, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

/* VT_OK when object o has no member but those in allowed (NULL-terminated); else
 * VT_ERR_INVALID at WHERE.NAME, "unknown field", for the first other one. */
enum vt_status vtd_json_known_fields(const cJSON *o, const char *const *allowed, const char *where,
                                     struct vt_error *err);

/* True when v is an array of n finite numbers in [lo, hi]; they go to out (may be NULL). */
bool vtd_json_vec(const cJSON *v, int n, double lo, double hi, double *out);

/* Parses and checks a scene document: every field known, every value of its type and range,
 * every model stored, every primitive buildable, the limits above kept. On VT_OK *doc is the
 * document (caller owns: cJSON_Delete; nothing added to it); else *doc is NULL, err says where
 * and what ("instances[3].scale", "instances": "more than 100000 instances") and *verdict (may
 * be NULL) which kind of refusal it is. The status is VT_ERR_INVALID (VTD_SCENE_INVALID),
 * VT_ERR_LIMIT (VTD_SCENE_TOO_LARGE or VTD_SCENE_TOO_MUCH_WORK: the verdict tells them apart)
 * or VT_ERR_NOMEM (VTD_SCENE_NOMEM). Linear in the document: each distinct model is looked up
 * once, each distinct primitive built once. */
enum vt_status vtd_scene_check_ex(cJSON **doc, const char *text, size_t n, struct vtd_store *store,
                                  enum vtd_scene_verdict *verdict, struct vt_error *err);
/* vtd_scene_check_ex without the verdict. */
enum vt_status vtd_scene_check(cJSON **doc, const char *text, size_t n, struct vtd_store *store,
                               struct vt_error *err);

/* True for a texture override's URL: a path on this server ("/api/models/ID/textures/a.png"):
 * '/' first and neither '/' nor a backslash right after it; no backslash, space or control byte
 * anywhere; at most 1000 bytes. (Browsers drop tabs and newlines from a URL and read a backslash
 * as '/': "/" then a backslash, or "/", a tab, "/", would be protocol-relative.) */
bool vtd_scene_texture_url_ok(const char *url);

/* Composes a checked scene into glTF (a stored document need not be checked again: a model
 * deleted since is reported here, "instances[N].model": "no stored model ..."). On VT_OK *gltf
 * (JSON, NUL-terminated) and *bin, *bin_size (instances.bin: the EXT_mesh_gpu_instancing
 * transforms; NULL when there are none) are the caller's to free; on failure all three are
 * NULL/0 and err says why. URIs are relative to /api/scenes/ID/scene.gltf: the models' buffers
 * and images at ../../models/ID/..., the primitives' at primitive/INDEX.bin (the first instance
 * of each), the transforms at instances.bin.
 * keep (may be NULL) is handed each primitive's mesh and buffer as they are made, by its
 * instance index (what primitive/INDEX.bin holds), valid during the call only: the daemon
 * writes primitive/INDEX.bin and its own manifest primitive/INDEX.gltf from them, which the
 * viewer and the renderer read. Linear in the scene (each distinct model read once, each
 * distinct primitive built once); the limits above hold here too (a document stored before
 * them fails with VT_ERR_LIMIT). No state is shared between calls: threads may compose at
 * once. */
typedef void (*vtd_scene_buffer_fn)(void *user, int index, const struct vt_primitive_mesh *mesh,
                                    const uint8_t *data, size_t n);
enum vt_status vtd_scene_compose(char **gltf, uint8_t **bin, size_t *bin_size,
                                 struct vtd_store *store, const cJSON *scene,
                                 vtd_scene_buffer_fn keep, void *user, struct vt_error *err);

/* Instance index's primitive, built into *out (caller owns: vt_primitive_destroy), for GET
 * /api/scenes/ID/primitive/INDEX.gltf|.bin (a batch of thousands of traces does not fit in a
 * URL's query). VT_ERR_INVALID, "instance N is not a primitive", when it is not one; *out
 * NULL on any failure. */
enum vt_status vtd_scene_primitive(struct vt_primitive_mesh **out, const cJSON *scene, int index,
                                   struct vt_error *err);

#endif
