/* Conversion jobs: a bounded queue and a fixed number of worker threads, each running one
 * conversion at a time in a child process (vitrined-worker) with CPU, memory and file-size
 * limits and a wall-clock timeout. Nothing here runs on libmicrohttpd's polling thread. */
#ifndef VITRINE_SERVER_JOBS_H
#define VITRINE_SERVER_JOBS_H

#include <spawn.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

enum vtd_job_outcome {
    VTD_JOB_CONVERTED, /* the worker exited 0: STAGE/meta.json is written */
    VTD_JOB_REFUSED,   /* the worker exited 1: STAGE/error.json says why */
    VTD_JOB_CPU,       /* killed at its CPU-time limit */
    VTD_JOB_TIMEOUT,   /* killed at the wall-clock limit */
    VTD_JOB_CRASHED,   /* died of a signal, or exited without saying why */
    VTD_JOB_STOPPED,   /* the server is stopping */
    VTD_JOB_SPAWN,     /* the worker could not be started */
};

struct vtd_job {
    const char *stage; /* the staged upload's directory */
    unsigned long req; /* request id, for the log */
    /* Filled in before done() is called: */
    enum vtd_job_outcome outcome;
    int detail;     /* signal number or exit status */
    double seconds; /* wall-clock time of the conversion */
    /* Called once, on a worker thread, when the job is over (also when it never ran). */
    void (*done)(struct vtd_job *job);
    void *user;
    struct vtd_job *next; /* queue link, owned by the queue */
};

struct vtd_jobs_config {
    const char *worker; /* path of vitrined-worker */
    unsigned workers, queue, threads, cpu_seconds, timeout_seconds, max_files;
    uint64_t memory, max_inflated, fsize;
};

struct vtd_jobs;

/* Starts the worker threads. Returns NULL (errno set) on failure. */
struct vtd_jobs *vtd_jobs_start(const struct vtd_jobs_config *cfg);
/* Queues a job; false when the queue is full or the server is stopping (done() is not called). */
bool vtd_jobs_submit(struct vtd_jobs *jobs, struct vtd_job *job);
/* True when a new job would be refused now (for answering 503 before reading a body). */
bool vtd_jobs_full(struct vtd_jobs *jobs);

/* An environment for a child process: first (may be NULL), then those of vitrined's own
 * variables that begin with one of keep's prefixes ("LANG=", "LC_"), nothing else (never the
 * token). The strings are environ's; the caller frees the array alone. */
char **vtd_child_env(const char *first, const char *const *keep, size_t nkeep);
/* posix_spawn(pid, path, fa, argv, env) for a child that starts with every signal's default
 * disposition and none blocked (vitrined blocks SIGTERM and SIGINT for sigwait); fa may be NULL.
 * Returns 0 or posix_spawn's error number. */
int vtd_spawn(pid_t *pid, const char *path, const posix_spawn_file_actions_t *fa,
              char *const argv[], char *const env[]);
/* Runs one job on the calling thread (start-up seeding). */
void vtd_jobs_run_now(struct vtd_jobs *jobs, struct vtd_job *job);
/* Runs `worker dir --probe file`: 0 when the worker confines itself (Landlock) so that it cannot
 * read file, 3 when the kernel has no Landlock, another value when the probe failed. */
int vtd_jobs_probe(const char *worker, const char *dir, const char *file);
/* Kills running conversions, fails queued ones (VTD_JOB_STOPPED), joins the threads, frees. */
void vtd_jobs_destroy(struct vtd_jobs *jobs);

#endif
