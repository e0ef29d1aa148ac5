#!/usr/bin/env python3
"""What an anonymous client must not be able to do to the real vitrined (issue 14): kill it with
one GET, stall its polling threads with heavy routes, hold memory with primitives it does not
read, reach it through another site's name (DNS rebinding) or change it from another site's page,
or hold connections by trickling a body or reading a response a byte at a time.

Each part starts its own daemon on port 0 with a temp data directory, and is a meson test of its
own (`--group NAME`; all of them with no argument)."""
import json
import os
import socket
import sys
import threading
import time

from vitrine_test import vtd
from vitrine_test.vtd import Checks, Daemon, json_body, sample_files, upload_multipart, vm_rss

checks = Checks()
check = checks.check
HAS_THUMBS = os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1"


def alive(d):
    st, _, _ = d.request("GET", "/api/models", timeout=30)
    return d.proc.poll() is None and st == 200


def raw(port, data, read_timeout=5.0):
    """Sends bytes as they are; returns what came back before the server closed or went quiet."""
    s = socket.create_connection(("127.0.0.1", port), timeout=read_timeout)
    s.sendall(data)
    out = b""
    try:
        while True:
            b = s.recv(65536)
            if not b:
                break
            out += b
    except socket.timeout:
        pass
    s.close()
    return out


def web_files():
    root = os.path.join(vtd.SOURCE_ROOT, "web")
    names = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            names.append(os.path.relpath(os.path.join(dirpath, f), root))
    return sorted(names)


def part_routes():
    """Finding 1: GET /viewer.html dereferenced NULL. Every file of web/ by its own name, every
    shader, and odd spellings of the page routes: each answered, the daemon alive after."""
    with Daemon(args=["--quiet"]) as d:
        st, _, body = upload_multipart(d, sample_files())
        mid = (json_body(body) or {}).get("id", "x" * 26)
        for name in web_files():
            st, h, _ = d.request("GET", "/" + name)
            check(f"GET /{name}: 200", st == 200, (st, h))
        for name in sorted(os.listdir(os.path.join(vtd.SOURCE_ROOT, "shaders"))):
            st, _, _ = d.request("GET", "/shaders/" + name)
            check(f"GET /shaders/{name}: answered", st in (200, 404), st)
        odd = ["/viewer.html", "/viewer.html/", "/view", "/view/", "/view//", f"/view/{mid}/",
               f"/view/{mid}/extra", f"/view/{mid}//x", "/view/scene", "/view/scene/",
               "/view/scene/" + "a" * 26, "/embed", "/embed/", f"/embed/{mid}/", "/embed//",
               "/view/" + "a" * 26, "/view/" + "A" * 26, "/view/" + "a" * 300, "/view/%2e%2e",
               "/view/../viewer.html", "/index.html/", "//", "///viewer.html", "/shaders/",
               "/shaders", "/shaders//mesh.vert", "/api", "/api/", "/api/models//",
               f"/api/models/{mid}//", f"/api/models/{mid}/textures/", "/api/scenes//",
               "/api/scenes/" + "a" * 26 + "/primitive/", "/api/scenes/" + "a" * 26 + "/primitive/-1.gltf",
               "/api/primitives/", "/api/primitives/.gltf", "/api/primitives/box.",
               "/api/primitives/box.gltf.bin"]
        for path in odd:
            st, _, body = d.request("GET", path)
            ok = st in (200, 301, 400, 404, 405) and (st < 400 or json_body(body) is not None)
            check(f"GET {path[:60]}: {st}, the daemon alive", ok and d.proc.poll() is None,
                  (st, body[:200]))
        st, h, _ = d.request("GET", f"/view/{mid}")
        check("/view/ID still preloads its model", mid in h.get("link", ""), h)
        st, h, _ = d.request("GET", "/viewer.html")
        check("/viewer.html: the page, no preload", st == 200 and "link" not in h, h)
        check("the daemon survived every route", alive(d), d.log()[-2000:])


def part_primitives():
    """Finding 3: a GET builds at most primitive-vertices; a repeat is answered from the cache;
    clients that do not read hold at most response-memory."""
    with Daemon(args=["--quiet", "--primitive-vertices", "100000"]) as d:
        st, _, body = d.request("GET", "/api/primitives/sphere.bin?segments=2800")
        doc = json_body(body) or {}
        check("sphere of 2800 segments (3.9M vertices): 422 naming the limit",
              st == 422 and doc.get("error") == "limit" and "100000" in doc.get("message", ""),
              (st, body[:300]))
        st, h1, b1 = d.request("GET", "/api/primitives/sphere.bin?segments=400")
        st2, h2, b2 = d.request("GET", "/api/primitives/sphere.bin?segments=400&r=0.5")
        check("a sphere under the cap builds; its canonical twin gives the same bytes and ETag",
              st == 200 and st2 == 200 and b1 == b2 and h1.get("etag") == h2.get("etag") and
              len(b1) > 100000, (st, st2, len(b1), h1.get("etag"), h2.get("etag")))
        st, h, g = d.request("GET", "/api/primitives/sphere.gltf?segments=400")
        doc = json_body(g) or {}
        check("its manifest names the canonical buffer",
              st == 200 and doc.get("buffers", [{}])[0].get("uri", "").startswith(
                  "sphere.bin?r=0.5&segments=400"), doc.get("buffers"))
        st, h, _ = d.request("GET", "/api/primitives/sphere.bin?segments=400",
                             headers={"If-None-Match": h1.get("etag", "")})
        check("If-None-Match: 304", st == 304, st)

    # Clients that ask for big primitives and never read: the answers held in memory stay within
    # response-memory (then 503 busy), and the daemon serves others meanwhile.
    # (Under ASan freed memory waits in a quarantine before it is reused: a small one here, so
    # that RSS shows what is held, not what was freed.)
    env = {"ASAN_OPTIONS": os.environ.get("ASAN_OPTIONS", "") + ":quarantine_size_mb=8"}
    with Daemon(args=["--quiet", "--response-memory", "16M", "--primitive-cache", "0",
                      "--primitive-vertices", "300000", "--min-rate", "0"], env=env) as d:
        base = vm_rss(d.proc.pid)
        socks = []
        for i in range(24):
            s = socket.create_connection(("127.0.0.1", d.port))
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            s.sendall(f"GET /api/primitives/sphere.bin?segments=700&r={1 + i} HTTP/1.1\r\n"
                      f"Host: 127.0.0.1\r\n\r\n".encode())
            socks.append(s)
        time.sleep(3)
        rss = vm_rss(d.proc.pid)
        st, _, body = d.request("GET", "/api/primitives/sphere.bin?segments=700&r=99", timeout=30)
        busy = st == 503 and (json_body(body) or {}).get("error") == "busy"
        st2, _, _ = d.request("GET", "/api/models", timeout=30)
        check("24 unread 11 MB primitives: the next is 503 busy (response-memory 16M), others "
              "are served", busy and st2 == 200, (st, body[:200], st2))
        check(f"... and the daemon's RSS grew by {(rss - base) / 2**20:.0f} MiB (< 100 MiB; "
              f"264 MiB if all were held)", rss - base < 100 * 2**20, (base, rss))
        for s in socks:
            s.close()
        check("the daemon lives on", alive(d))


def with_host(port, host):
    """GET /api/models with exactly this Host header: (status, body)."""
    data = raw(port, f"GET /api/models HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
               .encode())
    head, _, body = data.partition(b"\r\n\r\n")
    try:
        return int(head.split(b" ")[1]), body
    except (IndexError, ValueError):
        return 0, data


def part_host_and_origin():
    """Finding 7: without a token, Host must be an address, localhost or a server-name; writes
    that a page of another site sent are refused."""
    with Daemon(args=["--quiet", "--server-name", "models.example.com"]) as d:
        for host, want in [("127.0.0.1:%d" % d.port, 200), ("localhost:%d" % d.port, 200),
                           ("localhost", 200), ("[::1]:%d" % d.port, 200),
                           ("models.example.com", 200), ("MODELS.example.com:8443", 200),
                           ("evil.example", 421), ("evil.example:%d" % d.port, 421),
                           ("models.example.com.evil.example", 421), ("127.0.0.1.evil", 421),
                           ("", 421), ("[zz]", 421)]:
            st, body = with_host(d.port, host)
            check(f"Host '{host}': {want}", st == want and (want == 200 or (
                json_body(body) or {}).get("error") == "bad_host"), (st, body[:200]))
        scene = json.dumps({"instances": [{"primitive": {"type": "box"}}]}).encode()
        origin = "http://127.0.0.1:%d" % d.port
        for hdrs, want, what in [
                ({"Origin": "https://evil.example"}, 403, "an Origin of another site"),
                ({"Origin": "null"}, 403, "Origin: null"),
                ({"Sec-Fetch-Site": "cross-site"}, 403, "Sec-Fetch-Site: cross-site"),
                ({"Origin": origin, "Sec-Fetch-Site": "same-origin"}, 201, "the same origin"),
                ({"Origin": "https://models.example.com"}, 201, "a server-name origin"),
                ({}, 201, "no Origin (a tool)")]:
            h = {"Content-Type": "text/plain"}
            h.update(hdrs)
            st, _, body = d.request("POST", "/api/scenes", scene, h)
            check(f"a text/plain scene POST with {what}: {want}", st == want and (
                want != 403 or (json_body(body) or {}).get("error") == "cross_site"),
                (st, body[:200]))
        st, _, body = upload_multipart(d, sample_files(), headers={"Origin": "https://evil.example"})
        check("a form upload from another site: 403, nothing stored",
              st == 403 and vtd.list_ids(d) == [], (st, body[:200]))
        st, _, _ = d.request("GET", "/api/models", headers={"Origin": "https://evil.example"})
        check("reads from another site's page are not writes: 200", st == 200, st)
    with Daemon(args=["--quiet", "--token", "t0ken"]) as d:
        st, _ = with_host(d.port, "models.internal")
        check("with a token and no server-name, any Host is served", st == 200, st)


def part_slow_clients():
    """Finding 9: a body trickled or a response read slower than min-rate is cut off after
    min-rate-seconds; a client at a normal pace is not."""
    args = ["--min-rate", "2K", "--min-rate-seconds", "2", "--idle-timeout", "60",
            "--primitive-cache", "0"]
    with Daemon(args=args) as d:
        s = socket.create_connection(("127.0.0.1", d.port), timeout=30)
        s.sendall(b"POST /api/scenes HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                  b"Content-Type: application/json\r\nContent-Length: 100000\r\n\r\n")
        t0 = time.time()
        closed_at = None
        try:
            while time.time() - t0 < 20:
                s.sendall(b" ")
                time.sleep(0.2)
        except (BrokenPipeError, ConnectionResetError):
            closed_at = time.time() - t0
        s.close()
        # Without min-rate it would live to the idle timeout (60 s): closed while it trickles
        # (the 2 s window and the sweeper's 1 s tick, with room for a loaded machine).
        check(f"a body trickled at 5 bytes/s: closed while it trickles (after "
              f"{closed_at if closed_at is None else round(closed_at, 1)} s; window 2 s)",
              closed_at is not None and closed_at < 15, closed_at)

        # A slow reader: a 5 MB answer into a 4 KiB receive buffer, never read.
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        s.connect(("127.0.0.1", d.port))
        s.sendall(b"GET /api/primitives/sphere.bin?segments=500 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        time.sleep(7)
        s.settimeout(10)
        got = 0
        try:
            while True:
                b = s.recv(1 << 20)
                if not b:
                    break
                got += len(b)
        except (ConnectionResetError, socket.timeout):
            pass
        s.close()
        check(f"a response not read for 7 s: cut off ({got} of ~5 MB arrived)",
              0 < got < 4_000_000, got)
        check("... and the log says why", "min-rate" in d.log(), d.log()[-1500:])

        # A client that reads at a steady 64 KiB/s for longer than the window is served whole.
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
        s.connect(("127.0.0.1", d.port))
        s.sendall(b"GET /api/primitives/sphere.bin?segments=300 HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                  b"Connection: close\r\n\r\n")
        data = b""
        s.settimeout(30)
        while True:
            b = s.recv(8192)
            if not b:
                break
            data += b
            time.sleep(8192 / 65536)
        s.close()
        head, _, body = data.partition(b"\r\n\r\n")
        length = [int(line.split(b":")[1]) for line in head.split(b"\r\n")
                  if line.lower().startswith(b"content-length")]
        check(f"a reader at 64 KiB/s gets the whole {len(body)} bytes",
              length and len(body) == length[0], (head[:200], len(body)))
        check("the daemon lives on", alive(d))


def part_scenes():
    """Finding 4: each view of a scene's thumbnail adds a PNG: they are trimmed to
    thumbnail-cache as a model's are. Finding 2: a big compose runs on the pool, so GET / is
    answered meanwhile and SIGTERM stops the daemon at once."""
    with Daemon(args=["--quiet", "--thumbnail-cache", "100K"]) as d:
        st, _, body = upload_multipart(d, sample_files())
        mid = (json_body(body) or {}).get("id")
        doc = {"instances": [{"model": mid, "translation": [i % 300, 0, i // 300]}
                             for i in range(100000)]}
        st, _, body = d.request("POST", "/api/scenes", json.dumps(doc).encode(),
                                {"Content-Type": "application/json"}, timeout=600)
        sid = (json_body(body) or {}).get("id")
        check("a scene of 100,000 instances is stored (and composed)", st == 201, body[:200])
        if HAS_THUMBS:
            small = {"instances": [{"model": mid, "translation": [i, 0, 0]} for i in range(5)]}
            st, _, body = d.request("POST", "/api/scenes", json.dumps(small).encode(),
                                    {"Content-Type": "application/json"})
            tid = (json_body(body) or {}).get("id")
            thumbs = os.path.join(d.data, "scenes", f"{tid}.d", "thumbs")
            sizes = []
            for yaw in range(0, 160, 10):
                st, _, png = d.request("GET", f"/api/scenes/{tid}/thumbnail.png?w=256&yaw={yaw}",
                                       timeout=300)
                sizes.append(len(png) if st == 200 else (st, png[:100]))
            kept = sum(os.path.getsize(os.path.join(thumbs, f)) for f in os.listdir(thumbs)
                       if f.endswith(".png"))
            check(f"16 views of a scene's thumbnail rendered; {kept} bytes kept (thumbnail-cache "
                  f"100K plus the newest)", all(isinstance(x, int) for x in sizes) and
                  kept <= 100 * 1024 + max(x for x in sizes if isinstance(x, int)) and
                  kept >= 50 * 1024, (sizes, kept))
        # PUT it again (composed again on the pool) and time GET / meanwhile, then stop.
        body = json.dumps(doc).encode()
        t = threading.Thread(target=lambda: d.request("PUT", f"/api/scenes/{sid}", body,
                                                      {"Content-Type": "application/json"},
                                                      timeout=600))
        t.start()
        time.sleep(0.3)
        t0 = time.time()
        st, _, _ = d.request("GET", "/", timeout=60)
        check(f"GET / while a 100,000-instance scene is checked and composed: {st} in "
              f"{time.time() - t0:.2f} s", st == 200, st)
        t0 = time.time()
        rc = d.stop(timeout=60)
        check(f"SIGTERM meanwhile: exit 0 in {time.time() - t0:.1f} s (the compose finishes, "
              f"bounded)", rc == 0 and time.time() - t0 < 60, rc)
        t.join(timeout=60)


# One meson test() each (tests/integration/meson.build: hardening-NAME), in this order by hand.
GROUPS = {
    "scenes": part_scenes,
    "routes": part_routes,
    "primitives": part_primitives,
    "host-and-origin": part_host_and_origin,
    "slow-clients": part_slow_clients,
}


def main():
    return vtd.run_groups(GROUPS, checks)


if __name__ == "__main__":
    sys.exit(main())
