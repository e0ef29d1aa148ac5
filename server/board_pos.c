/* Reading KiCad's position file (Ref Val Package PosX PosY Rot Side) for board.c. */
#define _GNU_SOURCE
#include "board_internal.h"

#include "scene.h" /* vtd_json_fail */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Splits a .pos line into fields: CSV (commas, "quoted") or KiCad's ASCII (blanks). */
static int fields_of(char *line, bool csv, char **f, int max)
{
    int n = 0;
    char *p = line;
    while (*p && n < max) {
        if (!csv)
            while (*p == ' ' || *p == '\t')
                p++;
        if (!*p)
            break;
        char *start = p, *out = p;
        if (csv && *p == '"') {
            p++;
            while (*p && !(*p == '"' && p[1] != '"')) {
                if (*p == '"')
                    p++; /* "" inside quotes */
                *out++ = *p++;
            }
            if (*p == '"')
                p++;
        } else {
            while (*p && (csv ? *p != ',' : (*p != ' ' && *p != '\t')))
                *out++ = *p++;
        }
        char *next = *p ? p + 1 : p;
        bool comma = *p == ','; /* before the field's end is written: it may be that comma */
        *out = 0;
        f[n++] = start;
        if (csv && !comma)
            break;
        p = next;
        if (!csv && !*p)
            break;
    }
    return n;
}

static bool number(const char *s, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !isfinite(v) || fabs(v) > 1e7)
        return false;
    *out = v;
    return true;
}

struct part *vtd_board_positions(const char *text, size_t *count, struct vt_error *err)
{
    char *copy = strdup(text);
    size_t cap = 64, n = 0;
    struct part *parts = malloc(cap * sizeof *parts);
    if (!copy || !parts) {
        free(copy);
        free(parts);
        vt_fail_nomem(err);
        return NULL;
    }
    double unit = 1; /* mm */
    bool csv = false, header_seen = false, ok = true;
    int lineno = 0;
    for (char *save = NULL, *line = strtok_r(copy, "\n", &save); line && ok;
         line = strtok_r(NULL, "\n", &save)) {
        lineno++;
        size_t len = strlen(line);
        while (len && (line[len - 1] == '\r' || line[len - 1] == ' '))
            line[--len] = 0;
        if (!len)
            continue;
        if (line[0] == '#') {
            if (strstr(line, "Unit") && (strstr(line, "inch") || strstr(line, "in\0")))
                unit = 25.4;
            continue;
        }
        if (!header_seen && (!strncmp(line, "Ref,", 4) || !strncmp(line, "\"Ref\",", 6))) {
            csv = true;
            header_seen = true;
            continue;
        }
        header_seen = true;
        if (!csv && strchr(line, ','))
            csv = true;
        char *f[16];
        int nf = fields_of(line, csv, f, 16);
        double x, y, rot;
        if (nf < 7) {
            ok = !vtd_json_fail(
                err, VT_ERR_INVALID, NULL, NULL,
                "positions line %d: %d fields, a part has 7 (Ref Val Package PosX PosY Rot Side)",
                lineno, nf);
        } else if (!number(f[3], &x) || !number(f[4], &y) || !number(f[5], &rot)) {
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                                "positions line %d: PosX, PosY and Rot must be numbers", lineno);
        } else if (strcasecmp(f[6], "top") && strcasecmp(f[6], "bottom")) {
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                                "positions line %d: Side is top or bottom, not '%.20s'", lineno,
                                f[6]);
        } else if (n == MAX_COMPONENTS) {
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, "more than %d parts",
                                MAX_COMPONENTS);
        } else {
            if (n == cap) {
                cap *= 2;
                struct part *g = realloc(parts, cap * sizeof *parts);
                if (!g) {
                    ok = !vt_fail_nomem(err);
                    break;
                }
                parts = g;
            }
            struct part *p = &parts[n++];
            snprintf(p->ref, sizeof p->ref, "%s", f[0]);
            snprintf(p->value, sizeof p->value, "%s", f[1]);
            snprintf(p->package, sizeof p->package, "%s", f[2]);
            p->x = x * unit;
            p->y = y * unit;
            p->rot = rot;
            p->bottom = !strcasecmp(f[6], "bottom");
        }
    }
    free(copy);
    if (!ok) {
        free(parts);
        return NULL;
    }
    *count = n;
    return parts;
}
