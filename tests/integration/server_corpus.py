"""The corpus-uploads group (../shared/corpus): every OBJ uploaded three ways, the served
model.gltf/.bin byte-identical to what `vitrine convert` writes, and valid per the Khronos
validator. Run by run_server.py (`--group NAME`)."""
import json
import os
import shutil
import subprocess
import tempfile

from vitrine_test import vtd
from vitrine_test.server import check, jb, ROOT, convert, convert_path, get, upload_raw, upload_zip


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
