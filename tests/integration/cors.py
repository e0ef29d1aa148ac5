"""CORS on the real vitrined: none by default (no CORS headers unless an allow-listed origin); with cors-origins, reads under /api/ from a listed origin carry
Access-Control-Allow-Origin with that origin (and Vary: Origin), others and writes nothing; `*`
allows any; a malformed list stops the daemon at start with a message."""
import os
import subprocess
import sys

from vitrine_test.vtd import VITRINED, Checks, Daemon, json_body, sample_files, upload_multipart

checks = Checks()
check = checks.check
SHOP = "https://shop.example.com"


def main():
    with Daemon(args=["--quiet"]) as d:
        st, _, body = upload_multipart(d, sample_files())
        mid = (json_body(body) or {}).get("id")
        st, h, _ = d.request("GET", f"/api/models/{mid}/model.gltf", headers={"Origin": SHOP})
        check("by default: no Access-Control-Allow-Origin, whatever the Origin",
              st == 200 and "access-control-allow-origin" not in h, h)

    with Daemon(args=["--quiet", "--cors-origins", f"{SHOP}, http://localhost:5173"]) as d:
        st, _, body = upload_multipart(d, sample_files())
        mid = (json_body(body) or {}).get("id")
        paths = [f"/api/models/{mid}/model.gltf", f"/api/models/{mid}/model.bin",
                 f"/api/models/{mid}", "/api/models", "/api/primitives/box.gltf"]
        if os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1":
            paths.append(f"/api/models/{mid}/thumbnail.png")
        for path in paths:
            st, h, _ = d.request("GET", path, headers={"Origin": SHOP})
            check(f"GET {path.replace(mid, 'ID')} from a listed origin: allowed, Vary: Origin",
                  st == 200 and h.get("access-control-allow-origin") == SHOP and
                  "Origin" in h.get("vary", "") and "ETag" in h.get("access-control-expose-headers", ""),
                  (st, h))
        st, h, _ = d.request("GET", "/api/models", headers={"Origin": "http://localhost:5173"})
        check("the second origin of the list too", h.get("access-control-allow-origin") ==
              "http://localhost:5173", h)
        st, h, _ = d.request("GET", f"/api/models/{mid}/model.bin", headers={"Origin": "https://evil.example"})
        check("an origin not listed: no Allow-Origin, but Vary: Origin (no cache hands it on)",
              st == 200 and "access-control-allow-origin" not in h and "Origin" in h.get("vary", ""), h)
        st, h, _ = d.request("GET", f"/api/models/{mid}/model.bin")
        check("no Origin: no Allow-Origin, Vary: Origin", "access-control-allow-origin" not in h and
              "Origin" in h.get("vary", ""), h)
        st, h, _ = d.request("GET", "/", headers={"Origin": SHOP})
        check("the gallery page (not /api/): no header", "access-control-allow-origin" not in h, h)
        st, h, _ = d.request("DELETE", f"/api/models/{mid}", headers={"Origin": SHOP})
        check("a write from a listed origin: no header", "access-control-allow-origin" not in h, (st, h))

    with Daemon(args=["--quiet", "--cors-origins", "*"]) as d:
        st, h, _ = d.request("GET", "/api/models", headers={"Origin": "https://any.example"})
        st2, h2, _ = d.request("GET", "/api/models")
        check("cors-origins = *: every read carries * (with an Origin or without), no Vary: Origin",
              h.get("access-control-allow-origin") == "*" and "Origin" not in h.get("vary", "") and
              h2.get("access-control-allow-origin") == "*", (h, h2))

    for bad, words in [("shop.example.com", "not an origin"), ("https://shop.example.com/path", "not an origin"),
                       ("ftp://x", "not an origin"), ("https://Shop.example.com", "not an origin"),
                       ("https://shop.example.com:443", "default port"), ("http://a.example:80", "default port")]:
        r = subprocess.run([VITRINED, "--listen", "127.0.0.1:0", "--data", "/nonexistent/x",
                            "--cors-origins", bad], capture_output=True, text=True, timeout=30)
        check(f"cors-origins '{bad}': refused at start, saying so",
              r.returncode != 0 and "cors-origins" in r.stderr and words in r.stderr,
              (r.returncode, r.stderr[-300:]))
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
