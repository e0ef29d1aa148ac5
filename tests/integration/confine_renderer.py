"""The thumbnail renderer is confined: the real vitrined (port 0, temp data directory, a token in
its environment) and the real vitrined-render it starts.

vitrined says at start whether its renderers are confined. The running renderer has
no_new_privs, never sees the token, and was told to read the store's models/ and scenes/ and
to write only DATA/cache/render-0/; its thumbnails still land in models/ID/thumbs/ and nothing
stays in its own directory. Then the proof: the same program, started as vitrined started it
(its command line and environment, read from /proc), is asked over its own protocol to write a
PNG into the model's folder, into Mesa's shader cache and into /tmp, and to read a copy of the
model outside the store: every one is refused with EACCES and nothing is made, while the same
job into its own directory succeeds. Where the kernel has no Landlock, vitrined's warning is
checked instead and the rest is skipped."""
import ctypes
import os
import shutil
import signal
import subprocess
import sys
import tempfile

from vitrine_test import png
from vitrine_test.vtd import Checks, Daemon, json_body, sample_files, upload_multipart, wait_until

checks = Checks()
check = checks.check
TOKEN = "confine-test-token-4b1d"


def landlock_abi():
    """The kernel's Landlock ABI version, 0 without Landlock (x86-64 and arm64: syscall 444)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.syscall.restype = ctypes.c_long
    v = libc.syscall(444, None, ctypes.c_size_t(0), ctypes.c_uint32(1))
    return v if v > 0 else 0


def renderer_pids(d):
    out = []
    for t in os.listdir(f"/proc/{d.proc.pid}/task"):
        try:
            kids = open(f"/proc/{d.proc.pid}/task/{t}/children").read().split()
        except OSError:
            continue
        for k in kids:
            try:
                if b"vitrined-render" in open(f"/proc/{k}/cmdline", "rb").read():
                    out.append(int(k))
            except OSError:
                pass
    return out


def proc_list(pid, what):
    return [a.decode() for a in open(f"/proc/{pid}/{what}", "rb").read().split(b"\0") if a]


def arg(argv, name):
    return [argv[i + 1] for i in range(len(argv) - 1) if argv[i] == name]


class Renderer:
    """vitrined-render started with argv and env, spoken to over its line protocol."""

    def __init__(self, argv, env):
        self.p = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  env=env, text=True)
        self.ready = self.p.stdout.readline().rstrip("\n")

    def render(self, gltf, out, root=None):
        line = f"render\t{gltf}\t{out}\t64\t64\t30\t20\tffffff" + (f"\t{root}" if root else "")
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        return self.p.stdout.readline().rstrip("\n")

    def close(self):
        self.p.stdin.close()
        try:
            self.p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()


def main():
    abi = landlock_abi()
    print(f"this kernel's Landlock ABI: {abi}")
    env = {"VITRINED_TOKEN": TOKEN}
    with Daemon(args=["--quiet"], env=env) as d:
        auth = {"Authorization": f"Bearer {TOKEN}"}
        st, h, body = upload_multipart(d, sample_files(), headers=auth)
        mid = (json_body(body) or {}).get("id")
        if not check("an upload with the token: 201", st == 201, (st, body[:300])):
            return checks.done()
        thumbs = os.path.join(d.data, "models", mid, "thumbs")
        wait_until(lambda: os.path.isdir(thumbs) and os.listdir(thumbs), timeout=60)
        log = d.log()
        if abi:
            check("vitrined says its renderers are confined by Landlock",
                  "thumbnail renderers are confined by Landlock" in log, log[-1500:])
        else:
            check("no Landlock here: vitrined warns that renderers are not confined",
                  "warning: thumbnail renderers are not confined" in log, log[-1500:])
        pids = renderer_pids(d)
        if not check("one renderer runs", len(pids) == 1, pids):
            return checks.done()
        pid = pids[0]
        status = open(f"/proc/{pid}/status").read()
        check("the renderer has no_new_privs", "NoNewPrivs:\t1" in status,
              [ln for ln in status.splitlines() if "NoNew" in ln])
        renv = proc_list(pid, "environ")
        check("the renderer's environment holds no token (nor any VITRINED_ setting)",
              not any(TOKEN in e or e.startswith("VITRINED_") for e in renv),
              [e.split("=")[0] for e in renv])
        argv = proc_list(pid, "cmdline")
        data = os.path.realpath(d.data)
        reads = [os.path.realpath(p) for p in arg(argv, "--read")]
        writes = [os.path.realpath(p) for p in arg(argv, "--write")]
        own = os.path.join(data, "cache", "render-0")
        check("it reads DATA/models and DATA/scenes and writes DATA/cache/render-0 only",
              sorted(reads) == [os.path.join(data, "models"), os.path.join(data, "scenes")]
              and writes == [own],
              f"{argv} (no --write: vitrined gives vtd_thumbs_config no data directory)")

        # Thumbnails made by vitrined through it: in the model's folder, none left behind.
        st, h, body = d.request("GET", f"/api/models/{mid}/thumbnail.png?w=96&yaw=10")
        check("a thumbnail request: 200, a 96x96 PNG",
              st == 200 and body[:8] == png.SIGNATURE and png.size(body) == (96, 96), st)
        check("its PNG is in models/ID/thumbs/ (moved there by vitrined)",
              len([f for f in os.listdir(thumbs) if f.startswith("96x96-")]) == 1,
              os.listdir(thumbs))
        left = os.listdir(own) if os.path.isdir(own) else None
        check("and nothing stays in the renderer's own directory", left == [], left)

        if not abi:
            print("skip the probes: this kernel has no Landlock")
            return checks.done()

        # The proof: a renderer started exactly as vitrined starts it, told to do what a
        # renderer taken over by a hostile image would try.
        renv_dict = dict(e.split("=", 1) for e in renv if "=" in e)
        r = Renderer(argv, renv_dict)
        try:
            check(f"the same renderer started by hand is ready and confined (landlock {abi})",
                  r.ready.startswith("ready\t") and r.ready.endswith(f"\tlandlock {abi}"),
                  r.ready)
            folder = os.path.join(data, "models", mid)
            gltf = os.path.join(folder, "model.gltf")
            answer = r.render(gltf, os.path.join(own, "probe.png"))
            check("a job into its own directory: ok, the PNG is there",
                  answer.startswith("ok\t") and os.path.exists(os.path.join(own, "probe.png")),
                  answer)
            os.unlink(os.path.join(own, "probe.png"))
            before = sorted(os.listdir(folder))
            answer = r.render(gltf, os.path.join(folder, "evil.png"))
            check("a job writing into the model's folder: refused (EACCES), nothing made",
                  answer.startswith("error\t") and "Permission denied" in answer and
                  sorted(os.listdir(folder)) == before, answer)
            answer = r.render(gltf, os.path.join(thumbs, "evil.png"))
            check("a job writing straight into models/ID/thumbs/: refused (EACCES)",
                  answer.startswith("error\t") and "Permission denied" in answer and
                  "evil.png" not in " ".join(os.listdir(thumbs)), answer)
            mesa = renv_dict.get("MESA_SHADER_CACHE_DIR")
            if mesa and os.path.isdir(mesa):
                answer = r.render(gltf, os.path.join(mesa, "evil.png"))
                check("a job writing into Mesa's shader cache: refused (EACCES)",
                      answer.startswith("error\t") and "Permission denied" in answer, answer)
            outside = tempfile.mkdtemp(prefix="vitrine-confine-")
            try:
                answer = r.render(gltf, os.path.join(outside, "evil.png"))
                check("a job writing outside the data directory: refused (EACCES)",
                      answer.startswith("error\t") and "Permission denied" in answer and
                      os.listdir(outside) == [], answer)
                copy = os.path.join(outside, "m")
                shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("thumbs"))
                answer = r.render(os.path.join(copy, "model.gltf"), os.path.join(own, "c.png"))
                check("a job reading a model outside the store: refused (EACCES)",
                      answer.startswith("error\t") and "Permission denied" in answer, answer)
                staged = os.path.join(data, "tmp", "confine-probe")
                shutil.copytree(copy, staged)
                try:
                    answer = r.render(os.path.join(staged, "model.gltf"),
                                      os.path.join(own, "t.png"))
                finally:
                    shutil.rmtree(staged, ignore_errors=True)
                check("... nor one in DATA/tmp, where uploads are converted (EACCES)",
                      answer.startswith("error\t") and "Permission denied" in answer, answer)
            finally:
                shutil.rmtree(outside, ignore_errors=True)
            answer = r.render(gltf, os.path.join(own, "again.png"))
            check("and it still renders into its own directory afterwards",
                  answer.startswith("ok\t"), answer)
        finally:
            r.close()
            for f in os.listdir(own):
                os.unlink(os.path.join(own, f))

        # A renderer killed in the middle of a job is replaced with its directory emptied.
        open(os.path.join(own, "leftover.png.XXXXXX"), "w").write("partial")
        os.kill(pid, signal.SIGKILL)
        check("a killed renderer is replaced",
              wait_until(lambda: renderer_pids(d) and pid not in renderer_pids(d), timeout=30))
        check("the new one starts with its directory emptied",
              wait_until(lambda: os.listdir(own) == [], timeout=30), os.listdir(own))
        st, h, body = d.request("GET", f"/api/models/{mid}/thumbnail.png?w=80")
        check("and thumbnails are served again", st == 200, st)
        check("the daemon is still up", d.proc.poll() is None)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
