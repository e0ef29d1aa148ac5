"""What the daemon's API tests (tests/integration/run_server.py and its server_*.py groups)
share: their one Checks, the store as published, `vitrine convert` for reference files, uploads
raw and zipped, a raw socket, the daemon's converter processes, a big OBJ and a call in the
background."""
import os
import socket
import subprocess
import tempfile
import threading

from vitrine_test import vtd

C = vtd.Checks()
check = C.check
jb = vtd.json_body
ROOT = vtd.SOURCE_ROOT
WORKER = os.environ.get("VITRINED_WORKER_BIN") or os.path.join(
    os.path.dirname(vtd.VITRINED), "vitrined-worker")


def asan_build():
    with open(WORKER, "rb") as f:
        return b"__asan_init" in f.read()


def store_state(data):
    """What is published: {id: sorted file names} (the store is 'unchanged' when equal). The
    thumbnails in each model's thumbs/ are a cache, rendered in the background: not counted."""
    models = os.path.join(data, "models")
    out = {}
    for m in sorted(os.listdir(models)) if os.path.isdir(models) else []:
        files = []
        for dp, dirs, fs in os.walk(os.path.join(models, m)):
            if dp == os.path.join(models, m) and "thumbs" in dirs:
                dirs.remove("thumbs")
            files += [os.path.relpath(os.path.join(dp, f), os.path.join(models, m)) for f in fs]
        out[m] = sorted(files)
    return out


def convert(files, obj, glb=False):
    """`vitrine convert` of [(name, bytes)] written into a temp folder: {file: bytes}."""
    with tempfile.TemporaryDirectory(prefix="vt-ref-") as t:
        src = os.path.join(t, "src")
        for name, data in files:
            p = os.path.join(src, name)
            os.makedirs(os.path.dirname(p), exist_ok=True)
            open(p, "wb").write(data)
        out = os.path.join(t, "out")
        args = [vtd.VITRINE, "convert", os.path.join(src, obj), "-o", out, "-q"]
        r = subprocess.run(args + (["--glb"] if glb else []), capture_output=True)
        if r.returncode != 0:
            return None
        return {f: open(os.path.join(out, f), "rb").read() for f in os.listdir(out)}


def convert_path(path, glb=False):
    with tempfile.TemporaryDirectory(prefix="vt-ref-") as t:
        r = subprocess.run([vtd.VITRINE, "convert", path, "-o", t, "-q"] +
                           (["--glb"] if glb else []), capture_output=True)
        if r.returncode != 0:
            return None, r.stderr.decode(errors="replace")
        return {f: open(os.path.join(t, f), "rb").read() for f in os.listdir(t)}, ""


def get(d, path, headers=None):
    return d.request("GET", path, headers=headers)


def upload_raw(d, data, ctype="model/obj", query="", headers=None):
    h = {"Content-Type": ctype}
    h.update(headers or {})
    return d.request("POST", "/api/models" + query, data, h)


def upload_zip(d, entries, query="", headers=None):
    h = {"Content-Type": "application/zip"}
    h.update(headers or {})
    return d.request("POST", "/api/models" + query, vtd.zip_bytes(entries), h)


def raw_socket(port, data, read=True, timeout=10):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(data)
    out = b""
    if read:
        try:
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                out += chunk
                if b"\r\n\r\n" in out:
                    head, _, rest = out.partition(b"\r\n\r\n")
                    cl = [l for l in head.split(b"\r\n") if l.lower().startswith(b"content-length:")]
                    if cl and len(rest) >= int(cl[0].split(b":")[1]):
                        break
        except (socket.timeout, ConnectionResetError):
            pass
    s.close()
    return out


def status_of(resp):
    try:
        return int(resp.split(b" ", 2)[1])
    except (IndexError, ValueError):
        return 0


def worker_pids(daemon_pid):
    """vitrined-worker processes started by this daemon."""
    out = []
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            stat = open(f"/proc/{p}/stat").read()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            cmd = open(f"/proc/{p}/cmdline", "rb").read()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == daemon_pid and b"vitrined-worker" in cmd:
            out.append(int(p))
    return out


def big_obj(quads=150_000):
    """A grid of quads, a few MB of OBJ text: long enough to catch a conversion in flight."""
    n = int(quads ** 0.5) + 1
    lines = [f"v {x} {(x * y) % 7 * 0.01:.2f} {y}" for y in range(n) for x in range(n)]
    for y in range(n - 1):
        for x in range(n - 1):
            a = y * n + x + 1
            lines.append(f"f {a} {a + 1} {a + n + 1} {a + n}")
    return ("\n".join(lines) + "\n").encode()


def in_background(fn, *args):
    box = {}

    def run():
        try:
            box["result"] = fn(*args)
        except Exception as e:  # noqa: BLE001 - reported by the check that reads box
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, box
