#!/usr/bin/env python3
"""Heavy and hostile load on the real vitrined (issue 14, "go further").

Part 1, the event thread's budget: while every heavy route runs at once and over and over (a
scene of 100,000 instances stored and composed, a big primitive never built before, a list page
of 3,000 models, a thumbnail not yet rendered, an upload), `GET /` is answered in under 100 ms
each time. The bound is functional, with a wide margin: these routes took seconds to minutes on
the polling thread before their work moved to the pool.

Part 2, ceilings under abuse: 8 addresses x 60 connections send the worst anonymous requests
found (unread big primitives, scene bodies of 16 MiB trickled, uploads of max-upload trickled,
thumbnails of many views of a scene, scene documents read and not taken, half-sent headers);
the daemon's RSS, open descriptors and the store's disk use stay under the ceilings docs/api.md
gives for these settings, and a normal client is served throughout."""
import json
import os
import random
import re
import socket
import subprocess
import sys
import threading
import time
import uuid

from vitrine_test import vtd
from vitrine_test.vtd import Checks, Daemon, json_body, sample_files, upload_multipart, vm_rss

checks = Checks()
check = checks.check
HAS_THUMBS = os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1"
B32 = "abcdefghijklmnopqrstuvwxyz234567"


def new_id():
    return "".join(random.choice(B32) for _ in range(26))


def fds(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def du(path):
    total = 0
    for dirpath, _, files in os.walk(path):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_blocks * 512
            except FileNotFoundError:
                pass
    return total


def copy_models(data, mid, n):
    """n copies of a published model under new ids, as a restored backup would hold them."""
    src = os.path.join(data, "models", mid)
    meta = json.load(open(os.path.join(src, "meta.json")))
    for i in range(n):
        nid = new_id()
        dst = os.path.join(data, "models", nid)
        os.mkdir(dst)
        for f in os.listdir(src):
            if f in ("meta.json", "thumbs", "original"):
                continue
            os.link(os.path.join(src, f), os.path.join(dst, f))
        m = dict(meta, id=nid, name=f"copy {i}", created=f"2026-01-01T00:00:{i % 60:02d}.{i:03d}Z")
        with open(os.path.join(dst, "meta.json"), "w") as out:
            json.dump(m, out)


# GET / every 50 ms on a fresh connection until the given time: [[seconds, status], ...].
PROBE = r"""
import http.client, json, sys, time
port, stop = int(sys.argv[1]), float(sys.argv[2])
out = []
time.sleep(1)
while time.time() < stop:
    t0 = time.perf_counter()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    c.request("GET", "/")
    r = c.getresponse()
    r.read()
    c.close()
    out.append([time.perf_counter() - t0, r.status])
    time.sleep(0.05)
print(json.dumps(out))
"""


def part_latency():
    tmp = Daemon()  # the first daemon publishes the model that the copies are made of
    tmp.start()
    st, _, body = upload_multipart(tmp, sample_files())
    mid = (json_body(body) or {}).get("id")
    tmp.stop()
    check("the sample uploads", st == 201, body[:200])
    copy_models(tmp.data, mid, 3000)
    d = Daemon(data=tmp.data, args=[os.environ.get("ABUSE_LOG", "--quiet"), "--page-size", "5000", "--workers", "1",
                                    "--queue", "4"])
    d._tmp = tmp._tmp
    d.start()
    try:
        st, _, body = d.request("GET", "/api/models?limit=5000")
        check("3,001 models listed", st == 200 and (json_body(body) or {}).get("total") == 3001,
              body[:200])
        scene = json.dumps({"name": "100k", "instances": [
            {"model": mid, "translation": [i % 317, (i // 317) % 317, i // 100489]}
            for i in range(100000)]}).encode()
        st, _, body = d.request("POST", "/api/scenes", scene,
                                {"Content-Type": "application/json"}, timeout=600)
        sid = (json_body(body) or {}).get("id")
        check("a scene of 100,000 instances (6 MB) is stored", st == 201 and sid, body[:300])

        stop = time.time() + float(os.environ.get("VITRINE_ABUSE_SECONDS", "20"))
        done = {}
        lock = threading.Lock()

        def count(name, st):
            with lock:
                done.setdefault(name, {}).setdefault(st, 0)
                done[name][st] += 1

        def loop(name, fn):
            os.nice(10)  # this thread only (Linux keeps a nice value per thread)
            while time.time() < stop:
                try:
                    count(name, fn())
                except OSError as e:
                    count(name, type(e).__name__)

        heavy = {
            "scene PUT + compose": lambda: d.request("PUT", f"/api/scenes/{sid}", scene,
                                                     {"Content-Type": "application/json"},
                                                     timeout=600)[0],
            "scene.gltf": lambda: d.request("GET", f"/api/scenes/{sid}/scene.gltf",
                                            timeout=600)[0],
            "big primitive": lambda: d.request(
                "GET", f"/api/primitives/sphere.bin?segments=700&r={random.random()}",
                timeout=600)[0],
            "list of 3,001": lambda: d.request("GET", "/api/models?limit=5000", timeout=600)[0],
            "upload": lambda: upload_multipart(d, sample_files())[0],
        }
        if HAS_THUMBS:
            heavy["thumbnail miss"] = lambda: d.request(
                "GET", f"/api/models/{mid}/thumbnail.png?w=256&yaw={random.uniform(-180, 180):.2f}",
                timeout=600)[0]
        # The probe runs in a process of its own, started first: this one's threads share one
        # interpreter lock, whose waits would count as the server's, and they run at a lower
        # priority than the probe and the daemon, as a load from elsewhere would not compete
        # for this machine's two cores.
        probe = subprocess.Popen([sys.executable, "-c", PROBE, str(d.port), str(stop)],
                                 stdout=subprocess.PIPE, text=True)
        threads = [threading.Thread(target=loop, args=kv) for kv in heavy.items()]
        for t in threads:
            t.start()
        out, _ = probe.communicate(timeout=stop - time.time() + 120)
        lat = [tuple(x) for x in json.loads(out or "[]")]
        for t in threads:
            t.join()
        worst = max(x for x, _ in lat)
        lat_sorted = sorted(x for x, _ in lat)
        print(f"# GET / under load: {len(lat)} requests, median "
              f"{lat_sorted[len(lat) // 2] * 1000:.1f} ms, worst {worst * 1000:.1f} ms", flush=True)
        print(f"# heavy routes' answers: {done}", flush=True)
        check("GET / answered 200 every time", all(st == 200 for _, st in lat), lat[:5])
        # What is measured from outside includes the probe's own scheduling on a machine whose
        # two cores other work may hold (a sanitizer build, a fuzzer, the other suites): the
        # bound holds for all but a few probes, and none may come near a second, which a
        # compose on the polling thread (seconds) or any heavy route there would pass for
        # every probe it overlaps. The polling threads' own work is measured inside: no
        # handler call may use 50 ms of CPU (the daemon logs every call over 20 ms of wall time
        # with the CPU it used).
        slow = [x for x in lat_sorted if x >= 0.1]
        check(f"GET / under 100 ms while the heavy routes run: {len(lat) - len(slow)} of "
              f"{len(lat)} (at most 2 % over), worst {worst * 1000:.1f} ms (under 1 s)",
              len(slow) <= len(lat) * 0.02 and worst < 1.0, lat_sorted[-5:])
        calls = [float(m.group(1)) for m in re.finditer(r"took [0-9.]+ ms on the polling thread "
                                                          r"\(([0-9.]+) ms of CPU", d.log())]
        check(f"no handler call used 50 ms of CPU on a polling thread ({len(calls)} over 20 ms "
              f"of wall time; most CPU {max(calls, default=0):.1f} ms)",
              all(c < 50 for c in calls), calls[:10])
        for name in heavy:
            ok = sum(n for st, n in done.get(name, {}).items() if st in (200, 201))
            check(f"'{name}' was served meanwhile ({ok} times)", ok > 0, done.get(name))
        check("the daemon is alive", d.proc.poll() is None)
    finally:
        if os.environ.get("ABUSE_LOG"):
            open("/tmp/abuse.log", "w").write(d.log())
        d.cleanup()


class Abuser(threading.Thread):
    """One connection at a time from `source`, doing `kind` until stop."""

    def __init__(self, port, source, kind, stop, ctx):
        super().__init__(daemon=True)
        self.port, self.source, self.kind, self.stop, self.ctx = port, source, kind, stop, ctx
        self.sent = 0

    def connect(self):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        s.bind((self.source, 0))
        s.settimeout(5)
        s.connect(("127.0.0.1", self.port))
        return s

    def run(self):
        while time.time() < self.stop:
            try:
                s = self.connect()
                getattr(self, self.kind)(s)
            except OSError:
                time.sleep(0.2)
            finally:
                try:
                    s.close()
                except Exception:
                    pass

    def hold(self, s, seconds=30):
        """Keep the connection without reading, until the server closes it or time is up."""
        end = min(self.stop, time.time() + seconds)
        s.settimeout(0.5)
        while time.time() < end:
            try:
                s.send(b"")
                time.sleep(0.5)
            except OSError:
                return

    def unread_primitive(self, s):
        r = random.random()
        s.sendall(f"GET /api/primitives/sphere.bin?segments=700&r={r} HTTP/1.1\r\n"
                  f"Host: 127.0.0.1\r\n\r\n".encode())
        self.hold(s)

    def unread_scene(self, s):
        s.sendall(f"GET /api/scenes/{self.ctx['sid']} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
        self.hold(s)

    def trickled_scene(self, s):
        s.sendall(b"POST /api/scenes HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json"
                  b"\r\nContent-Length: 16000000\r\n\r\n")
        s.settimeout(5)
        chunk = b" " * 65536
        try:
            while time.time() < self.stop:
                s.sendall(chunk)  # fast at first (memory), then as slowly as the server allows
                time.sleep(0.5)
        except OSError:
            pass

    def trickled_upload(self, s):
        s.sendall(b"POST /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/obj\r\n"
                  b"Content-Length: 60000000\r\n\r\n")
        line = b"v 1 2 3\n" * 8192
        try:
            while time.time() < self.stop:
                s.sendall(line)
                time.sleep(0.3)
        except OSError:
            pass

    def thumbs(self, s):
        yaw = random.uniform(-180, 180)
        s.sendall(f"GET /api/scenes/{self.ctx['sid']}/thumbnail.png?w=512&yaw={yaw:.2f} HTTP/1.1\r\n"
                  f"Host: 127.0.0.1\r\nConnection: close\r\n\r\n".encode())
        s.settimeout(60)
        while s.recv(65536):
            pass

    def half_headers(self, s):
        s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
        self.hold(s)


def part_ceilings():
    mem_budget = 64 << 20
    body_budget = 64 << 20
    args = ["--quiet", "--response-memory", "64M", "--body-memory", "64M", "--max-upload", "64M",
            "--max-inflated", "64M", "--workers", "1", "--queue", "2", "--thumbnail-cache", "2M",
            "--min-rate", "4K", "--min-rate-seconds", "3", "--header-timeout", "5",
            "--disk-reserve", "0", "--max-per-ip", "64", "--max-connections", "512"]
    env = {"ASAN_OPTIONS": os.environ.get("ASAN_OPTIONS", "") + ":quarantine_size_mb=16"}
    with Daemon(args=args, env=env) as d:
        st, _, body = upload_multipart(d, sample_files())
        mid = (json_body(body) or {}).get("id")
        doc = json.dumps({"name": "big", "instances": [
            {"model": mid, "translation": [i, 0, 0], "info": {"pad": "x" * 100}}
            for i in range(60000)]}).encode()
        st, _, body = d.request("POST", "/api/scenes", doc, {"Content-Type": "application/json"},
                                timeout=600)
        sid = (json_body(body) or {}).get("id")
        check("setup: a model and a 9 MB scene", st == 201 and sid, body[:200])
        time.sleep(1)
        base_rss, base_fds, base_disk = vm_rss(d.proc.pid), fds(d.proc.pid), du(d.data)
        kinds = ["unread_primitive", "unread_scene", "trickled_scene", "trickled_upload",
                 "half_headers"] + (["thumbs"] if HAS_THUMBS else [])
        seconds = float(os.environ.get("VITRINE_ABUSE_SECONDS", "20"))
        stop = time.time() + seconds
        ctx = {"sid": sid}
        abusers = []
        for a in range(8):
            for i in range(60):
                abusers.append(Abuser(d.port, f"127.0.0.{2 + a}", kinds[(a * 60 + i) % len(kinds)],
                                      stop, ctx))
        for t in abusers:
            t.start()
        peak_rss = peak_fds = peak_disk = 0
        normal = []
        while time.time() < stop:
            peak_rss = max(peak_rss, vm_rss(d.proc.pid))
            peak_fds = max(peak_fds, fds(d.proc.pid))
            peak_disk = max(peak_disk, du(d.data))
            t0 = time.time()
            try:
                st, _, _ = d.request("GET", f"/api/models/{mid}/model.gltf", timeout=30)
            except OSError as e:
                st = str(e)
            normal.append((st, time.time() - t0))
            time.sleep(0.5)
        for t in abusers:
            t.join(timeout=60)
        rss_ceiling = mem_budget + body_budget + (160 << 20)
        fd_ceiling = 512 + 64
        disk_ceiling = (3 * (64 << 20) * 2) + (2 << 20) + (32 << 20)
        print(f"# baseline RSS {base_rss >> 20} MiB, fds {base_fds}, disk {base_disk >> 20} MiB; "
              f"peaks {peak_rss >> 20} MiB, {peak_fds} fds, {peak_disk >> 20} MiB", flush=True)
        check(f"RSS grew at most response-memory + body-memory + 160 MiB "
              f"({(peak_rss - base_rss) >> 20} MiB of {rss_ceiling >> 20})",
              peak_rss - base_rss < rss_ceiling, (base_rss, peak_rss))
        check(f"descriptors at most max-connections + 64 ({peak_fds})", peak_fds < fd_ceiling,
              peak_fds)
        check(f"disk grew at most (workers + queue) x (max-upload + max-inflated) + thumbnail-cache "
              f"+ 32 MiB ({(peak_disk - base_disk) >> 20} MiB of {disk_ceiling >> 20})",
              peak_disk - base_disk < disk_ceiling, (base_disk, peak_disk))
        ok = [t for st, t in normal if st == 200]
        check(f"a normal client was served throughout ({len(ok)} of {len(normal)}, worst "
              f"{max(t for _, t in normal):.2f} s)", len(ok) == len(normal) and
              max(t for _, t in normal) < 5, normal[:10])
        time.sleep(2)
        st, _, _ = d.request("GET", "/api/models")
        check("afterwards the daemon serves as before", st == 200 and d.proc.poll() is None)
        thumbs = os.path.join(d.data, "scenes", sid + ".d", "thumbs")
        if HAS_THUMBS and os.path.isdir(thumbs):
            size = sum(os.path.getsize(os.path.join(thumbs, f)) for f in os.listdir(thumbs))
            check(f"the scene's thumbnails kept within thumbnail-cache (+ one): {size} bytes",
                  size <= (2 << 20) + 2 * 1024 * 1024, size)


def main():
    part_latency()
    part_ceilings()
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
