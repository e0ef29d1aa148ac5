/* Thumbnail jobs: long-lived renderer processes (vitrined-render), each driven by a thread of
 * its own, and one queue in front of them (requests first, then the default thumbnails made
 * after uploads). A job that crashes or outlasts the timeout fails (and its renderer is killed
 * and started again); vitrined keeps serving. Identical jobs in flight are rendered once.
 * Renderers decode the store's images, so they are confined: they see a few harmless
 * environment variables (never the token), read the store and write only a directory of their
 * own; this side moves each finished PNG to its place (see vtd_thumbs_config.data). */
#ifndef VITRINE_SERVER_THUMBS_H
#define VITRINE_SERVER_THUMBS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

enum vtd_thumb_outcome {
    VTD_THUMB_DONE,        /* the PNG is in place */
    VTD_THUMB_FAILED,      /* the renderer cannot draw this model: message says why */
    VTD_THUMB_CRASHED,     /* the renderer died on it */
    VTD_THUMB_TIMEOUT,     /* it took longer than the timeout */
    VTD_THUMB_UNAVAILABLE, /* no renderer could be started: message says why */
    VTD_THUMB_STOPPED,     /* the server is stopping */
};

struct vtd_thumb_job {
    char gltf[4096], out[4096]; /* paths for the renderer */
    char root[4096];            /* "", or a scene's: its URIs may go up the tree within it */
    int width, height;
    double yaw, pitch;
    char background[7];  /* RRGGBB */
    bool background_job; /* made after an upload: after every request, nobody waits */
    /* Filled in before done(): */
    enum vtd_thumb_outcome outcome;
    int signal;
    char message[512];
    double ms;                          /* the whole job, as vitrined saw it */
    double load_ms, draw_ms, encode_ms; /* the renderer's account (0: the model was loaded) */
    /* Called once, on a renderer's thread (or the caller's when it never ran). */
    void (*done)(struct vtd_thumb_job *job);
    void *user;
    struct vtd_thumb_job *next, *followers; /* owned by the queue */
};

struct vtd_thumbs_config {
    const char *renderer; /* path of vitrined-render */
    /* The data directory. Each renderer then reads only DATA/models and DATA/scenes and writes
     * only into DATA/cache/render-N/ (Landlock, where the kernel has it); finished PNGs are
     * moved from there to the job's out. NULL: renderers are not confined, and write to out. */
    const char *data;
    unsigned renderers, queue, timeout_seconds;
    uint64_t memory, cache_bytes;
    /* Called once, on a renderer's thread, when the first renderer is ready (the fingerprint
     * is known from then on); may submit jobs. NULL: none. */
    void (*on_ready)(void *user);
    void *user;
    /* Where to store the new object before any renderer thread starts (on_ready may read it
     * there); set back to NULL when the start fails. NULL: nowhere. */
    struct vtd_thumbs **publish;
};

struct vtd_thumbs;

/* Starts the renderers and waits (10 seconds at most) until the first says it is ready.
 * Returns NULL (errno set) when threads cannot be made; a renderer that cannot start is not an
 * error here: vtd_thumbs_unavailable() says why. */
struct vtd_thumbs *vtd_thumbs_start(const struct vtd_thumbs_config *cfg);
/* The renderer's fingerprint (16 hex digits, "" before any started) and what it runs on. */
void vtd_thumbs_identity(struct vtd_thumbs *t, char fingerprint[17], char *description,
                         size_t size);
/* Why no renderer runs (copied into buf), or false when one does or may. */
bool vtd_thumbs_unavailable(struct vtd_thumbs *t, char *buf, size_t size);
/* Queues a job; false when the queue is full or the server is stopping (done() not called). */
bool vtd_thumbs_submit(struct vtd_thumbs *t, struct vtd_thumb_job *job);
/* Fails queued jobs (VTD_THUMB_STOPPED), kills the renderers, joins the threads. Afterwards
 * submit refuses and the identity calls still answer; free it once nothing can call (after
 * the HTTP daemon has stopped). Both accept NULL. */
void vtd_thumbs_stop(struct vtd_thumbs *t);
void vtd_thumbs_destroy(struct vtd_thumbs *t);

#endif
