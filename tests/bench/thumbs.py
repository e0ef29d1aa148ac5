#!/usr/bin/env python3
"""Thumbnail benchmark (not a test: it never fails on slow numbers).

Side by side in one run, for a 100k-triangle and a 2M-triangle torus (tests/bench/gen_obj.py
--size 100k / full, with normals), 512x512:

1. Latency of one uncached thumbnail from vitrined on a warm renderer (its process, context and
   shaders are up), over HTTP, in two cases:
     - model cold: the first request after vitrined starts (the renderer loads the model),
     - model loaded: a new view of a model the renderer has drawn before (after an upload the
       default thumbnail has loaded it);
   against Debian's `f3d --output` rendering the same OBJ at the same size, run on a persistent
   Xvfb display (f3d 1.3.1 has no offscreen mode); Xvfb's start is not counted.
   Targets: 10x faster than f3d for the 100k model and 3x for the 2M one, warm renderer.
2. Throughput: thumbnails per second with 8 concurrent clients asking for distinct uncached
   views of the 100k model; and requests per second for a cached thumbnail (wrk), beside
   vitrined serving a static file of the viewer of similar size (the same code path as any
   file: "close to static file serving").

Usage: tests/bench/thumbs.py [--build DIR] [--runs N] [--skip-2m] [--renderers N]
Needs: f3d, xvfb (Xvfb), wrk (deploy/install-deps.sh --bench); a build with thumbnails
(default: build-rel, else build)."""
import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "lib"))  # run by hand, not by meson
from vitrine_test import vtd  # noqa: E402


def log(msg):
    print(msg, flush=True)


def gen(size):
    out = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "bench", "gen_obj.py"),
                          "--size", size, "--quiet"], capture_output=True, text=True, check=True)
    return out.stdout.split()[0]  # the variant with normals


def start_xvfb():
    for n in range(90, 140):
        if os.path.exists(f"/tmp/.X11-unix/X{n}") or os.path.exists(f"/tmp/.X{n}-lock"):
            continue
        p = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(100):
            if os.path.exists(f"/tmp/.X11-unix/X{n}"):
                return p, f":{n}"
            if p.poll() is not None:
                break
            time.sleep(0.05)
        p.kill()
    sys.exit("cannot start Xvfb")


def f3d_ms(obj, display, out):
    env = dict(os.environ, DISPLAY=display)
    t0 = time.monotonic()
    r = subprocess.run(["f3d", "--output", out, "--resolution", "512,512", obj], env=env,
                       capture_output=True, text=True)
    ms = (time.monotonic() - t0) * 1e3
    if r.returncode or not os.path.exists(out):
        sys.exit(f"f3d failed: {r.returncode} {r.stderr[-500:]}")
    return ms


def upload(d, path):
    with open(path, "rb") as f:
        data = f.read()
    st, h, body = d.request("POST", "/api/models?filename=" + os.path.basename(path), data,
                            {"Content-Type": "model/obj"}, timeout=900)
    if st != 201:
        sys.exit(f"upload failed: {st} {body[:300]}")
    return vtd.json_body(body)["id"]


def thumb_ms(d, mid, query):
    t0 = time.monotonic()
    st, h, body = d.request("GET", f"/api/models/{mid}/thumbnail.png?{query}", timeout=600)
    ms = (time.monotonic() - t0) * 1e3
    if st != 200:
        sys.exit(f"thumbnail failed: {st} {body[:300]}")
    return ms, len(body)


def breakdown(d, mid, query):
    """The renderer's own account of a request, from the request log."""
    time.sleep(0.3)  # the log is read by a thread
    for line in reversed(d.log_lines):
        if mid in line and query in line and "thumb=rendered" in line:
            m = re.search(r"job_ms=([\d.]+) load_ms=([\d.]+) draw_ms=([\d.]+) png_ms=([\d.]+)", line)
            if m:
                return "job %s ms = load %s + draw/read %s + png %s" % m.groups()
    return ""


def wait_defaults(d, ids):
    for mid in ids:
        p = os.path.join(d.data, "models", mid, "thumbs")
        vtd.wait_until(lambda: os.path.isdir(p) and any(f.endswith(".png") for f in os.listdir(p)),
                       timeout=600, step=0.1)


def wrk_rps(url, seconds=5, conns=8):
    r = subprocess.run(["wrk", "-t2", f"-c{conns}", f"-d{seconds}s", url],
                       capture_output=True, text=True)
    m = re.search(r"Requests/sec:\s+([\d.]+)", r.stdout)
    bad = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", r.stdout)
    return (float(m.group(1)) if m else None), (bad.group(1) if bad else "0")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=None)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--skip-2m", action="store_true")
    ap.add_argument("--renderers", type=int, default=1)
    args = ap.parse_args()
    build = args.build or next((os.path.join(ROOT, b) for b in ("build-rel", "build")
                                if os.path.exists(os.path.join(ROOT, b, "server", "vitrined"))), None)
    if not build or not os.path.exists(os.path.join(build, "server", "vitrined-render")):
        sys.exit("no build with vitrined-render (meson setup build-rel -Dbuildtype=release)")
    for tool in ("f3d", "Xvfb", "wrk"):
        if not shutil.which(tool):
            sys.exit(f"{tool} is missing: deploy/install-deps.sh --bench")
    vtd.VITRINED = os.path.join(build, "server", "vitrined")
    models = [("100k", gen("100k"), 10)] + ([] if args.skip_2m else [("2M", gen("full"), 3)])
    log(f"build {build}; {os.cpu_count()} CPUs; f3d on Xvfb (persistent display); "
        f"{args.runs} runs each, medians")
    xvfb, display = start_xvfb()
    tmp = tempfile.mkdtemp(prefix="vitrine-thumbs-bench-")
    results = {}
    try:
        # f3d first, each file once to warm the page cache.
        f3d = {}
        for name, obj, _ in models:
            f3d_ms(obj, display, os.path.join(tmp, "f3d.png"))
            f3d[name] = statistics.median(f3d_ms(obj, display, os.path.join(tmp, f"f3d-{name}.png"))
                                          for _ in range(args.runs))
            log(f"f3d {name}: {f3d[name]:.0f} ms")
        data = os.path.join(tmp, "data")
        rargs = ["--thumbnail-renderers", str(args.renderers), "--thumbnail-timeout", "600",
                 "--convert-timeout", "3000", "--max-upload", "1G"]
        with vtd.Daemon(data=data, args=rargs) as d:
            ids = {name: upload(d, obj) for name, obj, _ in models}
            wait_defaults(d, ids.values())
            # Model loaded: new views of a model the renderer has drawn.
            for name, _, _ in models:
                times = []
                for k in range(args.runs):
                    q = f"yaw={100 + k}"
                    times.append(thumb_ms(d, ids[name], q)[0])
                results[(name, "loaded")] = statistics.median(times)
                log(f"vitrined {name}, model loaded: {results[(name, 'loaded')]:.0f} ms "
                    f"({breakdown(d, ids[name], f'yaw={100 + args.runs - 1}')})")
        # Model cold: the first request after each start (renderer up, model not loaded).
        cold = {name: [] for name, _, _ in models}
        for k in range(args.runs):
            with vtd.Daemon(data=data, args=rargs) as d:
                for name, _, _ in models:
                    q = f"yaw={200 + k}"
                    cold[name].append(thumb_ms(d, ids[name], q)[0])
                    if k == args.runs - 1:
                        log(f"vitrined {name}, model cold: {statistics.median(cold[name]):.0f} ms "
                            f"({breakdown(d, ids[name], q)})")
        for name in cold:
            results[(name, "cold")] = statistics.median(cold[name])

        # Throughput.
        with vtd.Daemon(data=data, args=rargs + ["--quiet"]) as d:
            mid = ids["100k"]
            thumb_ms(d, mid, "yaw=1")  # loads it
            n, clients, lock, done = 64, 8, threading.Lock(), []
            todo = list(range(n))

            def client():
                while True:
                    with lock:
                        if not todo:
                            return
                        k = todo.pop()
                    st, _, _ = d.request("GET", f"/api/models/{mid}/thumbnail.png?yaw={300 + k}.5",
                                         timeout=600)
                    with lock:
                        done.append(st)
            t0 = time.monotonic()
            threads = [threading.Thread(target=client) for _ in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            secs = time.monotonic() - t0
            ok = sum(1 for s in done if s == 200)
            rate = ok / secs
            log(f"throughput, {clients} clients, {n} distinct uncached views of the 100k model: "
                f"{rate:.1f} thumbnails/s ({ok}/{n} answered 200)")
            st, _, png = d.request("GET", f"/api/models/{mid}/thumbnail.png")
            cached, bad = wrk_rps(d.url(f"/api/models/{mid}/thumbnail.png"))
        # The same bytes as a static file of the viewer, from the same server build.
        web = os.path.join(tmp, "web")
        shutil.copytree(os.path.join(ROOT, "web"), web)
        with open(os.path.join(web, "same.png"), "wb") as f:
            f.write(png)
        with vtd.Daemon(data=data, args=rargs + ["--quiet", "--web", web]) as d:
            plain, bad2 = wrk_rps(d.url("/same.png"))
        log(f"cached thumbnail ({len(png) / 1024:.0f} KB), wrk 8 connections: {cached:.0f} req/s "
            f"(non-2xx {bad}); the same PNG as a static file: {plain:.0f} req/s (non-2xx {bad2}); "
            f"ratio {cached / plain:.2f}")
    finally:
        xvfb.kill()
        shutil.rmtree(tmp, ignore_errors=True)

    log("")
    log("| model | f3d --output (Xvfb) | vitrined, model cold | ratio | vitrined, model loaded | "
        "ratio | target |")
    log("|---|---|---|---|---|---|---|")
    for name, _, target in models:
        c, l = results[(name, "cold")], results[(name, "loaded")]
        log(f"| {name} | {f3d[name]:.0f} ms | {c:.0f} ms | {f3d[name] / c:.1f}x | {l:.0f} ms | "
            f"{f3d[name] / l:.1f}x | {target}x |")


if __name__ == "__main__":
    main()
