"""The api group: uploads by multipart, raw OBJ and zip (and gzip in each), listing and paging,
metadata, files with ETag / Range / gzip, delete, static viewer files, leftover stages removed
at start, the request log, a restart. Run by run_server.py (`--group NAME`)."""
import gzip
import os
import tempfile

from vitrine_test import vtd
from vitrine_test.server import (check, jb, ROOT, store_state, convert, get, upload_raw,
                                 upload_zip, big_obj)


# ---- The API ----------------------------------------------------------------------------------

def api_tests():
    sample = vtd.sample_files()
    ref = convert(sample, "vase.obj")
    ref_glb = convert(sample, "vase.obj", glb=True)
    obj = dict(sample)["vase.obj"]
    with tempfile.TemporaryDirectory(prefix="vitrined-") as tmp:
        data = os.path.join(tmp, "data")
        os.makedirs(os.path.join(data, "tmp", "half-written"))
        open(os.path.join(data, "tmp", "half-written", "model.bin"), "w").write("partial")
        d = vtd.Daemon(data=data, args=["--web", os.path.join(ROOT, "web")]).start()
        try:
            check("prints the port it got", d.port > 0)
            check("leftover stages are removed at start",
                  os.listdir(os.path.join(data, "tmp")) == [])

            st, h, body = vtd.upload_multipart(d, sample)
            m = jb(body) or {}
            check("multipart upload: 201 with Location and the model's JSON",
                  st == 201 and h.get("location") == f"/api/models/{m.get('id')}" and
                  {"id", "name", "urls", "stats", "warnings"} <= set(m), f"{st} {body[:300]}")
            check("201: urls viewer, gltf, glb, thumbnail",
                  all(k in m.get("urls", {}) for k in ("viewer", "gltf", "glb", "thumbnail")), m)
            check("201: stats from the conversion",
                  m.get("stats", {}).get("counts", {}).get("triangles") == 744, m.get("stats"))
            check("201: name from the OBJ", m.get("name") == "vase", m.get("name"))
            mid = m.get("id", "")
            for name in ("model.gltf", "model.bin", "checker.png"):
                st, h, got = get(d, f"/api/models/{mid}/{name}")
                check(f"multipart: served {name} byte-identical to vitrine convert",
                      st == 200 and got == ref.get(name), f"{st} {len(got)}")
            st, h, got = get(d, f"/api/models/{mid}/model.glb")
            check("multipart: served model.glb byte-identical to vitrine convert --glb",
                  st == 200 and got == ref_glb.get("model.glb") and
                  h.get("content-type") == "model/gltf-binary", f"{st} {h}")
            st, h, got = get(d, f"/api/models/{mid}/textures/checker.png")
            check("textures/NAME serves the texture", st == 200 and got == ref["checker.png"] and
                  h.get("content-type") == "image/png", st)
            st, h, got = get(d, f"/api/models/{mid}/model.gltf")
            check("model.gltf: model/gltf+json, immutable, ETag, nosniff",
                  h.get("content-type") == "model/gltf+json" and "immutable" in
                  h.get("cache-control", "") and h.get("etag", "").startswith('"') and
                  h.get("x-content-type-options") == "nosniff", h)

            # ETag, Range, gzip
            etag = h.get("etag", "")
            st, h, got = get(d, f"/api/models/{mid}/model.gltf", {"If-None-Match": etag})
            check("If-None-Match: 304, no body", st == 304 and got == b"", st)
            st, h, got = get(d, f"/api/models/{mid}/model.gltf",
                             {"If-None-Match": '"other", ' + etag})
            check("If-None-Match with a list: 304", st == 304, st)
            bin_ref = ref["model.bin"]
            st, h, got = get(d, f"/api/models/{mid}/model.bin", {"Range": "bytes=100-199"})
            check("Range: 206 with Content-Range and the bytes",
                  st == 206 and got == bin_ref[100:200] and
                  h.get("content-range") == f"bytes 100-199/{len(bin_ref)}", f"{st} {h}")
            st, h, got = get(d, f"/api/models/{mid}/model.bin", {"Range": "bytes=-10"})
            check("Range suffix: the last 10 bytes", st == 206 and got == bin_ref[-10:], st)
            st, h, got = get(d, f"/api/models/{mid}/model.bin",
                             {"Range": f"bytes={len(bin_ref) - 5}-"})
            check("Range open-ended", st == 206 and got == bin_ref[-5:], st)
            st, h, got = get(d, f"/api/models/{mid}/model.bin",
                             {"Range": f"bytes={len(bin_ref)}-"})
            check("Range past the end: 416 with bytes */size",
                  st == 416 and h.get("content-range") == f"bytes */{len(bin_ref)}", f"{st} {h}")
            st, h, got = get(d, f"/api/models/{mid}/model.bin", {"Range": "bytes=0-1,5-6"})
            check("several ranges: the whole file (200)", st == 200 and got == bin_ref, st)
            st, h, got = get(d, f"/api/models/{mid}/model.bin",
                             {"Range": "bytes=0-9", "If-Range": '"stale"'})
            check("If-Range that does not match: the whole file", st == 200 and got == bin_ref,
                  st)
            for name in ("model.gltf", "model.bin"):
                st, h, got = get(d, f"/api/models/{mid}/{name}", {"Accept-Encoding": "gzip"})
                check(f"{name} with Accept-Encoding gzip: the gzip copy",
                      st == 200 and h.get("content-encoding") == "gzip" and
                      gzip.decompress(got) == ref[name] and len(got) < len(ref[name]) and
                      "accept-encoding" in h.get("vary", "").lower(), f"{st} {h}")
            st, h, got = get(d, f"/api/models/{mid}/model.bin",
                             {"Accept-Encoding": "gzip;q=0, identity"})
            check("gzip;q=0: identity", st == 200 and "content-encoding" not in h and
                  got == bin_ref, h)
            st, h, got = get(d, f"/api/models/{mid}/model.bin",
                             {"Accept-Encoding": "gzip", "Range": "bytes=0-9"})
            check("a range is served from the plain file", st == 206 and got == bin_ref[:10], st)
            st, h, got = d.request("HEAD", f"/api/models/{mid}/model.bin")
            check("HEAD: length without a body",
                  st == 200 and got == b"" and int(h.get("content-length", -1)) == len(bin_ref), h)

            # raw, gzip and zip uploads of the same model
            st, h, body = upload_raw(d, obj, query="?filename=vase.obj")
            raw = jb(body) or {}
            ref_raw = convert([("vase.obj", obj)], "vase.obj")
            st2, _, got = get(d, f"/api/models/{raw.get('id')}/model.gltf")
            check("raw model/obj upload: 201, gltf identical to vitrine convert of the OBJ alone",
                  st == 201 and got == ref_raw["model.gltf"], f"{st} {body[:200]}")
            check("raw upload without its MTL: a missing_file warning",
                  any(w.get("code") == "missing_file" for w in raw.get("warnings", [])),
                  raw.get("warnings"))
            st, h, body = upload_raw(d, gzip.compress(obj), query="?filename=vase.obj",
                                     headers={"Content-Encoding": "gzip"})
            g = jb(body) or {}
            st2, _, got = get(d, f"/api/models/{g.get('id')}/model.bin")
            check("raw OBJ with Content-Encoding gzip: 201, same model",
                  st == 201 and got == ref_raw["model.bin"], f"{st} {body[:200]}")
            st, h, body = upload_raw(d, gzip.compress(obj), ctype="application/gzip",
                                     query="?filename=vase.obj.gz")
            check("application/gzip body: 201", st == 201, f"{st} {body[:200]}")
            st, h, body = upload_zip(d, [("vase/" + n, b) for n, b in sample])
            z = jb(body) or {}
            st2, _, got = get(d, f"/api/models/{z.get('id')}/model.gltf")
            check("zip of a folder: 201, gltf identical to vitrine convert of the folder",
                  st == 201 and got == ref["model.gltf"], f"{st} {body[:200]}")
            ctype, mp = vtd.multipart([("vase.zip", vtd.zip_bytes(sample))])
            st, h, body = d.request("POST", "/api/models", mp, {"Content-Type": ctype})
            check("a zip sent as a multipart file: 201", st == 201, f"{st} {body[:200]}")
            st, h, body = vtd.upload_multipart(
                d, [("vase.obj.gz", gzip.compress(obj)), ("vase.mtl", dict(sample)["vase.mtl"]),
                    ("checker.png", dict(sample)["checker.png"])])
            g = jb(body) or {}
            st2, _, got = get(d, f"/api/models/{g.get('id')}/model.gltf")
            check("multipart with vase.obj.gz: 201, same as the plain upload",
                  st == 201 and got == ref["model.gltf"], f"{st} {body[:200]}")
            st, h, body = vtd.upload_multipart(d, sample, fields={"name": "My vase ✓"})
            check("form field 'name' names the model",
                  st == 201 and (jb(body) or {}).get("name") == "My vase ✓", body[:200])
            two = sample + [("other.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")]
            st, h, body = vtd.upload_multipart(d, two)
            check("two OBJ files without a choice: 422 naming them",
                  st == 422 and b"other.obj" in body and b"vase.obj" in body, f"{st} {body}")
            ctype, mp = vtd.multipart(two)
            st, h, body = d.request("POST", "/api/models?obj=other.obj", mp,
                                    {"Content-Type": ctype})
            check("?obj= picks one: 201 with its triangle",
                  st == 201 and (jb(body) or {}).get("stats", {}).get("counts", {})
                  .get("triangles") == 1, f"{st} {body[:200]}")

            # metadata, list and paging
            st, h, body = get(d, f"/api/models/{mid}")
            meta = jb(body) or {}
            check("GET /api/models/{id}: metadata, stats, warnings, upload",
                  st == 200 and meta.get("id") == mid and "warnings" in meta and
                  meta.get("upload", {}).get("kind") == "multipart" and
                  h.get("content-type") == "application/json", f"{st} {body[:200]}")
            ids = vtd.list_ids(d)
            check("list: every upload (9), newest first", len(ids) == 9 and ids[-1] == mid, ids)
            st, h, body = get(d, "/api/models?limit=3")
            page = jb(body) or {}
            check("paging: limit, total, next",
                  st == 200 and len(page.get("models", [])) == 3 and page.get("total") == 9 and
                  page.get("next") == "/api/models?offset=3&limit=3", page.get("next"))
            st, h, body = get(d, "/api/models?offset=8&limit=3")
            page = jb(body) or {}
            check("last page: next is null",
                  len(page.get("models", [])) == 1 and page.get("next") is None, page)
            for q in ("limit=0", "limit=abc", "offset=-1", "limit="):
                st, h, body = get(d, f"/api/models?{q}")
                check(f"list ?{q}: 400 JSON", st == 400 and (jb(body) or {}).get("error"), st)
            st, h, body = get(d, "/api/models?limit=100000")
            check("list ?limit past page-size: served as page-size (100), said in limit",
                  st == 200 and (jb(body) or {}).get("limit") == 100, body[:200])

            # delete
            victim = ids[0]
            st, h, body = d.request("DELETE", f"/api/models/{victim}")
            check("DELETE: 200 JSON", st == 200 and (jb(body) or {}).get("deleted") == victim,
                  f"{st} {body}")
            st1, _, _ = get(d, f"/api/models/{victim}")
            st2, _, _ = get(d, f"/api/models/{victim}/model.gltf")
            check("deleted: 404 for metadata and files, not listed, gone from disk",
                  st1 == 404 and st2 == 404 and victim not in vtd.list_ids(d) and
                  not os.path.exists(os.path.join(data, "models", victim)), (st1, st2))
            st, h, body = d.request("DELETE", f"/api/models/{victim}")
            check("DELETE again: 404", st == 404, st)

            # files over 16 KiB are answered from cached mappings of the page cache
            grid = big_obj(3600)
            grid_ref = convert([("grid.obj", grid)], "grid.obj")["model.bin"]
            big = []
            for _ in range(2):
                st, h, body = upload_raw(d, grid, query="?filename=grid.obj")
                big.append((jb(body) or {}).get("id"))

            def bin_inode(model):
                return os.stat(os.path.join(data, "models", model, "model.bin")).st_ino

            def mappings(ino, pid=None):
                """The daemon's mappings of inode ino (by inode: a delete renames first)."""
                maps = open(f"/proc/{pid or d.proc.pid}/maps").read()
                return [l for l in maps.splitlines() if l.split()[4:5] == [str(ino)]]

            def mapped_from(model, pid=None):
                return mappings(bin_inode(model), pid)
            st, _, got = get(d, f"/api/models/{big[0]}/model.bin")
            st2, h2, part = get(d, f"/api/models/{big[0]}/model.bin",
                                {"Range": "bytes=4095-70000"})
            check("a buffer over 16 KiB: whole and ranged from a mapping, the same bytes",
                  len(grid_ref) > 70000 and st == 200 and got == grid_ref and st2 == 206 and
                  part == grid_ref[4095:70001] and mapped_from(big[0]), (st, st2, len(got)))
            ino = bin_inode(big[0])
            st, h, body = d.request("DELETE", f"/api/models/{big[0]}")
            left = mappings(ino)
            check("deleted: its files are unmapped, so their disk space is freed",
                  st == 200 and not left, left)
            st, h, body = get(d, f"/api/models/{mid}/thumbnail.png")
            check("thumbnail.png: a PNG (thumbnails.py tests them through)",
                  st == 200 and h.get("content-type") == "image/png" and body[:4] == b"\x89PNG",
                  (st, body[:200]))

            # the viewer's static files
            st, h, body = get(d, "/")
            check("GET /: index.html, text/html, strict CSP, nosniff",
                  st == 200 and h.get("content-type", "").startswith("text/html") and
                  "default-src 'self'" in h.get("content-security-policy", "") and
                  h.get("x-content-type-options") == "nosniff", f"{st} {h}")
            st, h, body = get(d, "/index.js")
            check("GET /index.js: text/javascript",
                  st == 200 and h.get("content-type", "").startswith("text/javascript"), h)
            st, h, body = get(d, "/style.css")
            check("GET /style.css: text/css",
                  st == 200 and h.get("content-type", "").startswith("text/css"), h)
            for p in ("/../meson.build", "/%2e%2e/meson.build", "/.git/config", "/nope.html"):
                st, h, body = get(d, p)
                check(f"static {p}: 404 JSON", st == 404 and body.startswith(b'{"error"'), st)

            before = store_state(data)
            rc = d.stop()
            check("SIGTERM: exits 0", rc == 0, rc)
            log = d.log()
            lines = [l for l in log.splitlines() if l.startswith("req=")]
            check("one log line per request: id, client, method, path, status, bytes, ms",
                  len(lines) >= 50 and all(" from=127.0.0.1 " in l and " status=" in l and
                                           " ms=" in l and " bytes=" in l for l in lines) and
                  any(" method=POST " in l and " status=201 " in l and " model=" in l
                      for l in lines), log[-600:])
            check("no sanitizer reports", "runtime error" not in log and
                  "Sanitizer" not in log, log[-800:])
            d2 = vtd.Daemon(data=data, args=["--map-cache", "0"]).start()
            check("restart: the same models listed", sorted(vtd.list_ids(d2)) == sorted(before),
                  "")
            st, _, got = get(d2, f"/api/models/{big[1]}/model.bin")
            st2, h2, part = get(d2, f"/api/models/{big[1]}/model.bin",
                                {"Range": "bytes=4095-70000"})
            check("--map-cache 0: buffers by sendfile, whole and ranged, the same bytes",
                  st == 200 and got == grid_ref and st2 == 206 and
                  part == grid_ref[4095:70001] and not mapped_from(big[1], d2.proc.pid),
                  (st, st2))
            d2.stop()
        finally:
            d.cleanup()
