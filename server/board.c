/* Circuit-board assemblies (board.h): what a PCB tool exports, turned into a scene.
 *
 * The board's own frame is KiCad's: X right, Y up, Z out of the top copper, millimetres. The
 * scene is Y-up, so a board point (x, y, z) lands at (x, z, -y): the top side faces +Y.
 * Package models are Y-up as Vitrine's OBJ models are (a mapping's rotation turns models drawn
 * otherwise). A top part turned by θ about the board's normal is Ry(θ) in the scene; a bottom
 * part is turned over about the board's X axis first (Rz(180) Ry(-θ) in the scene, as KiCad
 * flips it) and sits under the board. */
#define _GNU_SOURCE
#include "board.h"

#include "scene.h" /* vtd_json_known_fields, vtd_json_fail */

#include <vitrine/transform.h>

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_COMPONENTS 100000
#define MAX_TRACES     1000000
#define COPPER_LIFT    0.02 /* mm above (below) the board: traces never z-fight its faces */
/* A trace's round caps are polygons whose edges stray at most this far (mm) inside the circle:
 * 4 segments a half circle for a 0.25 mm trace, 8 for 1 mm (each costs triangles per trace). */
#define CAP_TOLERANCE 0.01
#define LABEL_LIFT    0.01 /* mm off a placeholder's face */

struct part {
    char ref[64], value[128], package[128];
    double x, y, rot;
    bool bottom;
};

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
        *out = 0;
        f[n++] = start;
        if (csv && *p != ',')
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

/* KiCad's position file, ASCII or CSV. */
static struct part *parse_positions(const char *text, size_t *count, struct vt_error *err)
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

/* A placeholder's footprint from the package name: imperial chip codes (0603 = 1.6 x 0.8 mm),
 * "..._3.9x4.9mm", a few common outlines; else 2 x 2 mm. */
static void package_size(const char *pkg, double *w, double *d, double *h)
{
    static const struct {
        const char *code;
        double w, d, h;
    } chips[] = {{"0201", 0.6, 0.3, 0.25},   {"0402", 1.0, 0.5, 0.35},   {"0603", 1.6, 0.8, 0.45},
                 {"0805", 2.0, 1.25, 0.5},   {"1206", 3.2, 1.6, 0.55},   {"1210", 3.2, 2.5, 0.55},
                 {"2010", 5.0, 2.5, 0.6},    {"2512", 6.3, 3.2, 0.6},    {"SOT-23", 2.9, 1.3, 1.0},
                 {"SOT-223", 6.5, 3.5, 1.6}, {"TO-220", 10.0, 4.5, 9.0}, {"QFN", 4.0, 4.0, 0.9}};
    *w = 2, *d = 2, *h = 1;
    const char *x = NULL;
    for (const char *p = pkg; *p; p++) {
        if (*p == 'x' && p > pkg && isdigit((unsigned char)p[-1]) && isdigit((unsigned char)p[1]))
            x = p;
    }
    if (x) {
        const char *a = x;
        while (a > pkg && (isdigit((unsigned char)a[-1]) || a[-1] == '.'))
            a--;
        double pw = strtod(a, NULL), pd = strtod(x + 1, NULL);
        if (pw > 0 && pd > 0 && pw < 200 && pd < 200) {
            *w = pw, *d = pd, *h = fmin(3, fmax(0.5, fmin(pw, pd) * 0.4));
            return;
        }
    }
    for (size_t i = 0; i < sizeof chips / sizeof *chips; i++)
        if (strstr(pkg, chips[i].code)) {
            *w = chips[i].w, *d = chips[i].d, *h = chips[i].h;
            return;
        }
}

static cJSON *vec(const double *v, int n)
{
    cJSON *a = cJSON_CreateArray();
    for (int i = 0; i < n; i++)
        cJSON_AddItemToArray(a, cJSON_CreateNumber(fabs(v[i]) < 1e-12 ? 0 : v[i]));
    return a;
}

static bool vec_of(const cJSON *v, int n, double *out)
{
    if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != n)
        return false;
    int i = 0;
    const cJSON *x;
    cJSON_ArrayForEach(x, v) {
        if (!cJSON_IsNumber(x) || !isfinite(x->valuedouble) || fabs(x->valuedouble) > 1e7)
            return false;
        out[i++] = x->valuedouble;
    }
    return true;
}

static const char *layer_color(const char *layer)
{
    if (!strcmp(layer, "F.Cu"))
        return "d9a441";
    if (!strcmp(layer, "B.Cu"))
        return "c87d3c";
    return "c0c0c0";
}

/* Traces: per layer, one polyline primitive (a batch: one draw call each). */
struct layer_lines {
    char name[32];
    char *lines;
    size_t len, cap, count;
    double widest;
};

/* Segments per half circle for caps of this width (see CAP_TOLERANCE): the sagitta of each is
 * r (1 - cos(pi / 2n)). */
static int cap_segments(double width)
{
    double r = width / 2;
    if (r <= CAP_TOLERANCE)
        return 2;
    double n = ceil(M_PI / (2 * acos(1 - CAP_TOLERANCE / r)));
    return n < 2 ? 2 : n > 16 ? 16 : (int)n;
}

/* One line of a batch; z (its height: labels) only where not NAN. */
static bool lines_add_z(struct layer_lines *l, double x1, double y1, double x2, double y2, double w,
                        double z)
{
    char buf[200];
    int n = snprintf(buf, sizeof buf, "%s%.6g,%.6g,%.6g,%.6g,%.6g", l->len ? ";" : "", x1, y1, x2,
                     y2, w);
    if (!isnan(z))
        n += snprintf(buf + n, sizeof buf - (size_t)n, ",%.6g", z);
    if (l->len + (size_t)n + 1 > l->cap) {
        size_t cap = (l->len + (size_t)n + 1) * 2;
        char *g = realloc(l->lines, cap);
        if (!g)
            return false;
        l->lines = g;
        l->cap = cap;
    }
    memcpy(l->lines + l->len, buf, (size_t)n + 1);
    l->len += (size_t)n;
    if (w > l->widest)
        l->widest = w;
    l->count++;
    return true;
}

static bool lines_add(struct layer_lines *l, double x1, double y1, double x2, double y2, double w)
{
    return lines_add_z(l, x1, y1, x2, y2, w, NAN);
}

/* A placeholder's label: its reference in the stroke font on the box's face away from the
 * board, along its longer side, as large as fits, reading left to right or bottom to top as
 * seen from its side. Underneath it is mirrored to read from below with the board turned over
 * about its X axis, as the viewer turns it (a vertical drag) and as a thumbnail from a negative
 * pitch shows it (KiCad's flipped view turns about Y instead: there it reads upside down). q
 * turns the box (w along x, d along z) into the scene; (x, y) is its centre on the board, z the
 * face's height in the batch's plane. */
static bool label_add(struct layer_lines *l, const char *ref, const double *q, double x, double y,
                      double w, double d, double z, bool bottom)
{
    static const double ax[3] = {1, 0, 0}, az[3] = {0, 0, 1};
    double sa[3], sz[3];
    vt_quat_rotate(sa, q, ax);
    vt_quat_rotate(sz, q, az);
    /* Scene to board plane: (x, -z). */
    double dir[2] = {sa[0], -sa[2]}, along = w, across = d;
    if (d > w)
        dir[0] = sz[0], dir[1] = -sz[2], along = d, across = w;
    double len = hypot(dir[0], dir[1]);
    if (!(len > 1e-9))
        return true; /* standing on end: no face to write on */
    /* Laid out as seen from its side: from below, y runs the other way (m = -1). */
    double m = bottom ? -1 : 1, u[2] = {dir[0] / len, m * dir[1] / len};
    if (u[0] < -1e-9 || (fabs(u[0]) <= 1e-9 && u[1] < 0))
        u[0] = -u[0], u[1] = -u[1];
    double up[2] = {-u[1], u[0]}, tw;
    size_t n = vt_text_strokes(ref, NULL, 0, &tw);
    if (!n || !(tw > 0))
        return true;
    double size = fmin(across * 0.5, along * 0.8 / (tw + 0.15)), stroke = size * 0.15;
    double(*seg)[4] = malloc(n * sizeof *seg);
    if (!seg)
        return false;
    vt_text_strokes(ref, seg, n, &tw);
    bool ok = true;
    for (size_t i = 0; ok && i < n; i++) {
        double p[2][2];
        for (int e = 0; e < 2; e++) {
            double tx = (seg[i][e * 2] - tw / 2) * size, ty = (seg[i][e * 2 + 1] - 0.5) * size;
            p[e][0] = x + tx * u[0] + ty * up[0];
            p[e][1] = y + m * (tx * u[1] + ty * up[1]);
        }
        ok = lines_add_z(l, p[0][0], p[0][1], p[1][0], p[1][1], stroke, z);
    }
    free(seg);
    return ok;
}

/* board.outline as the slab primitive's points ("x,y;x,y;..."). */
static bool outline_points(const cJSON *outline, char **out, struct vt_error *err)
{
    size_t cap = (size_t)cJSON_GetArraySize(outline) * 40 + 1, len = 0;
    char *text = malloc(cap);
    if (!text)
        return !vt_fail_nomem(err);
    text[0] = 0;
    int i = 0;
    const cJSON *p;
    cJSON_ArrayForEach(p, outline) {
        double q[2];
        if (!vec_of(p, 2, q)) {
            free(text);
            {
                char path[40];
                snprintf(path, sizeof path, "board.outline[%d]", i);
                return !vtd_json_fail(err, VT_ERR_INVALID, path, NULL, "[x, y]");
            }
        }
        len += (size_t)snprintf(text + len, cap - len, "%s%.6g,%.6g", i ? ";" : "", q[0], q[1]);
        i++;
    }
    *out = text;
    return true;
}

enum vt_status vtd_board_scene(cJSON **out, cJSON **report, const char *text, size_t n,
                               struct vt_error *err)
{
    struct vt_error local;
    if (!err)
        err = &local; /* its status is the one returned */
    *out = NULL;
    static const char *const top_fields[] = {"name",     "board",  "positions",
                                             "packages", "traces", NULL};
    *report = NULL;
    cJSON *in = cJSON_ParseWithLength(text, n);
    cJSON *scene = NULL, *instances = NULL;
    struct part *parts = NULL;
    size_t nparts = 0;
    struct layer_lines layers[16], labels[2]; /* labels: top, bottom */
    size_t nlayers = 0;
    memset(layers, 0, sizeof layers);
    memset(labels, 0, sizeof labels);
    bool ok = true;
    if (!cJSON_IsObject(in))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                            "a board is a JSON object with board, positions, packages, traces");
    else
        ok = (vtd_json_known_fields(in, top_fields, "", err) == VT_OK);
    /* The board: width x height from an origin, thickness. */
    const cJSON *b = cJSON_GetObjectItemCaseSensitive(in, "board");
    double w = 0, h = 0, t = 1.6, origin[2] = {0, 0};
    const cJSON *outline = NULL;
    char *outline_text = NULL;
    const char *board_color = "1f5f3a";
    if (ok) {
        static const char *const bf[] = {"width", "height",  "thickness", "origin",
                                         "color", "outline", NULL};
        const cJSON *v;
        outline = cJSON_GetObjectItemCaseSensitive(b, "outline");
        if (!cJSON_IsObject(b))
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board",
                                "an object {\"width\", \"height\", \"thickness\"}");
        else if (!(ok = (vtd_json_known_fields(b, bf, "board", err) == VT_OK)))
            ;
        else if (outline && (!cJSON_IsArray(outline) || cJSON_GetArraySize(outline) < 3))
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.outline",
                                "3 or more [x, y] corners");
        else if (outline)
            ok = outline_points(outline, &outline_text, err);
        else if (!cJSON_IsNumber(v = cJSON_GetObjectItemCaseSensitive(b, "width")) ||
                 !((w = v->valuedouble) > 0) || w > 1e5 ||
                 !cJSON_IsNumber(v = cJSON_GetObjectItemCaseSensitive(b, "height")) ||
                 !((h = v->valuedouble) > 0) || h > 1e5)
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                                "board.width and board.height: millimetres above 0");
        if (ok && (v = cJSON_GetObjectItemCaseSensitive(b, "thickness")) &&
            (!cJSON_IsNumber(v) || !((t = v->valuedouble) > 0) || t > 100))
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.thickness",
                                "millimetres above 0 (1.6 by default)");
        else if (ok && (v = cJSON_GetObjectItemCaseSensitive(b, "origin")) && !vec_of(v, 2, origin))
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.origin",
                                "[x, y], the board's lower left corner");
        else if (ok && (v = cJSON_GetObjectItemCaseSensitive(b, "color")))
            board_color = cJSON_GetStringValue(v) ? v->valuestring : "";
    }
    const char *pos = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(in, "positions"));
    if (ok && cJSON_GetObjectItemCaseSensitive(in, "positions") && !pos)
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "positions",
                            "the text of a KiCad .pos file (ASCII or CSV)");
    if (ok && pos && !(parts = parse_positions(pos, &nparts, err)))
        ok = false;
    const cJSON *packages = cJSON_GetObjectItemCaseSensitive(in, "packages");
    if (ok && packages && !cJSON_IsObject(packages))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "packages",
                            "an object {package name: {\"model\": id, ...}}");
    if (ok) {
        const cJSON *p;
        cJSON_ArrayForEach(p, packages) {
            static const char *const pf[] = {"model", "offset", "rotation", "scale", NULL};
            char where[200];
            snprintf(where, sizeof where, "packages.%.100s", p->string);
            double tmp[3];
            const cJSON *m = cJSON_GetObjectItemCaseSensitive(p, "model");
            const cJSON *v;
            if (!cJSON_IsObject(p) || !(ok = (vtd_json_known_fields(p, pf, where, err) == VT_OK))) {
                if (ok)
                    ok = !vtd_json_fail(
                        err, VT_ERR_INVALID, where, NULL,
                        "an object {\"model\": id, \"offset\", \"rotation\", \"scale\"}");
                break;
            }
            if (!cJSON_IsString(m) || !vtd_id_valid(m->valuestring)) {
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, "model", "a stored model's id");
                break;
            }
            if (((v = cJSON_GetObjectItemCaseSensitive(p, "offset")) && !vec_of(v, 3, tmp)) ||
                ((v = cJSON_GetObjectItemCaseSensitive(p, "rotation")) && !vec_of(v, 3, tmp))) {
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                                    "offset and rotation are 3 numbers");
                break;
            }
            if ((v = cJSON_GetObjectItemCaseSensitive(p, "scale")) &&
                (!cJSON_IsNumber(v) || !(v->valuedouble > 0))) {
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, "scale", "a number above 0");
                break;
            }
        }
    }
    /* The scene. */
    if (ok) {
        scene = cJSON_CreateObject();
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(in, "name"));
        cJSON_AddStringToObject(scene, "name", name ? name : "board");
        cJSON_AddStringToObject(scene, "background", "20242a");
        instances = cJSON_AddArrayToObject(scene, "instances");
        /* The board: a box (or its outline extruded) with its top face at y = 0. */
        cJSON *bi = cJSON_CreateObject();
        cJSON_AddStringToObject(bi, "name", "board");
        cJSON *prim = cJSON_AddObjectToObject(bi, "primitive");
        cJSON_AddStringToObject(prim, "type", outline_text ? "slab" : "box");
        cJSON *pp = cJSON_AddObjectToObject(prim, "params");
        if (outline_text) {
            /* Drawn in the board's plane from z = -t to 0, laid onto the scene by Rx(-90). */
            cJSON_AddStringToObject(pp, "points", outline_text);
            cJSON_AddNumberToObject(pp, "h", t);
            double c[3] = {0, -t, 0}, rx[3] = {-90, 0, 0};
            cJSON_AddItemToObject(bi, "translation", vec(c, 3));
            cJSON_AddItemToObject(bi, "rotation", vec(rx, 3));
        } else {
            cJSON_AddNumberToObject(pp, "w", w);
            cJSON_AddNumberToObject(pp, "h", t);
            cJSON_AddNumberToObject(pp, "d", h);
            double c[3] = {origin[0] + w / 2, -t / 2, -(origin[1] + h / 2)};
            cJSON_AddItemToObject(bi, "translation", vec(c, 3));
        }
        cJSON_AddStringToObject(pp, "color", board_color);
        cJSON_AddStringToObject(bi, "layer", "board");
        cJSON_AddItemToArray(instances, bi);
    }
    size_t placed = 0, placeholders = 0, bottom = 0;
    for (size_t i = 0; ok && i < nparts; i++) {
        const struct part *p = &parts[i];
        const cJSON *map = cJSON_GetObjectItemCaseSensitive(packages, p->package);
        cJSON *x = cJSON_CreateObject();
        cJSON_AddStringToObject(x, "name", p->ref);
        double side[4], r0[4];
        /* Top: Ry(θ); bottom: Rz(180) Ry(-θ), under the board. */
        if (p->bottom) {
            double qz[4], qy[4];
            vt_quat_from_axis_degrees(qz, 2, 180);
            vt_quat_from_axis_degrees(qy, 1, -p->rot);
            vt_quat_multiply(side, qz, qy);
        } else {
            vt_quat_from_axis_degrees(side, 1, p->rot);
        }
        double off[3] = {0, 0, 0}, rot[3] = {0, 0, 0}, scale = 1;
        double pw = 2, pd = 2, ph = 1;
        if (map) {
            cJSON_AddStringToObject(x, "model",
                                    cJSON_GetObjectItemCaseSensitive(map, "model")->valuestring);
            vec_of(cJSON_GetObjectItemCaseSensitive(map, "offset"), 3, off);
            vec_of(cJSON_GetObjectItemCaseSensitive(map, "rotation"), 3, rot);
            const cJSON *s = cJSON_GetObjectItemCaseSensitive(map, "scale");
            if (cJSON_IsNumber(s))
                scale = s->valuedouble;
            placed++;
        } else {
            /* A placeholder box sized from the package name, resting on the board. */
            package_size(p->package, &pw, &pd, &ph);
            cJSON *prim = cJSON_AddObjectToObject(x, "primitive");
            cJSON_AddStringToObject(prim, "type", "box");
            cJSON *pp = cJSON_AddObjectToObject(prim, "params");
            cJSON_AddNumberToObject(pp, "w", pw);
            cJSON_AddNumberToObject(pp, "h", ph);
            cJSON_AddNumberToObject(pp, "d", pd);
            cJSON_AddStringToObject(pp, "color", "6b6f78");
            off[1] = ph / 2; /* the box is centred: lift it onto the surface */
            placeholders++;
        }
        vt_quat_from_euler(r0, rot);
        double q[4];
        vt_quat_multiply(q, side, r0);
        /* The offset is in the part's frame: turned with it. */
        double qo[3];
        vt_quat_rotate(qo, q, off);
        double tr[3] = {p->x + qo[0], (p->bottom ? -t : 0) + qo[1], -p->y + qo[2]};
        cJSON_AddItemToObject(x, "translation", vec(tr, 3));
        cJSON_AddItemToObject(x, "quaternion", vec(q, 4));
        if (!map && !label_add(&labels[p->bottom], p->ref, q, p->x, p->y, pw, pd,
                               p->bottom ? -(t + ph + LABEL_LIFT) : ph + LABEL_LIFT, p->bottom))
            ok = !vt_fail_nomem(err);
        if (scale != 1)
            cJSON_AddNumberToObject(x, "scale", scale);
        cJSON_AddStringToObject(x, "layer", p->bottom ? "bottom" : "top");
        cJSON *info = cJSON_AddObjectToObject(x, "info");
        cJSON_AddStringToObject(info, "reference", p->ref);
        cJSON_AddStringToObject(info, "value", p->value);
        cJSON_AddStringToObject(info, "package", p->package);
        cJSON_AddStringToObject(info, "side", p->bottom ? "bottom" : "top");
        if (!map)
            cJSON_AddStringToObject(info, "placeholder", "no model for this package");
        cJSON_AddItemToArray(instances, x);
        if (p->bottom)
            bottom++;
    }
    /* Traces: segments {x1, y1, x2, y2, width, layer} or polylines {points, width, layer}. */
    const cJSON *traces = cJSON_GetObjectItemCaseSensitive(in, "traces");
    if (ok && traces && !cJSON_IsArray(traces))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "traces", "a list of segments or polylines");
    int ti = 0;
    size_t segments = 0;
    const cJSON *tr;
    const cJSON *trace_list = ok ? traces : (const cJSON *)NULL;
    cJSON_ArrayForEach(tr, trace_list) {
        static const char *const tf[] = {"x1", "y1", "x2", "y2", "points", "width", "layer", NULL};
        char where[48];
        snprintf(where, sizeof where, "traces[%d]", ti++);
        if (!cJSON_IsObject(tr) || !(ok = (vtd_json_known_fields(tr, tf, where, err) == VT_OK))) {
            if (ok)
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, NULL, "an object");
            break;
        }
        const cJSON *wv = cJSON_GetObjectItemCaseSensitive(tr, "width");
        double tw = cJSON_IsNumber(wv) ? wv->valuedouble : 0.25;
        if (!(tw > 0) || tw > 100) {
            ok = !vtd_json_fail(err, VT_ERR_INVALID, where, "width", "millimetres above 0");
            break;
        }
        const char *layer = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(tr, "layer"));
        if (!layer)
            layer = "F.Cu";
        size_t li = 0;
        while (li < nlayers && strcmp(layers[li].name, layer))
            li++;
        if (li == nlayers) {
            if (nlayers == 16 || strlen(layer) >= sizeof layers[0].name) {
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, "layer",
                                    "at most 16 layers, names under 32 bytes");
                break;
            }
            snprintf(layers[nlayers].name, sizeof layers[nlayers].name, "%s", layer);
            nlayers++;
        }
        const cJSON *pts = cJSON_GetObjectItemCaseSensitive(tr, "points");
        double s[4];
        const char *keys[4] = {"x1", "y1", "x2", "y2"};
        if (pts) {
            double prev[2] = {0, 0};
            int k = 0;
            const cJSON *pt;
            if (!cJSON_IsArray(pts) || cJSON_GetArraySize(pts) < 2) {
                ok = !vtd_json_fail(err, VT_ERR_INVALID, where, "points",
                                    "at least two [x, y] points");
                break;
            }
            cJSON_ArrayForEach(pt, pts) {
                double q[2];
                if (!vec_of(pt, 2, q)) {
                    {
                        char path[80];
                        snprintf(path, sizeof path, "%s.points[%d]", where, k);
                        ok = !vtd_json_fail(err, VT_ERR_INVALID, path, NULL, "[x, y]");
                    }
                    break;
                }
                if (k++ && !lines_add(&layers[li], prev[0], prev[1], q[0], q[1], tw))
                    ok = !vt_fail_nomem(err);
                prev[0] = q[0], prev[1] = q[1];
                segments += k > 1;
            }
        } else {
            for (int k = 0; k < 4 && ok; k++) {
                const cJSON *v = cJSON_GetObjectItemCaseSensitive(tr, keys[k]);
                if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble) || fabs(v->valuedouble) > 1e7)
                    ok = !vtd_json_fail(err, VT_ERR_INVALID, where, keys[k],
                                        "a number (or give points)");
                else
                    s[k] = v->valuedouble;
            }
            if (ok && !lines_add(&layers[li], s[0], s[1], s[2], s[3], tw))
                ok = !vt_fail_nomem(err);
            segments++;
        }
        if (ok && segments > MAX_TRACES)
            ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL, "more than %d trace segments",
                                MAX_TRACES);
        if (!ok)
            break;
    }
    for (size_t li = 0; ok && li < nlayers; li++) {
        /* Drawn in the board's XY plane, laid onto the scene's XZ plane by Rx(-90): board y
         * becomes scene -z, and the line's +Z face looks up. */
        bool back = !strcmp(layers[li].name, "B.Cu");
        cJSON *x = cJSON_CreateObject();
        char name[64];
        snprintf(name, sizeof name, "traces %.31s", layers[li].name);
        cJSON_AddStringToObject(x, "name", name);
        cJSON *prim = cJSON_AddObjectToObject(x, "primitive");
        cJSON_AddStringToObject(prim, "type", "polyline");
        cJSON *pp = cJSON_AddObjectToObject(prim, "params");
        cJSON_AddStringToObject(pp, "lines", layers[li].lines);
        cJSON_AddNumberToObject(pp, "z", back ? -(t + COPPER_LIFT) : COPPER_LIFT);
        cJSON_AddStringToObject(pp, "side", back ? "bottom" : "top");
        cJSON_AddNumberToObject(pp, "segments", cap_segments(layers[li].widest));
        cJSON_AddStringToObject(pp, "color", layer_color(layers[li].name));
        double rx[3] = {-90, 0, 0};
        cJSON_AddItemToObject(x, "rotation", vec(rx, 3));
        cJSON_AddStringToObject(x, "layer", layers[li].name);
        cJSON_AddItemToArray(instances, x);
    }
    /* Labels: one batch a side, on its silkscreen layer; clicks go through them to the part. */
    for (int side = 0; ok && side < 2; side++) {
        if (!labels[side].count)
            continue;
        const char *layer = side ? "B.Silkscreen" : "F.Silkscreen";
        cJSON *x = cJSON_CreateObject();
        char name[64];
        snprintf(name, sizeof name, "labels %s", layer);
        cJSON_AddStringToObject(x, "name", name);
        cJSON *prim = cJSON_AddObjectToObject(x, "primitive");
        cJSON_AddStringToObject(prim, "type", "polyline");
        cJSON *pp = cJSON_AddObjectToObject(prim, "params");
        cJSON_AddStringToObject(pp, "lines", labels[side].lines);
        cJSON_AddStringToObject(pp, "side", side ? "bottom" : "top");
        cJSON_AddNumberToObject(pp, "segments", 2);
        cJSON_AddStringToObject(pp, "color", "f2f2f2");
        double rx[3] = {-90, 0, 0};
        cJSON_AddItemToObject(x, "rotation", vec(rx, 3));
        cJSON_AddStringToObject(x, "layer", layer);
        cJSON_AddFalseToObject(x, "pickable");
        cJSON_AddItemToArray(instances, x);
    }
    if (ok) {
        *report = cJSON_CreateObject();
        cJSON_AddNumberToObject(*report, "components", (double)nparts);
        cJSON_AddNumberToObject(*report, "with_models", (double)placed);
        cJSON_AddNumberToObject(*report, "placeholders", (double)placeholders);
        cJSON_AddNumberToObject(*report, "bottom", (double)bottom);
        cJSON_AddNumberToObject(*report, "trace_segments", (double)segments);
        cJSON_AddNumberToObject(*report, "trace_layers", (double)nlayers);
        cJSON_AddNumberToObject(*report, "label_strokes",
                                (double)(labels[0].count + labels[1].count));
    }
    for (size_t li = 0; li < nlayers; li++)
        free(layers[li].lines);
    free(labels[0].lines);
    free(labels[1].lines);
    free(outline_text);
    free(parts);
    cJSON_Delete(in);
    if (!ok) {
        cJSON_Delete(scene);
        return err->status;
    }
    *out = scene;
    return VT_OK;
}
