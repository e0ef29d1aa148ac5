/* fuzz_http's request bodies, built from the input's bytes: JSON values, scene and board
 * documents (with the tables of the keys and values their checks read), KiCad position files,
 * OBJ and MTL, gzip, a stored zip, multipart. */
#define _GNU_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "fuzz_http.h"

/* ---- Tables: what the handlers read ---------------------------------------------------------- */

static const char *const prim_types[] = {"box",      "rectangle", "quad", "triangle", "circle",
                                         "cylinder", "sphere",    "line", "polyline", "slab",
                                         "text",     "cone",      "",     "BOX"};

static const char *const json_numbers[] = {
    "0",     "1",      "-1",     "0.5",   "2",  "90",      "-90",    "360",
    "1e308", "-1e308", "1e-320", "1e999", "-0", "3.14159", "100000", "4294967296",
    "2800",  "4096",   "0.0001", "1.6",   "45", "1e3"};

static const char *const json_strings[] = {"@M",
                                           "@S",
                                           "@X",
                                           "",
                                           "ff0000",
                                           "#00ff00",
                                           "00FF00",
                                           "fff",
                                           "zzzzzz",
                                           "top",
                                           "bottom",
                                           "F.Cu",
                                           "B.Cu",
                                           "F.Silkscreen",
                                           "nearest",
                                           "bilinear",
                                           "trilinear",
                                           "anisotropic",
                                           "/api/models/@M/checker.png",
                                           "/api/models/@M/textures/checker.png",
                                           "//elsewhere.example/t.png",
                                           "http://elsewhere.example/t.png",
                                           "../../etc/passwd",
                                           "/api/models/@X/a.png",
                                           "javascript:x",
                                           "vase",
                                           "R_0603_1608Metric",
                                           "SOT-23",
                                           "\\u0000",
                                           "\\ud800",
                                           "box",
                                           "text",
                                           "R12"};

static const char *const scene_keys[] = {"name",      "background", "ambient", "light", "camera",
                                         "instances", "extras",     "version", ""};

static const char *const instance_keys[] = {
    "name",      "model",          "translation", "rotation", "scale",    "visible",   "color",
    "overrides", "texture_filter", "layer",       "info",     "pickable", "primitive", "colour"};

static const char *const prim_params[] = {"w",      "h",     "d",      "color", "r",     "segments",
                                          "capped", "p",     "a",      "b",     "width", "z",
                                          "side",   "lines", "points", "text",  "size",  "x"};

static const char *const packages[] = {"R_0603_1608Metric",
                                       "C_0805_2012Metric",
                                       "0201",
                                       "2512",
                                       "SOT-23",
                                       "SOT-223",
                                       "TO-220",
                                       "QFN-16_3x3mm",
                                       "SOIC-8_3.9x4.9mm_P1.27mm",
                                       "X_1.5x2.5mm",
                                       "",
                                       "LED"};

/* A string of the input made safe to stand inside a JSON string. */
static void put_json_chars(struct buf *b, struct in *in, size_t max)
{
    const uint8_t *s;
    size_t n = bytes(in, max, &s);
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '"' || s[i] == '\\')
            putf(b, "\\%c", s[i]);
        else if (s[i] < 0x20)
            putf(b, "\\u%04x", s[i]);
        else
            put(b, s + i, 1);
    }
}
static void gen_json(struct buf *b, struct in *in, int depth);

static void gen_color(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 4 == 0)
        gen_json(b, in, 2);
    else {
        unsigned r = u8(in), g = u8(in), bl = u8(in);
        putf(b, "\"%s%02x%02x%02x\"", k & 4 ? "#" : "", r, g, bl);
    }
}

static void gen_number(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 2)
        puts_(b, PICK(in, json_numbers));
    else
        putf(b, "%g", (double)(int16_t)u16(in) / (double)(1 + k % 64));
}

static void gen_vec(struct buf *b, struct in *in, unsigned n)
{
    puts_(b, "[");
    for (unsigned i = 0; i < n; i++) {
        if (i)
            puts_(b, ",");
        gen_number(b, in);
    }
    puts_(b, "]");
}

/* Any JSON value (and now and then not JSON). */
static void gen_json(struct buf *b, struct in *in, int depth)
{
    unsigned k = u8(in) % 12;
    if (depth > 4 && k >= 7)
        k = 0;
    switch (k) {
    case 0:
    case 1: gen_number(b, in); break;
    case 2: {
        const char *s = PICK(in, json_strings);
        puts_(b, "\"");
        put_subst(b, s, strlen(s));
        puts_(b, "\"");
        break;
    }
    case 3:
        puts_(b, "\"");
        put_json_chars(b, in, 64);
        puts_(b, "\"");
        break;
    case 4: puts_(b, u8(in) % 2 ? "true" : "false"); break;
    case 5: puts_(b, "null"); break;
    case 6: put_input(b, in, 16); break; /* raw bytes: not always JSON */
    case 7:
    case 8: gen_vec(b, in, u8(in) % 5); break;
    case 9:
    case 10: {
        puts_(b, "{");
        unsigned n = u8(in) % 5;
        for (unsigned i = 0; i < n; i++) {
            if (i)
                puts_(b, ",");
            puts_(b, "\"");
            if (u8(in) % 4 == 0)
                put_json_chars(b, in, 24);
            else
                puts_(b, PICK(in, instance_keys));
            puts_(b, "\":");
            gen_json(b, in, depth + 1);
        }
        puts_(b, "}");
        break;
    }
    default: {
        puts_(b, "[");
        unsigned n = u8(in) % 5;
        for (unsigned i = 0; i < n; i++) {
            if (i)
                puts_(b, ",");
            gen_json(b, in, depth + 1);
        }
        puts_(b, "]");
        break;
    }
    }
}

static void gen_primitive(struct buf *b, struct in *in)
{
    puts_(b, "{\"type\":\"");
    puts_(b, PICK(in, prim_types));
    puts_(b, "\",\"params\":{");
    unsigned n = u8(in) % 5;
    for (unsigned i = 0; i < n; i++) {
        if (i)
            puts_(b, ",");
        putf(b, "\"%s\":", PICK(in, prim_params));
        unsigned k = u8(in) % 4;
        if (k == 0)
            gen_json(b, in, 3);
        else if (k == 1)
            gen_number(b, in);
        else
            putf(b, "\"%s\"", PICK(in, param_values));
    }
    puts_(b, "}}");
}

static void gen_instance(struct buf *b, struct in *in)
{
    unsigned mask = u16(in);
    if (!(mask & 0x3000))
        mask |= u8(in) % 2 ? 0x0002 : 0x1000; /* mostly a model or a primitive */
    puts_(b, "{");
    bool first = true;
    for (unsigned i = 0; i < sizeof instance_keys / sizeof instance_keys[0]; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", instance_keys[i]);
        first = false;
        bool fuzz = u8(in) % 8 == 0; /* a value of any kind */
        if (fuzz) {
            gen_json(b, in, 2);
            continue;
        }
        switch (i) {
        case 1: putf(b, "\"%s\"", u8(in) % 8 ? cur->model : missing_id); break;
        case 2:
        case 3: gen_vec(b, in, 3); break;
        case 4:
            if (u8(in) % 2)
                gen_vec(b, in, 3);
            else
                gen_number(b, in);
            break;
        case 5:
        case 11: puts_(b, u8(in) % 2 ? "true" : "false"); break;
        case 6: gen_color(b, in); break;
        case 7: {
            putf(b, "{\"%s\":{\"color\":", u8(in) % 2 ? "vase" : "");
            gen_color(b, in);
            puts_(b, ",\"texture\":\"");
            const char *s = PICK(in, json_strings);
            put_subst(b, s, strlen(s));
            puts_(b, "\"}}");
            break;
        }
        case 12: gen_primitive(b, in); break;
        default: gen_json(b, in, 2); break;
        }
    }
    puts_(b, "}");
}

void gen_scene(struct buf *b, struct in *in)
{
    unsigned mask = u8(in) | 0x20; /* instances, nearly always */
    if (u8(in) % 16 == 0)
        mask &= ~0x20u;
    puts_(b, "{");
    bool first = true;
    for (unsigned i = 0; i < sizeof scene_keys / sizeof scene_keys[0]; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", scene_keys[i]);
        first = false;
        switch (i) {
        case 1:
        case 2: gen_color(b, in); break;
        case 3:
            puts_(b, "{\"direction\":");
            gen_vec(b, in, u8(in) % 2 ? 3 : u8(in) % 5);
            puts_(b, ",\"color\":");
            gen_color(b, in);
            puts_(b, "}");
            break;
        case 4:
            puts_(b, "{\"yaw\":");
            gen_number(b, in);
            puts_(b, ",\"pitch\":");
            gen_number(b, in);
            puts_(b, "}");
            break;
        case 5: {
            puts_(b, "[");
            unsigned n = u8(in) % 8;
            /* Now and then many copies of one instance: a scene's size is work for compose. */
            unsigned copies = u8(in) % 32 == 0 ? 1 + u8(in) * 2 : 1;
            for (unsigned j = 0; j < n; j++) {
                size_t at = b->n;
                if (j)
                    puts_(b, ",");
                gen_instance(b, in);
                size_t from = at + (j ? 1 : 0), len = b->n - from;
                for (unsigned c = 1; c < copies; c++) {
                    puts_(b, ",");
                    put(b, b->p + from, len);
                }
            }
            puts_(b, "]");
            break;
        }
        default: gen_json(b, in, 1); break;
        }
    }
    puts_(b, "}");
}

/* A KiCad .pos file: ASCII (blanks) or CSV, with parts from the tables and the input. */
static void gen_positions(struct buf *b, struct in *in)
{
    bool csv = u8(in) % 3 == 0;
    unsigned n = u8(in) % 10;
    if (csv)
        puts_(b, "Ref,Val,Package,PosX,PosY,Rot,Side\\n");
    else
        puts_(b, "## Unit = mm, Angle = deg.\\n# Ref     Val       Package     PosX   PosY   Rot  "
                 "Side\\n");
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        const char *sep = csv ? "," : "  ";
        if (k % 16 == 15) {
            put_json_chars(b, in, 80);
        } else {
            putf(b, "%s%u%s", k & 1 ? "R" : "U", i, sep);
            if (csv && k & 2)
                puts_(b, "\\\"10k, 1%\\\"");
            else
                puts_(b, "10k");
            putf(b, "%s%s%s", sep, PICK(in, packages), sep);
            gen_number(b, in);
            puts_(b, sep);
            gen_number(b, in);
            puts_(b, sep);
            gen_number(b, in);
            putf(b, "%s%s", sep, k & 4 ? "bottom" : k & 8 ? "top" : "left");
        }
        puts_(b, "\\n");
    }
    if (u8(in) % 2)
        puts_(b, "## End\\n");
}

void gen_board(struct buf *b, struct in *in)
{
    unsigned mask = u8(in) | 0x06;
    puts_(b, "{");
    bool first = true;
    const char *keys[] = {"name", "board", "positions", "packages", "traces", "extra"};
    for (unsigned i = 0; i < 6; i++) {
        if (!(mask & (1u << i)))
            continue;
        putf(b, "%s\"%s\":", first ? "" : ",", keys[i]);
        first = false;
        bool fuzz = u8(in) % 16 == 0;
        if (fuzz) {
            gen_json(b, in, 2);
            continue;
        }
        switch (i) {
        case 1: {
            unsigned bm = u8(in);
            puts_(b, "{\"thickness\":");
            gen_number(b, in);
            if (bm & 1) {
                puts_(b, ",\"outline\":[");
                unsigned n = u8(in) % 8;
                for (unsigned j = 0; j < n; j++) {
                    puts_(b, j ? "," : "");
                    gen_vec(b, in, u8(in) % 8 ? 2 : 3);
                }
                puts_(b, "]");
            } else {
                puts_(b, ",\"width\":");
                gen_number(b, in);
                puts_(b, ",\"height\":");
                gen_number(b, in);
            }
            if (bm & 2) {
                puts_(b, ",\"origin\":");
                gen_vec(b, in, 2);
            }
            if (bm & 4) {
                puts_(b, ",\"color\":");
                gen_color(b, in);
            }
            puts_(b, "}");
            break;
        }
        case 2:
            puts_(b, "\"");
            gen_positions(b, in);
            puts_(b, "\"");
            break;
        case 3: {
            puts_(b, "{");
            unsigned n = u8(in) % 3;
            for (unsigned j = 0; j < n; j++) {
                const char *pkg = PICK(in, packages);
                putf(b, "%s\"%s\":{\"model\":\"%s\",\"offset\":", j ? "," : "", pkg,
                     u8(in) % 8 ? cur->model : missing_id);
                gen_vec(b, in, 3);
                puts_(b, ",\"rotation\":");
                gen_vec(b, in, 3);
                puts_(b, ",\"scale\":");
                gen_number(b, in);
                puts_(b, "}");
            }
            puts_(b, "}");
            break;
        }
        case 4: {
            puts_(b, "[");
            unsigned n = u8(in) % 6;
            for (unsigned j = 0; j < n; j++) {
                puts_(b, j ? "," : "");
                if (u8(in) % 2) {
                    puts_(b, "{\"x1\":");
                    gen_number(b, in);
                    puts_(b, ",\"y1\":");
                    gen_number(b, in);
                    puts_(b, ",\"x2\":");
                    gen_number(b, in);
                    puts_(b, ",\"y2\":");
                    gen_number(b, in);
                } else {
                    puts_(b, "{\"points\":[");
                    unsigned m = u8(in) % 6;
                    for (unsigned q = 0; q < m; q++) {
                        puts_(b, q ? "," : "");
                        gen_vec(b, in, 2);
                    }
                    puts_(b, "]");
                }
                puts_(b, ",\"width\":");
                gen_number(b, in);
                putf(b, ",\"layer\":\"%s\"}", u8(in) % 2 ? "F.Cu" : "B.Cu");
            }
            puts_(b, "]");
            break;
        }
        default: gen_json(b, in, 2); break;
        }
    }
    puts_(b, "}");
}

/* A small OBJ (and now and then an MTL reference), with the input's lines mixed in. */
void gen_obj(struct buf *b, struct in *in)
{
    unsigned k = u8(in);
    if (k % 4 == 0)
        puts_(b, "mtllib m.mtl\nusemtl red\n");
    unsigned nv = 3 + u8(in) % 6;
    for (unsigned i = 0; i < nv; i++)
        putf(b, "v %d %d %d\n", (int)(i % 3), (int)(i / 3), (int)(i % 2));
    if (k & 4)
        puts_(b, "vt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n");
    else
        puts_(b, "f 1 2 3\n");
    if (k & 8)
        putf(b, "f %d %d %d\n", -1, (int)nv, 2);
    if (k & 16)
        put_input(b, in, 200);
}

static void gen_mtl(struct buf *b, struct in *in)
{
    puts_(b, "newmtl red\nKd 1 0 0\n");
    if (u8(in) % 2)
        puts_(b, "map_Kd t.png\n");
    if (u8(in) % 2)
        put_input(b, in, 100);
}

void gen_gzip(struct buf *b, const char *data, size_t n, bool corrupt)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    if (deflateInit2(&z, 6, Z_DEFLATED, 31, 8, Z_DEFAULT_STRATEGY) != Z_OK)
        die("deflateInit2");
    uLong bound = deflateBound(&z, (uLong)n) + 32;
    unsigned char *out = malloc(bound);
    if (!out)
        die("out of memory");
    z.next_in = (Bytef *)data;
    z.avail_in = (uInt)n;
    z.next_out = out;
    z.avail_out = (uInt)bound;
    deflate(&z, Z_FINISH);
    size_t len = bound - z.avail_out;
    deflateEnd(&z);
    if (corrupt && len > 12)
        out[len / 2] ^= 0x55, len -= len / 4;
    put(b, out, len);
    free(out);
}

static void le16(struct buf *b, unsigned v)
{
    unsigned char c[2] = {(unsigned char)v, (unsigned char)(v >> 8)};
    put(b, c, 2);
}

static void le32(struct buf *b, uint32_t v)
{
    unsigned char c[4] = {(unsigned char)v, (unsigned char)(v >> 8), (unsigned char)(v >> 16),
                          (unsigned char)(v >> 24)};
    put(b, c, 4);
}

/* A zip of stored entries (names from the input now and then), maybe with a lying size. */
void gen_zip(struct buf *b, struct in *in)
{
    struct buf files[3] = {{0}}, names[3] = {{0}};
    unsigned n = 1 + u8(in) % 3, lie = u8(in);
    static const char *const znames[] = {
        "m.obj",    "chair/m.obj", "m.mtl",    "t.png",    "__MACOSX/._m.obj",
        "../m.obj", "/abs.obj",    "a\\b.obj", "m.obj.gz", "C:/x.obj"};
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        if (k % 8 == 7)
            put_input(&names[i], in, 40);
        else
            puts_(&names[i], i == 0 ? znames[k % 2] : PICK(in, znames));
        if (i == 0)
            gen_obj(&files[i], in);
        else if (strstr(names[i].p ? names[i].p : "", ".mtl"))
            gen_mtl(&files[i], in);
        else
            put_input(&files[i], in, 100);
    }
    struct buf central = {0};
    for (unsigned i = 0; i < n; i++) {
        uint32_t offset = (uint32_t)b->n;
        uint32_t crc = (uint32_t)crc32(0, (const Bytef *)files[i].p, (uInt)files[i].n);
        uint32_t size = (uint32_t)files[i].n;
        uint32_t claimed = lie % 4 == 1 && i == 0 ? 0x7fffffffu : size;
        le32(b, 0x04034b50);
        le16(b, 20), le16(b, lie % 4 == 2 ? 1 : 0), le16(b, 0), le16(b, 0), le16(b, 0);
        le32(b, crc), le32(b, size), le32(b, claimed);
        le16(b, (unsigned)names[i].n), le16(b, 0);
        put(b, names[i].p, names[i].n);
        put(b, files[i].p, files[i].n);
        le32(&central, 0x02014b50);
        le16(&central, 20), le16(&central, 20), le16(&central, lie % 4 == 2 ? 1 : 0);
        le16(&central, 0), le16(&central, 0), le16(&central, 0);
        le32(&central, crc), le32(&central, size), le32(&central, claimed);
        le16(&central, (unsigned)names[i].n), le16(&central, 0), le16(&central, 0);
        le16(&central, 0), le16(&central, 0), le32(&central, 0), le32(&central, offset);
        put(&central, names[i].p, names[i].n);
    }
    uint32_t cd_at = (uint32_t)b->n;
    put(b, central.p, central.n);
    le32(b, 0x06054b50);
    le16(b, 0), le16(b, 0), le16(b, n), le16(b, lie % 4 == 3 ? 60000 : n);
    le32(b, (uint32_t)central.n), le32(b, cd_at), le16(b, 0);
    buf_free(&central);
    for (unsigned i = 0; i < n; i++) {
        buf_free(&files[i]);
        buf_free(&names[i]);
    }
}

void gen_multipart(struct buf *b, struct in *in, const char *boundary)
{
    unsigned n = 1 + u8(in) % 4;
    static const char *const fields[] = {"file", "file", "file", "name", "obj", "files", ""};
    static const char *const fnames[] = {"m.obj",    "m.mtl",        "t.png",     "m.obj.gz",
                                         "../m.obj", "tex/t.png",    "a\\b.obj",  "m.zip",
                                         "",         "%2e%2e/m.obj", "C:\\m.obj", "m.obj\"; x=\"y"};
    for (unsigned i = 0; i < n; i++) {
        unsigned k = u8(in);
        putf(b, "--%s\r\n", boundary);
        const char *field = i == 0 ? "file" : PICK(in, fields);
        const char *fname = i == 0 ? "m.obj" : PICK(in, fnames);
        putf(b, "Content-Disposition: form-data; name=\"%s\"", field);
        if (strcmp(field, "name") && strcmp(field, "obj"))
            putf(b, "; filename=\"%s\"", fname);
        puts_(b, "\r\n");
        if (k & 1)
            puts_(b, "Content-Type: application/octet-stream\r\n");
        if (k & 2)
            put_input(b, in, 40); /* a header of the input's */
        puts_(b, "\r\n");
        if (!strcmp(field, "name") || !strcmp(field, "obj"))
            put_input(b, in, 64);
        else if (strstr(fname, ".mtl"))
            gen_mtl(b, in);
        else if (strstr(fname, ".png"))
            put(b, fixture_png, k & 4 ? fixture_png_n : fixture_png_n / 2);
        else if (strstr(fname, ".gz")) {
            struct buf o = {0};
            gen_obj(&o, in);
            gen_gzip(b, o.p, o.n, k & 8);
            buf_free(&o);
        } else if (strstr(fname, ".zip"))
            gen_zip(b, in);
        else
            gen_obj(b, in);
        puts_(b, "\r\n");
    }
    if (u8(in) % 8)
        putf(b, "--%s--\r\n", boundary);
}
