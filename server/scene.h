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

/* Writes a message into msg (for the checks' "where: what") and returns false. */
bool vtd_say(char *msg, size_t size, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

/* True when object o has no member but those in allowed (NULL-terminated); else msg says
 * "WHERE.NAME: unknown field" for the first other one. */
bool vtd_json_known_fields(const cJSON *o, const char *const *allowed, const char *where,
                           char *msg, size_t size);

/* Parses and checks a scene document: every field known, every value of its type and range,
 * every model stored, every primitive buildable, the limits above kept. Returns the document
 * (the caller's, with nothing added), or NULL with msg saying where and what
 * ("instances[3].scale: ...", "instances: more than 100000 instances") and *verdict (may be
 * NULL) which kind of refusal it is. Linear in the document: each distinct model is looked up
 * once, each distinct primitive built once. */
cJSON *vtd_scene_check_ex(const char *text, size_t n, struct vtd_store *store,
                          enum vtd_scene_verdict *verdict, char *msg, size_t size);
/* vtd_scene_check_ex without the verdict. */
cJSON *vtd_scene_check(const char *text, size_t n, struct vtd_store *store, char *msg,
                       size_t size);

/* True for a texture override's URL: a path on this server ("/api/models/ID/textures/a.png"):
 * '/' first and neither '/' nor a backslash right after it; no backslash, space or control byte
 * anywhere; at most 1000 bytes. (Browsers drop tabs and newlines from a URL and read a backslash
 * as '/': "/" then a backslash, or "/", a tab, "/", would be protocol-relative.) */
bool vtd_scene_texture_url_ok(const char *url);

/* Composes a checked scene into glTF (a stored document need not be checked again: a model
 * deleted since is reported here, "instances[N].model: no stored model ..."): *gltf (JSON, NUL-terminated) and *bin (instances.bin:
 * the EXT_mesh_gpu_instancing transforms), both for the caller to free. URIs are relative to
 * /api/scenes/ID/scene.gltf: the models' buffers and images at ../../models/ID/..., the
 * primitives' at primitive/INDEX.bin (the first instance of each), the transforms at
 * instances.bin. */
/* keep (may be NULL) is handed each primitive's mesh and buffer as they are made, by its
 * instance index (what primitive/INDEX.bin holds): the daemon writes primitive/INDEX.bin and
 * its own manifest primitive/INDEX.gltf from them, which the viewer and the renderer read.
 * Linear in the scene (each distinct model read once, each distinct primitive built once);
 * the limits above hold here too (a document stored before them fails with msg). No state is
 * shared between calls: threads may compose at once. */
typedef void (*vtd_scene_buffer_fn)(void *user, int index, const struct vt_primitive_mesh *mesh,
                                    const uint8_t *data, size_t n);
bool vtd_scene_compose(struct vtd_store *store, const cJSON *scene, char **gltf, uint8_t **bin,
                       size_t *bin_size, vtd_scene_buffer_fn keep, void *user, char *msg,
                       size_t size);

/* Instance index's primitive, built (for GET /api/scenes/ID/primitive/INDEX.gltf|.bin: a
 * batch of thousands of traces does not fit in a URL's query). NULL with msg when it is not
 * one. */
struct vt_primitive_mesh *vtd_scene_primitive(const cJSON *scene, int index, char *msg,
                                              size_t size);

#endif
