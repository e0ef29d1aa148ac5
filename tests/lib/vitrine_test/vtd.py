"""Shared by the integration suites: start the real vitrined on port 0 with a temp data
directory, talk HTTP to it, build upload bodies, count checks, and run a file's groups."""
import http.client
import io
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import zipfile

# tests/lib/vitrine_test/vtd.py: four levels below the source root.
SOURCE_ROOT = os.environ.get("VITRINE_SOURCE_ROOT", os.path.abspath(os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "..", "..")))
SAMPLE_DIR = os.path.join(SOURCE_ROOT, "tests", "fixtures", "sample")


def binary(env_name, *fallback):
    """A built program: from the environment meson sets, else a path under build/."""
    p = os.environ.get(env_name)
    if p:
        return p
    return os.path.join(SOURCE_ROOT, "build", *fallback)


VITRINED = binary("VITRINED", "server", "vitrined")
VITRINE = binary("VITRINE", "converter", "tools", "vitrine")


def corpus_dir():
    """../shared/corpus (or VITRINE_CORPUS), or None when this machine has none."""
    d = os.environ.get("VITRINE_CORPUS") or os.path.join(SOURCE_ROOT, "..", "shared", "corpus")
    return d if os.path.isdir(d) else None


class Checks:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def check(self, name, cond, detail=""):
        if cond:
            self.passed += 1
            print(f"ok   {name}", flush=True)
        else:
            self.failed += 1
            print(f"FAIL {name}: {str(detail)[:600]}", flush=True)
        return cond

    def done(self):
        print(f"{self.passed} passed, {self.failed} failed", flush=True)
        return 1 if self.failed else 0


def run_groups(groups, checks, argv=None):
    """main() of a test file whose checks fall into groups of unrelated behaviour, each a
    meson test() of its own. groups: {name: function}, run in order. With no argument every
    group runs (by hand); `--group NAME` (repeatable) runs only those; `--list-groups` prints
    the names, one a line (tests/integration/meson.build checks its table against them, so
    that every check runs exactly once across the tests). A group that raises is one failed
    check and the others still run. Returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--list-groups"]:
        print("\n".join(groups))
        return 0
    chosen = []
    while argv:
        if argv[0] == "--group" and len(argv) > 1 and argv[1] in groups:
            chosen.append(argv[1])
            argv = argv[2:]
        else:
            print(f"usage: {os.path.basename(sys.argv[0])} [--list-groups | --group NAME...]; "
                  f"groups: {', '.join(groups)} (got {' '.join(argv)!r})", file=sys.stderr)
            return 2
    for name in chosen or list(groups):
        print(f"== {name}", flush=True)
        try:
            groups[name]()
        except Exception as e:  # noqa: BLE001 - a crash of one group is a failure, not an abort
            import traceback
            traceback.print_exc()
            checks.check(f"{name} ran to the end", False, repr(e))
    return checks.done()


class Daemon:
    """vitrined on 127.0.0.1:0 with data in `data` (a temp dir by default). Its stderr (the
    request log) is collected in self.log; start() returns once the port is printed."""

    def __init__(self, data=None, args=(), env=None, listen="127.0.0.1:0"):
        self._tmp = None
        if data is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="vitrined-")
            data = os.path.join(self._tmp.name, "data")
        self.data = data
        self.args = list(args)
        self.env = env
        self.listen = listen
        self.proc = None
        self.port = 0
        self.log_lines = []
        self._reader = None

    def start(self, timeout=60):
        env = dict(os.environ)
        env.update(self.env or {})
        self.proc = subprocess.Popen(
            [VITRINED, "--listen", self.listen, "--data", self.data] + self.args,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.log_lines = []
        self._reader = threading.Thread(target=self._read_log, daemon=True)
        self._reader.start()
        line = self.proc.stdout.readline()
        if "http://" not in line:
            self.proc.wait(timeout=timeout)
            self._reader.join(timeout=5)
            raise RuntimeError(f"vitrined did not start: {line!r} {self.log()[-2000:]}")
        self.port = int(line.rsplit(":", 1)[1].strip().rstrip("/"))
        return self

    def _read_log(self):
        for line in self.proc.stderr:
            self.log_lines.append(line)

    def log(self):
        return "".join(self.log_lines)

    def url(self, path=""):
        return f"http://127.0.0.1:{self.port}{path}"

    def stop(self, sig=signal.SIGTERM, timeout=30):
        """Signals the daemon and waits; returns its exit status (None if it had to be
        killed)."""
        if not self.proc or self.proc.poll() is not None:
            return self.proc.returncode if self.proc else None
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            rc = None
        if self._reader:
            self._reader.join(timeout=5)
        return rc

    def kill(self):
        return self.stop(signal.SIGKILL)

    def cleanup(self):
        self.stop()
        if self._tmp:
            self._tmp.cleanup()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.cleanup()

    def request(self, method, path, body=None, headers=None, timeout=120, source=None):
        return request(self.port, method, path, body, headers, timeout, source)


def request(port, method, path, body=None, headers=None, timeout=120, source=None):
    """One request on a fresh connection. Returns (status, headers with lowercase names,
    body bytes). `source` binds the client to an address (e.g. 127.0.0.2)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout,
                                   source_address=(source, 0) if source else None)
    c.putrequest(method, path, skip_accept_encoding=True)
    hdrs = dict(headers or {})
    if body is not None and not any(k.lower() in ("content-length", "transfer-encoding")
                                    for k in hdrs):
        hdrs["Content-Length"] = str(len(body))
    for k, v in hdrs.items():
        c.putheader(k, v)
    c.endheaders()
    if body is not None and any(k.lower() == "transfer-encoding" and "chunked" in v.lower()
                                for k, v in hdrs.items()):
        # Chunked: the body in 64 KiB chunks, then the last (empty) chunk.
        try:
            for i in range(0, len(body), 65536):
                part = body[i:i + 65536]
                c.send(b"%x\r\n" % len(part) + part + b"\r\n")
            c.send(b"0\r\n\r\n")
        except (BrokenPipeError, ConnectionResetError):
            pass  # answered (and closed) before the end: read the answer
    elif body is not None:
        try:
            c.send(body)
        except (BrokenPipeError, ConnectionResetError):
            pass
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, dict((k.lower(), v) for k, v in r.getheaders()), data


def json_body(data):
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None


def multipart(files, fields=None, boundary=None):
    """A multipart/form-data body as browsers and curl -F send it. files: [(filename, bytes)]
    sent as field "file". Returns (content_type, body)."""
    boundary = boundary or "vitrine-" + uuid.uuid4().hex
    out = io.BytesIO()
    for k, v in (fields or {}).items():
        out.write(f"--{boundary}\r\nContent-Disposition: form-data; name=\"{k}\"\r\n\r\n"
                  .encode())
        out.write(v.encode() if isinstance(v, str) else v)
        out.write(b"\r\n")
    for name, data in files:
        if isinstance(name, str):
            name = name.encode()
        out.write(f"--{boundary}\r\n".encode())
        out.write(b'Content-Disposition: form-data; name="file"; filename="' + name + b'"\r\n')
        out.write(b"Content-Type: application/octet-stream\r\n\r\n")
        out.write(data)
        out.write(b"\r\n")
    out.write(f"--{boundary}--\r\n".encode())
    return f"multipart/form-data; boundary={boundary}", out.getvalue()


def zip_bytes(entries, compression=zipfile.ZIP_DEFLATED):
    """A zip archive of [(name, bytes)]."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as z:
        for name, data in entries:
            z.writestr(name, data)
    return buf.getvalue()


def upload_multipart(d, files, fields=None, headers=None):
    ctype, body = multipart(files, fields)
    h = {"Content-Type": ctype}
    h.update(headers or {})
    return d.request("POST", "/api/models", body, h)


def sample_files():
    """The sample vase model: [(name, bytes)] of its OBJ, MTL and texture."""
    return [(n, open(os.path.join(SAMPLE_DIR, n), "rb").read())
            for n in ("vase.obj", "vase.mtl", "checker.png")]


def list_ids(d):
    st, _, body = d.request("GET", "/api/models?limit=100")
    ids = []
    doc = json_body(body) or {}
    ids += [m["id"] for m in doc.get("models", [])]
    while doc.get("next"):
        st, _, body = d.request("GET", doc["next"])
        doc = json_body(body) or {}
        ids += [m["id"] for m in doc.get("models", [])]
    return ids


def free_port():
    """A TCP port on 127.0.0.1 that was free a moment ago (for servers that need one given)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def vm_rss(pid):
    """A process's resident memory in bytes (VmRSS), 0 when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def wait_until(pred, timeout=10.0, step=0.05):
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


if __name__ == "__main__":
    sys.exit("a module for the test suites: import vitrine_test.vtd")
