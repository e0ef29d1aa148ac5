#!/usr/bin/env python3
"""Integration tests of vitrined: the real daemon on port 0 with a temp data directory.

What exists of the server so far is the store and serving it (uploads come with issue 3's next
part), so models are put in place with `vitrine convert` into the store's layout and fetched
back over HTTP."""
import http.client
import os
import signal
import subprocess
import sys
import tempfile
import time

ID = "abcdefghijklmnopqrstuvwx23"
passed = failed = 0


def check(name, cond, detail=""):
    global passed, failed
    if cond:
        passed += 1
        print(f"ok   {name}")
    else:
        failed += 1
        print(f"FAIL {name}: {detail}")


def request(port, method, path, body=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.putrequest(method, path, skip_accept_encoding=True)
    if body is not None:
        c.putheader("Content-Length", str(len(body)))
    c.endheaders()
    if body is not None:
        c.send(body)
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, dict((k.lower(), v) for k, v in r.getheaders()), data


def main():
    vitrined = os.environ.get("VITRINED") or sys.argv[1]
    vitrine = os.environ.get("VITRINE") or sys.argv[2]
    root = os.environ.get("VITRINE_SOURCE_ROOT", os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.abspath(__file__)))))
    sample = os.path.join(root, "tests", "fixtures", "sample", "vase.obj")
    with tempfile.TemporaryDirectory(prefix="vitrined-") as tmp:
        data = os.path.join(tmp, "data")
        model = os.path.join(data, "models", ID)
        os.makedirs(os.path.join(data, "tmp", "half-written"))
        os.makedirs(os.path.join(data, "models"))
        open(os.path.join(data, "tmp", "half-written", "model.bin"), "w").write("partial")
        subprocess.run([vitrine, "convert", sample, "-o", model, "-q"], check=True)
        os.symlink("/etc/passwd", os.path.join(model, "passwd"))
        outside = os.path.join(tmp, "secret.txt")
        open(outside, "w").write("SENTINEL-outside-the-store")

        p = subprocess.Popen([vitrined, "--listen", "127.0.0.1:0", "--data", data],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = p.stdout.readline()
        port = int(line.rsplit(":", 1)[1].strip().rstrip("/")) if "http://" in line else 0
        check("prints the port it got", port > 0, line)
        if not port:
            p.kill()
            print(f"{passed} passed, {failed + 1} failed")
            return 1
        check("leftover stages are removed at start",
              not os.path.exists(os.path.join(data, "tmp", "half-written")))

        st, h, body = request(port, "GET", "/api/models")
        check("list: 200 JSON", st == 200 and h.get("content-type") == "application/json", st)
        check("list holds the model", f'"id":"{ID}"'.encode() in body, body[:200])
        check("every answer has nosniff", h.get("x-content-type-options") == "nosniff", h)

        for name, ctype in (("model.gltf", "model/gltf+json"),
                            ("model.bin", "application/octet-stream"),
                            ("checker.png", "image/png")):
            st, h, body = request(port, "GET", f"/api/models/{ID}/{name}")
            want = open(os.path.join(model, name), "rb").read()
            check(f"{name}: byte-identical to vitrine convert", st == 200 and body == want,
                  f"status {st}, {len(body)} vs {len(want)} bytes")
            check(f"{name}: Content-Type {ctype}", h.get("content-type") == ctype, h)
        st, h, body = request(port, "HEAD", f"/api/models/{ID}/model.bin")
        check("HEAD: length without a body", st == 200 and body == b"" and
              int(h.get("content-length", -1)) == os.path.getsize(os.path.join(model, "model.bin")),
              h)

        hostile = [
            f"/api/models/{ID}/../../secret.txt",
            f"/api/models/{ID}/%2e%2e/%2e%2e/secret.txt",
            f"/api/models/{ID}/%252e%252e/secret.txt",
            f"/api/models/{ID}/..%5c..%5csecret.txt",
            f"/api/models/{ID}//etc/passwd",
            f"/api/models/{ID}/passwd",
            f"/api/models/{ID}/.",
            "/api/models/../../../../etc/passwd",
            "/api/models/%2e%2e%2f%2e%2e%2fetc%2fpasswd/x",
            "/api/models/ABCDEFGHIJKLMNOPQRSTUVWX23/model.gltf",
            "/api/models/abcdefghijklmnopqrstuvwx2/model.gltf",
            "/etc/passwd",
        ]
        for path in hostile:
            st, h, body = request(port, "GET", path)
            check(f"hostile {path}: 404 JSON, nothing outside",
                  st == 404 and h.get("content-type") == "application/json" and
                  b"SENTINEL" not in body and b"root:" not in body, f"{st} {body[:120]}")
        st, h, body = request(port, "GET", f"/api/models/{ID}/model.bin%00.png")
        check("an encoded NUL in the URL: 400 JSON", st == 400 and body.startswith(b'{"error"'),
              f"{st} {body[:100]}")
        st, h, body = request(port, "POST", "/api/models", b"v 0 0 0\n")
        check("POST: 405 JSON (uploads are not in yet)",
              st == 405 and body.startswith(b'{"error"'), f"{st} {body[:100]}")
        st, h, body = request(port, "DELETE", f"/api/models/{ID}")
        check("DELETE: 405, model kept", st == 405 and os.path.isdir(model), st)

        p.send_signal(signal.SIGTERM)
        try:
            rc = p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = None
        err = p.stderr.read()
        check("SIGTERM: exits 0", rc == 0, f"rc={rc}")
        lines = [l for l in err.splitlines() if l.startswith("req=")]
        check("one log line per request, with status and time",
              len(lines) >= 20 and all(" status=" in l and " ms=" in l for l in lines) and
              any(f'path="/api/models/{ID}/model.bin" status=200 bytes=' in l for l in lines),
              err[-400:])
        check("no sanitizer reports", "runtime error" not in err and "Sanitizer" not in err,
              err[-500:])
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
