"""check_deploy.py (g): vitrined under strace with the example config (an upload, a listing, a
download, SIGTERM), every system call, socket family, mapping and write it and its worker make
checked against the unit's SystemCallFilter, RestrictAddressFamilies, MemoryDenyWriteExecute,
RestrictNamespaces and ProtectSystem."""
import os
import re
import select
import shutil
import signal
import subprocess

from vitrine_test import vtd
from vitrine_test.deploy import EXAMPLE, VITRINED, check, skip, clean_env, run


# ---- (g): the sandbox against what vitrined does ------------------------------------------------

def syscall_groups(analyze):
    rc, out, _ = run([analyze, "syscall-filter", "--no-pager"])
    if rc != 0:
        return None
    groups, cur = {}, None
    for line in out.splitlines():
        if line.startswith("@"):
            cur = line.split()[0]
            groups[cur] = []
        elif cur and line.strip() and not line.strip().startswith("#"):
            groups[cur].append(line.strip())

    def expand(name, seen):
        if not name.startswith("@"):
            return {name}
        if name in seen:
            return set()
        seen.add(name)
        out = set()
        for x in groups.get(name, []):
            out |= expand(x, seen)
        return out

    return lambda name: expand(name, set())


def allowed_syscalls(svc, expand):
    allowed = None
    for line in svc.get("SystemCallFilter", []):
        deny = line.startswith("~")
        names = set()
        for n in line.lstrip("~").split():
            names |= expand(n)
        if deny:
            allowed = (allowed if allowed is not None else set()) - names
        else:
            allowed = (allowed or set()) | names
    return allowed


def descendants(trace, roots):
    """roots and every thread or process they started (clone, fork, vfork), from strace -f."""
    kids = {}
    for t in trace:
        m = re.match(r"^(\d+)\s+(?:clone3?|v?fork)\(.*\)\s+=\s+(\d+)", t)
        if m:
            kids.setdefault(int(m.group(1)), []).append(int(m.group(2)))
    out, todo = set(), list(roots)
    while todo:
        p = todo.pop()
        if p not in out:
            out.add(p)
            todo.extend(kids.get(p, []))
    return out


def children(pid):
    """The processes whose parent is pid."""
    out = []
    for d in os.listdir("/proc"):
        try:
            with open(f"/proc/{d}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out.append(int(d))
    return out


def check_sandbox(svc, tmp):
    strace = shutil.which("strace")
    if not strace:
        skip("sandbox vs. vitrined's system calls", "strace is not installed")
        return
    data = os.path.join(tmp, "sandbox-data")
    log = os.path.join(tmp, "strace.log")
    cmd = [strace, "-f", "-qq", "-y", "-o", log, VITRINED, "--config", EXAMPLE,
           "--listen", "127.0.0.1:0", "--data", data]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         # LeakSanitizer cannot run under ptrace: off for this run.
                         env=clean_env({"VITRINED_TOKEN": "t0ken",
                                        "ASAN_OPTIONS": os.environ.get("ASAN_OPTIONS", "") +
                                        ":detect_leaks=0"}), cwd=tmp)
    ready, _, _ = select.select([p.stdout], [], [], 60)
    line = p.stdout.readline() if ready else ""
    if "http://" not in line:
        for pid in children(p.pid):
            os.kill(pid, signal.SIGKILL)
        p.kill()
        out, err = p.communicate()
        skip("sandbox vs. vitrined's system calls", f"vitrined under strace did not start "
             f"(ptrace not permitted?): {(line + err).strip()[:300]}")
        return
    port = int(line.rsplit(":", 1)[1].strip().rstrip("/"))
    ctype, body = vtd.multipart(vtd.sample_files())
    st, _, b = vtd.request(port, "POST", "/api/models", body,
                           {"Content-Type": ctype, "Authorization": "Bearer t0ken"})
    doc = vtd.json_body(b) or {}
    ok = st == 201
    st2, _, _ = vtd.request(port, "GET", "/api/models?limit=1")
    st3, _, _ = vtd.request(port, "GET", (doc.get("urls") or {}).get("gltf", "/"))
    # SIGTERM to vitrined itself (strace would only detach); strace exits with its status.
    tracee = children(p.pid)
    for pid in tracee:
        os.kill(pid, signal.SIGTERM)
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        for pid in tracee:
            os.kill(pid, signal.SIGKILL)
        p.kill()
        _, err = p.communicate()
    check("under strace with the example config: upload 201, list 200, download 200, "
          "SIGTERM exits 0", ok and st2 == 200 and st3 == 200 and p.returncode == 0,
          f"{st} {b[:200]} {st2} {st3} rc={p.returncode} {err[-500:]}")
    with open(log, errors="replace") as f:
        trace = f.read().splitlines()
    calls = [m for m in (re.match(r"^\d+\s+([a-z0-9_]+)\((.*)", t) for t in trace) if m]
    check("strace saw the worker run", any(c.group(1) == "execve" and "vitrined-worker" in
                                           c.group(2) for c in calls))
    names = {c.group(1) for c in calls}

    analyze = shutil.which("systemd-analyze")
    expand = syscall_groups(analyze) if analyze else None
    if expand is None:
        skip("SystemCallFilter allows every call vitrined made",
             "systemd-analyze syscall-filter is not available")
    else:
        allowed = allowed_syscalls(svc, expand)
        denied = sorted(names - allowed) if allowed is not None else []
        check(f"SystemCallFilter allows all {len(names)} system calls vitrined and its worker "
              "made", allowed is not None and not denied, f"denied: {denied}")

    fams = set(" ".join(svc.get("RestrictAddressFamilies", [])).split())
    used = {m.group(1) for c in calls if c.group(1) in ("socket", "socketpair")
            for m in [re.match(r"(AF_\w+)", c.group(2))] if m}
    check(f"RestrictAddressFamilies allows the sockets made ({', '.join(sorted(used))})",
          used <= fams, f"used {used}, allowed {fams}")
    # Writable+executable memory only in the thumbnail renderer (llvmpipe's JIT), which is why
    # the unit has no MemoryDenyWriteExecute; vitrined and its converters make none.
    renderers = descendants(trace, {int(t.split()[0]) for t in trace
                                    if re.match(r"^\d+\s+execve\(", t) and "vitrined-render" in t})
    wx = [c.group(0) for c in calls if c.group(1) in ("mmap", "mprotect", "pkey_mprotect")
          and "PROT_WRITE" in c.group(2) and "PROT_EXEC" in c.group(2)
          and int(c.group(0).split()[0]) not in renderers]
    check("no writable+executable mapping outside the thumbnail renderer", not wx, wx[:3])
    ns = [c.group(0) for c in calls if c.group(1) in ("unshare", "setns") or
          (c.group(1).startswith("clone") and "CLONE_NEW" in c.group(2))]
    check("RestrictNamespaces: no namespace created", not ns, ns[:3])

    # ProtectSystem=strict: every write lands in the store (the StateDirectory).
    writes = []
    root = os.path.realpath(data)
    path_re = re.compile(r'(?:(?:AT_FDCWD|-?\d+)<([^>]*)>,\s*)?"((?:[^"\\]|\\.)*)"')
    for c in calls:
        name, args = c.group(1), c.group(2)
        if name in ("open", "openat", "openat2", "creat"):
            if name != "creat" and not re.search(r"O_(WRONLY|RDWR|CREAT|TRUNC)", args):
                continue
        elif name not in ("mkdir", "mkdirat", "rename", "renameat", "renameat2", "unlink",
                          "unlinkat", "rmdir", "link", "linkat", "symlink", "symlinkat",
                          "truncate", "chmod", "fchmodat", "mknod", "mknodat", "utimensat"):
            continue
        for base, arg in path_re.findall(args):
            if name == "openat" and base and arg == "":
                continue
            full = arg if arg.startswith("/") else os.path.join(base or tmp, arg)
            full = os.path.normpath(full)
            if full != root and not full.startswith(root + "/") and full != "/dev/null":
                writes.append(f"{name}: {full}")
    check("ProtectSystem=strict: every write is inside the store", not writes, writes[:5])
