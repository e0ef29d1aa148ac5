#!/usr/bin/env python3
"""Load on the real vitrined.

Part 1: 8 clients upload (multipart of the sample vase, raw OBJ, gzip OBJ, zip) and 32 download
(the list, a model's JSON, model.gltf/.bin/.glb and the texture, with and without
Accept-Encoding: gzip, with Range and If-None-Match, each on its own keep-alive connection) at
once for a bounded time. Every answer is checked against reference bytes fetched before the
load: status, body, Content-Type, ETag, Content-Encoding, Content-Range. An upload is answered 201
with the model's JSON, or 503 "busy" with Retry-After (--workers 2 --queue 5 leave room for 7 of
the 8 uploaders, so that some are); nothing else. Afterwards every model that
got a 201 is listed and served, the daemon stops on SIGTERM with status 0 and its log holds one
line per request made.

Part 2: 200 connections from 127.0.0.1 send a request line and then one header byte every half
second, never finishing the headers (reconnecting when the server closes them, so the pressure
lasts). --max-per-ip lets 64 of them in; the server must close those after --header-timeout,
and meanwhile a client from 127.0.0.2 is answered promptly, then one from 127.0.0.1 again.

VITRINE_LOAD_SECONDS sets part 1's duration (default 15)."""
import gzip
import http.client
import json
import os
import random
import re
import select
import socket
import sys
import threading
import time

from vitrine_test import vtd

DURATION = float(os.environ.get("VITRINE_LOAD_SECONDS", "15"))
UPLOADERS = 8
DOWNLOADERS = 32
ID_RE = re.compile(r"^[a-z2-7]{26}$")
ETAG_RE = re.compile(r'^"[0-9a-f]+-[0-9a-f]+-[0-9a-f]+(-gz)?"$')
TYPES = {"model.gltf": "model/gltf+json", "model.bin": "application/octet-stream",
         "model.glb": "model/gltf-binary", "checker.png": "image/png"}
GZ_FILES = ("model.gltf", "model.bin")  # the ones stored with a gzip copy

checks = vtd.Checks()


# ---- Bookkeeping shared by the threads -----------------------------------------------------

class Stats:
    def __init__(self):
        self.lock = threading.Lock()
        self.requests = 0          # every request this script sent to the daemon under test
        self.counts = {}           # what happened, by name
        self.lat = {"download": [], "upload": []}
        self.failures = {"download": [], "upload": []}
        self.failure_count = {"download": 0, "upload": 0}
        self.created = []          # (id, kind) of every upload answered 201

    def sent(self, n=1):
        with self.lock:
            self.requests += n

    def count(self, name, n=1):
        with self.lock:
            self.counts[name] = self.counts.get(name, 0) + n

    def latency(self, what, seconds):
        with self.lock:
            self.lat[what].append(seconds)

    def fail(self, what, detail):
        with self.lock:
            self.failure_count[what] += 1
            if len(self.failures[what]) < 10:
                self.failures[what].append(detail)


def percentiles(values):
    if not values:
        return "none"
    v = sorted(values)

    def p(q):
        return v[min(len(v) - 1, int(q * len(v)))] * 1e3
    return (f"p50 {p(0.50):.1f} ms, p90 {p(0.90):.1f} ms, p99 {p(0.99):.1f} ms, "
            f"max {v[-1] * 1e3:.1f} ms")


def hdr_lower(resp):
    return dict((k.lower(), v) for k, v in resp.getheaders())


# ---- Uploads ---------------------------------------------------------------------------------

SAMPLE = vtd.sample_files()
OBJ = SAMPLE[0][1]
PNG = SAMPLE[2][1]
KINDS = ("multipart", "raw", "gzip", "zip")
TEXTURED = ("multipart", "zip")  # kinds that carry the MTL and texture


def upload_request(kind):
    """(path, body, headers) of an upload of the sample vase as `kind`."""
    if kind == "multipart":
        ctype, body = vtd.multipart(SAMPLE)
        return "/api/models", body, {"Content-Type": ctype}
    if kind == "raw":
        return "/api/models?filename=vase.obj", OBJ, {"Content-Type": "model/obj"}
    if kind == "gzip":
        return "/api/models?filename=vase.obj.gz", gzip.compress(OBJ), {
            "Content-Type": "application/gzip"}
    return "/api/models", vtd.zip_bytes(SAMPLE), {"Content-Type": "application/zip"}


def check_created(kind, st, h, body, vertices):
    """None when a 201 answer is right, else what is wrong."""
    doc = vtd.json_body(body)
    if not isinstance(doc, dict):
        return f"201 with a body that is not JSON: {body[:200]!r}"
    mid = doc.get("id")
    urls = doc.get("urls") or {}
    if not isinstance(mid, str) or not ID_RE.match(mid):
        return f"201 without a valid id: {body[:300]!r}"
    for k, f in (("gltf", "model.gltf"), ("bin", "model.bin"), ("glb", "model.glb")):
        if urls.get(k) != f"/api/models/{mid}/{f}":
            return f"201 with urls.{k} = {urls.get(k)!r}"
    if urls.get("self") != f"/api/models/{mid}" or h.get("location") != urls.get("self"):
        return f"201 with self {urls.get('self')!r}, Location {h.get('location')!r}"
    if h.get("content-type") != "application/json":
        return f"201 with Content-Type {h.get('content-type')!r}"
    got = ((doc.get("stats") or {}).get("counts") or {}).get("vertices")
    if vertices is not None and got != vertices:
        return f"201 for {kind} with {got} vertices, expected {vertices}"
    return None


def check_busy(st, h, body):
    doc = vtd.json_body(body)
    if not (h.get("retry-after") or "").isdigit():
        return f"503 without a Retry-After: {h}"
    if not isinstance(doc, dict) or doc.get("error") != "busy":
        return f"503 whose error is not 'busy': {body[:300]!r}"
    return None


def uploader(n, port, stop_at, stats, vertices):
    """Uploads the vase over and over (a fresh connection each time), cycling the kinds."""
    i = n
    while time.monotonic() < stop_at:
        kind = KINDS[i % len(KINDS)]
        i += 1
        path, body, headers = upload_request(kind)
        t0 = time.perf_counter()
        stats.sent()
        try:
            st, h, data = vtd.request(port, "POST", path, body, headers, timeout=120)
        except (OSError, http.client.HTTPException) as e:
            stats.count("upload error")
            stats.fail("upload", f"{kind}: {type(e).__name__}: {e}")
            continue
        stats.latency("upload", time.perf_counter() - t0)
        if st == 201:
            why = check_created(kind, st, h, data, vertices.get(kind))
            if why:
                stats.fail("upload", f"{kind}: {why}")
                stats.count("upload 201 wrong")
            else:
                stats.count("upload 201")
                with stats.lock:
                    stats.created.append((json.loads(data)["id"], kind))
        elif st == 503:
            why = check_busy(st, h, data)
            if why:
                stats.fail("upload", f"{kind}: {why}")
                stats.count("upload 503 wrong")
            else:
                stats.count("upload 503")
            time.sleep(1.0)  # Retry-After says 10 s; a shorter pause keeps the pressure on
        else:
            stats.count(f"upload {st}")
            stats.fail("upload", f"{kind}: status {st}: {data[:300]!r}")


# ---- Downloads -------------------------------------------------------------------------------

class Ref:
    """What one initial model serves: its JSON and each file's bytes, ETags and gzip copy."""

    def __init__(self, mid, kind):
        self.id = mid
        self.kind = kind
        self.meta = None
        self.files = {}  # name -> {"body", "etag", "gz", "gz_etag"}


def fetch_refs(d, stats, mid, kind):
    ref = Ref(mid, kind)
    stats.sent()
    st, h, ref.meta = d.request("GET", f"/api/models/{mid}")
    if st != 200:
        raise RuntimeError(f"GET /api/models/{mid}: {st}")
    names = ["model.gltf", "model.bin", "model.glb"] + (["checker.png"] if kind in TEXTURED
                                                        else [])
    for name in names:
        path = f"/api/models/{mid}/{name}"
        stats.sent()
        st, h, body = d.request("GET", path)
        if st != 200 or not h.get("etag"):
            raise RuntimeError(f"GET {path}: {st} {h}")
        f = {"body": body, "etag": h["etag"], "gz": None, "gz_etag": None}
        if name in GZ_FILES:
            stats.sent()
            st, gh, gz = d.request("GET", path, headers={"Accept-Encoding": "gzip"})
            if st != 200 or gh.get("content-encoding") != "gzip" or gzip.decompress(gz) != body:
                raise RuntimeError(f"GET {path} with gzip: {st} {gh}")
            f["gz"], f["gz_etag"] = gz, gh["etag"]
        ref.files[name] = f
    return ref


def pick_request(rng, refs, by_kind, stats):
    """(path, headers, expect): one download of the mix and the function checking it."""
    r = rng.random()
    if r < 0.08:
        limit = rng.choice((5, 20, 100))
        return f"/api/models?limit={limit}", {}, ("list", limit)
    if r < 0.18:
        ref = rng.choice(refs)
        return f"/api/models/{ref.id}", {}, ("meta", ref)
    if r < 0.26:
        # A model uploaded during the run: served as soon as its 201 is out.
        with stats.lock:
            created = stats.created[-50:]
        if created:
            mid, kind = rng.choice(created)
            name = rng.choice(list(by_kind[kind].files))
            headers = {"Accept-Encoding": "gzip"} if rng.random() < 0.5 else {}
            return f"/api/models/{mid}/{name}", headers, ("new", by_kind[kind], name)
    ref = rng.choice(refs)
    name = rng.choice(list(ref.files))
    f = ref.files[name]
    headers = {}
    mode = rng.random()
    if mode < 0.35:
        headers["Accept-Encoding"] = rng.choice(("gzip", "gzip, deflate, br", "br;q=1, gzip;q=0.5"))
    elif mode < 0.65:
        size = len(f["body"])
        a = rng.randrange(size)
        form = rng.random()
        if form < 0.4:
            b = rng.randrange(a, size)
            headers["Range"] = f"bytes={a}-{b}"
        elif form < 0.7:
            headers["Range"] = f"bytes={a}-"
        else:
            headers["Range"] = f"bytes=-{rng.randrange(1, size + 1)}"
        if rng.random() < 0.5:
            headers["Accept-Encoding"] = "gzip"  # a range is always of the identity bytes
    elif mode < 0.72:
        gzv = name in GZ_FILES and rng.random() < 0.5
        if gzv:
            headers["Accept-Encoding"] = "gzip"
        headers["If-None-Match"] = f["gz_etag"] if gzv else f["etag"]
    return f"/api/models/{ref.id}/{name}", headers, ("file", ref, name)


def wants_gzip(headers):
    ae = headers.get("Accept-Encoding", "")
    return "gzip" in ae and "gzip;q=0," not in ae and not ae.endswith("gzip;q=0")


def check_file(ref, name, headers, st, h, body, exact_etag=True):
    """None when a file's answer is right, else what is wrong."""
    f = ref.files[name]
    full = f["body"]
    want_type = TYPES[name]
    gz = name in GZ_FILES and wants_gzip(headers) and "Range" not in headers
    etag = h.get("etag")
    if not etag or not ETAG_RE.match(etag):
        return f"ETag {etag!r}"
    want_etag = f["gz_etag"] if gz else f["etag"]
    if exact_etag and etag != want_etag:
        return f"ETag {etag!r}, expected {want_etag!r}"
    if not exact_etag and etag.endswith('-gz"') != gz:
        return f"ETag {etag!r} for the {'gzip' if gz else 'identity'} copy"
    if "If-None-Match" in headers:
        if st != 304 or body:
            return f"If-None-Match: status {st}, {len(body)} bytes"
        return None
    if h.get("content-type") != want_type:
        return f"Content-Type {h.get('content-type')!r}, expected {want_type!r}"
    if gz:
        if st != 200 or h.get("content-encoding") != "gzip":
            return f"status {st}, Content-Encoding {h.get('content-encoding')!r}"
        try:
            plain = gzip.decompress(body)
        except (OSError, EOFError) as e:
            return f"gzip body does not decompress: {e}"
        if plain != full:
            return f"gunzipped body differs ({len(plain)} bytes, expected {len(full)})"
        return None
    if h.get("content-encoding"):
        return f"Content-Encoding {h.get('content-encoding')!r} unasked"
    rng = headers.get("Range")
    if rng:
        size = len(full)
        spec = rng[len("bytes="):]
        a_s, b_s = spec.split("-")
        if not a_s:
            a, b = max(0, size - int(b_s)), size - 1
        else:
            a, b = int(a_s), min(int(b_s), size - 1) if b_s else size - 1
        if st != 206:
            return f"Range {rng}: status {st}"
        if h.get("content-range") != f"bytes {a}-{b}/{size}":
            return f"Range {rng}: Content-Range {h.get('content-range')!r}"
        if body != full[a:b + 1]:
            return f"Range {rng}: {len(body)} bytes that differ from the file's {a}-{b}"
        return None
    if st != 200:
        return f"status {st}"
    if body != full:
        return f"body differs ({len(body)} bytes, expected {len(full)})"
    return None


def check_list(limit, st, h, body, state):
    if st != 200 or h.get("content-type") != "application/json":
        return f"status {st}, Content-Type {h.get('content-type')!r}"
    doc = vtd.json_body(body)
    if not isinstance(doc, dict) or not isinstance(doc.get("models"), list):
        return f"not a list: {body[:200]!r}"
    total = doc.get("total")
    models = doc["models"]
    if not isinstance(total, int) or total < state["total"]:
        return f"total {total!r} after {state['total']} (nothing is deleted)"
    state["total"] = total
    if len(models) != min(limit, total):
        return f"{len(models)} models for limit {limit} of {total}"
    ids = [m.get("id") for m in models]
    if len(set(ids)) != len(ids) or not all(isinstance(i, str) and ID_RE.match(i) for i in ids):
        return f"ids {ids[:5]}..."
    for m in models:
        if (m.get("urls") or {}).get("glb") != f"/api/models/{m['id']}/model.glb":
            return f"entry without its urls: {json.dumps(m)[:200]}"
    return None


def downloader(n, port, refs, by_kind, stop_at, stats):
    rng = random.Random(1000 + n)
    conn = None
    state = {"total": len(refs)}
    while time.monotonic() < stop_at:
        path, headers, expect = pick_request(rng, refs, by_kind, stats)
        if conn is None:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
            stats.count("download connections")
        t0 = time.perf_counter()
        stats.sent()
        try:
            conn.putrequest("GET", path, skip_accept_encoding=True)
            for k, v in headers.items():
                conn.putheader(k, v)
            conn.endheaders()
            resp = conn.getresponse()
            body = resp.read()
        except (OSError, http.client.HTTPException) as e:
            stats.count("download error")
            stats.fail("download", f"GET {path} {headers}: {type(e).__name__}: {e}")
            conn.close()
            conn = None
            continue
        stats.latency("download", time.perf_counter() - t0)
        st, h = resp.status, hdr_lower(resp)
        if expect[0] == "list":
            why = check_list(expect[1], st, h, body, state)
        elif expect[0] == "meta":
            why = None if (st == 200 and body == expect[1].meta and
                           h.get("content-type") == "application/json") else \
                f"status {st}, {len(body)} bytes, Content-Type {h.get('content-type')!r}"
        elif expect[0] == "new":
            why = check_file(expect[1], expect[2], headers, st, h, body, exact_etag=False)
        else:
            why = check_file(expect[1], expect[2], headers, st, h, body)
        if why:
            stats.count("download wrong")
            stats.fail("download", f"GET {path} {headers}: {why}")
        else:
            stats.count(f"download {st}")
        if resp.will_close:
            stats.count("download closed by server")
            conn.close()
            conn = None
    if conn:
        conn.close()


# ---- Part 1 ----------------------------------------------------------------------------------

def log_tail(d):
    """The daemon's last messages other than request lines (a sanitizer's report, say)."""
    other = [ln for ln in d.log_lines if not ln.startswith("req=") and
             "reached connection limit" not in ln]
    return "".join(other[-40:])


def sanitizer(d):
    """A sanitized build reports to stderr; an error that does not stop it shows only there."""
    rep = [ln for ln in d.log_lines if "runtime error:" in ln or "Sanitizer" in ln]
    checks.check("no sanitizer report in the daemon's log", not rep, "".join(rep[:5]))


def log_requests(d):
    return [ln for ln in d.log_lines if ln.startswith("req=")]


def part1():
    print(f"# part 1: {UPLOADERS} uploaders, {DOWNLOADERS} downloaders, {DURATION:g} s",
          flush=True)
    stats = Stats()
    # 2 converters and 5 waiting: room for 7 of the 8 uploaders, so that "busy" is answered
    # now and then under load too.
    d = vtd.Daemon(args=["--workers", "2", "--queue", "5"])
    d.start()
    try:
        # Reference models: one of each kind, two more multipart.
        refs, by_kind, vertices = [], {}, {}
        for kind in KINDS + ("multipart", "zip"):
            path, body, headers = upload_request(kind)
            stats.sent()
            st, h, data = d.request("POST", path, body, headers)
            if not checks.check(f"reference upload ({kind}) 201", st == 201, data[:300]):
                return
            doc = json.loads(data)
            why = check_created(kind, st, h, data, None)
            checks.check(f"reference upload ({kind}) answer", why is None, why)
            vertices.setdefault(kind, doc["stats"]["counts"]["vertices"])
            ref = fetch_refs(d, stats, doc["id"], kind)
            refs.append(ref)
            by_kind.setdefault(kind, ref)
        served = [r.files["checker.png"]["body"] for r in refs if r.kind in TEXTURED]
        checks.check("the texture served is one PNG for every upload (the converter's own "
                     "encoding of the uploaded one)",
                     served and all(b == served[0] and b[:8] == PNG[:8] for b in served))
        for kind in KINDS:
            same = [r for r in refs if r.kind == kind]
            checks.check(f"uploads of the same {kind} convert to the same files",
                         all(r.files[n]["body"] == same[0].files[n]["body"]
                             for r in same for n in r.files))
        initial = [r.id for r in refs]

        t_start = time.monotonic()
        stop_at = t_start + DURATION
        threads = [threading.Thread(target=uploader, args=(i, d.port, stop_at, stats, vertices),
                                    daemon=True) for i in range(UPLOADERS)]
        threads += [threading.Thread(target=downloader,
                                     args=(i, d.port, refs, by_kind, stop_at, stats),
                                     daemon=True) for i in range(DOWNLOADERS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=DURATION + 180)
        elapsed = time.monotonic() - t_start
        checks.check("every client thread finished", not any(t.is_alive() for t in threads))

        c = stats.counts
        n_dl = sum(v for k, v in c.items() if k.startswith("download ") and k[9:].isdigit())
        n_up = c.get("upload 201", 0) + c.get("upload 503", 0)
        print(f"# {n_dl + n_up} requests in {elapsed:.1f} s: "
              f"{(n_dl + n_up) / elapsed:.0f} requests/s "
              f"({n_dl / elapsed:.0f} downloads/s, {n_up / elapsed:.1f} uploads/s)", flush=True)
        print(f"# counts: {json.dumps(dict(sorted(c.items())))}", flush=True)
        print(f"# download latency: {percentiles(stats.lat['download'])}", flush=True)
        print(f"# upload latency:   {percentiles(stats.lat['upload'])}", flush=True)

        checks.check("every download answered correctly", stats.failure_count["download"] == 0,
                     f"{stats.failure_count['download']} wrong: " +
                     " | ".join(stats.failures["download"]))
        checks.check("every upload answered 201 or 503 busy", stats.failure_count["upload"] == 0,
                     f"{stats.failure_count['upload']} wrong: " +
                     " | ".join(stats.failures["upload"]))
        checks.check("downloads were made", n_dl >= DOWNLOADERS * 10, n_dl)
        checks.check("uploads were made", c.get("upload 201", 0) >= UPLOADERS, c)
        checks.check("most uploads got 201", c.get("upload 201", 0) > 0.5 * max(1, n_up),
                     f"{c.get('upload 201', 0)} of {n_up}")
        checks.check("keep-alive connections stayed open",
                     c.get("download closed by server", 0) == 0 and
                     c.get("download connections", 0) == DOWNLOADERS, c)

        # Every 201 is listed and served.
        created = list(stats.created)
        conn = http.client.HTTPConnection("127.0.0.1", d.port, timeout=60)

        def get(path):
            stats.sent()
            conn.request("GET", path)
            r = conn.getresponse()
            return r.status, hdr_lower(r), r.read()

        listed, nxt = [], "/api/models?limit=100"
        while nxt:
            st, _, body = get(nxt)
            doc = vtd.json_body(body) or {}
            listed += [m["id"] for m in doc.get("models", [])]
            nxt = doc.get("next") if st == 200 else None
        want = set(initial) | {mid for mid, _ in created}
        checks.check("every model that got a 201 is listed, and nothing else",
                     set(listed) == want and len(listed) == len(want),
                     f"{len(listed)} listed, {len(want)} expected; missing "
                     f"{sorted(want - set(listed))[:5]}, extra {sorted(set(listed) - want)[:5]}")
        bad = []
        for mid, kind in created:
            ref = by_kind[kind]
            st, h, body = get(f"/api/models/{mid}")
            doc = vtd.json_body(body) or {}
            if st != 200 or doc.get("id") != mid:
                bad.append(f"{mid}: GET /api/models/{mid}: {st}")
                continue
            for name in ref.files:
                st, h, body = get(f"/api/models/{mid}/{name}")
                if st != 200 or body != ref.files[name]["body"] or \
                        h.get("content-type") != TYPES[name] or not h.get("etag"):
                    bad.append(f"{mid} ({kind}) {name}: {st}, {len(body)} bytes")
        conn.close()
        checks.check(f"the files of all {len(created)} models uploaded under load are served",
                     not bad, bad[:5])

        rc = d.stop()
        if not checks.check("SIGTERM stops the daemon with status 0", rc == 0, rc):
            print(f"# the daemon's last messages:\n{log_tail(d)}", flush=True)
        lines = log_requests(d)
        print(f"# {stats.requests} requests sent, {len(lines)} logged", flush=True)
        server_ms = [float(m.group(1)) / 1e3 for ln in lines if " method=GET " in ln
                     for m in [re.search(r" ms=([0-9.]+)", ln)] if m]
        print(f"# time in the server per GET (from its log): {percentiles(server_ms)}",
              flush=True)
        sanitizer(d)
        checks.check("one log line per request", len(lines) == stats.requests,
                     f"{len(lines)} lines, {stats.requests} requests")
        n201 = sum(1 for ln in lines if " method=POST " in ln and " status=201 " in ln)
        checks.check("the log's 201s are the uploads answered 201",
                     n201 == len(created) + len(refs), f"{n201} vs {len(created) + len(refs)}")
        odd = [ln for ln in lines if "aborted=1" in ln or
               (re.search(r" status=5\d\d ", ln) and " status=503 " not in ln)]
        checks.check("no request aborted or failed in the log", not odd, odd[:5])
    finally:
        d.cleanup()


# ---- Part 2 ----------------------------------------------------------------------------------

class Slow:
    """One connection that never finishes its headers."""

    def __init__(self):
        self.sock = None
        self.opened = 0.0
        self.next_byte = 0.0
        self.retry_at = 0.0
        self.first_wave = True


def part2():
    header_timeout = 2
    slots_n, max_per_ip = 200, 64
    attack_s = 8.0
    print(f"# part 2: {slots_n} slow-header connections from 127.0.0.1, "
          f"--header-timeout {header_timeout}, --max-per-ip {max_per_ip}", flush=True)
    d = vtd.Daemon(args=["--header-timeout", str(header_timeout),
                         "--max-per-ip", str(max_per_ip)])
    d.start()
    try:
        st, _, body = vtd.upload_multipart(d, SAMPLE)
        checks.check("a model to list", st == 201, body[:200])
        mid = (vtd.json_body(body) or {}).get("id")

        slots = [Slow() for _ in range(slots_n)]
        res = {"accepted_first": 0, "refused_first": 0, "accepted": 0, "refused": 0,
               "connect_failed": 0, "server_closed": 0, "early": [], "late": [],
               "lifetimes": [], "answered": [], "open_at_end": 0}
        stop = threading.Event()
        t0 = time.monotonic()

        def closed(s, now):
            """The server closed s's connection (or refused it)."""
            life = now - s.opened
            s.sock.close()
            s.sock = None
            if life < 1.0:  # taken and closed at once: over --max-per-ip
                res["refused"] += 1
                if s.first_wave:
                    res["refused_first"] += 1
                s.retry_at = now + 0.5
            else:
                res["accepted"] += 1
                if s.first_wave:
                    res["accepted_first"] += 1
                res["server_closed"] += 1
                res["lifetimes"].append(life)
                if life > header_timeout + 3:
                    res["late"].append(round(life, 2))
                if life < header_timeout - 0.5:
                    res["early"].append(round(life, 2))
                s.retry_at = now
            s.first_wave = False

        def attacker():
            while True:
                now = time.monotonic()
                attacking = now - t0 < attack_s and not stop.is_set()
                if not attacking:
                    break
                for s in slots:
                    if s.sock is None and now >= s.retry_at:
                        try:
                            sk = socket.create_connection(("127.0.0.1", d.port), timeout=2,
                                                          source_address=("127.0.0.1", 0))
                            sk.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Trickle: ")
                            sk.setblocking(False)
                        except OSError:
                            res["connect_failed"] += 1
                            s.retry_at = now + 0.5
                            continue
                        s.sock = sk
                        s.opened = time.monotonic()
                        s.next_byte = s.opened + 0.5
                live = [s for s in slots if s.sock is not None]
                if live:
                    r, _, _ = select.select([s.sock for s in live], [], [], 0.05)
                else:
                    r = []
                    time.sleep(0.05)
                now = time.monotonic()
                ready = set(r)
                for s in live:
                    if s.sock in ready:
                        try:
                            data = s.sock.recv(4096)
                        except BlockingIOError:
                            continue
                        except OSError:
                            data = b""
                        if data:
                            res["answered"].append(data[:80])
                        closed(s, now)
                    elif now >= s.next_byte:
                        try:
                            s.sock.send(b"a")
                            s.next_byte = now + 0.5
                        except BlockingIOError:
                            pass
                        except OSError:
                            closed(s, now)
            for s in slots:
                if s.sock is not None:
                    res["open_at_end"] += 1
                    s.sock.close()
                    s.sock = None

        at = threading.Thread(target=attacker, daemon=True)
        at.start()
        time.sleep(1.0)  # the first wave is in and trickling
        normal = []
        local_refused = 0
        while time.monotonic() - t0 < attack_s - 0.5:
            t = time.perf_counter()
            try:
                st, h, body = vtd.request(d.port, "GET", "/api/models", timeout=30,
                                          source="127.0.0.2")
                ok = st == 200 and mid in [m.get("id") for m in
                                           (vtd.json_body(body) or {}).get("models", [])]
            except (OSError, http.client.HTTPException) as e:
                ok, st = False, f"{type(e).__name__}: {e}"
            normal.append((time.perf_counter() - t, ok, st))
            # A client from the flooded address is expected to be turned away meanwhile.
            try:
                st1, _, _ = vtd.request(d.port, "GET", "/api/models", timeout=5)
                if st1 != 200:
                    local_refused += 1
            except (OSError, http.client.HTTPException):
                local_refused += 1
            time.sleep(0.4)
        at.join(timeout=60)
        checks.check("the slow-header client finished", not at.is_alive())

        lat = [x[0] for x in normal]
        print(f"# first wave: {res['accepted_first']} accepted, {res['refused_first']} refused "
              f"(--max-per-ip {max_per_ip}); in all {res['accepted']} accepted and closed by the "
              f"server, {res['refused']} refused, {res['connect_failed']} connects failed, "
              f"{res['open_at_end']} still open at the end", flush=True)
        if res["lifetimes"]:
            lt = sorted(res["lifetimes"])
            print(f"# slow connections lived {lt[0]:.2f} to {lt[-1]:.2f} s "
                  f"(median {lt[len(lt) // 2]:.2f} s)", flush=True)
        print(f"# client from 127.0.0.2: {len(normal)} requests, {percentiles(lat)}; "
              f"client from 127.0.0.1 turned away {local_refused} times meanwhile", flush=True)

        checks.check("some slow connections were accepted, at most --max-per-ip at once",
                     0 < res["accepted_first"] <= max_per_ip, res["accepted_first"])
        checks.check("the rest of the first wave was refused",
                     res["accepted_first"] + res["refused_first"] == slots_n,
                     f"{res['accepted_first']} + {res['refused_first']}")
        checks.check("slow connections kept coming after the first were closed",
                     res["accepted"] > res["accepted_first"], res["accepted"])
        checks.check(f"the server closed each slow connection within {header_timeout} + 3 s",
                     not res["late"], res["late"][:10])
        checks.check("no slow connection was closed long before the header timeout",
                     not res["early"], res["early"][:10])
        checks.check("no slow connection got an answer", not res["answered"],
                     res["answered"][:3])
        checks.check("the client from 127.0.0.2 was served during the flood",
                     len(normal) >= 5 and all(ok for _, ok, _ in normal),
                     [x for x in normal if not x[1]][:3] or len(normal))
        checks.check("... promptly (each answer within 2 s)", lat and max(lat) < 2.0,
                     f"max {max(lat) if lat else None}")

        def local_ok():
            try:
                st, _, body = vtd.request(d.port, "GET", "/api/models", timeout=10)
                return st == 200 and mid in body.decode(errors="replace")
            except (OSError, http.client.HTTPException):
                return False
        checks.check("afterwards a client from 127.0.0.1 is served again",
                     vtd.wait_until(local_ok, timeout=10, step=0.2))

        rc = d.stop()
        if not checks.check("SIGTERM stops the daemon with status 0", rc == 0, rc):
            print(f"# the daemon's last messages:\n{log_tail(d)}", flush=True)
        swept = [int(m.group(1)) for m in
                 re.finditer(r"closed (\d+) connection\(s\) that sent no complete request "
                             r"headers", d.log())]
        print(f"# the log: {len(swept)} sweeps closed {sum(swept)} connection(s)", flush=True)
        sanitizer(d)
        checks.check("the log tells of the connections closed for slow headers",
                     swept and sum(swept) >= res["server_closed"],
                     f"{sum(swept)} logged, {res['server_closed']} seen closed")
    finally:
        d.cleanup()


def main():
    t = time.monotonic()
    part1()
    part2()
    print(f"# {time.monotonic() - t:.1f} s in all", flush=True)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
