/* Circuit-board assemblies: POST /api/boards turns what a PCB tool exports into a scene.
 *
 *     {"name": "blinky",
 *      "board": {"width": 50, "height": 30, "thickness": 1.6, "origin": [0, 0], "color": "1f5f3a"},
 *      "positions": "<a KiCad .pos file, ASCII or CSV>",
 *      "packages": {"R_0603_1608Metric": {"model": "ID", "offset": [0, 0, 0],
 *                                         "rotation": [0, 0, 0], "scale": 1}},
 *      "traces": [{"x1": 0, "y1": 0, "x2": 10, "y2": 0, "width": 0.25, "layer": "F.Cu"},
 *                 {"points": [[0, 0], [5, 5]], "width": 0.5, "layer": "B.Cu"}]}
 *
 * Millimetres, KiCad's board frame (X right, Y up). Bottom parts are turned over to the
 * underside; a package without a model becomes a placeholder box sized from its name; traces
 * become thick lines with round caps, one batch per layer. */
#ifndef VITRINE_SERVER_BOARD_H
#define VITRINE_SERVER_BOARD_H

#include <vitrine/vitrine.h>

#include <cjson/cJSON.h>
#include <stddef.h>

/* The scene for a board description: on VT_OK *scene (caller owns: cJSON_Delete) and *report,
 * the counts (components, with_models, placeholders, bottom, trace_segments, trace_layers,
 * label_strokes; caller owns). Else both are NULL and err (may be NULL) says where and what as
 * scene.h's checks do: err->file the JSON path ("traces[3].width", "" for the document or a
 * positions line), err->message what is wrong; VT_ERR_INVALID, or VT_ERR_NOMEM. The models a
 * package names are not looked up here: the scene's check does that. */
enum vt_status vtd_board_scene(cJSON **scene, cJSON **report, const char *text, size_t n,
                               struct vt_error *err);

#endif
