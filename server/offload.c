/* The polling threads' helpers (offload.h): a mutex, a condition and a FIFO of tasks. */
#define _GNU_SOURCE
#include "offload.h"

#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <unistd.h>

struct vtd_offload {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    struct vtd_task *head, *tail;
    size_t waiting, running, queue;
    bool stopping;
    unsigned nthreads;
    pthread_t threads[];
};

static void *pool_main(void *arg)
{
    struct vtd_offload *p = arg;
    /* Below the polling threads: on a busy machine a compose waits, a GET / does not (Linux
     * gives each thread its own nice value). */
    setpriority(PRIO_PROCESS, (id_t)gettid(), 10);
    pthread_mutex_lock(&p->lock);
    for (;;) {
        while (!p->head && !p->stopping)
            pthread_cond_wait(&p->wake, &p->lock);
        struct vtd_task *t = p->head;
        if (!t)
            break; /* stopping with nothing left */
        p->head = t->next;
        if (!p->head)
            p->tail = NULL;
        p->waiting--;
        bool stopped = p->stopping;
        p->running++;
        pthread_mutex_unlock(&p->lock);
        t->next = NULL;
        t->stopped = stopped;
        if (!stopped)
            t->run(t);
        t->done(t);
        pthread_mutex_lock(&p->lock);
        p->running--;
    }
    pthread_mutex_unlock(&p->lock);
    return NULL;
}

struct vtd_offload *vtd_offload_start(unsigned threads, unsigned queue)
{
    if (threads < 1)
        threads = 1;
    struct vtd_offload *p = calloc(1, sizeof *p + threads * sizeof(pthread_t));
    if (!p)
        return NULL;
    pthread_mutex_init(&p->lock, NULL);
    pthread_cond_init(&p->wake, NULL);
    p->queue = queue;
    for (unsigned i = 0; i < threads; i++) {
        int e = pthread_create(&p->threads[i], NULL, pool_main, p);
        if (e) {
            p->nthreads = i;
            vtd_offload_destroy(p);
            errno = e;
            return NULL;
        }
        p->nthreads = i + 1;
    }
    return p;
}

bool vtd_offload_submit(struct vtd_offload *p, struct vtd_task *t)
{
    pthread_mutex_lock(&p->lock);
    bool ok = !p->stopping && p->waiting < p->queue;
    if (ok) {
        t->next = NULL;
        t->stopped = false;
        if (p->tail)
            p->tail->next = t;
        else
            p->head = t;
        p->tail = t;
        p->waiting++;
        pthread_cond_signal(&p->wake);
    }
    pthread_mutex_unlock(&p->lock);
    return ok;
}

size_t vtd_offload_pending(struct vtd_offload *p)
{
    pthread_mutex_lock(&p->lock);
    size_t n = p->waiting + p->running;
    pthread_mutex_unlock(&p->lock);
    return n;
}

void vtd_offload_destroy(struct vtd_offload *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->lock);
    p->stopping = true;
    pthread_cond_broadcast(&p->wake);
    pthread_mutex_unlock(&p->lock);
    for (unsigned i = 0; i < p->nthreads; i++)
        pthread_join(p->threads[i], NULL);
    pthread_cond_destroy(&p->wake);
    pthread_mutex_destroy(&p->lock);
    free(p);
}
