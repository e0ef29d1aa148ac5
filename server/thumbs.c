/* Thumbnail jobs (thumbs.h): a thread per renderer process, one queue for all. */
#define _GNU_SOURCE
#include "thumbs.h"
#include "jobs.h"

#include "store.h" /* vtd_write_all */

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

/* EGL start and shader compile: well under a second, slower under ASan. */
#define READY_SECONDS 60
#define RETRY_SECONDS 5  /* after a renderer could not start */
#define START_WAIT    10 /* vtd_thumbs_start waits this long for a first renderer */

struct renderer {
    struct vtd_thumbs *t;
    unsigned index;
    pthread_t thread;
    pid_t pid; /* 0: none running */
    int to, from;
    int pidfd; /* readable once the renderer has exited (-1 where the kernel has no pidfd) */
    char buf[2048];
    size_t have;
    struct vtd_thumb_job *job; /* running now (for merging identical jobs) */
    double failed_at;          /* when it last could not start */
    char dir[PATH_MAX];        /* "" or DATA/cache/render-N: the one place it may write */
};

struct vtd_thumbs {
    struct vtd_thumbs_config cfg;
    char *path;
    pthread_mutex_t lock;
    pthread_cond_t wake, ready;
    struct vtd_thumb_job *head, *tail, *bg_head, *bg_tail;
    unsigned waiting, bg_waiting;
    bool stopping, answered; /* answered: a renderer said ready or fatal */
    int cancel[2];           /* written at stop: wakes threads blocked reading a renderer */
    char fingerprint[17], description[256], unavailable[512];
    char reads[2][PATH_MAX]; /* DATA/models, DATA/scenes: what renderers may read */
    bool told;               /* the renderers' confinement was logged */
    char **env;              /* the renderers' environment */
    struct renderer *r;
    unsigned n;
};

/* What a renderer may see of vitrined's environment: what EGL, Mesa and the GPU drivers read,
 * locale, time zone and the sanitizers' options. Not VITRINED_TOKEN or any other setting. */
static char **renderer_env(void)
{
    static const char *const keep[] = {"PATH=",
                                       "LANG=",
                                       "LC_",
                                       "TZ=",
                                       "HOME=",
                                       "XDG_CACHE_HOME=",
                                       "LD_LIBRARY_PATH=",
                                       "MESA_",
                                       "LIBGL_",
                                       "GALLIUM_",
                                       "LP_",
                                       "EGL_",
                                       "__EGL_",
                                       "__GLX_",
                                       "__GL_",
                                       "__NV_",
                                       "DRI_PRIME=",
                                       "ASAN_OPTIONS=",
                                       "UBSAN_OPTIONS=",
                                       "LSAN_OPTIONS=",
                                       "ASAN_SYMBOLIZER_PATH="};
    return vtd_child_env(NULL, keep, sizeof keep / sizeof keep[0]);
}

/* DATA/cache/render-N, made (0700) and emptied: what a renderer that died left is gone. */
static bool clean_dir(const char *dir)
{
    if (mkdir(dir, 0700) != 0 && errno != EEXIST)
        return false;
    int fd = open(dir, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
    if (!d) {
        if (fd >= 0)
            close(fd);
        return false;
    }
    struct dirent *e;
    while ((e = readdir(d)))
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
            unlinkat(fd, e->d_name, 0); /* it can make nothing but files */
    closedir(d);
    return true;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

/* ---- The renderer process ------------------------------------------------------------------ */

static void reap(struct renderer *r, bool kill_it, int *status)
{
    int st = 0;
    /* The pipes first: a renderer left alive (kill_it false) sees its stdin end and exits. */
    if (r->to >= 0)
        close(r->to);
    if (r->from >= 0)
        close(r->from);
    if (r->pid > 0) {
        if (kill_it)
            kill(r->pid, SIGKILL);
        while (waitpid(r->pid, &st, 0) < 0 && errno == EINTR) {
        }
    }
    if (r->pidfd >= 0)
        close(r->pidfd);
    r->to = r->from = r->pidfd = -1;
    r->pid = 0;
    r->have = 0;
    if (status)
        *status = st;
}

/* One line from the renderer into line (NUL-terminated, no newline) before deadline: 1 read,
 * 0 the renderer closed its end (died), -1 timed out, -2 the server is stopping. */
static int read_line(struct renderer *r, char *line, size_t size, double deadline)
{
    for (;;) {
        char *nl = memchr(r->buf, '\n', r->have);
        if (nl) {
            size_t n = (size_t)(nl - r->buf);
            snprintf(line, size, "%.*s", (int)n, r->buf);
            memmove(r->buf, nl + 1, r->have - n - 1);
            r->have -= n + 1;
            return 1;
        }
        if (r->have == sizeof r->buf)
            r->have = 0; /* a line longer than any the renderer writes: drop it */
        double left = deadline - now_s();
        if (left <= 0)
            return -1;
        /* The process's exit as well as its pipe's: a child it left behind (a symboliser
         * under ASan, say) may keep the pipe open after it died. */
        struct pollfd p[3] = {
            {r->from, POLLIN, 0}, {r->t->cancel[0], POLLIN, 0}, {r->pidfd, POLLIN, 0}};
        int ms = left > 1 ? 1000 : (int)(left * 1000) + 1;
        int k = poll(p, r->pidfd >= 0 ? 3 : 2, ms);
        if (k < 0 && errno != EINTR)
            return 0;
        if (k > 0 && (p[1].revents & POLLIN))
            return -2;
        if (k > 0 && (p[2].revents & POLLIN) && !(p[0].revents & POLLIN))
            return 0; /* exited, nothing more to read */
        if (k > 0 && (p[0].revents & (POLLIN | POLLHUP | POLLERR))) {
            ssize_t got = read(r->from, r->buf + r->have, sizeof r->buf - r->have);
            if (got < 0 && errno == EINTR)
                continue;
            if (got <= 0)
                return 0;
            r->have += (size_t)got;
        }
    }
}

static void set_unavailable(struct vtd_thumbs *t, const char *msg)
{
    pthread_mutex_lock(&t->lock);
    snprintf(t->unavailable, sizeof t->unavailable, "%s", msg);
    t->answered = true;
    pthread_cond_broadcast(&t->ready);
    pthread_mutex_unlock(&t->lock);
}

static const char *signal_name(int sig)
{
    const char *s = sigabbrev_np(sig);
    return s ? s : "?";
}

/* Starts a renderer and waits for its ready line. false: msg says why. */
static bool spawn(struct renderer *r, char *msg, size_t size)
{
    struct vtd_thumbs *t = r->t;
    int in[2], out[2];
    if (pipe2(in, O_CLOEXEC) != 0)
        return snprintf(msg, size, "pipe: %s", strerror(errno)), false;
    if (pipe2(out, O_CLOEXEC) != 0) {
        close(in[0]);
        close(in[1]);
        return snprintf(msg, size, "pipe: %s", strerror(errno)), false;
    }
    char mem[24], cache[24];
    snprintf(mem, sizeof mem, "%llu", (unsigned long long)t->cfg.memory);
    snprintf(cache, sizeof cache, "%llu", (unsigned long long)t->cfg.cache_bytes);
    char *argv[] = {t->path,     "--memory", mem,         "--cache-bytes", cache,  "--read",
                    t->reads[0], "--read",   t->reads[1], "--write",       r->dir, NULL};
    if (!r->dir[0]) {
        argv[5] = NULL; /* not confined: no data directory */
    } else if (!clean_dir(r->dir)) {
        snprintf(msg, size, "cannot make %.300s: %s", r->dir, strerror(errno));
        close(in[0]);
        close(in[1]);
        close(out[0]);
        close(out[1]);
        return false;
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    pid_t pid;
    int rc = vtd_spawn(&pid, t->path, &fa, argv, t->env);
    posix_spawn_file_actions_destroy(&fa);
    close(in[0]);
    close(out[1]);
    if (rc != 0) {
        close(in[1]);
        close(out[0]);
        return snprintf(msg, size, "cannot start %s: %s", t->path, strerror(rc)), false;
    }
    r->pid = pid;
    r->to = in[1];
    r->from = out[0];
    r->pidfd = (int)syscall(SYS_pidfd_open, pid, 0);
    r->have = 0;
    char line[1024];
    int got = read_line(r, line, sizeof line, now_s() + READY_SECONDS);
    if (got == 1 && !strncmp(line, "ready\t", 6) && strlen(line) > 23 && line[22] == '\t') {
        /* ready, fingerprint, description, confinement ("landlock N" or "none: why") */
        char *conf = strchr(line + 23, '\t');
        if (conf)
            *conf++ = 0;
        pthread_mutex_lock(&t->lock);
        bool first = !t->fingerprint[0], tell = !t->told;
        t->told = true;
        memcpy(t->fingerprint, line + 6, 16);
        t->fingerprint[16] = 0;
        snprintf(t->description, sizeof t->description, "%.250s", line + 23);
        t->unavailable[0] = 0;
        t->answered = true;
        pthread_cond_broadcast(&t->ready);
        pthread_mutex_unlock(&t->lock);
        if (tell && conf && !strncmp(conf, "landlock ", 9))
            fprintf(stderr,
                    "vitrined: thumbnail renderers are confined by Landlock: they read the store's "
                    "models/ and scenes/ and write only in cache/render-N/\n");
        else if (tell)
            fprintf(stderr,
                    "vitrined: warning: thumbnail renderers are not confined (%s): they are held "
                    "by their resource limits only\n",
                    conf && !strncmp(conf, "none: ", 6) ? conf + 6 : "an older renderer");
        if (first && t->cfg.on_ready)
            t->cfg.on_ready(t->cfg.user);
        return true;
    }
    int status;
    reap(r, true, &status);
    if (got == 1 && !strncmp(line, "fatal\t", 6))
        snprintf(msg, size, "the renderer cannot start: %.400s", line + 6);
    else if (got == -1)
        snprintf(msg, size, "the renderer did not start in %d seconds", READY_SECONDS);
    else if (got == -2)
        snprintf(msg, size, "the server is stopping");
    else if (WIFSIGNALED(status))
        snprintf(msg, size, "the renderer died starting (signal %s)",
                 signal_name(WTERMSIG(status)));
    else
        snprintf(msg, size, "the renderer exited starting (status %d)", WEXITSTATUS(status));
    return false;
}

/* Runs one job on r's renderer, starting one where none runs. */
static void run(struct renderer *r, struct vtd_thumb_job *job)
{
    struct vtd_thumbs *t = r->t;
    double t0 = now_s();
    char line[13000], out[PATH_MAX + 16];
    /* A confined renderer writes into its own directory; the PNG is moved to job->out below. */
    if (r->dir[0])
        snprintf(out, sizeof out, "%s/job.png", r->dir);
    else
        snprintf(out, sizeof out, "%s", job->out);
    int n = snprintf(line, sizeof line, "render\t%s\t%s\t%d\t%d\t%.2f\t%.2f\t%s%s%s\n", job->gltf,
                     out, job->width, job->height, job->yaw, job->pitch, job->background,
                     job->root[0] ? "\t" : "", job->root);
    if (n <= 0 || (size_t)n >= sizeof line || strpbrk(job->gltf, "\t\n") ||
        strpbrk(job->out, "\t\n") || strpbrk(job->root, "\t\n")) {
        job->outcome = VTD_THUMB_FAILED;
        snprintf(job->message, sizeof job->message, "the model's path cannot be sent");
        return;
    }
    for (int attempt = 0;; attempt++) {
        if (!r->pid) {
            if (r->failed_at && now_s() - r->failed_at < RETRY_SECONDS) {
                job->outcome = VTD_THUMB_UNAVAILABLE;
                pthread_mutex_lock(&t->lock);
                snprintf(job->message, sizeof job->message, "%s", t->unavailable);
                pthread_mutex_unlock(&t->lock);
                return;
            }
            char msg[512];
            if (!spawn(r, msg, sizeof msg)) {
                r->failed_at = now_s();
                set_unavailable(t, msg);
                fprintf(stderr, "vitrined: thumbnails: %s\n", msg);
                job->outcome = VTD_THUMB_UNAVAILABLE;
                snprintf(job->message, sizeof job->message, "%s", msg);
                return;
            }
            r->failed_at = 0;
        }
        /* A renderer that died while idle has closed its stdout (or dies as we write): start
         * another, once. */
        struct pollfd hup[2] = {{r->from, POLLIN, 0}, {r->pidfd, POLLIN, 0}};
        bool dead = poll(hup, r->pidfd >= 0 ? 2 : 1, 0) > 0 &&
                    ((hup[0].revents & (POLLHUP | POLLERR)) || (hup[1].revents & POLLIN));
        if (!dead && vtd_write_all(r->to, line, (size_t)n))
            break;
        reap(r, true, NULL);
        if (attempt) {
            job->outcome = VTD_THUMB_CRASHED;
            snprintf(job->message, sizeof job->message, "the renderer stopped taking jobs");
            return;
        }
    }
    /* The timeout runs from the job's start in the renderer, not from a renderer's start. */
    double sent = now_s();
    char answer[1200];
    int got = read_line(r, answer, sizeof answer, sent + t->cfg.timeout_seconds);
    job->ms = (now_s() - t0) * 1e3;
    if (got == 1 && !strncmp(answer, "ok\t", 3)) {
        job->outcome = VTD_THUMB_DONE;
        size_t bytes;
        if (sscanf(answer + 3, "%zu\t%lf\t%lf\t%lf", &bytes, &job->load_ms, &job->draw_ms,
                   &job->encode_ms) != 4)
            job->load_ms = job->draw_ms = job->encode_ms = 0;
        /* The renderer made out (it can make nothing but regular files there); it takes its
         * place here, where the renderer cannot write. */
        struct stat st;
        const char *why = NULL;
        if (!r->dir[0])
            return;
        if (lstat(out, &st) != 0)
            why = strerror(errno);
        else if (!S_ISREG(st.st_mode))
            why = "not a regular file";
        else if (rename(out, job->out) != 0)
            why = strerror(errno);
        if (why) {
            job->outcome = VTD_THUMB_FAILED;
            snprintf(job->message, sizeof job->message,
                     "cannot move the renderer's PNG to %.400s: %s", job->out, why);
            unlink(out);
        }
        return;
    }
    if (got == 1 && !strncmp(answer, "error\t", 6)) {
        const char *m = strchr(answer + 6, '\t');
        job->outcome = VTD_THUMB_FAILED;
        snprintf(job->message, sizeof job->message, "%.500s", m ? m + 1 : answer + 6);
        return;
    }
    int status = 0;
    if (got == -2) {
        reap(r, true, NULL);
        job->outcome = VTD_THUMB_STOPPED;
        snprintf(job->message, sizeof job->message, "the server is stopping");
        return;
    }
    reap(r, true, &status); /* killing one that already died changes nothing */
    if (got == -1) {
        job->outcome = VTD_THUMB_TIMEOUT;
        snprintf(job->message, sizeof job->message,
                 "the thumbnail took longer than %u seconds (thumbnail-timeout); the renderer was "
                 "stopped and starts again",
                 t->cfg.timeout_seconds);
    } else {
        job->outcome = VTD_THUMB_CRASHED;
        job->signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
        if (job->signal)
            snprintf(job->message, sizeof job->message,
                     "the renderer died drawing this thumbnail (signal %s); it starts again",
                     signal_name(job->signal));
        else if (got == 1)
            snprintf(job->message, sizeof job->message,
                     "the renderer answered nonsense; it was stopped and starts again");
        else
            snprintf(job->message, sizeof job->message,
                     "the renderer quit drawing this thumbnail (exit status %d); it starts again",
                     WIFEXITED(status) ? WEXITSTATUS(status) : -1);
    }
}

/* ---- The queue ------------------------------------------------------------------------------ */

static void finish(struct vtd_thumb_job *job)
{
    struct vtd_thumb_job *f = job->followers;
    job->followers = NULL;
    while (f) {
        struct vtd_thumb_job *next = f->next;
        f->outcome = job->outcome;
        f->signal = job->signal;
        f->ms = job->ms;
        f->load_ms = job->load_ms;
        f->draw_ms = job->draw_ms;
        f->encode_ms = job->encode_ms;
        memcpy(f->message, job->message, sizeof f->message);
        f->next = f->followers = NULL;
        f->done(f);
        f = next;
    }
    job->done(job);
}

static void *renderer_main(void *arg)
{
    struct renderer *r = arg;
    struct vtd_thumbs *t = r->t;
    char msg[512];
    /* Warm from the start: the first request finds a context and compiled shaders. */
    if (!spawn(r, msg, sizeof msg)) {
        r->failed_at = now_s();
        set_unavailable(t, msg);
        fprintf(stderr, "vitrined: thumbnails: %s\n", msg);
    }
    pthread_mutex_lock(&t->lock);
    for (;;) {
        while (!t->head && !t->bg_head && !t->stopping) {
            if (r->pid) {
                /* Idle: look at the renderer every second, and start another at once if it
                 * died (the OOM killer, a signal), so the next request finds one warm. */
                struct timespec tick;
                clock_gettime(CLOCK_REALTIME, &tick);
                tick.tv_sec += 1;
                if (pthread_cond_timedwait(&t->wake, &t->lock, &tick) == 0 || t->head ||
                    t->bg_head || t->stopping)
                    continue;
                struct pollfd exited = {r->pidfd, POLLIN, 0};
                if (r->pidfd < 0 || poll(&exited, 1, 0) != 1)
                    continue;
                pthread_mutex_unlock(&t->lock);
                int status;
                reap(r, true, &status);
                fprintf(stderr,
                        "vitrined: thumbnails: the idle renderer died (%s %d); starting "
                        "another\n",
                        WIFSIGNALED(status) ? "signal" : "exit status",
                        WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status));
                if (spawn(r, msg, sizeof msg)) {
                    r->failed_at = 0;
                } else {
                    r->failed_at = now_s();
                    set_unavailable(t, msg);
                }
                pthread_mutex_lock(&t->lock);
                continue;
            }
            /* No renderer (it could not start): try again every RETRY_SECONDS, so that
             * thumbnails come back by themselves once whatever stopped it is fixed. */
            struct timespec until;
            clock_gettime(CLOCK_REALTIME, &until);
            until.tv_sec += RETRY_SECONDS;
            if (pthread_cond_timedwait(&t->wake, &t->lock, &until) == 0 || t->stopping || t->head ||
                t->bg_head)
                continue;
            pthread_mutex_unlock(&t->lock);
            if (spawn(r, msg, sizeof msg))
                r->failed_at = 0;
            else
                r->failed_at = now_s();
            pthread_mutex_lock(&t->lock);
        }
        struct vtd_thumb_job *job = t->head ? t->head : t->bg_head;
        if (!job)
            break;
        if (job == t->head) {
            if (!(t->head = job->next))
                t->tail = NULL;
            t->waiting--;
        } else {
            if (!(t->bg_head = job->next))
                t->bg_tail = NULL;
            t->bg_waiting--;
        }
        job->next = NULL;
        bool stopping = t->stopping;
        r->job = job;
        pthread_mutex_unlock(&t->lock);
        if (stopping) {
            job->outcome = VTD_THUMB_STOPPED;
            snprintf(job->message, sizeof job->message, "the server is stopping");
        } else {
            run(r, job);
        }
        pthread_mutex_lock(&t->lock);
        r->job = NULL; /* no follower joins it after this */
        pthread_mutex_unlock(&t->lock);
        finish(job);
        /* Warm again after a crash or a timeout, before the next request comes. */
        if (!r->pid && !stopping && !r->failed_at && !spawn(r, msg, sizeof msg)) {
            r->failed_at = now_s();
            set_unavailable(t, msg);
        }
        pthread_mutex_lock(&t->lock);
    }
    pthread_mutex_unlock(&t->lock);
    reap(r, true, NULL);
    return NULL;
}

struct vtd_thumbs *vtd_thumbs_start(const struct vtd_thumbs_config *cfg)
{
    struct vtd_thumbs *t = calloc(1, sizeof *t);
    if (!t)
        return NULL;
    t->cfg = *cfg;
    t->n = cfg->renderers ? cfg->renderers : 1;
    t->path = strdup(cfg->renderer);
    t->r = calloc(t->n, sizeof *t->r);
    t->env = renderer_env();
    if (!t->path || !t->r || !t->env || pipe2(t->cancel, O_CLOEXEC) != 0) {
        free(t->path);
        free(t->r);
        free(t->env);
        free(t);
        return NULL;
    }
    if (cfg->data) {
        char cache[PATH_MAX];
        snprintf(cache, sizeof cache, "%s/cache", cfg->data);
        if (mkdir(cache, 0750) != 0 && errno != EEXIST)
            fprintf(stderr, "vitrined: thumbnails: cannot make %s: %s\n", cache, strerror(errno));
        snprintf(t->reads[0], sizeof t->reads[0], "%s/models", cfg->data);
        snprintf(t->reads[1], sizeof t->reads[1], "%s/scenes", cfg->data);
    }
    pthread_mutex_init(&t->lock, NULL);
    pthread_cond_init(&t->wake, NULL);
    pthread_cond_init(&t->ready, NULL);
    if (cfg->publish)
        *cfg->publish = t;
    unsigned started = 0;
    for (unsigned i = 0; i < t->n; i++) {
        t->r[i] = (struct renderer){.t = t, .index = i, .to = -1, .from = -1, .pidfd = -1};
        if (cfg->data)
            snprintf(t->r[i].dir, sizeof t->r[i].dir, "%s/cache/render-%u", cfg->data, i);
        if (pthread_create(&t->r[i].thread, NULL, renderer_main, &t->r[i]) != 0)
            break;
        started++;
    }
    if (started < t->n) {
        t->n = started;
        vtd_thumbs_stop(t);
        if (cfg->publish)
            *cfg->publish = NULL;
        vtd_thumbs_destroy(t);
        errno = EAGAIN;
        return NULL;
    }
    pthread_mutex_lock(&t->lock);
    struct timespec until;
    clock_gettime(CLOCK_REALTIME, &until);
    until.tv_sec += START_WAIT;
    while (!t->answered && pthread_cond_timedwait(&t->ready, &t->lock, &until) == 0) {
    }
    pthread_mutex_unlock(&t->lock);
    return t;
}

void vtd_thumbs_identity(struct vtd_thumbs *t, char fingerprint[17], char *description, size_t size)
{
    pthread_mutex_lock(&t->lock);
    memcpy(fingerprint, t->fingerprint, 17);
    if (description)
        snprintf(description, size, "%s", t->description);
    pthread_mutex_unlock(&t->lock);
}

bool vtd_thumbs_unavailable(struct vtd_thumbs *t, char *buf, size_t size)
{
    pthread_mutex_lock(&t->lock);
    bool none = t->unavailable[0] != 0;
    /* Unavailable only while no renderer runs: one that started since clears it. */
    if (none)
        snprintf(buf, size, "%s", t->unavailable);
    pthread_mutex_unlock(&t->lock);
    return none;
}

/* A queued or running job making the same file, or NULL. Called locked. */
static struct vtd_thumb_job *same(struct vtd_thumbs *t, const struct vtd_thumb_job *job,
                                  struct vtd_thumb_job ***bg_link)
{
    for (unsigned i = 0; i < t->n; i++)
        if (t->r[i].job && !strcmp(t->r[i].job->out, job->out))
            return t->r[i].job;
    for (struct vtd_thumb_job *q = t->head; q; q = q->next)
        if (!strcmp(q->out, job->out))
            return q;
    for (struct vtd_thumb_job **l = &t->bg_head; *l; l = &(*l)->next)
        if (!strcmp((*l)->out, job->out)) {
            *bg_link = l;
            return *l;
        }
    return NULL;
}

bool vtd_thumbs_submit(struct vtd_thumbs *t, struct vtd_thumb_job *job)
{
    job->next = job->followers = NULL;
    job->load_ms = job->draw_ms = job->encode_ms = job->ms = 0;
    job->outcome = VTD_THUMB_STOPPED;
    job->message[0] = 0;
    job->signal = 0;
    pthread_mutex_lock(&t->lock);
    if (t->stopping) {
        pthread_mutex_unlock(&t->lock);
        return false;
    }
    struct vtd_thumb_job **bg_link = NULL;
    struct vtd_thumb_job *twin = same(t, job, &bg_link);
    if (twin) {
        if (bg_link && !job->background_job) {
            /* Someone waits for a default thumbnail still queued: it goes first now. */
            *bg_link = twin->next;
            if (t->bg_tail == twin) {
                t->bg_tail = NULL;
                for (struct vtd_thumb_job *q = t->bg_head; q; q = q->next)
                    t->bg_tail = q;
            }
            t->bg_waiting--;
            twin->next = NULL;
            if (t->tail)
                t->tail->next = twin;
            else
                t->head = twin;
            t->tail = twin;
            t->waiting++;
        }
        job->next = twin->followers;
        twin->followers = job;
        pthread_mutex_unlock(&t->lock);
        return true;
    }
    bool bg = job->background_job;
    if ((bg ? t->bg_waiting : t->waiting) >= t->cfg.queue) {
        pthread_mutex_unlock(&t->lock);
        return false;
    }
    struct vtd_thumb_job **head = bg ? &t->bg_head : &t->head, **tail = bg ? &t->bg_tail : &t->tail;
    if (*tail)
        (*tail)->next = job;
    else
        *head = job;
    *tail = job;
    if (bg)
        t->bg_waiting++;
    else
        t->waiting++;
    pthread_cond_signal(&t->wake);
    pthread_mutex_unlock(&t->lock);
    return true;
}

void vtd_thumbs_stop(struct vtd_thumbs *t)
{
    if (!t)
        return;
    pthread_mutex_lock(&t->lock);
    if (t->stopping) {
        pthread_mutex_unlock(&t->lock);
        return;
    }
    t->stopping = true;
    pthread_cond_broadcast(&t->wake);
    pthread_mutex_unlock(&t->lock);
    if (write(t->cancel[1], "x", 1) < 0) {
        /* the threads still see stopping at their next job */
    }
    for (unsigned i = 0; i < t->n; i++)
        pthread_join(t->r[i].thread, NULL);
    /* Jobs still queued never ran. */
    struct vtd_thumb_job *lists[2] = {t->head, t->bg_head};
    for (int k = 0; k < 2; k++) {
        for (struct vtd_thumb_job *q = lists[k]; q;) {
            struct vtd_thumb_job *next = q->next;
            q->outcome = VTD_THUMB_STOPPED;
            snprintf(q->message, sizeof q->message, "the server is stopping");
            finish(q);
            q = next;
        }
    }
    t->head = t->bg_head = NULL;
}

void vtd_thumbs_destroy(struct vtd_thumbs *t)
{
    if (!t)
        return;
    close(t->cancel[0]);
    close(t->cancel[1]);
    pthread_mutex_destroy(&t->lock);
    pthread_cond_destroy(&t->wake);
    pthread_cond_destroy(&t->ready);
    free(t->path);
    free(t->r);
    free(t->env);
    free(t);
}
