/* Threads: how many a conversion may use, and the one pattern the mesh build runs on them (a
 * job split in two halves, the second on its own thread). The OBJ parser starts its own, one
 * per chunk (obj.c). */
#include "internal.h"

#include <pthread.h>
#include <unistd.h>

unsigned vt_threads_wanted(const struct vt_convert_options *opts)
{
    if (opts && opts->threads)
        return opts->threads;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    return ncpu > 0 ? (unsigned)ncpu : 1;
}

void vt_run_pair(void *(*fn)(void *), void *a, void *b)
{
    pthread_t tid;
    bool threaded = b && pthread_create(&tid, NULL, fn, b) == 0;
    if (a)
        fn(a);
    if (threaded)
        pthread_join(tid, NULL);
    else if (b)
        fn(b);
}
