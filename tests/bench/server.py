#!/usr/bin/env python3
"""vitrined benchmarks (not tests: they never fail on slow numbers).

1. Static serving with wrk: requests/s and MB/s for a ~1 KB manifest and ~1 MB and ~10 MB
   buffers, from vitrined (release build, request log on, written to a file) and from nginx
   serving the same files from the same disk, in the same run; prints both and the ratio.
   Target: vitrined at 90 % of nginx or better on every size. Also prints each one's 99th
   percentile latency (wrk --latency) and any wrk timeouts (over 2 s).
2. Upload-to-201 latency for a 100k-triangle OBJ and the ~170 MB benchmark OBJ
   (tests/bench/gen_obj.py --size full), against `vitrine convert` alone on the same file:
   the difference is the server's overhead (receiving, staging, spawning the worker, gzip
   copies, .glb, fsync, publishing).

Usage: tests/bench/server.py [--build DIR] [--duration S] [--connections N] [--threads N]
                             [--skip-upload] [--skip-big]
Needs: wrk and nginx (deploy/install-deps.sh --bench), a build with vitrined (default: build-rel,
else build)."""
import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "lib"))  # run by hand, not by meson
from vitrine_test import vtd  # noqa: E402



def grid_obj(n):
    """An n x n vertex grid of quads (2(n-1)^2 triangles), normals computed by the converter."""
    lines = [f"v {x * 0.01:.3f} {((x * 7 + y * 3) % 11) * 0.001:.4f} {y * 0.01:.3f}"
             for y in range(n) for x in range(n)]
    lines += [f"f {y * n + x + 1} {y * n + x + 2} {(y + 1) * n + x + 2} {(y + 1) * n + x + 1}"
              for y in range(n - 1) for x in range(n - 1)]
    return ("\n".join(lines) + "\n").encode()


def upload(d, data, name):
    st, h, body = d.request("POST", f"/api/models?filename={name}", data,
                            {"Content-Type": "model/obj"}, timeout=600)
    if st != 201:
        sys.exit(f"upload of {name} failed: {st} {body[:300]}")
    return vtd.json_body(body)["id"]


def wrk(url, args):
    r = subprocess.run(["wrk", "--latency", f"-t{args.threads}", f"-c{args.connections}",
                        f"-d{args.duration}s", url], capture_output=True, text=True)
    out = r.stdout
    rps = re.search(r"Requests/sec:\s+([\d.]+)", out)
    tps = re.search(r"Transfer/sec:\s+([\d.]+)(\w+)", out)
    bad = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    errs = re.search(r"Socket errors:(.*)", out)
    p99 = re.search(r"^\s*99%\s+([\d.]+)(us|ms|s)\s*$", out, re.M)
    if not rps or not tps:
        return None, None, out + r.stderr, None
    unit = {"B": 1e-6, "KB": 1024 / 1e6, "MB": 1024 ** 2 / 1e6, "GB": 1024 ** 3 / 1e6}
    mbs = float(tps.group(1)) * unit.get(tps.group(2), 1)
    note = ""
    if bad:
        note += f" non-2xx={bad.group(1)}"
    if errs:
        note += f" socket errors:{errs.group(1).strip()}"
    ms = float(p99.group(1)) * {"us": 1e-3, "ms": 1, "s": 1e3}[p99.group(2)] if p99 else None
    return float(rps.group(1)), mbs, note, ms


def nginx_conf(tmp, root, port):
    temp = os.path.join(tmp, "nginx-temp")
    os.makedirs(temp, exist_ok=True)
    user = "user root;\n" if os.getuid() == 0 else ""
    conf = os.path.join(tmp, "nginx.conf")
    open(conf, "w").write(f"""{user}worker_processes auto;
daemon off;
pid {tmp}/nginx.pid;
error_log {tmp}/nginx-error.log;
events {{ worker_connections 4096; }}
http {{
    access_log {tmp}/nginx-access.log;
    sendfile on;
    tcp_nopush on;
    keepalive_requests 1000000;
    client_body_temp_path {temp}/body;
    proxy_temp_path {temp}/proxy;
    fastcgi_temp_path {temp}/fastcgi;
    uwsgi_temp_path {temp}/uwsgi;
    scgi_temp_path {temp}/scgi;
    types {{ model/gltf+json gltf; application/octet-stream bin; }}
    server {{
        listen 127.0.0.1:{port};
        root {root};
        location / {{ add_header Cache-Control "public, max-age=31536000, immutable"; }}
    }}
}}
""")
    return conf


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=None)
    ap.add_argument("--duration", type=int, default=10)
    ap.add_argument("--connections", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--skip-upload", action="store_true")
    ap.add_argument("--skip-big", action="store_true", help="no 170 MB upload")
    args = ap.parse_args()
    build = args.build or next((os.path.join(ROOT, b) for b in ("build-rel", "build")
                                if os.path.exists(os.path.join(ROOT, b, "server", "vitrined"))),
                               None)
    if not build:
        sys.exit("no build with server/vitrined (meson setup build-rel -Dbuildtype=release)")
    vtd.VITRINED = os.path.join(build, "server", "vitrined")
    vitrine = os.path.join(build, "converter", "tools", "vitrine")
    for tool in ("wrk", "nginx"):
        if not shutil.which(tool) and not os.path.exists(f"/usr/sbin/{tool}"):
            sys.exit(f"{tool} is missing: deploy/install-deps.sh --bench")
    nginx = shutil.which("nginx") or "/usr/sbin/nginx"
    print(f"vitrined: {vtd.VITRINED}\nmachine: {os.cpu_count()} CPUs; wrk -t{args.threads} "
          f"-c{args.connections} -d{args.duration}s; all on this machine", flush=True)

    with tempfile.TemporaryDirectory(prefix="vt-bench-") as tmp:
        os.chmod(tmp, 0o755)
        data = os.path.join(tmp, "data")
        log = open(os.path.join(tmp, "vitrined.log"), "w")
        d = vtd.Daemon(data=data, args=["--workers", "2"])
        d.start()
        small = upload(d, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "tri.obj")
        mid = upload(d, grid_obj(170), "grid-1mb.obj")
        mid4 = upload(d, grid_obj(285), "grid-4mb.obj")
        big = upload(d, grid_obj(450), "grid-10mb.obj")
        files = [("manifest", small, "model.gltf"), ("buffer ~1 MB", mid, "model.bin"),
                 ("buffer ~4 MB", mid4, "model.bin"), ("buffer ~10 MB", big, "model.bin")]
        # Serve with the request log on, to a file (the daemon's stderr).
        d.stop()
        d.proc = subprocess.Popen([vtd.VITRINED, "--listen", "127.0.0.1:0", "--data", data],
                                  stdout=subprocess.PIPE, stderr=log, text=True)
        line = d.proc.stdout.readline()
        vport = int(line.rsplit(":", 1)[1].strip().rstrip("/"))
        nport = vtd.free_port()
        conf = nginx_conf(tmp, os.path.join(data, "models"), nport)
        ng = subprocess.Popen([nginx, "-c", conf], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE)
        time.sleep(0.5)
        rows = []
        try:
            for label, mid_, name in files:
                size = os.path.getsize(os.path.join(data, "models", mid_, name))
                path = f"/{mid_}/{name}"
                v = wrk(f"http://127.0.0.1:{vport}/api/models{path}", args)
                n = wrk(f"http://127.0.0.1:{nport}{path}", args)
                rows.append((f"{label} ({size / 1024:.1f} KiB)" if size < 1 << 20 else
                             f"{label} ({size / 2 ** 20:.1f} MiB)", v, n))
                print(f"  {label}: vitrined {v[0]} req/s{v[2] or ''}, nginx {n[0]} req/s"
                      f"{n[2] or ''}", flush=True)
        finally:
            ng.terminate()
            ng.wait()
            d.proc.terminate()
            d.proc.wait()
            log.close()
        lines = sum(1 for l in open(os.path.join(tmp, "vitrined.log")) if l.startswith("req="))
        print(f"\n## Static files (wrk, {args.connections} connections, {args.duration} s; "
              f"vitrined logged {lines} request lines)\n")
        print("| file | vitrined req/s | vitrined MB/s | p99 | nginx req/s | nginx MB/s | p99 | "
              "vitrined / nginx |")
        print("|---|---|---|---|---|---|---|---|")

        def ms(x):
            return f"{x:,.1f} ms" if x is not None else "?"
        for label, v, n in rows:
            if v[0] is None or n[0] is None:
                print(f"| {label} | failed | | | | | | |")
                continue
            print(f"| {label} | {v[0]:,.0f} | {v[1]:,.1f} | {ms(v[3])} | {n[0]:,.0f} | "
                  f"{n[1]:,.1f} | {ms(n[3])} | {v[0] / n[0]:.2f} |")

        if args.skip_upload:
            return 0
        print("\n## Upload to 201 versus `vitrine convert` alone (median of runs)\n")
        inputs = [("100k triangles", os.path.join(tmp, "grid-100k.obj"), 3)]
        open(inputs[0][1], "wb").write(grid_obj(225))
        if not args.skip_big:
            cache = os.environ.get("VITRINE_BENCH_CACHE", "/tmp/vitrine-bench")
            subprocess.run([sys.executable, os.path.join(ROOT, "tests", "bench", "gen_obj.py"),
                            "--size", "full", "--cache", cache, "--quiet"], check=True)
            inputs.append(("~170 MB benchmark OBJ", os.path.join(cache, "torus-full.obj"), 1))
        d = vtd.Daemon(data=os.path.join(tmp, "data2"), args=["--quiet"])
        d.start()
        print("| input | OBJ size | vitrine convert | upload to 201 (raw body) | overhead |")
        print("|---|---|---|---|---|")
        try:
            for label, path, runs in inputs:
                body = open(path, "rb").read()
                conv, up = [], []
                for _ in range(runs):
                    with tempfile.TemporaryDirectory(prefix="vt-conv-") as out:
                        t0 = time.perf_counter()
                        subprocess.run([vitrine, "convert", path, "-o", out, "-q"], check=True)
                        conv.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    upload(d, body, os.path.basename(path))
                    up.append(time.perf_counter() - t0)
                c, u = statistics.median(conv), statistics.median(up)
                print(f"| {label} | {len(body) / 1e6:.1f} MB | {c:.2f} s | {u:.2f} s | "
                      f"+{u - c:.2f} s ({u / c:.2f}x) |", flush=True)
        finally:
            d.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
