"""Golden images: `vitrine convert` then `vitrine thumbnail` (real EGL, the renderer vitrined
runs) for corpus models and our own transparency fixture, compared with the PNGs in golden/.

    run_golden.py            compare (corpus models are skipped, saying so, where there is none)
    run_golden.py --update   render and write golden/ anew (look at every image before committing)

By hand: PYTHONPATH=tests/lib python3 tests/thumbs/run_golden.py [--update] (vitrine from build/).

Tolerance: on one Mesa build the output is byte-identical run to run (PLATFORM.md), so any
difference here is a change in what we draw. Other llvmpipe builds and CPUs (vector width,
rasteriser rounding at 4x MSAA edges) move edge pixels a little: a mean absolute difference of
at most 1.5 (of 255) per channel and at most 1% of pixels off by more than 24 pass; a changed
light, material, camera or a missing texture or primitive moves far more (the test below says
how much each image differs, so the margin is visible)."""
import os
import subprocess
import sys
import tempfile

from vitrine_test import png
from vitrine_test.vtd import SOURCE_ROOT, VITRINE, Checks, corpus_dir

GOLDEN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden")
SIZE = "256x256"
MEAN_MAX, FAR_MAX, FAR_THRESHOLD = 1.5, 0.01, 24

# name, where (corpus or fixture), path, what it exercises
MODELS = [
    ("box-textured", "corpus", "obj2gltf/box-textured/box-textured.obj", "a texture (map_Kd)"),
    ("cornell-box", "corpus", "mcguire-cornellbox/CornellBox-Original.obj",
     "eight materials, one light-emitting (Ke)"),
    ("bunny", "corpus", "glmark2/bunny.obj", "70k triangles, normals computed (the file has none)"),
    ("testmixed", "corpus", "assimp/testmixed.obj", "triangles and lines in one file"),
    ("stellarium", "corpus", "stellarium/Testscene/Stellarium-Testscene_withGrid_Bump.obj", "textured materials, many objects"),
    ("glass", "fixture", "glass/glass.obj", "a see-through material (d 0.35) over opaque ones"),
]


def render(obj, out_png, tmp):
    gl = os.path.join(tmp, os.path.basename(out_png) + ".d")
    r = subprocess.run([VITRINE, "convert", obj, "-o", gl, "-q"], capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"convert {obj}: {r.stderr}")
    r = subprocess.run([VITRINE, "thumbnail", os.path.join(gl, "model.gltf"), "-o", out_png,
                        "--size", SIZE], capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"thumbnail {obj}: {r.stderr}")


def main():
    update = "--update" in sys.argv
    checks = Checks()
    corpus = corpus_dir()
    if not corpus:
        print("skip corpus models: ../shared/corpus is not on this machine (VITRINE_CORPUS unset)")
    ran = 0
    with tempfile.TemporaryDirectory(prefix="vitrine-golden-") as tmp:
        for name, where, rel, what in MODELS:
            base = corpus if where == "corpus" else os.path.join(SOURCE_ROOT, "tests", "fixtures")
            if not base:
                continue
            obj = os.path.join(base, rel)
            out = os.path.join(tmp, name + ".png")
            render(obj, out, tmp)
            golden = os.path.join(GOLDEN, name + ".png")
            data = open(out, "rb").read()
            if update:
                with open(golden, "wb") as f:
                    f.write(data)
                print(f"wrote {golden} ({len(data)} bytes): {what}")
                continue
            if not checks.check(f"{name}: a golden image exists", os.path.exists(golden), golden):
                continue
            got, want = png.decode(data), png.decode(open(golden, "rb").read())
            mean, far = png.compare(got, want, FAR_THRESHOLD)
            ran += 1
            checks.check(f"{name} ({what}): mean difference {mean:.3f} (<= {MEAN_MAX}), "
                         f"{far * 100:.2f}% of pixels off by more than {FAR_THRESHOLD} "
                         f"(<= {FAR_MAX * 100:.0f}%)",
                         mean <= MEAN_MAX and far <= FAR_MAX,
                         f"rendered image kept at {out}" if not update else "")
            if mean > MEAN_MAX or far > FAR_MAX:
                keep = os.path.join(os.environ.get("MESON_BUILD_ROOT", tmp), f"golden-{name}.png")
                with open(keep, "wb") as f:
                    f.write(data)
                print(f"     the differing render is at {keep}")
        if update:
            return 0
        # Each golden image is a picture of something, not a blank background.
        for name, *_ in MODELS:
            g = os.path.join(GOLDEN, name + ".png")
            if os.path.exists(g):
                img = png.decode(open(g, "rb").read())
                bg = img.pixel(0, 0)
                share = len(png.covered(img, bg)) / (img.width * img.height)
                checks.check(f"{name}: the golden image shows a model ({share * 100:.0f}% of it)",
                             share > 0.03, share)
    checks.check("at least one model was compared", ran > 0, ran)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
