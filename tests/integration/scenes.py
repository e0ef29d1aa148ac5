"""Scenes on the real vitrined: POST/GET/PUT/DELETE /api/scenes, the checks on a document (which
instance, which field), and GET scene.gltf: one glTF for the whole scene that points at the
models' own buffers, uses EXT_mesh_gpu_instancing for models placed more than once, carries
visibility and overrides in extras, and passes the Khronos validator (its resources fetched
from the server as a client would, into a mirror of the URL tree)."""
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
import urllib.parse
import zlib

from vitrine_test import png
from vitrine_test.vtd import (SOURCE_ROOT, Checks, Daemon, json_body, multipart, sample_files,
                              upload_multipart)

checks = Checks()
check = checks.check


def upload(d, files):
    st, h, body = upload_multipart(d, files)
    if st != 201:
        raise RuntimeError(f"upload: {st} {body[:300]}")
    return json_body(body)["id"]


def fixture(name):
    folder = os.path.join(SOURCE_ROOT, "tests", "fixtures", name)
    return [(f, open(os.path.join(folder, f), "rb").read()) for f in sorted(os.listdir(folder))
            if not f.endswith(".py")]


def post(d, doc, method="POST", path="/api/scenes", headers=None):
    body = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
    h = {"Content-Type": "application/json"}
    h.update(headers or {})
    return d.request(method, path, body=body, headers=h)


def main():
    validator = os.path.join(SOURCE_ROOT, "tests", "tools", "validate-gltf.mjs")
    have_validator = os.path.isdir(os.path.join(SOURCE_ROOT, "node_modules", "gltf-validator"))
    with Daemon(args=["--quiet"]) as d, tempfile.TemporaryDirectory(prefix="vt-scene-") as tmp:
        vase = upload(d, sample_files())
        glass = upload(d, fixture("glass"))
        scene = {
            "name": "a shelf", "background": "ffffff", "ambient": "404040",
            "light": {"direction": [1, 1, 1], "color": "ffffff"}, "camera": {"yaw": 20, "pitch": 30},
            "instances": [
                {"name": "vase 1", "model": vase, "translation": [0, 0, 0]},
                {"name": "vase 2", "model": vase, "translation": [2, 0, 0], "rotation": [0, 90, 0],
                 "color": "ff0000"},
                {"name": "vase 3", "model": vase, "translation": [4, 0, 0], "scale": 0.5,
                 "visible": False, "overrides": {"lid": {"color": "00ff00"}}},
                {"name": "glass", "model": glass, "translation": [0, 0, 3], "scale": [1, 2, 1],
                 "texture_filter": "nearest", "info": {"reference": "G1"}},
                {"name": "shelf", "primitive": {"type": "box", "params": {"w": 6, "h": 0.1, "d": 5}},
                 "translation": [2, -0.05, 1.5]},
                {"name": "post a", "primitive": {"type": "cylinder", "params": {"r": 0.05, "h": 2}},
                 "translation": [-1, 1, 0]},
                {"name": "post b", "primitive": {"type": "cylinder", "params": {"r": 0.05, "h": 2}},
                 "translation": [5, 1, 0]},
            ]}
        st, h, body = post(d, scene)
        made = json_body(body) or {}
        sid = made.get("id", "")
        check("POST /api/scenes: 201 with the id, its URLs and a Location",
              st == 201 and len(sid) == 26 and h.get("location") == f"/api/scenes/{sid}" and
              made.get("urls", {}).get("gltf") == f"/api/scenes/{sid}/scene.gltf", (st, body[:300]))
        st, h, body = d.request("GET", f"/api/scenes/{sid}")
        check("GET the scene: the document as sent", st == 200 and json_body(body) == scene, st)
        st2, _, _ = d.request("GET", f"/api/scenes/{sid}", headers={"If-None-Match": h.get("etag")})
        check("its ETag gives 304", st2 == 304, st2)

        st, h, body = d.request("GET", f"/api/scenes/{sid}/scene.gltf")
        g = json_body(body) or {}
        check("GET scene.gltf: 200 model/gltf+json", st == 200 and
              h.get("content-type") == "model/gltf+json" and g.get("asset", {}).get("version") == "2.0",
              (st, body[:300]))
        used = g.get("extensionsUsed", [])
        inst = [n for n in g.get("nodes", []) if "EXT_mesh_gpu_instancing" in n.get("extensions", {})]
        counts = {g["accessors"][n["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["TRANSLATION"]]["count"]
                  for n in inst}
        check("the vase (3 copies) and the post (2) are drawn with EXT_mesh_gpu_instancing: "
              "one node per mesh node, counts 3 and 2",
              "EXT_mesh_gpu_instancing" in used and len(inst) == 3 + 1 and counts == {3, 2},
              (used, len(inst), counts))
        uris = [b["uri"] for b in g.get("buffers", [])]
        check("buffers are the models' own, by URL (not copied), the primitives', and the "
              "instances' transforms",
              f"../../models/{vase}/model.bin" in uris and f"../../models/{glass}/model.bin" in uris and
              any(u.startswith("primitive/") and u.endswith(".bin") for u in uris) and "instances.bin" in uris,
              uris)
        groups = [n for n in g["nodes"] if n.get("extras", {}).get("vitrine", {}).get("instances")]
        vase_group = [x for x in groups if x["name"] == vase]
        extras = vase_group[0]["extras"]["vitrine"]["instances"] if vase_group else []
        check("visibility and overrides ride in extras, per instance",
              len(extras) == 3 and extras[2].get("visible") is False and
              extras[1].get("color") == "ff0000" and extras[2]["overrides"]["lid"]["color"] == "00ff00",
              extras)
        sc = g["scenes"][0]
        check("lights, background and camera in the scene's extras",
              sc["extras"]["vitrine"]["background"] == "ffffff" and
              sc["extras"]["vitrine"]["camera"]["yaw"] == 20, sc.get("extras"))
        single = [n for n in g["nodes"] if n.get("name") == "glass"]
        check("a model placed once is a node with its transform (scale 1,2,1) over its nodes",
              single and single[0]["scale"] == [1, 2, 1] and single[0].get("children"), single)

        # Everything the document points at, fetched relative to its URL, into a mirror.
        base = f"/api/scenes/{sid}/scene.gltf"
        root = os.path.join(tmp, "mirror")
        doc_path = os.path.join(root, base.lstrip("/"))
        os.makedirs(os.path.dirname(doc_path))
        with open(doc_path, "wb") as f:
            f.write(body)
        fetched = True
        for u in uris + [i["uri"] for i in g.get("images", [])]:
            url = urllib.parse.urljoin(base, u)
            st, _, data = d.request("GET", url)
            fetched = fetched and st == 200
            local = os.path.join(root, urllib.parse.unquote(url).lstrip("/"))
            os.makedirs(os.path.dirname(local), exist_ok=True)
            with open(local, "wb") as f:
                f.write(data)
        check("every buffer and image the scene names is served", fetched)
        if have_validator:
            r = subprocess.run(["node", validator, "--root", root, doc_path], capture_output=True,
                               text=True)
            check("the Khronos validator finds no error in scene.gltf", r.returncode == 0,
                  (r.stdout + r.stderr)[-1500:])
        else:
            print("skip the glTF validator: node_modules/gltf-validator missing (npm ci)")

        # Thumbnails of scenes: rendered by the same renderer, cached, hiding and tinting.
        if os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1":
            st, h, body = d.request("GET", f"/api/scenes/{sid}/thumbnail.png?w=200")
            ok = st == 200 and h.get("content-type") == "image/png"
            img = png.decode(body) if ok else None
            check("GET /api/scenes/ID/thumbnail.png: a 200x200 PNG on the scene's background",
                  ok and (img.width, img.height) == (200, 200) and img.pixel(0, 0) == (255, 255, 255),
                  (st, body[:200]))
            st2, h2, body2 = d.request("GET", f"/api/scenes/{sid}/thumbnail.png?w=200")
            check("asked again: the same file (cached)", st2 == 200 and body2 == body and
                  h2.get("etag") == h.get("etag"), st2)

            def shot(instances, **scene):
                st, _, b = post(d, dict({"background": "000000", "instances": instances}, **scene))
                i = (json_body(b) or {}).get("id")
                st, _, b = d.request("GET", f"/api/scenes/{i}/thumbnail.png?w=160")
                if st != 200:
                    return None
                im = png.decode(b)
                drawn = red = green = 0
                for y in range(im.height):
                    for x in range(im.width):
                        p = im.pixel(x, y)
                        drawn += sum(p) > 30
                        red += p[0] > 80 and p[0] > 3 * p[1] and p[0] > 3 * p[2]
                        green += p[1] > 80 and p[1] > 3 * p[0] and p[1] > 3 * p[2]
                return drawn, red, green
            two = [{"model": vase, "translation": [-1, 0, 0]},
                   {"model": vase, "translation": [1, 0, 0], "color": "ff0000"}]
            plain = shot([two[0], dict(two[1], color="cccccc")])
            red = shot(two)
            hidden = shot([two[0], dict(two[1], visible=False)])
            check(f"a colour override tints its instance in the thumbnail (red pixels {plain} -> "
                  f"{red})", plain and red and red[1] > plain[1] + 300, (plain, red))
            check(f"a hidden instance is not drawn in it (red pixels {red} -> {hidden})",
                  hidden and red and hidden[1] < red[1] / 20, (red, hidden))
            # One geometry's colour: the right vase's lid green, the rest of it (and the other
            # vase) as they were; an instance colour with it keeps the lid green.
            lid = shot([two[0], dict(two[1], color="cccccc", overrides={"lid": {"color": "00ff00"}})])
            both = shot([two[0], dict(two[1], overrides={"lid": {"color": "00ff00"}})])
            check(f"a per-geometry colour override tints that geometry only (green {plain[2]} -> "
                  f"{lid[2]}; with the instance red, red {both[1]} and green {both[2]})",
                  lid and both and lid[2] > plain[2] + 50 and lid[1] <= plain[1] + 10 and
                  both[2] > 50 and abs(both[2] - lid[2]) < 20 and 300 < both[1] < red[1],
                  (plain, lid, both))
            # The scene's lights: no ambient and a black light leave the models black.
            dark = shot(two, ambient="000000", light={"color": "000000"})
            dim = shot(two, ambient="101010", light={"color": "303030"})
            check(f"the scene's ambient and light colours are the thumbnail's (lit pixels "
                  f"{plain[0]} -> {dim[0]} dim -> {dark[0]} unlit)",
                  dark and dim and dark[0] < plain[0] / 20 and dark[0] < dim[0] < plain[0],
                  (plain, dim, dark))
            # A texture override: the plinth (the textured geometry) takes a red image stored
            # with another model, drawn by the thumbnail as the viewer draws it.
            def red_png(n=8):
                raw = b"".join(b"\x00" + b"\xe0\x10\x10" * n for _ in range(n))
                chunk = lambda t, d: (struct.pack(">I", len(d)) + t + d +
                                      struct.pack(">I", zlib.crc32(t + d) & 0xffffffff))
                return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", n, n, 8, 2, 0, 0, 0)) +
                        chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
            quad = upload(d, [("quad.obj", b"mtllib quad.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 1 1 0\n"
                                            b"v 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n"),
                              ("quad.mtl", b"newmtl red\nKd 1 1 1\nmap_Kd red.png\n"), ("red.png", red_png())])
            tex = shot([two[0], {"model": vase, "translation": [1, 0, 0],
                                 "overrides": {"plinth": {"texture": f"/api/models/{quad}/textures/red.png"}}}])
            bare = shot([two[0], {"model": vase, "translation": [1, 0, 0]}])
            gone = shot([two[0], {"model": vase, "translation": [1, 0, 0],
                                  "overrides": {"plinth": {"texture": "/api/models/" + "a" * 26 + "/red.png"}}}])
            coded = shot([two[0], {"model": vase, "translation": [1, 0, 0],
                                   "overrides": {"plinth": {"texture": f"/api/models/{quad}/%72ed.png?v=2"}}}])
            check(f"a texture override is drawn in the thumbnail (red {bare[1]} -> {tex[1]}; named "
                  f"percent-encoded with a query, as a URL may, {coded[1]}); one that cannot be read "
                  f"leaves the geometry's own ({gone[1]})",
                  tex and bare and gone and coded and tex[1] > bare[1] + 200 and coded == tex and
                  gone == bare, (bare, tex, coded, gone))
            side = shot(two, light={"direction": [-1, 0, 0.2]})
            check("the scene's light direction is the thumbnail's (a light from the left: another "
                  "picture)", side and side != red, (red, side))

        # Invalid documents: which instance, which field.
        for doc, words in [
            (b"{nope", "not JSON"),
            ({"instances": []}, "instances: a list of 1 to"),
            ({"instances": [{"model": "a" * 26}]}, "instances[0].model: no stored model"),
            ({"instances": [{"model": vase}, {"model": vase, "scale": 0}]}, "instances[1].scale"),
            ({"instances": [{"model": vase, "translation": [1, 2]}]}, "instances[0].translation"),
            ({"instances": [{"model": vase, "rotation": [0, "a", 0]}]}, "instances[0].rotation"),
            ({"instances": [{"model": vase, "colour": "ff0000"}]}, "instances[0].colour: unknown field"),
            ({"instances": [{"model": vase}], "lights": {}}, "lights: unknown field"),
            ({"instances": [{"model": vase, "primitive": {"type": "box"}}]}, "either \"model\""),
            ({"instances": [{"primitive": {"type": "box", "params": {"w": -1}}}]},
             "instances[0].primitive: box: w must be above 0"),
            ({"instances": [{"primitive": {"type": "teapot"}}]}, "no primitive 'teapot'"),
            ({"instances": [{"model": vase, "visible": "yes"}]}, "instances[0].visible"),
            ({"instances": [{"model": vase, "overrides": {"lid": {"colour": "ff0000"}}}]},
             "overrides.lid.colour: unknown field"),
            ({"instances": [{"model": vase}], "background": "white"}, "background: RRGGBB"),
        ]:
            st, h, body = post(d, doc)
            b = json_body(body) or {}
            check(f"invalid scene: 400 bad_scene saying '{words}'",
                  st == 400 and b.get("error") == "bad_scene" and words in b.get("message", ""),
                  (st, body[:300]))

        # Texture overrides name this server's own paths only (finding 6): a protocol-relative
        # URL, a backslash (read as '/'), a tab or newline (dropped by URL parsers), a scheme.
        for url in ["//elsewhere.example/t.png", "/\\elsewhere.example/t.png",
                    "/\t/elsewhere.example/t.png", "/\n/elsewhere.example/t.png",
                    "https://elsewhere.example/t.png", "api/models/t.png",
                    f"/api/models/{vase}/a\\b.png", "/a b.png", "/"]:
            st, h, body = post(d, {"instances": [{"model": vase, "overrides": {
                "plinth": {"texture": url}}}]})
            b = json_body(body) or {}
            check(f"a texture override {url!r}: 400 bad_scene, a URL path on this server",
                  st == 400 and b.get("error") == "bad_scene" and
                  "instances[0].overrides.plinth.texture: a URL path on this server" in
                  b.get("message", ""), (st, body[:300]))

        # Scene work is bounded and linear (finding 2): 100,000 copies of one box compose into
        # one instanced node (the quadratic compose took minutes), and the limits answer 413
        # (too many instances) or 422 (too much geometry) naming the limit. The bound of 60 s is
        # for the quadratic case only: the machine may be slow and sanitized.
        many = {"name": "many boxes", "instances": [
            {"primitive": {"type": "box", "params": {"w": 0.5}},
             "translation": [i % 100, i // 100 % 100, i // 10000]} for i in range(100000)]}
        t0 = time.monotonic()
        st, h, body = post(d, many)
        mid = (json_body(body) or {}).get("id")
        st2, h2, body2 = d.request("GET", f"/api/scenes/{mid}/scene.gltf", timeout=300)
        st3, _, body3 = d.request("GET", f"/api/scenes/{mid}/instances.bin", timeout=300)
        took = time.monotonic() - t0
        g = json_body(body2) or {}
        inst = [n for n in g.get("nodes", [])
                if "EXT_mesh_gpu_instancing" in n.get("extensions", {})]
        counts = [g["accessors"][n["extensions"]["EXT_mesh_gpu_instancing"]["attributes"][a]]
                  ["count"] for n in inst for a in ("TRANSLATION", "ROTATION", "SCALE")]
        group = [n for n in g.get("nodes", [])
                 if n.get("extras", {}).get("vitrine", {}).get("instances")]
        check(f"a scene of 100,000 boxes: 201, scene.gltf one instanced node of 100,000 copies, "
              f"instances.bin 100,000 transforms ({took:.1f} s)",
              st == 201 and st2 == 200 and st3 == 200 and len(inst) == 1 and
              counts == [100000] * 3 and len(body3) == 100000 * 10 * 4 and len(group) == 1 and
              len(group[0]["extras"]["vitrine"]["instances"]) == 100000 and
              group[0]["extras"]["vitrine"]["instances"][99999]["instance"] == 99999 and
              len(g.get("meshes", [])) == 1 and took < 60,
              (st, st2, st3, len(inst), counts, len(body3), took, body[:200], body2[:200]))
        tx = struct.unpack_from("<3f", body3, 12 * 12345) if len(body3) >= 12 * 12346 else None
        check("its transforms are the instances' translations, in order",
              tx == (12345 % 100, 12345 // 100 % 100, 12345 // 10000), tx)

        over = {"instances": [{"primitive": {"type": "box"}}] * 100001}
        st, h, body = post(d, over)
        b = json_body(body) or {}
        check("100,001 instances: 413 naming the limit of 100000",
              st == 413 and "more than 100000" in b.get("message", ""), (st, body[:300]))

        t0 = time.monotonic()
        distinct = {"instances": [{"primitive": {"type": "box", "params": {"w": 1 + i / 1000}},
                                   "translation": [i % 100, 0, i // 100]} for i in range(20000)]}
        st, h, body = post(d, distinct)
        b = json_body(body) or {}
        took = time.monotonic() - t0
        check(f"20,000 distinct boxes: 422 naming the limit of 10000 distinct primitives, at the "
              f"first one past it ({took:.1f} s)",
              st == 422 and "instances[10000].primitive: more than 10000 distinct primitives" in
              b.get("message", "") and took < 60, (st, body[:300], took))
        def sphere(segments):
            return {"primitive": {"type": "sphere", "params": {"segments": segments}}}
        spheres = {"instances": [sphere(1800 + 2 * i) for i in range(3)]}
        st, h, body = post(d, spheres)
        b = json_body(body) or {}
        check("three spheres of 1.6M vertices each: 422, the third past the 4194304 vertices a "
              "scene's primitives have in all",
              st == 422 and
              b.get("message", "").startswith("instances[2].primitive: sphere: more than") and
              "4194304 vertices in all" in b.get("message", ""), (st, body[:300]))
        st, h, body = post(d, {"instances": [sphere(4096)]})
        b = json_body(body) or {}
        check("one sphere over libvitrine's 4M vertices: 422 naming it",
              st == 422 and "more than 4194304 vertices" in b.get("message", ""), (st, body[:300]))
        # Each distinct primitive counts once: 10,000 copies of a 16,000-vertex sphere fit.
        st, h, body = post(d, {"instances": [sphere(176)] * 10000})
        check("10,000 copies of one large sphere: 201 (a primitive counts once)", st == 201,
              (st, body[:300]))

        # Replace, then delete.
        st, h, body = d.request("GET", f"/api/scenes/{sid}/scene.gltf")
        old_etag = h.get("etag")
        smaller = {"instances": [{"model": vase}]}
        st, h, body = post(d, smaller, "PUT", f"/api/scenes/{sid}")
        check("PUT replaces it: 200", st == 200, (st, body[:200]))
        st, h, body = d.request("GET", f"/api/scenes/{sid}")
        check("GET gives the new document", json_body(body) == smaller)
        st, h, body = d.request("GET", f"/api/scenes/{sid}/scene.gltf")
        check("scene.gltf changes with it (a new ETag, no instancing for one copy)",
              st == 200 and h.get("etag") != old_etag and
              "EXT_mesh_gpu_instancing" not in (json_body(body) or {}).get("extensionsUsed", []),
              h.get("etag"))
        st, _, _ = post(d, smaller, "PUT", "/api/scenes/" + "b" * 26)
        check("PUT to a scene that does not exist: 404", st == 404, st)
        # A model deleted under a scene: the composed glTF says which instance.
        other = upload(d, sample_files())
        st, h, body = post(d, {"instances": [{"model": vase}, {"model": other}]})
        sid2 = (json_body(body) or {}).get("id")
        d.request("DELETE", f"/api/models/{other}")
        st, h, body = d.request("GET", f"/api/scenes/{sid2}/scene.gltf")
        b = json_body(body) or {}
        check("a scene whose model was deleted: 409 scene_broken naming the instance",
              st == 409 and b.get("error") == "scene_broken" and "instances[1].model" in
              b.get("message", ""), (st, body[:300]))
        # The list: every stored scene, newest first, paged.
        st, _, body = d.request("GET", "/api/scenes")
        lst = json_body(body) or {}
        listed = [e.get("id") for e in lst.get("scenes", [])]
        stored = [e for e in lst.get("scenes", []) if e.get("id") == sid]
        check(f"GET /api/scenes: the {lst.get('total')} stored scenes, newest first, each with its "
              "name, instance count, time and urls",
              st == 200 and lst.get("total") == len(listed) and sid in listed and sid2 in listed and
              listed.index(sid2) < listed.index(sid) and stored and
              stored[0].get("instances") == len(smaller["instances"]) and
              stored[0].get("urls", {}).get("viewer") == f"/view/scene/{sid}" and
              stored[0].get("urls", {}).get("thumbnail") == f"/api/scenes/{sid}/thumbnail.png" and
              str(stored[0].get("modified", "")).endswith("Z") and lst.get("next") is None,
              (st, body[:600]))
        st, _, body = d.request("GET", "/api/scenes?limit=2&offset=1")
        page = json_body(body) or {}
        check("paged: limit 2 from offset 1 gives the next two and a next link",
              st == 200 and [e["id"] for e in page.get("scenes", [])] == listed[1:3] and
              page.get("next") == "/api/scenes?offset=3&limit=2", (st, body[:300]))
        st, _, _ = d.request("GET", "/api/scenes?limit=0")
        st2, _, _ = d.request("PATCH", "/api/scenes")
        check("limit=0 is 400, PATCH 405", st == 400 and st2 == 405, (st, st2))
        st, _, _ = d.request("DELETE", f"/api/scenes/{sid}")
        st2, _, _ = d.request("GET", f"/api/scenes/{sid}")
        st3, _, body = d.request("GET", "/api/scenes")
        check("DELETE: 200, then 404, and gone from the list", st == 200 and st2 == 404 and
              sid not in [e.get("id") for e in (json_body(body) or {}).get("scenes", [])], (st, st2))

    with Daemon(args=["--quiet", "--token", "s3cret"]) as d:
        st, _, body = post(d, {"instances": [{"primitive": {"type": "sphere"}}]})
        check("with a token set: POST without it is 401", st == 401, st)
        st, _, body = post(d, {"instances": [{"primitive": {"type": "sphere"}}]},
                           headers={"Authorization": "Bearer s3cret"})
        check("and with it 201 (a scene of primitives only)", st == 201, (st, body[:200]))
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
