"""GET /api/primitives/{type}.gltf and .bin on the real vitrined: every type, with defaults and
with parameters, fetched as a client would (the manifest, then its buffer by the relative URI it
names) and checked by the Khronos glTF validator; ETags, 304, caching; every kind of bad
request (unknown type, unknown parameter, bad value: 404/400 JSON naming what is wrong)."""
import json
import os
import subprocess
import sys
import tempfile
import urllib.parse

from vitrine_test.vtd import SOURCE_ROOT, Checks, Daemon, json_body

checks = Checks()
check = checks.check

CASES = [
    ("box", ""), ("box", "w=2&h=0.5&d=3&color=ff8800"),
    ("rectangle", "w=4&h=1"), ("quad", "p=0,0,0,2,0,0,2,1,0.5,0,1,0.5"),
    ("triangle", "p=0,0,0,1,0,0,0,1,0"), ("circle", "r=2&segments=7"),
    ("cylinder", "r=0.2&h=3&segments=24"), ("cylinder", "capped=0"),
    ("sphere", "segments=64"), ("line", "a=0,0&b=10,5&width=0.4&side=bottom"),
    ("polyline", "lines=0,0,1,0;1,0,1,1,0.2;5,5,6,7&width=0.1&z=0.02"),
    ("polyline", "points=0,0;1,0;1,1;0,1;0,0"),
    ("slab", "points=0,0;4,0;4,1;1,1;1,3;0,3&h=0.3"),
    ("polyline", "lines=0,0,1,0,0.2,1.5;0,1,1,1"),
    ("text", "text=R12%20C3&size=1.5"),
    ("text", "text=U1&side=bottom&color=ffffff"),
]


def main():
    node = os.environ.get("NODE", "node")
    validator = os.path.join(SOURCE_ROOT, "tests", "tools", "validate-gltf.mjs")
    have_validator = os.path.isdir(os.path.join(SOURCE_ROOT, "node_modules", "gltf-validator"))
    with Daemon(args=["--quiet"]) as d, tempfile.TemporaryDirectory(prefix="vt-prim-") as tmp:
        files = []
        for i, (typ, q) in enumerate(CASES):
            path = f"/api/primitives/{typ}.gltf" + (f"?{q}" if q else "")
            st, h, body = d.request("GET", path)
            doc = json_body(body) or {}
            ok = st == 200 and h.get("content-type") == "model/gltf+json" and \
                doc.get("asset", {}).get("version") == "2.0"
            check(f"{typ} {q or '(defaults)'}: 200 model/gltf+json", ok, (st, body[:200]))
            if not ok:
                continue
            buf = doc["buffers"][0]
            uri = buf["uri"]
            bin_path = urllib.parse.urljoin(path, uri)
            st2, h2, data = d.request("GET", bin_path)
            check(f"{typ}: its buffer {uri[:40]}... is served, byteLength bytes",
                  st2 == 200 and len(data) == buf["byteLength"] and
                  h2.get("content-type") == "application/octet-stream", (st2, len(data)))
            sub = os.path.join(tmp, str(i))
            os.makedirs(sub)
            with open(os.path.join(sub, f"{typ}.gltf"), "w") as f:
                json.dump(doc, f)
            with open(os.path.join(sub, urllib.parse.unquote(uri)), "wb") as f:
                f.write(data)
            files.append(os.path.join(sub, f"{typ}.gltf"))
            etag = h.get("etag")
            st3, _, b3 = d.request("GET", path, headers={"If-None-Match": etag})
            check(f"{typ}: ETag and 304", bool(etag) and st3 == 304 and b3 == b"" and
                  "max-age" in h.get("cache-control", ""), (etag, st3))
        if have_validator and files:
            r = subprocess.run([node, validator] + files, capture_output=True, text=True)
            check(f"the Khronos validator finds no error in the {len(files)} primitives",
                  r.returncode == 0, (r.stdout + r.stderr)[-1500:])
        else:
            print("skip the glTF validator: node_modules/gltf-validator missing (npm ci)")

        # The same primitive however its parameters are spelled: one ETag.
        _, a, _ = d.request("GET", "/api/primitives/sphere.gltf?r=0.5&color=FF0000")
        _, b, _ = d.request("GET", "/api/primitives/sphere.gltf?color=%23ff0000&r=0.50&segments=32")
        check("equal parameters spelled differently: the same ETag", a.get("etag") == b.get("etag"),
              (a.get("etag"), b.get("etag")))

        for path, status, code, words in [
            ("/api/primitives/teapot.gltf", 404, "not_found", "box, rectangle"),
            ("/api/primitives/box.obj", 404, "not_found", "TYPE.gltf"),
            ("/api/primitives/box", 404, "not_found", "TYPE.gltf"),
            ("/api/primitives/box.gltf?width=2", 400, "bad_parameter", "no parameter 'width'"),
            ("/api/primitives/box.gltf?w=-2", 400, "bad_parameter", "w must be above 0"),
            ("/api/primitives/box.gltf?w=abc", 400, "bad_parameter", "w must be a number"),
            ("/api/primitives/sphere.gltf?segments=2", 400, "bad_parameter", "segments must be"),
            ("/api/primitives/quad.gltf?p=1,2,3", 400, "bad_parameter", "p must be 12 numbers"),
            ("/api/primitives/polyline.gltf", 400, "bad_parameter", "either lines"),
            ("/api/primitives/line.bin?side=left", 400, "bad_parameter", "side must be"),
            ("/api/primitives/text.gltf", 400, "bad_parameter", "text is required"),
            ("/api/primitives/text.gltf?text=a%0Ab", 400, "bad_parameter", "control character"),
        ]:
            st, h, body = d.request("GET", path)
            b = json_body(body) or {}
            check(f"{path}: {status} {code} saying '{words}'",
                  st == status and b.get("error") == code and words in b.get("message", ""),
                  (st, body[:300]))
        st, _, _ = d.request("POST", "/api/primitives/box.gltf", body=b"")
        check("POST a primitive: 405", st == 405, st)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
