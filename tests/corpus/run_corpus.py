#!/usr/bin/env python3
"""Converts every file of the shared OBJ corpus and checks the result.

For each OBJ listed in REFERENCE.json:
  - `vitrine convert` must succeed (except the files pinned in EXPECTED_ERRORS);
  - counts and bounding boxes must agree with tinyobjloader and fast_obj wherever those two
    agree with each other; where we differ on purpose, PINNED holds our answer and why;
  - every output must pass the Khronos glTF Validator with zero errors.

The corpus is not part of this repository: it is read from $VITRINE_CORPUS (or
../shared/corpus next to the source tree). Without it the test is skipped (exit 77).
"""
import json
import math
import os
import subprocess
import sys
import tempfile

SKIP = 77

# Files where our answer differs from both reference parsers, and why ours is right.
PINNED = {
    # Faces 2-4 of "quadOnly" and two of "arbitrary" are bow-ties (self-intersecting) in one
    # plane; ear clipping drops the zero-area ears of collinear runs that fan triangulation keeps.
    "pywavefront/arbitrary-faces.obj": {"triangles": 15},
    # Continuation lines ("\" at the end) join the two halves of three long faces; fast_obj
    # does not join them and tinyobjloader fails. Ear clipping drops ears with no area (the
    # faces have collinear runs along the wall), so fewer than sum(n - 2).
    "trimesh/wallhole.obj": {"triangles": 57},
    # Concave faces: ear clipping, minus one zero-area ear on a collinear run. tinyobjloader's
    # built-in clipper loses part of the polygon (8); fan triangulation folds it (14).
    "tinyobjloader/issue-319-002.obj": {"triangles": 13},
    # Inline comments after 'f' data: we read them as comments (4 quads + 2 quads = 12
    # triangles); fast_obj reads the comment words as faces' extra vertices, tinyobjloader fails.
    "online3dviewer/cube_with_materials_comments.obj": {"triangles": 12},
}

# Files that must not convert, with the error we give.
EXPECTED_ERRORS = {
    # "f -4 -3 -2" before any 'v': there is nothing the indices can mean. tinyobjloader fails
    # too; fast_obj "succeeds" by reading garbage.
    "tinyobjloader/invalid-relative-vertex-index.obj":
        "invalid-relative-vertex-index.obj:1:3: relative vertex index -4 out of range",
}


def close(a, b):
    return all(math.isclose(x, y, rel_tol=1e-6, abs_tol=1e-7) for x, y in zip(a, b))


def reference_value(ref, field):
    """The value both parsers agree on, or None."""
    t, f = ref.get("tinyobjloader", {}), ref.get("fast_obj", {})
    if not t.get("ok") or not f.get("ok"):
        return None
    if field == "triangles":
        a, b = t.get("triangles"), f.get("triangles_fan")
    elif field == "lines":
        a, b = t.get("line_segments"), f.get("line_segments")
    elif field == "points":
        a = b = t.get("points")  # fast_obj ignores 'p'
    elif field in ("bbox_min", "bbox_max"):
        a, b = t.get(field), f.get(field)
        if a is None or b is None or not close(a, b):
            return None
        return a
    else:
        a, b = t.get(field), f.get(field)
    return a if a == b else None


def main():
    vitrine = os.environ.get("VITRINE") or (sys.argv[1] if len(sys.argv) > 1 else None)
    root = os.environ.get("VITRINE_SOURCE_ROOT", os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.abspath(__file__)))))
    corpus = os.environ.get("VITRINE_CORPUS") or os.path.join(root, "..", "shared", "corpus")
    if not vitrine:
        print("usage: run_corpus.py VITRINE (or set $VITRINE)")
        return 2
    ref_path = os.path.join(corpus, "REFERENCE.json")
    if not os.path.exists(ref_path):
        print(f"SKIP: no corpus at {corpus} (REFERENCE.json missing); set VITRINE_CORPUS")
        return SKIP
    validator = os.path.join(root, "tests", "tools", "validate-gltf.mjs")
    if not os.path.isdir(os.path.join(root, "node_modules", "gltf-validator")):
        print("FAIL: the glTF validator is not installed; run `npm ci` in", root)
        return 1

    files = json.load(open(ref_path))["files"]
    passed = failed = 0
    outputs = {}
    with tempfile.TemporaryDirectory(prefix="vitrine-corpus-") as tmp:
        for i, (name, ref) in enumerate(sorted(files.items())):
            out = os.path.join(tmp, f"{i:03d}")
            cmd = [vitrine, "convert", os.path.join(corpus, name), "-o", out, "--json"]
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            problems = []
            if "AddressSanitizer" in p.stderr or "runtime error" in p.stderr:
                problems.append("sanitizer: " + p.stderr.strip()[:2000])
            if name in EXPECTED_ERRORS:
                want = EXPECTED_ERRORS[name]
                if p.returncode != 1 or want not in p.stderr:
                    problems.append(f"expected error '{want}', got rc={p.returncode} "
                                    f"stderr={p.stderr.strip()!r}")
            elif p.returncode != 0:
                problems.append(f"conversion failed (rc={p.returncode}): {p.stderr.strip()}")
            else:
                got = json.loads(p.stdout)
                counts = got["counts"]
                ours = {
                    "positions": counts["obj_positions"],
                    "texcoords": counts["obj_texcoords"],
                    "normals": counts["obj_normals"],
                    "triangles": counts["triangles"],
                    "lines": counts["lines"],
                    "points": counts["points"],
                    "bbox_min": got["bbox"]["min"],
                    "bbox_max": got["bbox"]["max"],
                }
                pinned = PINNED.get(name, {})
                for field, value in ours.items():
                    if field in pinned:
                        if value != pinned[field]:
                            problems.append(f"{field}: {value}, pinned {pinned[field]}")
                        continue
                    want = reference_value(ref, field)
                    if want is None:
                        continue
                    same = close(value, want) if field.startswith("bbox") else value == want
                    if not same:
                        problems.append(f"{field}: ours {value}, tinyobjloader and fast_obj "
                                        f"{want}")
                outputs[name] = os.path.join(out, "model.gltf")
                # The same model as one .glb, textures embedded.
                glb = out + "-glb"
                q = subprocess.run([vitrine, "convert", os.path.join(corpus, name), "-o", glb,
                                    "--glb", "-q"], capture_output=True, text=True, timeout=120)
                if q.returncode != 0:
                    problems.append(f"--glb failed (rc={q.returncode}): {q.stderr.strip()}")
                else:
                    outputs[name + " (glb)"] = os.path.join(glb, "model.glb")
            if problems:
                failed += 1
                print(f"FAIL {name}: " + "; ".join(problems))
            else:
                passed += 1
                print(f"ok   {name}")

        # One validator process for all outputs (node starts slowly).
        if outputs:
            names = list(outputs)
            p = subprocess.run(["node", validator, "--json", *outputs.values()],
                               capture_output=True, text=True, timeout=600)
            try:
                reports = json.loads(p.stdout)
                if isinstance(reports, dict):
                    reports = [reports]
            except ValueError:
                reports = []
            for i, name in enumerate(names):
                r = reports[i] if i < len(reports) else None
                if r is None:
                    failed += 1
                    print(f"FAIL validate {name}: no report ({p.stderr.strip()[:500]})")
                    continue
                issues = r.get("issues", {})
                errors = [m for m in issues.get("messages", []) if m.get("severity") == 0]
                if issues.get("numErrors", 1):
                    failed += 1
                    print(f"FAIL validate {name}: {issues.get('numErrors')} errors: "
                          + "; ".join(f"{m['code']} at {m.get('pointer')}" for m in errors[:5]))
                else:
                    passed += 1
                    print(f"ok   validate {name} ({issues.get('numWarnings')} warnings)")

    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
