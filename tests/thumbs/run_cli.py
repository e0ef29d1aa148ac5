"""`vitrine thumbnail` on hostile and broken glTF files (written here) and bad arguments: each
is a one-line error naming the file and what is wrong, exit status 1 (2 for usage), never a
crash or a read out of bounds (run under ASan in build-asan), and no output file."""
import json
import os
import struct
import subprocess
import sys
import tempfile

from vitrine_test import png
from vitrine_test.vtd import VITRINE, Checks

checks = Checks()
check = checks.check


def triangle(**over):
    """A valid one-triangle glTF (+ its buffer), with parts replaced by over."""
    pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    idx = struct.pack("<3H", 0, 1, 2) + b"\0\0"
    g = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "buffers": [{"byteLength": 44, "uri": "t.bin"}],
    }
    g.update(over)
    return g, pos + idx


def run(tmp, gltf, data, extra=()):
    d = tempfile.mkdtemp(dir=tmp)
    path = os.path.join(d, "model.gltf")
    with open(path, "w" if isinstance(gltf, str) else "w") as f:
        f.write(gltf if isinstance(gltf, str) else json.dumps(gltf))
    if data is not None:
        with open(os.path.join(d, "t.bin"), "wb") as f:
            f.write(data)
    out = os.path.join(d, "out.png")
    r = subprocess.run([VITRINE, "thumbnail", path, "-o", out, "--size", "64x64", *extra],
                       capture_output=True, text=True, timeout=120)
    return r, out


def main():
    with tempfile.TemporaryDirectory(prefix="vitrine-cli-") as tmp:
        g, data = triangle()
        r, out = run(tmp, g, data)
        ok = r.returncode == 0 and os.path.exists(out)
        check("a valid triangle renders: exit 0, a 64x64 PNG", ok and
              png.size(open(out, "rb").read()) == (64, 64), r.stderr)
        r, out = run(tmp, g, data, ["--yaw", "90", "--pitch", "-30", "--background", "#ff0000"])
        check("--yaw, --pitch, --background: the corner is the background",
              r.returncode == 0 and png.decode(open(out, "rb").read()).pixel(0, 0) == (255, 0, 0),
              r.stderr)

        base = triangle()[0]

        def with_(path, value):
            g = json.loads(json.dumps(base))
            node = g
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value
            return g

        bad = [
            ("not JSON", "{ nope", data, "not JSON"),
            ("glTF 1.0", with_(["asset", "version"], "1.0"), data, "glTF 2.0"),
            ("an index past the vertices", base, struct.pack("<9f", *[0] * 9) +
             struct.pack("<3H", 0, 1, 7) + b"\0\0", "not below"),
            ("an accessor past its bufferView", with_(["accessors", 0, "count"], 4), data,
             "past the end"),
            ("a bufferView past its buffer", with_(["bufferViews", 1, "byteLength"], 600), data,
             "past the end"),
            ("a buffer shorter than byteLength", base, data[:20], "shorter"),
            ("a missing buffer file", base, None, "cannot open"),
            ("a buffer URI with ..", with_(["buffers", 0, "uri"], "../t.bin"), data,
             "not a relative file name"),
            ("an absolute buffer URI", with_(["buffers", 0, "uri"], "/etc/passwd"), data,
             "not a relative file name"),
            ("a data: URI", with_(["buffers", 0, "uri"], "data:application/octet-stream;base64,AA"),
             data, "not a relative file name"),
            ("a node cycle", with_(["nodes"], [{"mesh": 0, "children": [1]}, {"children": [0]}]),
             data, "cycle"),
            ("a node that does not exist", with_(["scenes", 0, "nodes"], [5]), data,
             "does not exist"),
            ("a mesh that does not exist", with_(["nodes", 0, "mesh"], 3), data, "does not exist"),
            ("a material that does not exist",
             with_(["meshes", 0, "primitives", 0, "material"], 2), data, "does not exist"),
            ("a sparse accessor", with_(["accessors", 0, "sparse"], {"count": 1}), data, "sparse"),
            ("signed indices", with_(["accessors", 1, "componentType"], 5122), data, "indices"),
            ("integer positions", with_(["accessors", 0, "componentType"], 5125), data,
             "not supported"),
            ("a negative count", with_(["accessors", 0, "count"], -1), data, "malformed"),
            ("a huge count", with_(["accessors", 0, "count"], 2 ** 40), data, "past the end"),
            ("a count past 2^53", with_(["accessors", 0, "count"], 2 ** 62), data, "malformed"),
            ("a fractional offset", with_(["accessors", 0, "byteOffset"], 1.5), data,
             "malformed"),
            ("an odd stride", with_(["bufferViews", 0, "byteStride"], 7), data, "malformed"),
            ("mode 9", with_(["meshes", 0, "primitives", 0, "mode"], 9), data, "mode"),
            ("no POSITION", with_(["meshes", 0, "primitives", 0, "attributes"], {}), data,
             "POSITION"),
            ("a required extension", dict(base, extensionsRequired=["KHR_draco_mesh_compression"]),
             data, "KHR_draco_mesh_compression"),
        ]
        for name, g, blob, words in bad:
            r, out = run(tmp, g, blob)
            line = r.stderr.strip()
            check(f"{name}: exit 1, one line naming the file and '{words}', no PNG",
                  r.returncode == 1 and words in line and "model.gltf" in line and
                  line.count("\n") == 0 and not os.path.exists(out) and
                  "Sanitizer" not in r.stderr, f"rc={r.returncode} {r.stderr[-400:]}")

        # A texture that is not an image: drawn without it (the viewer does the same).
        g, data = triangle()
        g["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = 2
        g["accessors"].append({"bufferView": 2, "componentType": 5126, "count": 3,
                               "type": "VEC2"})
        g["bufferViews"].append({"buffer": 0, "byteOffset": 44, "byteLength": 24})
        g["buffers"][0]["byteLength"] = 68
        g["meshes"][0]["primitives"][0]["material"] = 0
        g["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        g["textures"] = [{"source": 0}]
        g["images"] = [{"uri": "t.bin"}]
        r, out = run(tmp, g, data + struct.pack("<6f", 0, 0, 1, 0, 0, 1))
        check("a texture that is not an image: still rendered, without it", r.returncode == 0,
              r.stderr)

        for args, what in [(["--size", "15x64"], "--size below 16"),
                           (["--size", "64x2049"], "--size above 2048"),
                           (["--size", "64"], "--size without x"),
                           (["--yaw", "nan"], "--yaw nan"), (["--pitch", "abc"], "--pitch abc"),
                           (["--background", "12345"], "--background of 5 digits")]:
            r, out = run(tmp, triangle()[0], triangle()[1], args)
            check(f"{what}: usage error, exit 2", r.returncode == 2 and r.stderr, r.stderr)
        r = subprocess.run([VITRINE, "thumbnail", "/nonexistent/model.gltf", "-o",
                            os.path.join(tmp, "x.png")], capture_output=True, text=True)
        check("a missing file: exit 1 and a message", r.returncode == 1 and
              "nonexistent" in r.stderr, r.stderr)
        r = subprocess.run([VITRINE, "thumbnail", "model.gltf"], capture_output=True, text=True)
        check("no -o: usage, exit 2", r.returncode == 2, r.stderr)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
