/* Conversion jobs: see jobs.h. */
#define _GNU_SOURCE
#include "jobs.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

struct vtd_jobs {
    struct vtd_jobs_config cfg;
    char *worker;
    pthread_mutex_t lock;
    pthread_cond_t wake;
    struct vtd_job *head, *tail;
    unsigned waiting, running;
    bool stopping;
    int cancel; /* eventfd: readable once stopping */
    pthread_t *threads;
    unsigned nthreads;
    char **env; /* the worker's environment: a few harmless variables, never the token */
};

char **vtd_child_env(const char *first, const char *const *keep, size_t nkeep)
{
    size_t n = 0;
    for (char **e = environ; *e; e++)
        n++;
    char **out = calloc(n + 2, sizeof *out);
    if (!out)
        return NULL;
    size_t k = 0;
    if (first)
        out[k++] = (char *)first;
    for (char **e = environ; *e; e++) {
        for (size_t i = 0; i < nkeep; i++) {
            if (strncmp(*e, keep[i], strlen(keep[i])) == 0) {
                out[k++] = *e;
                break;
            }
        }
    }
    return out;
}

int vtd_spawn(pid_t *pid, const char *path, const posix_spawn_file_actions_t *fa,
              char *const argv[], char *const env[])
{
    posix_spawnattr_t attr;
    int rc = posix_spawnattr_init(&attr);
    if (rc != 0)
        return rc;
    /* The child starts with default signal handling and nothing blocked (vitrined blocks
     * SIGTERM/SIGINT for sigwait). */
    sigset_t none, all;
    sigemptyset(&none);
    sigfillset(&all);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &all);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    rc = posix_spawn(pid, path, fa, &attr, argv, env);
    posix_spawnattr_destroy(&attr);
    return rc;
}

/* What the worker may see of vitrined's environment: locale, time zone and the sanitizers'
 * options. Not VITRINED_TOKEN or anything else: the worker reads hostile input. */
static char **worker_env(void)
{
    static const char *const keep[] = {
        "LANG=", "LC_", "TZ=", "ASAN_OPTIONS=", "UBSAN_OPTIONS=", "LSAN_OPTIONS="};
    return vtd_child_env("PATH=/usr/bin:/bin", keep, sizeof keep / sizeof keep[0]);
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

/* Runs vitrined-worker on the job's stage and waits for it, within the wall-clock limit. */
static void run_job(struct vtd_jobs *js, struct vtd_job *job)
{
    const struct vtd_jobs_config *c = &js->cfg;
    char cpu[24], mem[24], fsize[24], files[24], infl[24], threads[24];
    snprintf(cpu, sizeof cpu, "%u", c->cpu_seconds);
    snprintf(mem, sizeof mem, "%llu", (unsigned long long)c->memory);
    snprintf(fsize, sizeof fsize, "%llu", (unsigned long long)c->fsize);
    snprintf(files, sizeof files, "%u", c->max_files);
    snprintf(infl, sizeof infl, "%llu", (unsigned long long)c->max_inflated);
    snprintf(threads, sizeof threads, "%u", c->threads);
    char *argv[] = {js->worker,
                    (char *)job->stage,
                    "--cpu",
                    cpu,
                    "--memory",
                    mem,
                    "--fsize",
                    fsize,
                    "--max-files",
                    files,
                    "--max-inflated",
                    infl,
                    "--threads",
                    threads,
                    NULL};
    double t0 = now_s();
    pid_t pid;
    int rc = vtd_spawn(&pid, js->worker, NULL, argv, js->env);
    if (rc != 0) {
        job->outcome = VTD_JOB_SPAWN;
        job->detail = rc;
        job->seconds = now_s() - t0;
        return;
    }
    int pidfd = (int)syscall(SYS_pidfd_open, pid, 0);
    bool timed_out = false, stopped = false;
    int status = 0;
    for (;;) {
        pid_t w = waitpid(pid, &status, WNOHANG);
        if (w == pid)
            break;
        if (w < 0 && errno != EINTR) {
            status = 0;
            break;
        }
        double left = (double)c->timeout_seconds - (now_s() - t0);
        if (left <= 0 || stopped) {
            if (left <= 0)
                timed_out = true;
            kill(pid, SIGKILL);
            while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
            }
            break;
        }
        struct pollfd p[2] = {{pidfd, POLLIN, 0}, {js->cancel, POLLIN, 0}};
        int ms = left > 1 ? 1000 : (int)(left * 1000) + 1;
        if (pidfd < 0)
            ms = 10; /* no pidfd (old kernel): poll the child */
        int n = poll(pidfd >= 0 ? p : p + 1, pidfd >= 0 ? 2 : 1, ms);
        if (n > 0 && (p[1].revents & POLLIN))
            stopped = true;
    }
    if (pidfd >= 0)
        close(pidfd);
    job->seconds = now_s() - t0;
    if (stopped) {
        job->outcome = VTD_JOB_STOPPED;
    } else if (timed_out) {
        job->outcome = VTD_JOB_TIMEOUT;
    } else if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
        job->outcome = VTD_JOB_CONVERTED;
    } else if (WIFEXITED(status) && WEXITSTATUS(status) == 1) {
        job->outcome = VTD_JOB_REFUSED; /* the caller checks that error.json exists */
    } else if (WIFSIGNALED(status) &&
               (WTERMSIG(status) == SIGXCPU ||
                (WTERMSIG(status) == SIGKILL && job->seconds >= c->cpu_seconds * 0.9))) {
        job->outcome = VTD_JOB_CPU;
        job->detail = WTERMSIG(status);
    } else {
        job->outcome = VTD_JOB_CRASHED;
        job->detail = WIFSIGNALED(status) ? WTERMSIG(status) : -WEXITSTATUS(status);
    }
}

static void *worker_main(void *arg)
{
    struct vtd_jobs *js = arg;
    pthread_mutex_lock(&js->lock);
    for (;;) {
        while (!js->head && !js->stopping)
            pthread_cond_wait(&js->wake, &js->lock);
        struct vtd_job *job = js->head;
        if (!job)
            break; /* stopping and nothing queued */
        js->head = job->next;
        if (!js->head)
            js->tail = NULL;
        js->waiting--;
        js->running++;
        bool stopping = js->stopping;
        pthread_mutex_unlock(&js->lock);
        if (stopping)
            job->outcome = VTD_JOB_STOPPED;
        else
            run_job(js, job);
        /* The conversion is over: its slot is free before the answer goes out, so a client
         * that uploads again at once is not told the server is busy. */
        pthread_mutex_lock(&js->lock);
        js->running--;
        pthread_mutex_unlock(&js->lock);
        job->done(job);
        pthread_mutex_lock(&js->lock);
    }
    pthread_mutex_unlock(&js->lock);
    return NULL;
}

struct vtd_jobs *vtd_jobs_start(const struct vtd_jobs_config *cfg)
{
    struct vtd_jobs *js = calloc(1, sizeof *js);
    if (!js)
        return NULL;
    js->cfg = *cfg;
    js->worker = strdup(cfg->worker);
    js->cancel = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    js->threads = calloc(cfg->workers, sizeof *js->threads);
    js->env = worker_env();
    pthread_mutex_init(&js->lock, NULL);
    pthread_cond_init(&js->wake, NULL);
    if (!js->worker || js->cancel < 0 || !js->threads || !js->env) {
        vtd_jobs_destroy(js);
        return NULL;
    }
    for (unsigned i = 0; i < cfg->workers; i++) {
        if (pthread_create(&js->threads[i], NULL, worker_main, js) != 0) {
            vtd_jobs_destroy(js);
            return NULL;
        }
        js->nthreads++;
    }
    return js;
}

/* With the lock held: a job would be refused (every worker busy and the queue full). */
static bool full_locked(const struct vtd_jobs *js)
{
    return js->stopping || js->running + js->waiting >= js->nthreads + js->cfg.queue;
}

bool vtd_jobs_full(struct vtd_jobs *js)
{
    pthread_mutex_lock(&js->lock);
    bool full = full_locked(js);
    pthread_mutex_unlock(&js->lock);
    return full;
}

bool vtd_jobs_submit(struct vtd_jobs *js, struct vtd_job *job)
{
    pthread_mutex_lock(&js->lock);
    bool ok = !full_locked(js);
    if (ok) {
        job->next = NULL;
        if (js->tail)
            js->tail->next = job;
        else
            js->head = job;
        js->tail = job;
        js->waiting++;
        pthread_cond_signal(&js->wake);
    }
    pthread_mutex_unlock(&js->lock);
    return ok;
}

void vtd_jobs_run_now(struct vtd_jobs *js, struct vtd_job *job)
{
    run_job(js, job);
    job->done(job);
}

int vtd_jobs_probe(const char *worker, const char *dir, const char *file)
{
    char *argv[] = {(char *)worker, (char *)dir, "--probe", (char *)file, NULL};
    char **env = worker_env();
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    pid_t pid;
    int rc = env ? posix_spawn(&pid, worker, &fa, NULL, argv, env) : ENOMEM;
    posix_spawn_file_actions_destroy(&fa);
    free(env);
    if (rc != 0)
        return -1;
    int status;
    while (waitpid(pid, &status, 0) < 0) {
        if (errno != EINTR)
            return -1;
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

void vtd_jobs_destroy(struct vtd_jobs *js)
{
    if (!js)
        return;
    pthread_mutex_lock(&js->lock);
    js->stopping = true;
    pthread_cond_broadcast(&js->wake);
    pthread_mutex_unlock(&js->lock);
    if (js->cancel >= 0) {
        uint64_t one = 1;
        if (write(js->cancel, &one, sizeof one) < 0)
            perror("vitrined: eventfd");
    }
    for (unsigned i = 0; i < js->nthreads; i++)
        pthread_join(js->threads[i], NULL);
    pthread_mutex_destroy(&js->lock);
    pthread_cond_destroy(&js->wake);
    if (js->cancel >= 0)
        close(js->cancel);
    free(js->threads);
    free(js->worker);
    free(js->env);
    free(js);
}
