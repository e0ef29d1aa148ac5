"""POST /api/boards with the example board (tests/fixtures/board: a KiCad .pos file, a package
mapping to an uploaded resistor model, traces on two layers): the counts, bottom parts turned
over to the underside, placeholders sized from their package names, traces batched per layer,
the scene it makes (stored, composed, validated), and bad boards (400 JSON saying where)."""
import json
import math
import os
import subprocess
import sys
import tempfile
import urllib.parse

from vitrine_test import png
from vitrine_test.vtd import SOURCE_ROOT, Checks, Daemon, json_body, upload_multipart

checks = Checks()
check = checks.check
BOARD = os.path.join(SOURCE_ROOT, "tests", "fixtures", "board")


def rotate(q, v):
    """v turned by the unit quaternion q = [x, y, z, w]."""
    x, y, z, w = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return [v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx]


def main():
    text = open(os.path.join(BOARD, "blinky.json")).read()
    pos = open(os.path.join(BOARD, "blinky.pos")).read()
    check("the example board's request carries blinky.pos as it is", json.loads(text)["positions"] == pos)
    with Daemon(args=["--quiet"]) as d, tempfile.TemporaryDirectory(prefix="vt-board-") as tmp:
        files = [(f, open(os.path.join(BOARD, f), "rb").read()) for f in ("resistor.obj", "resistor.mtl")]
        st, _, body = upload_multipart(d, files)
        rid = (json_body(body) or {}).get("id")
        check("the resistor model uploads", st == 201, (st, body[:200]))
        st, h, body = d.request("POST", "/api/boards", body=text.replace("@RESISTOR@", rid).encode(),
                                headers={"Content-Type": "application/json"})
        made = json_body(body) or {}
        c = made.get("counts", {})
        check("POST /api/boards: 201, a scene, and its counts: 12 parts, 5 resistors with the "
              "model, 7 placeholders, 2 on the bottom, 13 trace segments on 2 layers",
              st == 201 and {k: v for k, v in c.items() if k != "label_strokes"} ==
              {"components": 12, "with_models": 5, "placeholders": 7, "bottom": 2,
               "trace_segments": 13, "trace_layers": 2} and c.get("label_strokes", 0) > 20,
              (st, body[:400]))
        sid = made.get("id")
        st, _, body = d.request("GET", f"/api/scenes/{sid}")
        scene = json_body(body) or {}
        inst = {i.get("name"): i for i in scene.get("instances", [])}
        check("the board is a 45 x 1.6 x 30 box with its top at y = 0",
              inst["board"]["primitive"]["params"] == {"w": 45, "h": 1.6, "d": 30, "color": "1f5f3a"} and
              inst["board"]["translation"] == [22.5, -0.8, -15], inst.get("board"))
        r1, r5 = inst["R1"], inst["R5"]
        up1 = rotate(r1["quaternion"], [0, 1, 0])
        up5 = rotate(r5["quaternion"], [0, 1, 0])
        check("R1 (top, at 10, 20) sits on the board at (10, 0, -20), its up still up",
              r1["translation"] == [10, 0, -20] and up1[1] > 0.999 and r1["model"] == rid, r1)
        check("R5 (bottom, at 30, 10) is turned over under the board: at (30, -1.6, -10), up "
              "pointing down", r5["translation"] == [30, -1.6, -10] and up5[1] < -0.999 and
              r5["layer"] == "bottom", r5)
        along = rotate(inst["R2"]["quaternion"], [1, 0, 0])
        check("R2 (Rot 90) turns its length from +X to board +Y (scene -Z)",
              abs(along[2] + 1) < 1e-6, along)
        u1 = inst["U1"]
        check("U1 (SOIC-8_3.9x4.9mm, no model) is a placeholder box 3.9 x 4.9 mm resting on the "
              "board, with its reference, value and package",
              u1["primitive"]["params"]["w"] == 3.9 and u1["primitive"]["params"]["d"] == 4.9 and
              abs(u1["translation"][1] - u1["primitive"]["params"]["h"] / 2) < 1e-9 and
              u1["info"]["reference"] == "U1" and u1["info"]["value"] == "NE555" and
              u1["info"]["package"].startswith("SOIC-8"), u1)
        check("C2 (C_1206) is 3.2 x 1.6 mm", inst["C2"]["primitive"]["params"]["w"] == 3.2 and
              inst["C2"]["primitive"]["params"]["d"] == 1.6, inst["C2"])
        tf, tb = inst.get("traces F.Cu"), inst.get("traces B.Cu")
        check("traces: one polyline batch per layer, top above the board, bottom below it",
              tf and tb and tf["primitive"]["type"] == "polyline" and
              tf["primitive"]["params"]["lines"].count(";") == 10 and
              tf["primitive"]["params"]["side"] == "top" and tb["primitive"]["params"]["side"] == "bottom" and
              tb["primitive"]["params"]["z"] < -1.6 and tf["rotation"] == [-90, 0, 0], (tf, tb))

        # Labels: every placeholder's reference on its face away from the board, one batch a
        # side, not pickable; each stroke inside its part's footprint at the face's height.
        lf, lb = inst.get("labels F.Silkscreen"), inst.get("labels B.Silkscreen")
        def strokes(batch):
            return [[float(v) for v in line.split(",")]
                    for line in batch["primitive"]["params"]["lines"].split(";")]
        holders = {n: i for n, i in inst.items() if "placeholder" in i.get("info", {})}
        def owner(line):
            """The placeholder whose footprint (board plane) holds both ends, and the face's
            height there, or None."""
            for name, i in holders.items():
                p = i["primitive"]["params"]
                bottom = i["layer"] == "bottom"
                x, z = i["translation"][0], i["translation"][2]
                ax = rotate(i["quaternion"], [1, 0, 0])
                az = rotate(i["quaternion"], [0, 0, 1])
                def inside(px, py):
                    dx, dz = px - x, -py - z
                    return (abs(dx * ax[0] + dz * ax[2]) <= p["w"] / 2 + 1e-6 and
                            abs(dx * az[0] + dz * az[2]) <= p["d"] / 2 + 1e-6)
                if inside(line[0], line[1]) and inside(line[2], line[3]):
                    face = -(1.6 + p["h"] + 0.01) if bottom else p["h"] + 0.01
                    return name, abs(line[5] - face) < 1e-4
            return None
        own_f = [owner(l) for l in strokes(lf)] if lf else []
        own_b = [owner(l) for l in strokes(lb)] if lb else []
        check("labels: one batch a side (F.Silkscreen, B.Silkscreen), not pickable, every stroke on "
              "a placeholder's outer face; all 6 top placeholders and C3 underneath labelled",
              lf and lb and lf.get("pickable") is False and lb.get("pickable") is False and
              lf["layer"] == "F.Silkscreen" and lb["primitive"]["params"]["side"] == "bottom" and
              all(o and o[1] for o in own_f + own_b) and
              {o[0] for o in own_f} == {"C1", "C2", "D1", "U1", "Q1", "J1"} and
              {o[0] for o in own_b} == {"C3"} and
              len(own_f) + len(own_b) == c.get("label_strokes"),
              (own_f, own_b))

        # Render checks: the board's thumbnail from straight above and from straight below.
        if os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1":
            def look(pitch):
                st, _, b = d.request("GET", f"/api/scenes/{sid}/thumbnail.png?w=720&h=480&yaw=0&pitch={pitch}")
                if st != 200:
                    return None
                im = png.decode(b)
                n = {"board": 0, "copper": 0, "label": 0, "resistor": 0}
                for y in range(im.height):
                    for x in range(im.width):
                        r, g_, bl = im.pixel(x, y)
                        if g_ > r + 25 and g_ > bl + 10:
                            n["board"] += 1
                        elif r > bl + 70 and g_ > bl + 30 and r > 90:
                            n["copper"] += 1
                        elif min(r, g_, bl) > 190:
                            n["label"] += 1
                        elif max(r, g_, bl) < 45 and im.pixel(0, 0) != (r, g_, bl):
                            n["resistor"] += 1  # the resistor bodies: near black
                return n
            top, under = look(89), look(-89)
            check(f"the board rendered from above: green board, the F.Cu copper, white labels, the "
                  f"resistors' black bodies ({top})",
                  top and top["board"] > 20000 and top["copper"] > 600 and top["label"] > 40 and
                  top["resistor"] > 15, top)
            check(f"from below: the underside, B.Cu's copper (less of it), C3's label and R5 "
                  f"({under})",
                  under and under["board"] > 20000 and 50 < under["copper"] < top["copper"] / 2 and
                  0 < under["label"] < top["label"] and under["resistor"] > 2, under)

        st, h, body = d.request("GET", f"/api/scenes/{sid}/scene.gltf")
        g = json_body(body) or {}
        inst_nodes = [n for n in g.get("nodes", []) if "EXT_mesh_gpu_instancing" in n.get("extensions", {})]
        counts = {n.get("name"): g["accessors"][n["extensions"]["EXT_mesh_gpu_instancing"]
                                               ["attributes"]["TRANSLATION"]]["count"]
                  for n in inst_nodes}
        check("scene.gltf: the five resistors are one model (body, two ends) drawn with GPU "
              "instancing, and so are the three identical 0805 placeholders (C1, C3, D1)",
              st == 200 and counts == {"body": 5, "end1": 5, "end2": 5, "box": 3}, (st, counts))
        if os.path.isdir(os.path.join(SOURCE_ROOT, "node_modules", "gltf-validator")):
            base = f"/api/scenes/{sid}/scene.gltf"
            root = os.path.join(tmp, "mirror")
            path = os.path.join(root, base.lstrip("/"))
            os.makedirs(os.path.dirname(path))
            open(path, "wb").write(body)
            for b in g["buffers"]:
                url = urllib.parse.urljoin(base, b["uri"])
                _, _, data = d.request("GET", url)
                local = os.path.join(root, urllib.parse.unquote(url).lstrip("/"))
                os.makedirs(os.path.dirname(local), exist_ok=True)
                open(local, "wb").write(data)
            r = subprocess.run(["node", os.path.join(SOURCE_ROOT, "tests", "tools", "validate-gltf.mjs"),
                                "--root", root, path], capture_output=True, text=True)
            check("the board's scene.gltf passes the Khronos validator", r.returncode == 0,
                  (r.stdout + r.stderr)[-1200:])

        # A board given by its outline: an extruded polygon, its top at y = 0.
        shaped = json.loads(text.replace("@RESISTOR@", rid))
        shaped["board"] = {"outline": [[0, 0], [45, 0], [45, 30], [20, 30], [20, 20], [0, 20]],
                           "thickness": 1.2}
        st, _, body = d.request("POST", "/api/boards", body=json.dumps(shaped).encode(),
                                headers={"Content-Type": "application/json"})
        sid2 = (json_body(body) or {}).get("id")
        st2, _, body2 = d.request("GET", f"/api/scenes/{sid2}")
        bd = {i.get("name"): i for i in (json_body(body2) or {}).get("instances", [])}.get("board", {})
        st3, _, _ = d.request("GET", f"/api/scenes/{sid2}/scene.gltf")
        check("a board outline (an L of six corners) becomes a slab 1.2 mm thick under y = 0",
              st == 201 and bd.get("primitive", {}).get("type") == "slab" and
              bd["primitive"]["params"]["h"] == 1.2 and bd.get("translation") == [0, -1.2, 0] and
              st3 == 200, (st, body[:300], bd))

        good = json.loads(text.replace("@RESISTOR@", rid))
        # KiCad's CSV position file: quoted names, unquoted numbers, the same parts.
        rows = ["Ref,Val,Package,PosX,PosY,Rot,Side"]
        for line in pos.splitlines():
            f = line.split()
            if len(f) == 7 and not line.startswith("#"):
                rows.append(",".join([f'"{x}"' for x in f[:3]] + f[3:6] + [f[6]]))
        as_csv = json.loads(json.dumps(good))
        as_csv["positions"] = "\n".join(rows) + "\n"
        st, _, body = d.request("POST", "/api/boards", body=json.dumps(as_csv).encode(),
                                headers={"Content-Type": "application/json"})
        cid = (json_body(body) or {}).get("id")
        st2, _, body2 = d.request("GET", f"/api/scenes/{cid}")
        from_csv = {i.get("name"): i for i in (json_body(body2) or {}).get("instances", [])}
        check(f"the same board from KiCad's CSV position file ({len(rows) - 1} parts): the same "
              "instances, placed the same", st == 201 and len(rows) - 1 == 12 and from_csv == inst,
              (st, body[:300]))
        for change, words in [
            (lambda b: b["board"].pop("width"), "board.width"),
            (lambda b: b["board"].update(outline=[[0, 0], [1, 1]]), "board.outline: 3 or more"),
            (lambda b: b.update(colour="red"), "colour: unknown field"),
            (lambda b: b.update(positions=pos.replace("R3        10k       R_0603_1608Metric          14.0000",
                                                      "R3        10k       R_0603_1608Metric          abc")),
             "positions line 7: PosX, PosY and Rot must be numbers"),
            (lambda b: b.update(positions=pos.replace("bottom", "left", 1)), "Side is top or bottom"),
            (lambda b: b.update(positions="R1 330 R_0603 1 2\n"), "positions line 1: 5 fields"),
            (lambda b: b["traces"].append({"x1": 0, "y1": 0, "x2": 1, "width": 0.2}), "traces[10].y2"),
            (lambda b: b["traces"].append({"points": [[0, 0]], "width": 0.2}), "traces[10].points"),
            (lambda b: b["traces"].append({"x1": 0, "y1": 0, "x2": 1, "y2": 1, "width": -1}),
             "traces[10].width"),
            (lambda b: b["packages"].update(X={"model": "a" * 26}), "no stored model"),
        ]:
            bad = json.loads(json.dumps(good))
            change(bad)
            st, _, body = d.request("POST", "/api/boards", body=json.dumps(bad).encode(),
                                    headers={"Content-Type": "application/json"})
            b = json_body(body) or {}
            ok = st == 400 and b.get("error") == "bad_board" and words in b.get("message", "")
            if words == "no stored model":  # an unused mapping is not checked against the store
                ok = st == 201
                words = "an unused package mapping is accepted (201)"
            check(f"bad board: {words}", ok, (st, body[:300]))
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
