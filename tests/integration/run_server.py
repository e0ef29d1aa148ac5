#!/usr/bin/env python3
"""Integration tests of vitrined: the real daemon on port 0 with a temp data directory. Seven
groups of unrelated behaviour, each a meson test (`--group NAME`; all of them with no argument):

- api: uploads by multipart, raw OBJ and zip (and gzip in each), listing and paging,
  metadata, files with ETag / Range / gzip, delete, static viewer files, leftover stages
  removed at start, the request log, a restart;
- hostile-requests: each with its documented status and the store unchanged;
- tokens: writes need the token when one is set; loopback-only without a token;
- config: defaults, and file < environment < command line, with errors that say where;
- converter-isolation: a converter that crashes, hangs, runs past its CPU time or its memory;
  its environment; Landlock;
- startup-shutdown: seeding; SIGTERM with a conversion in flight;
- corpus-uploads (../shared/corpus): every OBJ uploaded three ways, the served model.gltf/.bin
  byte-identical to what `vitrine convert` writes, and valid per the Khronos validator.

By hand: PYTHONPATH=tests/lib python3 tests/integration/run_server.py [--group api]"""
import gzip
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
import zlib

from vitrine_test import vtd

C = vtd.Checks()
check = C.check
jb = vtd.json_body
ROOT = vtd.SOURCE_ROOT
WORKER = os.environ.get("VITRINED_WORKER_BIN") or os.path.join(
    os.path.dirname(vtd.VITRINED), "vitrined-worker")


def asan_build():
    with open(WORKER, "rb") as f:
        return b"__asan_init" in f.read()


def store_state(data):
    """What is published: {id: sorted file names} (the store is 'unchanged' when equal). The
    thumbnails in each model's thumbs/ are a cache, rendered in the background: not counted."""
    models = os.path.join(data, "models")
    out = {}
    for m in sorted(os.listdir(models)) if os.path.isdir(models) else []:
        files = []
        for dp, dirs, fs in os.walk(os.path.join(models, m)):
            if dp == os.path.join(models, m) and "thumbs" in dirs:
                dirs.remove("thumbs")
            files += [os.path.relpath(os.path.join(dp, f), os.path.join(models, m)) for f in fs]
        out[m] = sorted(files)
    return out


def convert(files, obj, glb=False):
    """`vitrine convert` of [(name, bytes)] written into a temp folder: {file: bytes}."""
    with tempfile.TemporaryDirectory(prefix="vt-ref-") as t:
        src = os.path.join(t, "src")
        for name, data in files:
            p = os.path.join(src, name)
            os.makedirs(os.path.dirname(p), exist_ok=True)
            open(p, "wb").write(data)
        out = os.path.join(t, "out")
        args = [vtd.VITRINE, "convert", os.path.join(src, obj), "-o", out, "-q"]
        r = subprocess.run(args + (["--glb"] if glb else []), capture_output=True)
        if r.returncode != 0:
            return None
        return {f: open(os.path.join(out, f), "rb").read() for f in os.listdir(out)}


def convert_path(path, glb=False):
    with tempfile.TemporaryDirectory(prefix="vt-ref-") as t:
        r = subprocess.run([vtd.VITRINE, "convert", path, "-o", t, "-q"] +
                           (["--glb"] if glb else []), capture_output=True)
        if r.returncode != 0:
            return None, r.stderr.decode(errors="replace")
        return {f: open(os.path.join(t, f), "rb").read() for f in os.listdir(t)}, ""


def get(d, path, headers=None):
    return d.request("GET", path, headers=headers)


def upload_raw(d, data, ctype="model/obj", query="", headers=None):
    h = {"Content-Type": ctype}
    h.update(headers or {})
    return d.request("POST", "/api/models" + query, data, h)


def upload_zip(d, entries, query="", headers=None):
    h = {"Content-Type": "application/zip"}
    h.update(headers or {})
    return d.request("POST", "/api/models" + query, vtd.zip_bytes(entries), h)


def raw_socket(port, data, read=True, timeout=10):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(data)
    out = b""
    if read:
        try:
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                out += chunk
                if b"\r\n\r\n" in out:
                    head, _, rest = out.partition(b"\r\n\r\n")
                    cl = [l for l in head.split(b"\r\n") if l.lower().startswith(b"content-length:")]
                    if cl and len(rest) >= int(cl[0].split(b":")[1]):
                        break
        except (socket.timeout, ConnectionResetError):
            pass
    s.close()
    return out


def status_of(resp):
    try:
        return int(resp.split(b" ", 2)[1])
    except (IndexError, ValueError):
        return 0


def worker_pids(daemon_pid):
    """vitrined-worker processes started by this daemon."""
    out = []
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            stat = open(f"/proc/{p}/stat").read()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            cmd = open(f"/proc/{p}/cmdline", "rb").read()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == daemon_pid and b"vitrined-worker" in cmd:
            out.append(int(p))
    return out


def big_obj(quads=150_000):
    """A grid of quads, a few MB of OBJ text: long enough to catch a conversion in flight."""
    n = int(quads ** 0.5) + 1
    lines = [f"v {x} {(x * y) % 7 * 0.01:.2f} {y}" for y in range(n) for x in range(n)]
    for y in range(n - 1):
        for x in range(n - 1):
            a = y * n + x + 1
            lines.append(f"f {a} {a + 1} {a + n + 1} {a + n}")
    return ("\n".join(lines) + "\n").encode()


def in_background(fn, *args):
    box = {}

    def run():
        try:
            box["result"] = fn(*args)
        except Exception as e:  # noqa: BLE001 - reported by the check that reads box
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, box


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


# ---- The corpus -------------------------------------------------------------------------------

def corpus_tests():
    corpus = vtd.corpus_dir()
    if not corpus:
        print("skip corpus uploads: no ../shared/corpus here (set VITRINE_CORPUS)")
        return
    objs = []
    for dp, _, fs in os.walk(corpus):
        objs += [os.path.join(dp, f) for f in fs if f.lower().endswith(".obj")]
    objs.sort()
    validate = shutil.which("node") and os.path.isdir(os.path.join(ROOT, "node_modules",
                                                                    "gltf-validator"))
    mismatches = []
    to_validate = []
    counts = {"multipart": 0, "raw": 0, "zip": 0}
    with vtd.Daemon(args=["--workers", "2", "--queue", "64"]) as d, \
            tempfile.TemporaryDirectory(prefix="vt-served-") as served:
        for path in objs:
            rel = os.path.relpath(path, corpus)
            folder = os.path.dirname(path)
            # The model's files: the OBJ and everything beside it and below that is not
            # another OBJ (MTL files, textures), with their relative names.
            files = [(os.path.basename(path), open(path, "rb").read())]
            for dp, _, fs in os.walk(folder):
                for f in sorted(fs):
                    full = os.path.join(dp, f)
                    if full != path and not f.lower().endswith(".obj"):
                        files.append((os.path.relpath(full, folder), open(full, "rb").read()))
            ref, err = convert_path(path)
            ref_glb, _ = convert_path(path, glb=True)
            raw_ref = convert([files[0]], files[0][0])
            uploads = {
                "multipart": lambda: vtd.upload_multipart(d, files),
                "raw": lambda: upload_raw(d, files[0][1], query=f"?filename={files[0][0]}"),
                "zip": lambda: upload_zip(d, [("model/" + n, b) for n, b in files]),
            }
            for how, up in uploads.items():
                st, h, body = up()
                m = jb(body) or {}
                if ref is None:
                    # The converter refuses it: the server must say the same, with a place.
                    ok = st in (400, 422) and m.get("error") and m.get("message") and \
                        m["message"] in err
                    if not ok:
                        mismatches.append(f"{rel} ({how}): {st} {body[:200]} vs {err}")
                    counts[how] += ok
                    continue
                want = ref if how != "raw" else raw_ref
                if st != 201 or want is None:
                    mismatches.append(f"{rel} ({how}): {st} {body[:200]}")
                    continue
                same = True
                for name in ("model.gltf", "model.bin"):
                    _, _, got = get(d, f"/api/models/{m['id']}/{name}")
                    if got != want.get(name):
                        same = False
                        mismatches.append(f"{rel} ({how}): {name} differs from vitrine convert")
                if how == "multipart":
                    _, _, got = get(d, f"/api/models/{m['id']}/model.glb")
                    if got != ref_glb.get("model.glb"):
                        same = False
                        mismatches.append(f"{rel} ({how}): model.glb differs")
                    # Keep the served files for the validator.
                    out = os.path.join(served, m["id"])
                    os.makedirs(out)
                    gltf = json.loads(want["model.gltf"])
                    names = ["model.gltf", "model.bin", "model.glb"] + \
                        [i["uri"] for i in gltf.get("images", []) if "uri" in i]
                    for name in names:
                        _, _, got = get(d, f"/api/models/{m['id']}/{name}")
                        open(os.path.join(out, name), "wb").write(got)
                    to_validate += [os.path.join(out, "model.gltf"), os.path.join(out, "model.glb")]
                counts[how] += same
        for how, n in counts.items():
            check(f"corpus by {how}: {n}/{len(objs)} served byte-identical to vitrine convert "
                  f"(or refused with its error)", n == len(objs),
                  "\n".join(x for x in mismatches if f"({how})" in x))
        if validate and to_validate:
            r = subprocess.run(["node", os.path.join(ROOT, "tests", "tools", "validate-gltf.mjs"),
                                "--json"] + to_validate, capture_output=True, text=True)
            reports = json.loads(r.stdout) if r.stdout.strip().startswith("[") else []
            errors = [(f, rep["issues"]["numErrors"]) for f, rep in zip(to_validate, reports)
                      if rep["issues"]["numErrors"]]
            check(f"corpus: the {len(to_validate)} served .gltf/.glb pass the glTF validator",
                  r.returncode == 0 and len(reports) == len(to_validate) and not errors,
                  errors or r.stderr[-500:])
        else:
            print("skip validator: node_modules/gltf-validator missing (run npm ci)")


# ---- Hostile requests -------------------------------------------------------------------------

def hostile_tests():
    sample = vtd.sample_files()
    obj = dict(sample)["vase.obj"]
    with tempfile.TemporaryDirectory(prefix="vitrined-") as tmp:
        data = os.path.join(tmp, "data")
        outside = os.path.join(tmp, "secret.txt")
        open(outside, "w").write("SENTINEL-outside-the-store")
        d = vtd.Daemon(data=data, args=["--max-upload", "4M", "--max-files", "8",
                                        "--max-inflated", "64M"]).start()
        try:
            st, _, body = vtd.upload_multipart(d, sample)
            mid = (jb(body) or {}).get("id", "")
            os.symlink("/etc/passwd", os.path.join(data, "models", mid, "passwd"))
            os.symlink(outside, os.path.join(data, "models", mid, "secret.png"))
            state = store_state(data)
            n = [0]

            def expect(name, got_status, want, body=b"", code=None):
                n[0] += 1
                doc = jb(body) if body else None
                ok = got_status == want and (body == b"" or (doc and doc.get("error"))) and \
                    (code is None or (doc or {}).get("error") == code) and \
                    b"SENTINEL" not in body and b"root:" not in body
                check(f"hostile: {name}: {want}" + (f" {code}" if code else ""), ok,
                      f"{got_status} {body[:200]}")
                now = store_state(data)
                check(f"hostile: {name}: store unchanged", now == state,
                      set(now) ^ set(state))

            # Reading outside the store.
            for p in (f"/api/models/{mid}/../../secret.txt",
                      f"/api/models/{mid}/%2e%2e/%2e%2e/secret.txt",
                      f"/api/models/{mid}/%252e%252e/secret.txt",
                      f"/api/models/{mid}/..%5c..%5csecret.txt",
                      f"/api/models/{mid}//etc/passwd",
                      f"/api/models/{mid}/passwd",
                      f"/api/models/{mid}/secret.png",
                      f"/api/models/{mid}/textures/../meta.json",
                      f"/api/models/{mid}/meta.json",
                      f"/api/models/{mid}/original/upload.json",
                      f"/api/models/{mid}/.",
                      "/api/models/../../../../etc/passwd",
                      "/api/models/%2e%2e%2f%2e%2e%2fetc%2fpasswd/x",
                      "/api/models/ABCDEFGHIJKLMNOPQRSTUVWX23/model.gltf",
                      "/etc/passwd", "/..%2f..%2fetc%2fpasswd"):
                st, h, body = get(d, p)
                expect(f"GET {p}", st, 404, body, "not_found")
            st, h, body = get(d, f"/api/models/{mid}/model.bin%00.png")
            expect("an encoded NUL in the URL", st, 400, body)

            # Names in multipart uploads and zip archives.
            for bad in ("../../etc/passwd.obj", "/etc/passwd.obj", "..\\..\\evil.obj",
                        "C:\\evil\\a.obj", "%2e%2e/a.obj", "%252e%252e/a.obj", "a/../../b.obj",
                        "\\\\server\\share\\a.obj", "a\x01b.obj"):
                st, h, body = vtd.upload_multipart(d, [(bad, obj)])
                expect(f"multipart filename {bad!r}", st, 400, body, "bad_filename")
            st, h, body = vtd.upload_multipart(d, [(b"a.obj\x00.png", obj)])
            expect("multipart filename with a NUL byte (the part is dropped)", st, 400, body,
                   "bad_upload")
            for bad in ("../evil.obj", "/abs/evil.obj", "..\\evil.obj", "C:/evil.obj",
                        "ok/../../evil.obj", "%2e%2e/evil.obj"):
                st, h, body = upload_zip(d, [(bad, obj)])
                expect(f"zip entry {bad!r}", st, 400, body, "bad_upload")
            st, h, body = upload_raw(d, obj, query="?filename=../../x.obj")
            expect("raw upload ?filename=../../x.obj", st, 400, body, "bad_filename")

            # Sizes.
            r = raw_socket(d.port, b"POST /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                                   b"model/obj\r\nContent-Length: 5000000000\r\n\r\n")
            expect("Content-Length over max-upload, answered before the body",
                   status_of(r), 413, r.partition(b"\r\n\r\n")[2], "too_large")
            big = b"v 0 0 0\n" * (5 << 17)  # 5 MiB
            st, h, body = upload_raw(d, big, headers={"Transfer-Encoding": "chunked"})
            expect("chunked body past max-upload", st, 413, body, "too_large")
            r = raw_socket(d.port, b"POST /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                                   b"model/obj\r\nContent-Length: 10\r\n\r\nv 0 0 0\nv 1 0 0\n"
                                   b"f 1 2 3\n" * 10)
            expect("body longer than its Content-Length (the rest is not a request)",
                   status_of(r), 400, b"")
            bomb = zlib.compressobj(9, zlib.DEFLATED, 31)
            gz = bomb.compress(b"\0" * (80 << 20)) + bomb.flush()
            st, h, body = upload_raw(d, gz, ctype="application/gzip")
            expect(f"gzip bomb ({len(gz)} bytes inflating past max-inflated)", st, 413, body,
                   "too_large")
            zb = vtd.zip_bytes([("bomb.obj", b"\0" * (80 << 20))])
            st, h, body = d.request("POST", "/api/models", zb, {"Content-Type": "application/zip"})
            expect(f"zip bomb ({len(zb)} bytes, an entry of 80 MiB)", st, 413, body, "too_large")
            st, h, body = upload_zip(d, [("m.obj", obj)] + [(f"t{i}.png", b"x") for i in range(40)])
            expect("zip with more entries than max-files", st, 413, body, "too_large")
            st, h, body = vtd.upload_multipart(d, [(f"f{i}.mtl", b"x") for i in range(9)])
            expect("multipart with more files than max-files", st, 413, body, "too_large")
            # A zip whose directory understates an entry's size.
            z = bytearray(vtd.zip_bytes([("m.obj", obj)]))
            cd = z.rfind(b"PK\x01\x02")
            z[cd + 24:cd + 28] = (10).to_bytes(4, "little")
            lh = z.find(b"PK\x03\x04")
            z[lh + 22:lh + 26] = (10).to_bytes(4, "little")
            st, h, body = d.request("POST", "/api/models", bytes(z),
                                    {"Content-Type": "application/zip"})
            expect("zip entry longer than its stated size", st, 400, body, "bad_upload")
            st, h, body = d.request("POST", "/api/models", b"PK\x03\x04 not really a zip",
                                    {"Content-Type": "application/zip"})
            expect("a truncated zip", st, 400, body, "bad_upload")
            st, h, body = upload_raw(d, b"\x1f\x8b\x08\x00garbage", ctype="application/gzip")
            expect("corrupt gzip", st, 400, body, "bad_upload")

            # Malformed multipart.
            st, h, body = d.request("POST", "/api/models", b"--x\r\n",
                                    {"Content-Type": "multipart/form-data"})
            expect("multipart without a boundary", st, 400, body, "bad_upload")
            ctype, mp = vtd.multipart(sample)
            st, h, body = d.request("POST", "/api/models", mp[:len(mp) // 2],
                                    {"Content-Type": ctype,
                                     "Transfer-Encoding": "chunked"})
            expect("multipart cut in the middle", st, 400, body, "bad_upload")
            st, h, body = d.request("POST", "/api/models", mp,
                                    {"Content-Type": "multipart/form-data; boundary=other"})
            expect("multipart with the wrong boundary", st, 400, body, "bad_upload")
            st, h, body = d.request("POST", "/api/models",
                                    b"--b\r\nContent-Disposition: form-data; name=\"x\"\r\n\r\n"
                                    b"hello\r\n--b--\r\n",
                                    {"Content-Type": "multipart/form-data; boundary=b"})
            expect("multipart with no file", st, 400, body, "bad_upload")
            st, h, body = vtd.upload_multipart(d, [("a.obj", obj), ("a.obj", obj)])
            expect("multipart with the same file twice", st, 400, body, "bad_upload")

            # Types and content.
            for ct in ("image/png", "application/x-www-form-urlencoded", None):
                hdr = {"Content-Type": ct} if ct else {}
                st, h, body = d.request("POST", "/api/models", obj, hdr)
                expect(f"Content-Type {ct}", st, 415, body, "unsupported")
            st, h, body = upload_raw(d, obj, headers={"Content-Encoding": "br"})
            expect("Content-Encoding br", st, 415, body, "unsupported")
            st, h, body = upload_raw(d, b"v 0 0 0\nf 1 2 x\n", query="?filename=bad.obj")
            doc = jb(body) or {}
            expect("an OBJ that does not parse", st, 400, body, "parse")
            check("parse error: file, line, column and message",
                  doc.get("file") == "bad.obj" and doc.get("line") == 2 and
                  doc.get("column") == 7 and doc.get("message"), doc)
            st, h, body = upload_raw(d, b"v 0 0 0\nv 1 1 1\n")
            expect("an OBJ without faces", st, 422, body, "empty")
            st, h, body = vtd.upload_multipart(d, [("a.mtl", b"newmtl a\n")])
            expect("an upload without an OBJ", st, 422, body, "no_obj")
            st, h, body = upload_zip(d, [("a.png", b"x")])
            expect("a zip without an OBJ", st, 422, body, "no_obj")
            st, h, body = d.request("PUT", "/api/models", obj, {"Content-Type": "model/obj"})
            expect("PUT /api/models", st, 405, body, "method")
            check("405 says what is allowed", "POST" in h.get("allow", ""), h)
            st, h, body = d.request("POST", f"/api/models/{mid}", obj,
                                    {"Content-Type": "model/obj"})
            expect("POST onto a model", st, 405, body, "method")
            r = raw_socket(d.port, b"GET /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\n" +
                           b"X-Long: " + b"a" * 200_000 + b"\r\n\r\n")
            expect("a 200 KB header line", status_of(r), 431, b"")
            print(f"  ({n[0]} hostile requests)")
            check("at least 40 hostile requests", n[0] >= 40, n[0])
            st, h, body = get(d, "/api/models")
            check("after all that: the server still serves", st == 200, st)
            rc = d.stop()
            check("hostile: exits 0, no sanitizer report", rc == 0 and "Sanitizer" not in
                  d.log() and "runtime error" not in d.log(), d.log()[-800:])
        finally:
            d.cleanup()


# ---- Tokens and addresses ---------------------------------------------------------------------

def token_tests():
    sample = vtd.sample_files()
    with vtd.Daemon(args=["--token", "s3cret-token"]) as d:
        data = d.data
        st, h, body = vtd.upload_multipart(d, sample)
        check("token set, none sent: 401 with WWW-Authenticate, nothing stored",
              st == 401 and "bearer" in h.get("www-authenticate", "").lower() and
              (jb(body) or {}).get("error") == "token" and store_state(data) == {}, f"{st} {h}")
        for auth in ("Bearer wrong", "Bearer s3cret", "Bearer s3cret-token-x", "Basic czNjcmV0",
                     "s3cret-token", "Bearer "):
            st, h, body = vtd.upload_multipart(d, sample, headers={"Authorization": auth})
            check(f"token {auth!r}: 401, nothing stored", st == 401 and store_state(data) == {},
                  st)
        r = raw_socket(d.port, b"POST /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/obj"
                               b"\r\nContent-Length: 100000000\r\nExpect: 100-continue\r\n\r\n")
        check("a wrong token is answered before the body (no 100 Continue)",
              status_of(r) == 401 and b"100 Continue" not in r, r[:100])
        st, h, body = vtd.upload_multipart(d, sample,
                                           headers={"Authorization": "Bearer s3cret-token"})
        mid = (jb(body) or {}).get("id", "")
        check("the right token: 201", st == 201, st)
        st, h, body = get(d, f"/api/models/{mid}/model.gltf")
        check("reading needs no token", st == 200, st)
        st, h, body = d.request("DELETE", f"/api/models/{mid}")
        check("DELETE without the token: 401, the model stays",
              st == 401 and mid in vtd.list_ids(d), st)
        st, h, body = d.request("DELETE", f"/api/models/{mid}",
                                headers={"Authorization": "Bearer s3cret-token"})
        check("DELETE with it: 200", st == 200, st)

    r = subprocess.run([vtd.VITRINED, "--listen", "0.0.0.0:0", "--data", "/nonexistent/x"],
                       capture_output=True, text=True, timeout=30)
    check("a non-loopback address without a token: refuses to start (exit 2), says why",
          r.returncode == 2 and "token" in r.stderr and "allow-no-token" in r.stderr, r.stderr)
    for extra in (["--allow-no-token"], ["--token", "t"]):
        d = vtd.Daemon(listen="0.0.0.0:0", args=extra)
        try:
            d.start()
            st, _, _ = d.request("GET", "/api/models")
            check(f"0.0.0.0 with {extra[0]}: starts and serves", st == 200, st)
        except RuntimeError as e:
            check(f"0.0.0.0 with {extra[0]}: starts and serves", False, e)
        finally:
            d.cleanup()


def config_tests():
    with tempfile.TemporaryDirectory(prefix="vt-conf-") as t:
        conf = os.path.join(t, "v.conf")
        open(conf, "w").write("# a comment\nworkers = 3\nmax-upload = 1G  # inline\n"
                              "queue = 7\nheader-timeout = 4\n")

        def effective(args, env=None):
            e = {k: v for k, v in os.environ.items() if not k.startswith("VITRINED_")}
            e.update(env or {})
            r = subprocess.run([vtd.VITRINED] + args + ["--print-config"], capture_output=True,
                               text=True, env=e, timeout=30)
            return r.returncode, dict(l.split(" = ", 1) for l in r.stdout.splitlines()
                                      if " = " in l), r.stderr

        rc, cfg, _ = effective([])
        check("defaults: loopback 8080, ./data, 2 workers, 256 MiB uploads",
              rc == 0 and cfg.get("listen") == "127.0.0.1:8080" and cfg.get("data") == "./data"
              and cfg.get("workers") == "2" and cfg.get("max-upload") == str(256 << 20), cfg)
        rc, cfg, _ = effective(["--config", conf])
        check("config file values apply",
              cfg.get("workers") == "3" and cfg.get("max-upload") == str(1 << 30) and
              cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--config", conf], {"VITRINED_WORKERS": "5"})
        check("environment beats the file", cfg.get("workers") == "5" and
              cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--config", conf, "--workers", "6"], {"VITRINED_WORKERS": "5"})
        check("the command line beats the environment", cfg.get("workers") == "6", cfg)
        rc, cfg, _ = effective([], {"VITRINED_CONFIG": conf})
        check("VITRINED_CONFIG names the file", cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--token=abc", "--quiet"])
        check("--name=value and boolean flags; the token is never printed",
              cfg.get("token") == "(set)" and cfg.get("quiet") == "yes", cfg)
        open(conf, "a").write("workerz = 2\n")
        rc, cfg, err = effective(["--config", conf])
        check("an unknown setting in the file: exit 2 naming file:line",
              rc == 2 and f"{conf}:6" in err and "workerz" in err, err)
        rc, cfg, err = effective(["--workers", "0"])
        check("an out-of-range value: exit 2 with the range", rc == 2 and "1 to 64" in err, err)
        rc, cfg, err = effective([], {"VITRINED_MAX_UPLOAD": "lots"})
        check("a bad environment value: exit 2 naming the variable",
              rc == 2 and "VITRINED_MAX_UPLOAD" in err, err)
        rc, cfg, err = effective(["--bogus"])
        check("an unknown flag: exit 2", rc == 2 and "--bogus" in err, err)


# ---- Isolation of the converter ---------------------------------------------------------------

def isolation_tests():
    big = big_obj()
    with vtd.Daemon(args=["--workers", "1", "--queue", "0", "--convert-timeout", "3"],
                    env={"SECRET_OF_THE_DAEMON": "x"}) as d:
        data = d.data
        # A converter that crashes: kill it with SIGSEGV while it converts.
        t, box = in_background(upload_raw, d, big)
        pids = []
        vtd.wait_until(lambda: pids.extend(worker_pids(d.proc.pid)) or pids, 20, 0.005)
        if pids:
            os.kill(pids[0], signal.SIGSTOP)  # hold it so the next checks see it busy
            env = [e.split(b"=", 1)[0] for e in
                   open(f"/proc/{pids[0]}/environ", "rb").read().split(b"\0") if e]
            check("the converter gets a clean environment (no token, nothing of the daemon's)",
                  b"PATH" in env and b"SECRET_OF_THE_DAEMON" not in env and
                  all(k in (b"PATH", b"LANG", b"TZ") or k.startswith(b"LC_") or
                      k.endswith(b"SAN_OPTIONS") for k in env), env)
        # One converter, no queue: the next upload is refused with 503 and Retry-After.
        st, h, body = vtd.upload_multipart(d, vtd.sample_files())
        check("all converters busy and no queue: 503 busy with Retry-After",
              st == 503 and h.get("retry-after", "").isdigit() and
              (jb(body) or {}).get("error") == "busy", f"{st} {h} {body[:200]}")
        if pids:
            os.kill(pids[0], signal.SIGSEGV)
            os.kill(pids[0], signal.SIGCONT)
        t.join(60)
        st, h, body = box.get("result", (0, {}, b""))
        # (AddressSanitizer catches the SIGSEGV, reports it and aborts: signal 6 there.)
        check("a converter that crashes: 422 converter_crashed naming the signal",
              bool(pids) and st == 422 and (jb(body) or {}).get("error") == "converter_crashed"
              and (b"signal 11" in body or (asan_build() and b"signal 6" in body)),
              f"{pids} {st} {body[:300]}")
        check("the crashed upload left nothing", store_state(data) == {} and
              os.listdir(os.path.join(data, "tmp")) == [], store_state(data))
        # A converter that hangs: stopped, it is killed at convert-timeout.
        t, box = in_background(upload_raw, d, big)
        pids = []
        vtd.wait_until(lambda: pids.extend(worker_pids(d.proc.pid)) or pids, 20, 0.005)
        if pids:
            os.kill(pids[0], signal.SIGSTOP)
        t0 = time.time()
        t.join(60)
        st, h, body = box.get("result", (0, {}, b""))
        check("a converter that hangs: 503 timeout after convert-timeout, with Retry-After",
              bool(pids) and st == 503 and (jb(body) or {}).get("error") == "timeout" and
              "retry-after" in h and time.time() - t0 < 30, f"{st} {body[:200]}")
        check("no converter left behind", vtd.wait_until(
            lambda: not worker_pids(d.proc.pid), 5), worker_pids(d.proc.pid))
        st, h, body = vtd.upload_multipart(d, vtd.sample_files())
        check("after a crash and a hang the next upload converts", st == 201, st)

    # Landlock: the worker cannot read outside its stage.
    with tempfile.TemporaryDirectory(prefix="vt-probe-") as t:
        stage = os.path.join(t, "stage")
        os.makedirs(stage)
        secret = os.path.join(t, "secret.txt")
        open(secret, "w").write("x")
        r = subprocess.run([WORKER, stage, "--probe", secret], capture_output=True, text=True)
        if r.returncode == 3:
            print(f"skip Landlock: this kernel has none ({r.stdout.strip()})")
        else:
            check("the converter cannot read a file outside its upload (Landlock)",
                  r.returncode == 0 and "Permission denied" in r.stdout, r.stdout + r.stderr)
            r = subprocess.run([WORKER, stage, "--probe", os.path.join(stage, "x")],
                               capture_output=True, text=True)
            check("...while its own directory stays open to it ('No such file', not denied)",
                  "No such file" in r.stdout, r.stdout)
        with vtd.Daemon() as d:
            check("vitrined says at start whether converters are confined",
                  vtd.wait_until(lambda: "converters are confined by Landlock" in d.log() or
                                 (r.returncode == 3 and "no Landlock" in d.log()), 5),
                  d.log()[:500])

    # CPU time: a model whose conversion needs more than one CPU second, highly compressible.
    faces = gzip.compress(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 40_000_000, 1)
    with vtd.Daemon(args=["--convert-cpu", "1", "--convert-timeout", "120",
                          "--max-inflated", "1G", "--threads", "1"]) as d:
        st, h, body = upload_raw(d, faces, ctype="application/gzip")
        check("past convert-cpu: 422 cpu_limit",
              st == 422 and (jb(body) or {}).get("error") == "cpu_limit", f"{st} {body[:200]}")
        check("the CPU-limited upload left nothing", store_state(d.data) == {}, "")
    if asan_build():
        print("skip convert-memory: AddressSanitizer builds reserve terabytes of address space, "
              "so the worker sets no RLIMIT_AS there")
    else:
        with vtd.Daemon(args=["--convert-memory", "64M", "--max-inflated", "1G"]) as d:
            st, h, body = upload_raw(d, faces, ctype="application/gzip")
            check("past convert-memory: 422 nomem, the server keeps serving",
                  st == 422 and (jb(body) or {}).get("error") == "nomem" and
                  d.request("GET", "/api/models")[0] == 200, f"{st} {body[:200]}")


# ---- Start-up and shutdown --------------------------------------------------------------------

def lifecycle_tests():
    seed = os.path.join(vtd.SAMPLE_DIR, "vase.obj")
    with tempfile.TemporaryDirectory(prefix="vitrined-") as tmp:
        data = os.path.join(tmp, "data")
        d = vtd.Daemon(data=data, args=["--seed", seed]).start()
        ids = vtd.list_ids(d)
        st, _, got = d.request("GET", f"/api/models/{ids[0]}/model.gltf") if ids else (0, {}, b"")
        ref, _ = convert_path(seed)
        check("--seed publishes the sample into an empty store",
              len(ids) == 1 and st == 200 and got == ref["model.gltf"], ids)
        d.stop()
        d = vtd.Daemon(data=data, args=["--seed", seed]).start()
        check("--seed does nothing when the store has models", len(vtd.list_ids(d)) == 1, "")
        # SIGTERM with a conversion in flight: it is ended, nothing half-written survives.
        t, box = in_background(upload_raw, d, big_obj())
        vtd.wait_until(lambda: worker_pids(d.proc.pid), 20, 0.005)
        for p in worker_pids(d.proc.pid):
            os.kill(p, signal.SIGSTOP)
        t0 = time.time()
        rc = d.stop()
        t.join(30)
        check("SIGTERM during a conversion: exits 0 promptly", rc == 0 and time.time() - t0 < 15,
              rc)
        st = box.get("result", (0,))[0]
        check("the upload in flight is answered 503 or cut, never 201", st in (0, 503),
              box)
        check("nothing of it stays: one model, tmp empty", len(store_state(data)) == 1 and
              os.listdir(os.path.join(data, "tmp")) == [], store_state(data))
        d.cleanup()


# One meson test() each (tests/integration/meson.build), in this order when run by hand.
GROUPS = {
    "api": api_tests,
    "hostile-requests": hostile_tests,
    "tokens": token_tests,
    "config": config_tests,
    "converter-isolation": isolation_tests,
    "startup-shutdown": lifecycle_tests,
    "corpus-uploads": corpus_tests,
}


def main():
    return vtd.run_groups(GROUPS, C)


if __name__ == "__main__":
    sys.exit(main())
