/*
 * Filling a struct vt_error (vitrine/vitrine.h), for code built on libvitrine that reports its
 * failures the way libvitrine does: a status, where (file, 1-based line and column, 0 when
 * unknown) and a message, returned in one expression.
 *
 *     if (fd < 0)
 *         return vt_fail(err, VT_ERR_IO, path, 0, 0, "cannot open: %s", strerror(errno));
 *     if (!p)
 *         return vt_fail_nomem(err);
 *
 * err may be NULL (the caller wants the status only). The file name and the message are cut
 * to the struct's fields (255 and 511 bytes).
 */
#ifndef VITRINE_ERROR_H
#define VITRINE_ERROR_H

#include <vitrine/vitrine.h>

#include <stdarg.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Fills *err (when err is not NULL) with status, file (NULL for none), line, column and the
 * printf-formatted message; returns status. */
enum vt_status vt_fail(struct vt_error *err, enum vt_status status, const char *file, uint32_t line,
                       uint32_t column, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;

/* vt_fail with the message's arguments as a va_list, for a helper of one's own that adds
 * its own location (a JSON path, a store's folder) and forwards the rest. */
enum vt_status vt_failv(struct vt_error *err, enum vt_status status, const char *file,
                        uint32_t line, uint32_t column, const char *fmt, va_list ap)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 0)))
#endif
    ;

/* vt_fail(err, VT_ERR_NOMEM, NULL, 0, 0, "out of memory"). */
enum vt_status vt_fail_nomem(struct vt_error *err);

#ifdef __cplusplus
}
#endif

#endif
