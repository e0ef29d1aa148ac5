/* What board.c and board_pos.c share: a part as the position file places it. Private to the
 * boards' reader; board.h is its interface. */
#ifndef VITRINE_SERVER_BOARD_INTERNAL_H
#define VITRINE_SERVER_BOARD_INTERNAL_H

#include <vitrine/vitrine.h>

#include <stdbool.h>
#include <stddef.h>

#define MAX_COMPONENTS 100000

struct part {
    char ref[64], value[128], package[128];
    double x, y, rot;
    bool bottom;
};

/* KiCad's position file, ASCII (blank-separated) or CSV ("quoted" names, a Ref,... header),
 * millimetres or inches (a "## Unit = inches" comment): the parts in order, *count of them
 * (caller frees), or NULL with err saying which line is wrong. */
struct part *vtd_board_positions(const char *text, size_t *count, struct vt_error *err);

#endif
