/* Work that must not run on libmicrohttpd's polling threads (composing a scene, building a
 * primitive, a list page's JSON, reading and parsing a stored document): a few threads and a
 * bounded queue. The daemon suspends the request's connection, submits a task and returns;
 * the task runs here, then its done callback (on this pool's thread) resumes the connection,
 * whose handler answers on the polling thread from what the task left.
 *
 *     struct vtd_task *t = &rq->task;
 *     t->run = compose_scene; t->done = resume_request; t->user = rq;
 *     MHD_suspend_connection(c);
 *     if (!vtd_offload_submit(pool, t)) { MHD_resume_connection(c); ...503... }
 *
 * A task is the caller's storage and must stay valid until done has been called. */
#ifndef VITRINE_SERVER_OFFLOAD_H
#define VITRINE_SERVER_OFFLOAD_H

#include <stdbool.h>
#include <stddef.h>

struct vtd_task {
    void (*run)(struct vtd_task *t);  /* the work, on a pool thread */
    void (*done)(struct vtd_task *t); /* then this, on the same thread; stopped says why */
    void *user;
    bool stopped; /* the pool stopped before the task ran: run was not called */
    struct vtd_task *next;
};

struct vtd_offload;

/* threads at least 1; queue: tasks waiting at most (past it submit refuses). NULL when the
 * threads cannot be started (errno set). */
struct vtd_offload *vtd_offload_start(unsigned threads, unsigned queue);
/* false when the queue is full or the pool is stopping: the task is not taken. */
bool vtd_offload_submit(struct vtd_offload *pool, struct vtd_task *t);
/* Tasks waiting or running now (for the log and the tests' ceilings). */
size_t vtd_offload_pending(struct vtd_offload *pool);
/* Ends the pool: tasks waiting get done with stopped set, running ones finish; then joins.
 * Accepts NULL. */
void vtd_offload_destroy(struct vtd_offload *pool);

#endif
