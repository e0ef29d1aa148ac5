/* Connections and their deadlines. libmicrohttpd's timeout is one of inactivity: a client that
 * sends a header byte a second, or reads a response a byte a second, is never dropped. Every
 * connection is tracked here with its phase (daemon.h), and a sweeper thread closes those whose
 * request headers are overdue or whose body or response moves too slowly (min-rate). */
#define _GNU_SOURCE
#include "daemon.h"

#include <linux/tcp.h>
#include <netinet/in.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>

void vtd_connection_notify(void *cls, struct MHD_Connection *c, void **socket_context,
                           enum MHD_ConnectionNotificationCode code)
{
    struct vtd_server *sv = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        struct vtd_conn *cn = calloc(1, sizeof *cn);
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
        if (!cn)
            return;
        cn->fd = ci ? ci->connect_fd : -1;
        cn->phase = VTD_CONN_HEADERS;
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        pthread_mutex_lock(&sv->conns_lock);
        cn->next = sv->conns;
        if (sv->conns)
            sv->conns->prev = cn;
        sv->conns = cn;
        pthread_mutex_unlock(&sv->conns_lock);
        *socket_context = cn;
    } else if (*socket_context) {
        /* Called before libmicrohttpd closes the socket: once unlinked here, the sweeper can
         * no longer touch this descriptor. */
        struct vtd_conn *cn = *socket_context;
        pthread_mutex_lock(&sv->conns_lock);
        if (cn->prev)
            cn->prev->next = cn->next;
        else
            sv->conns = cn->next;
        if (cn->next)
            cn->next->prev = cn->prev;
        pthread_mutex_unlock(&sv->conns_lock);
        free(cn);
        *socket_context = NULL;
    }
}

void vtd_conn_phase(struct vtd_server *sv, struct vtd_request *rq, enum vtd_conn_phase phase)
{
    struct vtd_conn *cn = rq->conn;
    if (!cn)
        return;
    pthread_mutex_lock(&sv->conns_lock);
    if (cn->phase != phase) {
        cn->phase = phase;
        clock_gettime(CLOCK_MONOTONIC, &cn->since);
        cn->base = UINT64_MAX;
    }
    pthread_mutex_unlock(&sv->conns_lock);
}

/* The kernel's count of bytes this connection received (a body arriving) or had acknowledged
 * by the client (a response leaving): what a slow client cannot fake without moving them. */
static bool conn_bytes(int fd, enum vtd_conn_phase phase, uint64_t *out)
{
    struct tcp_info ti;
    socklen_t n = sizeof ti;
    memset(&ti, 0, sizeof ti);
    if (getsockopt(fd, IPPROTO_TCP, TCP_INFO, &ti, &n) != 0 ||
        n < offsetof(struct tcp_info, tcpi_bytes_received) + sizeof ti.tcpi_bytes_received)
        return false;
    *out = phase == VTD_CONN_BODY ? ti.tcpi_bytes_received : ti.tcpi_bytes_acked;
    return true;
}

/* libmicrohttpd's timeout is one of inactivity: a client that sends a header byte a second, or
 * reads a response a byte a second, is never dropped, and a few addresses could hold every
 * connection. Once a second: shut down connections whose request headers are overdue (idle
 * keep-alive ones included), and those whose body or response moved fewer than min-rate bytes
 * a second over the last min-rate-seconds; the polling thread then sees the socket close. */
void *vtd_sweeper(void *arg)
{
    struct vtd_server *sv = arg;
    const struct vtd_config *cfg = &sv->cfg;
    while (!atomic_load(&sv->stopping)) {
        struct timespec one = {1, 0};
        nanosleep(&one, NULL);
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        unsigned late = 0, slow = 0;
        pthread_mutex_lock(&sv->conns_lock);
        for (struct vtd_conn *cn = sv->conns; cn; cn = cn->next) {
            if (cn->fd < 0)
                continue;
            double age = (double)(now.tv_sec - cn->since.tv_sec) +
                         (double)(now.tv_nsec - cn->since.tv_nsec) / 1e9;
            bool drop = false;
            uint64_t bytes;
            if (cn->phase == VTD_CONN_HEADERS) {
                drop = age > cfg->header_timeout;
                late += drop;
            } else if ((cn->phase == VTD_CONN_BODY || cn->phase == VTD_CONN_SENDING) &&
                       cfg->min_rate && conn_bytes(cn->fd, cn->phase, &bytes)) {
                if (cn->base == UINT64_MAX) {
                    cn->base = bytes;
                    cn->since = now;
                } else if (age >= cfg->min_rate_seconds) {
                    drop = bytes - cn->base < cfg->min_rate * cfg->min_rate_seconds;
                    slow += drop;
                    cn->base = bytes;
                    cn->since = now;
                }
            }
            if (drop) {
                shutdown(cn->fd, SHUT_RDWR);
                cn->fd = -1;
            }
        }
        pthread_mutex_unlock(&sv->conns_lock);
        if (late && !cfg->quiet)
            fprintf(stderr,
                    "vitrined: closed %u connection(s) that sent no complete request "
                    "headers in %u s\n",
                    late, cfg->header_timeout);
        if (slow && !cfg->quiet)
            fprintf(stderr,
                    "vitrined: closed %u connection(s) whose body or response moved less than "
                    "%llu bytes a second over %u s (min-rate)\n",
                    slow, (unsigned long long)cfg->min_rate, cfg->min_rate_seconds);
    }
    return NULL;
}
