#!/usr/bin/env python3
"""Crash safety: SIGKILL vitrined during uploads, restart it on the same data directory and
check that nothing partial is listed or served and that every model that got a 201 is intact.

One data directory for the whole run. Each round starts the daemon, checks what the restart
left (DATA/tmp emptied, every directory of DATA/models complete, every listed model served
byte for byte, every model that ever got a 201 still there), then starts several uploads at
once (multipart of the sample files, raw OBJ, zip, and a generated OBJ of a few MB so that kills
land mid-body and mid-conversion; some bodies sent slowly in pieces) and kills the daemon with
SIGKILL after a random delay. No vitrined-worker of this data directory may outlive it.

Expected bytes: what was fetched right after a 201 or, when the daemon died before that fetch
(or for a model that was committed but whose 201 was never delivered), the output of
`vitrine convert` on the same input files: the converter is deterministic and the server's
model.gltf, model.bin and model.glb are byte-identical to it. Every upload carries its own
name (the `name` field / query argument) and its own OBJ object name and one moved vertex, so
each model's bytes are its own and a listed model is traced back to the upload it came from.

Environment: CRASH_SEED (default: random, printed), CRASH_ROUNDS (default 30),
CRASH_KEEP=1 keeps the data directory."""
import gzip
import hashlib
import http.client
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from vitrine_test import vtd

ROUNDS = int(os.environ.get("CRASH_ROUNDS", "30"))
SEED = int(os.environ["CRASH_SEED"]) if os.environ.get("CRASH_SEED") else \
    random.SystemRandom().randrange(1 << 32)
FILES = ("model.gltf", "model.bin", "model.glb")
REQUIRED = ("meta.json", "model.gltf", "model.bin", "model.glb", "original/upload.json")

checks = vtd.Checks()
rng = random.Random(SEED)


def id_valid(mid):
    return isinstance(mid, str) and len(mid) == 26 and \
        all(c in "abcdefghijklmnopqrstuvwxyz234567" for c in mid)


def digest(data):
    return (len(data), hashlib.sha256(data).hexdigest()[:16])


# ---- Inputs ---------------------------------------------------------------------------------

SAMPLE = dict(vtd.sample_files())
VASE_O = b"\no vase\n"
VASE_V = b"\nv 0.30000 0.20000 0.00000\n"
if VASE_O not in SAMPLE["vase.obj"] or VASE_V not in SAMPLE["vase.obj"]:
    sys.exit("the sample vase.obj has changed: update crash_safety.py")


def vase_obj(tag, k):
    """The sample OBJ with its own object name and one vertex moved: bytes of its own."""
    v = f"\nv 0.30000 0.20000 {k * 1e-5:.5f}\n".encode()
    return SAMPLE["vase.obj"].replace(VASE_O, b"\no vase_" + tag.encode() + b"\n", 1) \
        .replace(VASE_V, v, 1)


def grid_body(n):
    """A grid of n x n quads with some relief: ~3.4 MB of OBJ for n = 250."""
    out = []
    for j in range(n + 1):
        for i in range(n + 1):
            out.append(f"v {i / n:.6f} {((i * 7 + j * 13) % 17) / 170:.6f} {j / n:.6f}\n")
    w = n + 1
    for j in range(n):
        for i in range(n):
            a = j * w + i + 1
            out.append(f"f {a} {a + 1} {a + w + 1} {a + w}\n")
    return "".join(out).encode()


GRID = grid_body(int(os.environ.get("CRASH_GRID", "250")))


def big_obj(tag, k):
    return (f"# crash-safety grid {tag}\no grid_{tag}\nv 0 {k * 1e-5:.5f} 0\n"
            .encode() + GRID)


class Upload:
    """One upload: what is sent, the files the converter gets for the same model, what came
    back. phase: waiting, sending, sent (body complete: conversion and commit), done."""
    counter = 0

    def __init__(self, rnd, kind, slow):
        Upload.counter += 1
        k = Upload.counter
        self.tag = f"r{rnd:02d}u{k:03d}{kind[:3]}"
        self.kind = kind
        self.slow = slow
        if kind == "big":
            self.files = [("grid.obj", big_obj(self.tag, k))]
        else:
            self.files = [("vase.obj", vase_obj(self.tag, k)), ("vase.mtl", SAMPLE["vase.mtl"]),
                          ("checker.png", SAMPLE["checker.png"])]
        if kind == "multipart" or (kind == "big" and rng.random() < 0.5):
            self.ctype, self.body = vtd.multipart(self.files, {"name": self.tag})
            self.path = "/api/models"
        elif kind == "zip":
            self.ctype = "application/zip"
            self.body = vtd.zip_bytes(self.files)
            self.path = f"/api/models?name={self.tag}"
        else:  # raw OBJ alone (for the vase: no .mtl, no texture)
            self.files = self.files[:1]
            self.ctype = "model/obj"
            self.body = self.files[0][1]
            self.path = f"/api/models?filename={self.files[0][0]}&name={self.tag}"
        self.main = self.files[0][0]
        # Timing decided here, in the main thread, so that a seed gives the same plan.
        self.start_after = 0.0
        self.pieces = []
        if slow:
            n = rng.randint(5, 14)
            cuts = sorted(rng.sample(range(1, len(self.body)), n - 1))
            bounds = [0] + cuts + [len(self.body)]
            self.pieces = [(bounds[i], bounds[i + 1], rng.uniform(0.01, 0.04))
                           for i in range(n)]
        self.phase = "waiting"
        self.status = None  # None: no answer (the daemon died first)
        self.reply = b""
        self.error = ""
        self.id = None
        self.fetched = {}  # name -> bytes fetched right after the 201
        self.fetch_status = {}
        self.t_sent = self.t_answer = None

    def run(self, port):
        time.sleep(self.start_after)
        try:
            self.phase = "sending"
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
            c.putrequest("POST", self.path, skip_accept_encoding=True)
            c.putheader("Content-Type", self.ctype)
            c.putheader("Content-Length", str(len(self.body)))
            c.endheaders()
            if self.pieces:
                for a, b, pause in self.pieces:
                    c.send(self.body[a:b])
                    time.sleep(pause)
            else:
                c.send(self.body)
            self.phase = "sent"
            self.t_sent = time.monotonic()
            r = c.getresponse()
            data = r.read()
            c.close()
            self.status = r.status
            self.reply = data
            self.t_answer = time.monotonic()
        except (OSError, http.client.HTTPException) as e:
            self.error = f"{type(e).__name__}: {e}"
            self.phase = "done"
            return
        self.phase = "done"
        if self.status != 201:
            return
        doc = vtd.json_body(self.reply) or {}
        self.id = doc.get("id")
        if not id_valid(self.id):
            return
        for name in FILES:
            try:
                st, _, body = vtd.request(port, "GET", f"/api/models/{self.id}/{name}",
                                          timeout=60)
            except (OSError, http.client.HTTPException):
                break  # killed meanwhile: expected bytes come from the converter
            self.fetch_status[name] = st
            if st == 200:
                self.fetched[name] = body

    def describe(self):
        return f"{self.kind}{'/slow' if self.slow else ''}"


# ---- Expected bytes from the converter --------------------------------------------------------

_expected = {}


def converter_output(up):
    """{name: digest} of `vitrine convert` on the upload's files (model.glb with --glb)."""
    if up.tag in _expected:
        return _expected[up.tag]
    with tempfile.TemporaryDirectory(prefix="crash-conv-") as t:
        for name, data in up.files:
            with open(os.path.join(t, name), "wb") as f:
                f.write(data)
        src = os.path.join(t, up.main)
        out = {}
        for extra, outdir in (([], "out"), (["--glb"], "outglb")):
            p = subprocess.run([vtd.VITRINE, "convert", src, "-o", os.path.join(t, outdir),
                                "-q"] + extra, capture_output=True, text=True)
            if p.returncode != 0:
                checks.check(f"vitrine convert {up.tag}", False, p.stderr)
                return None
        for name, outdir in (("model.gltf", "out"), ("model.bin", "out"),
                             ("model.glb", "outglb")):
            with open(os.path.join(t, outdir, name), "rb") as f:
                out[name] = digest(f.read())
    _expected[up.tag] = out
    return out


# ---- Looking at the store ------------------------------------------------------------------

def workers_of(data):
    """pids of live vitrined-worker processes working in data."""
    pids = []
    needle = data.encode()
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            with open(f"/proc/{p}/cmdline", "rb") as f:
                cmd = f.read()
            with open(f"/proc/{p}/stat", "rb") as f:
                state = f.read().rsplit(b")", 1)[1].split()[0]
        except OSError:
            continue
        if b"vitrined-worker" in cmd and needle in cmd and state != b"Z":
            pids.append(int(p))
    return pids


def incomplete(model_dir):
    """What a published model directory lacks (a list of reasons; empty: complete)."""
    why = []
    for name in REQUIRED:
        p = os.path.join(model_dir, name)
        if not os.path.isfile(p) or os.path.islink(p):
            why.append(f"no {name}")
        elif name != "original/upload.json" and os.path.getsize(p) == 0:
            why.append(f"empty {name}")
    try:
        with open(os.path.join(model_dir, "meta.json"), "rb") as f:
            meta = json.loads(f.read())
        if meta.get("id") != os.path.basename(model_dir):
            why.append(f"meta.json id {meta.get('id')!r}")
    except (OSError, ValueError) as e:
        why.append(f"meta.json unreadable: {e}")
    try:
        with open(os.path.join(model_dir, "model.gltf"), "rb") as f:
            gltf = json.loads(f.read())
        for img in gltf.get("images", []):
            uri = img.get("uri", "")
            if uri and not uri.startswith("data:") and \
                    not os.path.isfile(os.path.join(model_dir, uri)):
                why.append(f"texture {uri} missing")
        for buf in gltf.get("buffers", []):
            uri = buf.get("uri", "")
            p = os.path.join(model_dir, uri)
            if uri and not uri.startswith("data:") and \
                    (not os.path.isfile(p) or os.path.getsize(p) != buf.get("byteLength")):
                why.append(f"buffer {uri} missing or not {buf.get('byteLength')} bytes")
    except (OSError, ValueError) as e:
        why.append(f"model.gltf unreadable: {e}")
    return why


class State:
    def __init__(self, data):
        self.data = data
        self.models = os.path.join(data, "models")
        self.tmp = os.path.join(data, "tmp")
        self.uploads = {}  # tag -> Upload
        self.created = {}  # id -> Upload: every upload that got a 201
        self.expect = {}  # id -> {name: digest}
        self.verified = set()  # ids whose gzip copies were checked
        self.unannounced = {}  # id -> where first seen: committed although no 201 arrived


def expected_for(st, mid, up):
    """{name: digest}: bytes fetched right after the 201 where there are, else the
    converter's."""
    if mid in st.expect:
        return st.expect[mid]
    exp = {}
    conv = None
    for name in FILES:
        if name in up.fetched and up.id == mid:
            exp[name] = digest(up.fetched[name])
        else:
            conv = conv or converter_output(up)
            if conv is None:
                return None
            exp[name] = conv[name]
    st.expect[mid] = exp
    return exp


def verify(st, d, label, rnd=0, final=False):
    """Everything a restart must show. Returns the number of failures found. Every listed
    model's metadata and model.gltf are compared at each restart, and so are all its files the
    first time it is seen, at the final restart, when it is small, and every 4th round; else
    model.bin and model.glb are HEAD-checked for their length (the data directory only grows:
    re-reading all of it each round would be quadratic)."""
    before = checks.failed
    leftovers = os.listdir(st.tmp)
    checks.check(f"{label}: DATA/tmp empty after start", not leftovers, leftovers)

    on_disk = sorted(os.listdir(st.models))
    partial = {}
    for name in on_disk:
        why = incomplete(os.path.join(st.models, name))
        if why:
            partial[name] = why
    checks.check(f"{label}: no partial model directory in DATA/models", not partial, partial)

    try:
        ids = vtd.list_ids(d)
    except (OSError, http.client.HTTPException) as e:
        checks.check(f"{label}: list the models", False, e)
        return checks.failed - before
    checks.check(f"{label}: the list has no duplicates", len(ids) == len(set(ids)), ids)
    checks.check(f"{label}: the list is what DATA/models holds",
                 set(ids) == set(on_disk),
                 f"listed only: {sorted(set(ids) - set(on_disk))}, "
                 f"on disk only: {sorted(set(on_disk) - set(ids))}")
    lost = sorted(set(st.created) - set(ids))
    checks.check(f"{label}: every model that got a 201 is listed ({len(st.created)})",
                 not lost, [(m, st.created[m].tag) for m in lost])

    bad = []
    for mid in ids:
        try:
            s, _, body = d.request("GET", f"/api/models/{mid}", timeout=60)
        except (OSError, http.client.HTTPException) as e:
            bad.append((mid, f"GET /api/models/{mid}: {e}"))
            continue
        meta = vtd.json_body(body)
        if s != 200 or not isinstance(meta, dict) or meta.get("id") != mid:
            bad.append((mid, f"GET /api/models/{mid}: {s} {body[:200]!r}"))
            continue
        up = st.created.get(mid) or st.uploads.get(meta.get("name"))
        if up is None:
            bad.append((mid, f"listed but no upload of this run is named {meta.get('name')!r}"))
            continue
        if meta.get("name") != up.tag:
            bad.append((mid, f"named {meta.get('name')!r}, its 201 was for {up.tag}"))
            continue
        if mid not in st.created:
            if up.status is not None:
                bad.append((mid, f"published although its upload {up.tag} was answered "
                                 f"{up.status} {up.reply[:200]!r}"))
                continue
            if mid not in st.unannounced:
                st.unannounced[mid] = f"{up.tag}, seen at {label}"
        exp = expected_for(st, mid, up)
        if exp is None:
            bad.append((mid, "no expected bytes"))
            continue
        full = final or mid not in st.verified or exp["model.bin"][0] < (1 << 20) or \
            (rnd + int(hashlib.sha256(mid.encode()).hexdigest()[:4], 16)) % 4 == 0
        for name in FILES:
            method = "GET" if full or name == "model.gltf" else "HEAD"
            try:
                s, h, body = d.request(method, f"/api/models/{mid}/{name}", timeout=60)
            except (OSError, http.client.HTTPException) as e:
                bad.append((mid, f"{method} {name}: {e}"))
                continue
            if method == "HEAD":
                if s != 200 or h.get("content-length") != str(exp[name][0]):
                    bad.append((mid, f"{up.tag} HEAD {name}: status {s}, length "
                                     f"{h.get('content-length')} != {exp[name][0]}"))
            elif s != 200 or digest(body) != exp[name]:
                bad.append((mid, f"{up.tag} {name}: status {s}, {digest(body)} != {exp[name]}"))
        if mid in st.verified:
            continue
        # First look at this model: its gzip copies (what browsers get) hold the same bytes.
        for name in ("model.gltf", "model.bin"):
            try:
                s, h, body = d.request("GET", f"/api/models/{mid}/{name}",
                                       headers={"Accept-Encoding": "gzip"}, timeout=60)
                if h.get("content-encoding") == "gzip":
                    body = gzip.decompress(body)
            except (OSError, http.client.HTTPException, EOFError, gzip.BadGzipFile) as e:
                bad.append((mid, f"{name} (gzip): {e}"))
                continue
            if s != 200 or digest(body) != exp[name]:
                bad.append((mid, f"{up.tag} {name} (gzip): status {s}, "
                                 f"{digest(body)} != {exp[name]}"))
        st.verified.add(mid)
    checks.check(f"{label}: all {len(ids)} listed models are served whole", not bad, bad)
    return checks.failed - before


# ---- One round ------------------------------------------------------------------------------

def plan_round(rnd, calibration=False):
    """Five uploads: the big grid, one of each small kind and one more; some slow, some
    starting a little later (for the calibration: all at once, none slow)."""
    def is_slow(p):
        return not calibration and rng.random() < p
    ups = [Upload(rnd, "big", is_slow(0.5))]
    for kind in ("multipart", "raw", "zip"):
        ups.append(Upload(rnd, kind, is_slow(0.4)))
    ups.append(Upload(rnd, rng.choice(("multipart", "raw", "zip")), is_slow(0.4)))
    rng.shuffle(ups)
    for u in ups:
        u.start_after = 0.0 if calibration else rng.choice((0.0, 0.0, rng.uniform(0.0, 0.2)))
    return ups


def plan_span(ups, answer_time):
    """About how long this round's uploads take, from the calibration's times of an answer
    after the body (conversion and commit, with five uploads queued for two converters) and
    the round's start delays and slow pieces."""
    est = max(u.start_after + sum(p for _, _, p in u.pieces) + answer_time[u.kind]
              for u in ups)
    return max(est, 0.2) * 1.1


def run_uploads(st, d, ups, kill_after, label):
    """Starts the uploads, kills the daemon after kill_after seconds (None: lets them all
    finish). Returns what was seen at the kill: phases and live workers."""
    for u in ups:
        st.uploads[u.tag] = u
    threads = [threading.Thread(target=u.run, args=(d.port,), daemon=True) for u in ups]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    seen = {}
    if kill_after is None:
        for t in threads:
            t.join(timeout=120)
        seen["elapsed"] = time.monotonic() - t0
    else:
        time.sleep(max(0.0, kill_after - (time.monotonic() - t0)))
        seen["phases"] = [u.phase for u in ups]
        seen["workers"] = len(workers_of(st.data))
        d.kill()
        seen["elapsed"] = time.monotonic() - t0
        for t in threads:
            t.join(timeout=90)
    hung = [u.tag for u, t in zip(ups, threads) if t.is_alive()]
    checks.check(f"{label}: every upload client finished", not hung, hung)
    for u in ups:
        if u.status == 201 and id_valid(u.id):
            st.created[u.id] = u
            if u.fetched:
                expected_for(st, u.id, u)
    return seen


def check_answers(label, ups, killed):
    """Every answer that came is a 201 (these uploads are all valid); right after it, its
    files were served."""
    wrong = [(u.tag, u.status, u.reply[:300]) for u in ups
             if u.status is not None and (u.status != 201 or not id_valid(u.id))]
    checks.check(f"{label}: every answer is a 201 with an id", not wrong, wrong)
    unserved = [(u.tag, u.fetch_status) for u in ups
                if u.status == 201 and any(s != 200 for s in u.fetch_status.values())]
    checks.check(f"{label}: a model is served right after its 201", not unserved, unserved)
    if not killed:
        missing = [u.tag for u in ups if u.status != 201]
        checks.check(f"{label}: without a kill every upload gets a 201", not missing,
                     [(u.tag, u.status, u.error) for u in ups if u.status != 201])


def sanitizer_report(d):
    log = d.log()
    for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:", "UndefinedBehavior"):
        i = log.find(marker)
        if i >= 0:
            return log[max(0, i - 200):i + 1500]
    return None


def start(data, what):
    """The daemon on data, or None (a failed check) when it does not start."""
    try:
        return vtd.Daemon(data=data).start()
    except RuntimeError as e:
        checks.check(what, False, e)
        return None


def main():
    print(f"crash-safety: seed {SEED} (CRASH_SEED={SEED} repeats the plan), {ROUNDS} rounds, "
          f"grid OBJ {len(GRID) / 1e6:.1f} MB", flush=True)
    t_start = time.monotonic()
    top = tempfile.mkdtemp(prefix="vitrined-crash-")
    data = os.path.join(top, "data")
    st = State(data)
    d = None
    coverage = {"sending": 0, "sent": 0, "workers": 0, "201": 0, "none": 0}
    try:
        # Calibration: one batch without a kill, to size the kill delays to this machine
        # (an AddressSanitizer build is several times slower).
        d = vtd.Daemon(data=data).start()
        verify(st, d, "start")
        ups = plan_round(0, calibration=True)
        seen = run_uploads(st, d, ups, None, "calibration")
        check_answers("calibration", ups, False)
        # The assumption the byte comparison rests on: the server's files are the converter's.
        same = all(converter_output(u) == {n: digest(u.fetched.get(n, b"")) for n in FILES}
                   for u in ups if u.status == 201)
        checks.check("calibration: the server's model files are `vitrine convert`'s", same,
                     [(u.tag, converter_output(u), {n: digest(u.fetched.get(n, b""))
                                                    for n in FILES}) for u in ups])
        answer_time = {}
        for u in ups:
            if u.t_answer is not None:
                answer_time[u.kind] = max(answer_time.get(u.kind, 0.0), u.t_answer - u.t_sent)
        for kind in ("big", "multipart", "raw", "zip"):
            answer_time.setdefault(kind, seen["elapsed"])
        print(f"calibration: 5 uploads at once took {seen['elapsed']:.2f}s; answers after the "
              f"body: " + ", ".join(f"{k} {v:.2f}s" for k, v in sorted(answer_time.items())),
              flush=True)
        d.kill()

        for rnd in range(1, ROUNDS + 1):
            ups = plan_round(rnd)
            span = plan_span(ups, answer_time)
            if rng.random() < 0.1:
                delay = rng.uniform(0.0, 0.03)  # on the headers
            else:
                delay = rng.uniform(0.02, span)  # bodies, conversions, commits, after
            label = f"round {rnd}"
            d = start(data, f"{label}: restart after SIGKILL")
            if d is None:
                break
            verify(st, d, f"{label} restart", rnd)
            seen = run_uploads(st, d, ups, delay, label)
            rep = sanitizer_report(d)
            checks.check(f"{label}: no sanitizer report", rep is None, rep)
            check_answers(label, ups, True)
            for u in ups:  # the kill range follows what this machine does
                if u.t_answer is not None:
                    answer_time[u.kind] = max(answer_time[u.kind], u.t_answer - u.t_sent)
            gone = vtd.wait_until(lambda: not workers_of(data), timeout=5)
            checks.check(f"{label}: no vitrined-worker outlives the daemon", gone,
                         workers_of(data))
            if not gone:
                for pid in workers_of(data):  # ours: started by the daemon this test ran
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except OSError:
                        pass
            phases = seen["phases"]
            coverage["sending"] += "sending" in phases
            coverage["sent"] += "sent" in phases
            coverage["workers"] += seen["workers"] > 0
            got = [f"{u.describe()}:{u.id[:8]}" for u in ups if u.status == 201]
            coverage["201"] += len(got)
            coverage["none"] += sum(u.status is None for u in ups)
            print(f"round {rnd:2d}: kill at {delay:.3f}s of {span:.2f}s; at the kill "
                  f"{phases.count('waiting')} waiting, {phases.count('sending')} sending, "
                  f"{phases.count('sent')} converting, {phases.count('done')} done, "
                  f"{seen['workers']} worker(s); 201: {', '.join(got) or 'none'}", flush=True)

        d = start(data, "final restart")
        if d is None:
            return checks.done()
        verify(st, d, "final restart", final=True)
        rc = d.stop(signal.SIGTERM)
        checks.check("SIGTERM stops the daemon with status 0", rc == 0, rc)
        rep = sanitizer_report(d)
        checks.check("final: no sanitizer report", rep is None, rep)
        d = None

        print(f"coverage: kills mid-body in {coverage['sending']} rounds, during conversion or "
              f"commit in {coverage['sent']} ({coverage['workers']} with a worker running); "
              f"{coverage['201']} uploads got a 201, {coverage['none']} no answer; "
              f"{len(st.unannounced)} committed without a delivered 201 "
              f"{sorted(st.unannounced.values())}", flush=True)
        checks.check("some kills landed while a body was arriving", coverage["sending"] > 0,
                     coverage)
        checks.check("some kills landed while a worker was converting", coverage["workers"] > 0,
                     coverage)
        checks.check("some uploads got a 201 before the kill", coverage["201"] > 0, coverage)
        checks.check("some uploads were cut off by the kill", coverage["none"] > 0, coverage)
        checks.check(f"{ROUNDS} rounds of SIGKILL", ROUNDS >= 25, ROUNDS)
    finally:
        if d is not None:
            d.kill()
        if os.environ.get("CRASH_KEEP") == "1":
            print(f"data kept in {data}")
        else:
            shutil.rmtree(top, ignore_errors=True)
    print(f"crash-safety: seed {SEED}, {time.monotonic() - t_start:.1f}s", flush=True)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
