"""The hostile-requests group: traversal, oversize, bombs, malformed multipart and more, each
with its documented status and the store unchanged. Run by run_server.py (`--group NAME`)."""
import os
import tempfile
import zlib

from vitrine_test import vtd
from vitrine_test.server import (check, jb, store_state, get, upload_raw, upload_zip,
                                 raw_socket, status_of)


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
