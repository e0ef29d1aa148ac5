"""The converter-isolation group: a converter that crashes, hangs, runs past its CPU time or its
memory; its environment; Landlock; 503 busy when no converter is free. Run by run_server.py
(`--group NAME`)."""
import gzip
import os
import signal
import subprocess
import tempfile
import time

from vitrine_test import vtd
from vitrine_test.server import (check, jb, WORKER, asan_build, store_state, upload_raw,
                                 worker_pids, big_obj, in_background)


# ---- Isolation of the converter ---------------------------------------------------------------

def isolation_tests():
    big = big_obj()
    with vtd.Daemon(args=["--workers", "1", "--queue", "0", "--convert-timeout", "3"],
                    env={"SECRET_OF_THE_DAEMON": "x"}) as d:
        data = d.data
        # A converter that crashes: kill it with SIGSEGV while it converts.
        t, box = in_background(upload_raw, d, big)
        pids = []
        vtd.wait_until(lambda: pids.extend(worker_pids(d.proc.pid)) or pids, 20, 0.005)
        if pids:
            os.kill(pids[0], signal.SIGSTOP)  # hold it so the next checks see it busy
            env = [e.split(b"=", 1)[0] for e in
                   open(f"/proc/{pids[0]}/environ", "rb").read().split(b"\0") if e]
            check("the converter gets a clean environment (no token, nothing of the daemon's)",
                  b"PATH" in env and b"SECRET_OF_THE_DAEMON" not in env and
                  all(k in (b"PATH", b"LANG", b"TZ") or k.startswith(b"LC_") or
                      k.endswith(b"SAN_OPTIONS") for k in env), env)
        # One converter, no queue: the next upload is refused with 503 and Retry-After.
        st, h, body = vtd.upload_multipart(d, vtd.sample_files())
        check("all converters busy and no queue: 503 busy with Retry-After",
              st == 503 and h.get("retry-after", "").isdigit() and
              (jb(body) or {}).get("error") == "busy", f"{st} {h} {body[:200]}")
        if pids:
            os.kill(pids[0], signal.SIGSEGV)
            os.kill(pids[0], signal.SIGCONT)
        t.join(60)
        st, h, body = box.get("result", (0, {}, b""))
        # (AddressSanitizer catches the SIGSEGV, reports it and aborts: signal 6 there.)
        check("a converter that crashes: 422 converter_crashed naming the signal",
              bool(pids) and st == 422 and (jb(body) or {}).get("error") == "converter_crashed"
              and (b"signal 11" in body or (asan_build() and b"signal 6" in body)),
              f"{pids} {st} {body[:300]}")
        check("the crashed upload left nothing", store_state(data) == {} and
              os.listdir(os.path.join(data, "tmp")) == [], store_state(data))
        # A converter that hangs: stopped, it is killed at convert-timeout.
        t, box = in_background(upload_raw, d, big)
        pids = []
        vtd.wait_until(lambda: pids.extend(worker_pids(d.proc.pid)) or pids, 20, 0.005)
        if pids:
            os.kill(pids[0], signal.SIGSTOP)
        t0 = time.time()
        t.join(60)
        st, h, body = box.get("result", (0, {}, b""))
        check("a converter that hangs: 503 timeout after convert-timeout, with Retry-After",
              bool(pids) and st == 503 and (jb(body) or {}).get("error") == "timeout" and
              "retry-after" in h and time.time() - t0 < 30, f"{st} {body[:200]}")
        check("no converter left behind", vtd.wait_until(
            lambda: not worker_pids(d.proc.pid), 5), worker_pids(d.proc.pid))
        st, h, body = vtd.upload_multipart(d, vtd.sample_files())
        check("after a crash and a hang the next upload converts", st == 201, st)

    # Landlock: the worker cannot read outside its stage.
    with tempfile.TemporaryDirectory(prefix="vt-probe-") as t:
        stage = os.path.join(t, "stage")
        os.makedirs(stage)
        secret = os.path.join(t, "secret.txt")
        open(secret, "w").write("x")
        r = subprocess.run([WORKER, stage, "--probe", secret], capture_output=True, text=True)
        if r.returncode == 3:
            print(f"skip Landlock: this kernel has none ({r.stdout.strip()})")
        else:
            check("the converter cannot read a file outside its upload (Landlock)",
                  r.returncode == 0 and "Permission denied" in r.stdout, r.stdout + r.stderr)
            r = subprocess.run([WORKER, stage, "--probe", os.path.join(stage, "x")],
                               capture_output=True, text=True)
            check("...while its own directory stays open to it ('No such file', not denied)",
                  "No such file" in r.stdout, r.stdout)
        with vtd.Daemon() as d:
            check("vitrined says at start whether converters are confined",
                  vtd.wait_until(lambda: "converters are confined by Landlock" in d.log() or
                                 (r.returncode == 3 and "no Landlock" in d.log()), 5),
                  d.log()[:500])

    # CPU time: a model whose conversion needs more than one CPU second, highly compressible.
    faces = gzip.compress(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 40_000_000, 1)
    with vtd.Daemon(args=["--convert-cpu", "1", "--convert-timeout", "120",
                          "--max-inflated", "1G", "--threads", "1"]) as d:
        st, h, body = upload_raw(d, faces, ctype="application/gzip")
        check("past convert-cpu: 422 cpu_limit",
              st == 422 and (jb(body) or {}).get("error") == "cpu_limit", f"{st} {body[:200]}")
        check("the CPU-limited upload left nothing", store_state(d.data) == {}, "")
    if asan_build():
        print("skip convert-memory: AddressSanitizer builds reserve terabytes of address space, "
              "so the worker sets no RLIMIT_AS there")
    else:
        with vtd.Daemon(args=["--convert-memory", "64M", "--max-inflated", "1G"]) as d:
            st, h, body = upload_raw(d, faces, ctype="application/gzip")
            check("past convert-memory: 422 nomem, the server keeps serving",
                  st == 422 and (jb(body) or {}).get("error") == "nomem" and
                  d.request("GET", "/api/models")[0] == 200, f"{st} {body[:200]}")
