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
#include "board_internal.h"

#include "scene.h" /* vtd_json_known_fields, vtd_json_fail, vtd_json_vec */

#include <vitrine/transform.h>

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_TRACES  1000000
#define COPPER_LIFT 0.02 /* mm above (below) the board: traces never z-fight its faces */
/* A trace's round caps are polygons whose edges stray at most this far (mm) inside the circle:
 * 4 segments a half circle for a 0.25 mm trace, 8 for 1 mm (each costs triangles per trace). */
#define CAP_TOLERANCE 0.01
#define LABEL_LIFT    0.01 /* mm off a placeholder's face */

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
        if (!vtd_json_vec(p, 2, -1e7, 1e7, q)) {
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

/* What vtd_board_scene builds up, one step after another. Each step returns VT_OK or the status
 * its error in err has; the steps after a failed one do not run. */
struct build {
    struct vt_error *err;
    cJSON *in;
    /* The board: width x height from an origin (or its outline), thickness. */
    double w, h, t, origin[2];
    char *outline_text;
    const char *board_color;
    struct part *parts;
    size_t nparts;
    const cJSON *packages;
    cJSON *scene, *instances;
    struct layer_lines layers[16], labels[2]; /* labels: top, bottom */
    size_t nlayers;
    size_t placed, placeholders, bottom, segments;
};

static enum vt_status status_of(const struct build *b, bool ok)
{
    return ok ? VT_OK : b->err->status;
}

/* The document: a JSON object with only the top-level fields a board has. */
static enum vt_status read_document(struct build *b, const char *text, size_t n)
{
    static const char *const top_fields[] = {"name",     "board",  "positions",
                                             "packages", "traces", NULL};
    b->in = cJSON_ParseWithLength(text, n);
    if (!cJSON_IsObject(b->in))
        return vtd_json_fail(b->err, VT_ERR_INVALID, NULL, NULL,
                             "a board is a JSON object with board, positions, packages, traces");
    return vtd_json_known_fields(b->in, top_fields, "", b->err);
}

/* "board": its size (or outline), thickness, origin and colour. */
static enum vt_status read_board(struct build *b)
{
    static const char *const bf[] = {"width", "height",  "thickness", "origin",
                                     "color", "outline", NULL};
    struct vt_error *err = b->err;
    const cJSON *bd = cJSON_GetObjectItemCaseSensitive(b->in, "board");
    const cJSON *outline = cJSON_GetObjectItemCaseSensitive(bd, "outline");
    const cJSON *v;
    bool ok = true;
    if (!cJSON_IsObject(bd))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board",
                            "an object {\"width\", \"height\", \"thickness\"}");
    else if (!(ok = (vtd_json_known_fields(bd, bf, "board", err) == VT_OK)))
        ;
    else if (outline && (!cJSON_IsArray(outline) || cJSON_GetArraySize(outline) < 3))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.outline", "3 or more [x, y] corners");
    else if (outline)
        ok = outline_points(outline, &b->outline_text, err);
    else if (!cJSON_IsNumber(v = cJSON_GetObjectItemCaseSensitive(bd, "width")) ||
             !((b->w = v->valuedouble) > 0) || b->w > 1e5 ||
             !cJSON_IsNumber(v = cJSON_GetObjectItemCaseSensitive(bd, "height")) ||
             !((b->h = v->valuedouble) > 0) || b->h > 1e5)
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, NULL,
                            "board.width and board.height: millimetres above 0");
    if (ok && (v = cJSON_GetObjectItemCaseSensitive(bd, "thickness")) &&
        (!cJSON_IsNumber(v) || !((b->t = v->valuedouble) > 0) || b->t > 100))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.thickness",
                            "millimetres above 0 (1.6 by default)");
    else if (ok && (v = cJSON_GetObjectItemCaseSensitive(bd, "origin")) &&
             !vtd_json_vec(v, 2, -1e7, 1e7, b->origin))
        ok = !vtd_json_fail(err, VT_ERR_INVALID, NULL, "board.origin",
                            "[x, y], the board's lower left corner");
    else if (ok && (v = cJSON_GetObjectItemCaseSensitive(bd, "color")))
        b->board_color = cJSON_GetStringValue(v) ? v->valuestring : "";
    return status_of(b, ok);
}

/* "positions": the parts, from the text of a KiCad .pos file. */
static enum vt_status read_positions(struct build *b)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(b->in, "positions");
    const char *pos = cJSON_GetStringValue(v);
    if (v && !pos)
        return vtd_json_fail(b->err, VT_ERR_INVALID, NULL, "positions",
                             "the text of a KiCad .pos file (ASCII or CSV)");
    if (pos && !(b->parts = vtd_board_positions(pos, &b->nparts, b->err)))
        return b->err->status;
    return VT_OK;
}

/* One "packages" mapping: {"model": id, "offset", "rotation", "scale"}. */
static enum vt_status check_package(struct build *b, const cJSON *p)
{
    static const char *const pf[] = {"model", "offset", "rotation", "scale", NULL};
    struct vt_error *err = b->err;
    char where[200];
    snprintf(where, sizeof where, "packages.%.100s", p->string);
    double tmp[3];
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(p, "model");
    const cJSON *v;
    if (!cJSON_IsObject(p))
        return vtd_json_fail(err, VT_ERR_INVALID, where, NULL,
                             "an object {\"model\": id, \"offset\", \"rotation\", \"scale\"}");
    enum vt_status st = vtd_json_known_fields(p, pf, where, err);
    if (st != VT_OK)
        return st;
    if (!cJSON_IsString(m) || !vtd_id_valid(m->valuestring))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "model", "a stored model's id");
    if (((v = cJSON_GetObjectItemCaseSensitive(p, "offset")) &&
         !vtd_json_vec(v, 3, -1e7, 1e7, tmp)) ||
        ((v = cJSON_GetObjectItemCaseSensitive(p, "rotation")) &&
         !vtd_json_vec(v, 3, -1e7, 1e7, tmp)))
        return vtd_json_fail(err, VT_ERR_INVALID, where, NULL, "offset and rotation are 3 numbers");
    if ((v = cJSON_GetObjectItemCaseSensitive(p, "scale")) &&
        (!cJSON_IsNumber(v) || !(v->valuedouble > 0)))
        return vtd_json_fail(err, VT_ERR_INVALID, where, "scale", "a number above 0");
    return VT_OK;
}

/* "packages": package name to a stored model and how it sits. */
static enum vt_status read_packages(struct build *b)
{
    b->packages = cJSON_GetObjectItemCaseSensitive(b->in, "packages");
    if (b->packages && !cJSON_IsObject(b->packages))
        return vtd_json_fail(b->err, VT_ERR_INVALID, NULL, "packages",
                             "an object {package name: {\"model\": id, ...}}");
    const cJSON *p;
    cJSON_ArrayForEach(p, b->packages) {
        enum vt_status st = check_package(b, p);
        if (st != VT_OK)
            return st;
    }
    return VT_OK;
}

/* The scene and its first instance, the board: a box (or its outline extruded) with its top
 * face at y = 0. */
static void add_board(struct build *b)
{
    b->scene = cJSON_CreateObject();
    const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(b->in, "name"));
    cJSON_AddStringToObject(b->scene, "name", name ? name : "board");
    cJSON_AddStringToObject(b->scene, "background", "20242a");
    b->instances = cJSON_AddArrayToObject(b->scene, "instances");
    cJSON *bi = cJSON_CreateObject();
    cJSON_AddStringToObject(bi, "name", "board");
    cJSON *prim = cJSON_AddObjectToObject(bi, "primitive");
    cJSON_AddStringToObject(prim, "type", b->outline_text ? "slab" : "box");
    cJSON *pp = cJSON_AddObjectToObject(prim, "params");
    if (b->outline_text) {
        /* Drawn in the board's plane from z = -t to 0, laid onto the scene by Rx(-90). */
        cJSON_AddStringToObject(pp, "points", b->outline_text);
        cJSON_AddNumberToObject(pp, "h", b->t);
        double c[3] = {0, -b->t, 0}, rx[3] = {-90, 0, 0};
        cJSON_AddItemToObject(bi, "translation", vec(c, 3));
        cJSON_AddItemToObject(bi, "rotation", vec(rx, 3));
    } else {
        cJSON_AddNumberToObject(pp, "w", b->w);
        cJSON_AddNumberToObject(pp, "h", b->t);
        cJSON_AddNumberToObject(pp, "d", b->h);
        double c[3] = {b->origin[0] + b->w / 2, -b->t / 2, -(b->origin[1] + b->h / 2)};
        cJSON_AddItemToObject(bi, "translation", vec(c, 3));
    }
    cJSON_AddStringToObject(pp, "color", b->board_color);
    cJSON_AddStringToObject(bi, "layer", "board");
    cJSON_AddItemToArray(b->instances, bi);
}

/* One part: its package's model (or a placeholder box with its label), turned to its side and
 * angle, the mapping's offset turned with it. */
static enum vt_status place_part(struct build *b, const struct part *p)
{
    const cJSON *map = cJSON_GetObjectItemCaseSensitive(b->packages, p->package);
    bool ok = true;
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
        vtd_json_vec(cJSON_GetObjectItemCaseSensitive(map, "offset"), 3, -1e7, 1e7, off);
        vtd_json_vec(cJSON_GetObjectItemCaseSensitive(map, "rotation"), 3, -1e7, 1e7, rot);
        const cJSON *s = cJSON_GetObjectItemCaseSensitive(map, "scale");
        if (cJSON_IsNumber(s))
            scale = s->valuedouble;
        b->placed++;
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
        b->placeholders++;
    }
    vt_quat_from_euler(r0, rot);
    double q[4];
    vt_quat_multiply(q, side, r0);
    /* The offset is in the part's frame: turned with it. */
    double qo[3];
    vt_quat_rotate(qo, q, off);
    double tr[3] = {p->x + qo[0], (p->bottom ? -b->t : 0) + qo[1], -p->y + qo[2]};
    cJSON_AddItemToObject(x, "translation", vec(tr, 3));
    cJSON_AddItemToObject(x, "quaternion", vec(q, 4));
    if (!map && !label_add(&b->labels[p->bottom], p->ref, q, p->x, p->y, pw, pd,
                           p->bottom ? -(b->t + ph + LABEL_LIFT) : ph + LABEL_LIFT, p->bottom))
        ok = !vt_fail_nomem(b->err);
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
    cJSON_AddItemToArray(b->instances, x);
    if (p->bottom)
        b->bottom++;
    return status_of(b, ok);
}

static enum vt_status place_parts(struct build *b)
{
    enum vt_status st = VT_OK;
    for (size_t i = 0; st == VT_OK && i < b->nparts; i++)
        st = place_part(b, &b->parts[i]);
    return st;
}

/* The batch (index into b->layers) for a trace's layer, added if new. */
static enum vt_status trace_layer(struct build *b, const cJSON *tr, const char *where, size_t *out)
{
    const char *layer = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(tr, "layer"));
    if (!layer)
        layer = "F.Cu";
    size_t li = 0;
    while (li < b->nlayers && strcmp(b->layers[li].name, layer))
        li++;
    if (li == b->nlayers) {
        if (b->nlayers == 16 || strlen(layer) >= sizeof b->layers[0].name)
            return vtd_json_fail(b->err, VT_ERR_INVALID, where, "layer",
                                 "at most 16 layers, names under 32 bytes");
        snprintf(b->layers[b->nlayers].name, sizeof b->layers[b->nlayers].name, "%s", layer);
        b->nlayers++;
    }
    *out = li;
    return VT_OK;
}

/* A polyline trace's points, each segment a line of the batch. */
static enum vt_status trace_points(struct build *b, const cJSON *pts, const char *where,
                                   struct layer_lines *l, double tw)
{
    double prev[2] = {0, 0};
    int k = 0;
    bool ok = true;
    const cJSON *pt;
    if (!cJSON_IsArray(pts) || cJSON_GetArraySize(pts) < 2)
        return vtd_json_fail(b->err, VT_ERR_INVALID, where, "points", "at least two [x, y] points");
    cJSON_ArrayForEach(pt, pts) {
        double q[2];
        if (!vtd_json_vec(pt, 2, -1e7, 1e7, q)) {
            char path[80];
            snprintf(path, sizeof path, "%s.points[%d]", where, k);
            ok = !vtd_json_fail(b->err, VT_ERR_INVALID, path, NULL, "[x, y]");
            break;
        }
        if (k++ && !lines_add(l, prev[0], prev[1], q[0], q[1], tw))
            ok = !vt_fail_nomem(b->err);
        prev[0] = q[0], prev[1] = q[1];
        b->segments += k > 1;
    }
    return status_of(b, ok);
}

/* A segment trace: x1, y1, x2, y2. */
static enum vt_status trace_segment(struct build *b, const cJSON *tr, const char *where,
                                    struct layer_lines *l, double tw)
{
    static const char *const keys[4] = {"x1", "y1", "x2", "y2"};
    double s[4];
    bool ok = true;
    for (int k = 0; k < 4 && ok; k++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(tr, keys[k]);
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble) || fabs(v->valuedouble) > 1e7)
            ok =
                !vtd_json_fail(b->err, VT_ERR_INVALID, where, keys[k], "a number (or give points)");
        else
            s[k] = v->valuedouble;
    }
    if (ok && !lines_add(l, s[0], s[1], s[2], s[3], tw))
        ok = !vt_fail_nomem(b->err);
    b->segments++;
    return status_of(b, ok);
}

/* traces[index]: a segment {x1, y1, x2, y2, width, layer} or a polyline {points, width, layer},
 * added to its layer's batch. */
static enum vt_status read_trace(struct build *b, const cJSON *tr, int index)
{
    static const char *const tf[] = {"x1", "y1", "x2", "y2", "points", "width", "layer", NULL};
    char where[48];
    snprintf(where, sizeof where, "traces[%d]", index);
    if (!cJSON_IsObject(tr))
        return vtd_json_fail(b->err, VT_ERR_INVALID, where, NULL, "an object");
    enum vt_status st = vtd_json_known_fields(tr, tf, where, b->err);
    if (st != VT_OK)
        return st;
    const cJSON *wv = cJSON_GetObjectItemCaseSensitive(tr, "width");
    double tw = cJSON_IsNumber(wv) ? wv->valuedouble : 0.25;
    if (!(tw > 0) || tw > 100)
        return vtd_json_fail(b->err, VT_ERR_INVALID, where, "width", "millimetres above 0");
    size_t li = 0;
    if ((st = trace_layer(b, tr, where, &li)) != VT_OK)
        return st;
    const cJSON *pts = cJSON_GetObjectItemCaseSensitive(tr, "points");
    st = pts ? trace_points(b, pts, where, &b->layers[li], tw)
             : trace_segment(b, tr, where, &b->layers[li], tw);
    if (st == VT_OK && b->segments > MAX_TRACES)
        st = vtd_json_fail(b->err, VT_ERR_INVALID, NULL, NULL, "more than %d trace segments",
                           MAX_TRACES);
    return st;
}

static enum vt_status read_traces(struct build *b)
{
    const cJSON *traces = cJSON_GetObjectItemCaseSensitive(b->in, "traces");
    if (traces && !cJSON_IsArray(traces))
        return vtd_json_fail(b->err, VT_ERR_INVALID, NULL, "traces",
                             "a list of segments or polylines");
    int ti = 0;
    const cJSON *tr;
    cJSON_ArrayForEach(tr, traces) {
        enum vt_status st = read_trace(b, tr, ti++);
        if (st != VT_OK)
            return st;
    }
    return VT_OK;
}

/* A batch of lines as a polyline instance named `name`, its params (*params: the caller adds
 * the rest) opening with the lines. */
static cJSON *batch_start(const char *name, const char *lines, cJSON **params)
{
    cJSON *x = cJSON_CreateObject();
    cJSON_AddStringToObject(x, "name", name);
    cJSON *prim = cJSON_AddObjectToObject(x, "primitive");
    cJSON_AddStringToObject(prim, "type", "polyline");
    *params = cJSON_AddObjectToObject(prim, "params");
    cJSON_AddStringToObject(*params, "lines", lines);
    return x;
}

/* The batch, drawn in the board's XY plane, laid onto the scene's XZ plane by Rx(-90) (board y
 * becomes scene -z, and the line's +Z face looks up), on its layer. */
static void batch_finish(cJSON *x, const char *layer)
{
    double rx[3] = {-90, 0, 0};
    cJSON_AddItemToObject(x, "rotation", vec(rx, 3));
    cJSON_AddStringToObject(x, "layer", layer);
}

/* The traces: one batch a layer. */
static void add_trace_batches(struct build *b)
{
    for (size_t li = 0; li < b->nlayers; li++) {
        bool back = !strcmp(b->layers[li].name, "B.Cu");
        char name[64];
        snprintf(name, sizeof name, "traces %.31s", b->layers[li].name);
        cJSON *pp, *x = batch_start(name, b->layers[li].lines, &pp);
        cJSON_AddNumberToObject(pp, "z", back ? -(b->t + COPPER_LIFT) : COPPER_LIFT);
        cJSON_AddStringToObject(pp, "side", back ? "bottom" : "top");
        cJSON_AddNumberToObject(pp, "segments", cap_segments(b->layers[li].widest));
        cJSON_AddStringToObject(pp, "color", layer_color(b->layers[li].name));
        batch_finish(x, b->layers[li].name);
        cJSON_AddItemToArray(b->instances, x);
    }
}

/* The labels: one batch a side, on its silkscreen layer; clicks go through them to the part. */
static void add_label_batches(struct build *b)
{
    for (int side = 0; side < 2; side++) {
        if (!b->labels[side].count)
            continue;
        const char *layer = side ? "B.Silkscreen" : "F.Silkscreen";
        char name[64];
        snprintf(name, sizeof name, "labels %s", layer);
        cJSON *pp, *x = batch_start(name, b->labels[side].lines, &pp);
        cJSON_AddStringToObject(pp, "side", side ? "bottom" : "top");
        cJSON_AddNumberToObject(pp, "segments", 2);
        cJSON_AddStringToObject(pp, "color", "f2f2f2");
        batch_finish(x, layer);
        cJSON_AddFalseToObject(x, "pickable");
        cJSON_AddItemToArray(b->instances, x);
    }
}

static cJSON *report_of(const struct build *b)
{
    cJSON *r = cJSON_CreateObject();
    cJSON_AddNumberToObject(r, "components", (double)b->nparts);
    cJSON_AddNumberToObject(r, "with_models", (double)b->placed);
    cJSON_AddNumberToObject(r, "placeholders", (double)b->placeholders);
    cJSON_AddNumberToObject(r, "bottom", (double)b->bottom);
    cJSON_AddNumberToObject(r, "trace_segments", (double)b->segments);
    cJSON_AddNumberToObject(r, "trace_layers", (double)b->nlayers);
    cJSON_AddNumberToObject(r, "label_strokes", (double)(b->labels[0].count + b->labels[1].count));
    return r;
}

/* The steps in order: the description is read and checked (document, board, positions,
 * packages), then the scene is built (board, parts, traces: read as they are added), then the
 * batches and the report. */
static enum vt_status build_scene(struct build *b, const char *text, size_t n)
{
    enum vt_status st = read_document(b, text, n);
    if (st == VT_OK)
        st = read_board(b);
    if (st == VT_OK)
        st = read_positions(b);
    if (st == VT_OK)
        st = read_packages(b);
    if (st != VT_OK)
        return st;
    add_board(b);
    if ((st = place_parts(b)) != VT_OK || (st = read_traces(b)) != VT_OK)
        return st;
    add_trace_batches(b);
    add_label_batches(b);
    return VT_OK;
}

enum vt_status vtd_board_scene(cJSON **out, cJSON **report, const char *text, size_t n,
                               struct vt_error *err)
{
    struct vt_error local;
    struct build b = {.err = err ? err : &local, /* its status is the one returned */
                      .t = 1.6,
                      .board_color = "1f5f3a"};
    *out = NULL;
    *report = NULL;
    enum vt_status st = build_scene(&b, text, n);
    if (st == VT_OK)
        *report = report_of(&b);
    for (size_t li = 0; li < b.nlayers; li++)
        free(b.layers[li].lines);
    free(b.labels[0].lines);
    free(b.labels[1].lines);
    free(b.outline_text);
    free(b.parts);
    cJSON_Delete(b.in);
    if (st != VT_OK) {
        cJSON_Delete(b.scene);
        return b.err->status;
    }
    *out = b.scene;
    return VT_OK;
}
