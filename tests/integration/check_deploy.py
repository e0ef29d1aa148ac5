#!/usr/bin/env python3
"""deploy/ against the daemon it deploys, so that the examples cannot drift from the code:

(a) deploy/vitrined.conf parses, and its commented-out `# name = value` lines are the real
    defaults (uncommented in a temp copy they change nothing `--print-config` shows);
(b) every setting `vitrined --help` lists is in the example, and nothing else is;
(c) deploy/nginx/vitrine.conf's limits match the daemon's defaults (client_max_body_size =
    max-upload, client_header_timeout = header-timeout, proxy_read_timeout >= convert-timeout,
    ...), its upstream is the example's listen;
(d) `nginx -t` accepts it (wrapped in a minimal nginx.conf in a temp dir), where nginx exists;
(e) deploy/vitrined.service: parsed as INI, ExecStart runs vitrined with the example's
    installed path, the store is its StateDirectory, the hardening is there; then
    `systemd-analyze verify` (and `security --offline`) where systemd-analyze works;
(f) deploy/Containerfile: EXPOSE matches its listen setting and the health check's port, the
    runtime stage installs the packages of the libraries vitrined links, a token is documented;
(g) the sandbox allows what vitrined does: vitrined runs under strace with the example config
    (an upload, a listing, a download, SIGTERM), and every system call, socket family, mapping
    and write it and its worker make is checked against the unit's SystemCallFilter,
    RestrictAddressFamilies, MemoryDenyWriteExecute, RestrictNamespaces and ProtectSystem.

Run: PYTHONPATH=tests/lib VITRINED=build/server/vitrined python3 tests/integration/check_deploy.py
"""
import os
import re
import select
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile

from vitrine_test import vtd

ROOT = os.path.abspath(vtd.SOURCE_ROOT)
DEPLOY = os.path.join(ROOT, "deploy")
EXAMPLE = os.path.join(DEPLOY, "vitrined.conf")
UNIT = os.path.join(DEPLOY, "vitrined.service")
NGINX_EXAMPLE = os.path.join(DEPLOY, "nginx", "vitrine.conf")
CONTAINERFILE = os.path.join(DEPLOY, "Containerfile")
VITRINED = os.path.abspath(vtd.VITRINED)
INSTALLED_CONFIG = "/etc/vitrine/vitrined.conf"  # where README and the unit put the example

checks = vtd.Checks()
check = checks.check


def skip(name, why):
    print(f"skip {name}: {why}", flush=True)


def clean_env(extra=None):
    """The environment without any VITRINED_* setting (meson's VITRINED_WORKER_BIN and the
    caller's own would otherwise leak into --print-config)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("VITRINED_")}
    env.update(extra or {})
    return env


def run(cmd, env=None, timeout=60, **kw):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                           env=env if env is not None else clean_env(), **kw)
        return p.returncode, p.stdout, p.stderr
    except FileNotFoundError as e:
        return 127, "", str(e)
    except subprocess.TimeoutExpired:
        return 124, "", "timed out"


def print_config(*args, env=None):
    """{name: value} from `vitrined ARGS --print-config`, or (None, stderr)."""
    rc, out, err = run([VITRINED] + list(args) + ["--print-config"], env=env)
    if rc != 0:
        return None, f"rc={rc} {err.strip()}"
    cfg = {}
    for line in out.splitlines():
        name, sep, value = line.partition(" = ")
        if sep:
            cfg[name.strip()] = value.strip()
        elif line.endswith(" ="):
            cfg[line[:-2].strip()] = ""
    return cfg, err


def parse_size(text):
    """vitrined's sizes: 256M, 1G, 4096 (K, M, G, T as powers of 1024; an optional B/iB)."""
    m = re.fullmatch(r"(\d+)([kmgtKMGT]?)(?:i?B)?", text.strip())
    if not m:
        return None
    return int(m.group(1)) * 1024 ** " kmgt".index((m.group(2) or " ").lower())


# ---- (a), (b): the example config ---------------------------------------------------------------

NAME = r"([a-z][a-z0-9-]*)"
ACTIVE_RE = re.compile(r"^\s*" + NAME + r"\s*=\s*(.*?)\s*$")
DEFAULT_RE = re.compile(r"^#\s?" + NAME + r"\s*=\s*(.*?)\s*$")
EXAMPLE_RE = re.compile(r"^#\s*e\.g\.\s+" + NAME + r"\s*=\s*(.*?)\s*$")


def read_example():
    """The example's lines: active {name: value}, defaults {name: (lineno, value)} for
    `# name = value`, examples {name: value} for `# e.g. name = value`, and all names in
    order (with repeats)."""
    active, defaults, examples, names = {}, {}, {}, []
    with open(EXAMPLE) as f:
        lines = f.read().splitlines()
    for i, line in enumerate(lines):
        m = EXAMPLE_RE.match(line)
        if m:
            examples[m.group(1)] = m.group(2)
            names.append(m.group(1))
            continue
        m = DEFAULT_RE.match(line)
        if m:
            defaults[m.group(1)] = (i, m.group(2))
            names.append(m.group(1))
            continue
        m = ACTIVE_RE.match(line.split("#", 1)[0])
        if m:
            active[m.group(1)] = m.group(2)
            names.append(m.group(1))
    return lines, active, defaults, examples, names


def help_settings():
    rc, out, err = run([VITRINED, "--help"])
    names = []
    for line in out.splitlines():
        m = re.match(r"^\s+--([a-z][a-z0-9-]*)", line)
        if m and m.group(1) not in ("config", "print-config"):
            names.append(m.group(1))
    return rc, names


def check_example(tmp):
    lines, active, defaults, examples, names = read_example()
    builtin, err = print_config()
    check("vitrined --print-config (no config file) works", builtin is not None, err)
    builtin = builtin or {}
    as_is, err = print_config("--config", EXAMPLE)
    check("vitrined --config deploy/vitrined.conf --print-config works", as_is is not None, err)
    as_is = as_is or {}

    # The example's active lines are in effect, as written.
    for name, value in sorted(active.items()):
        want = value
        if parse_size(value) is not None and re.search(r"[kmgtKMGT]", value):
            want = str(parse_size(value))
        check(f"example: '{name} = {value}' is in effect", as_is.get(name) == want,
              f"--print-config says {name} = {as_is.get(name)!r}")
    # Everything else is the built-in default.
    rest = {k: v for k, v in as_is.items() if k not in active and builtin.get(k) != v}
    check("example: only its active lines differ from the defaults", not rest, rest)

    # Uncommenting `# name = value` lines must change nothing: they are the defaults.
    copy = list(lines)
    for name, (i, value) in defaults.items():
        copy[i] = f"{name} = {value}"
    uncommented = os.path.join(tmp, "vitrined-uncommented.conf")
    with open(uncommented, "w") as f:
        f.write("\n".join(copy) + "\n")
    un, err = print_config("--config", uncommented)
    check(f"example with its {len(defaults)} '# name = value' lines uncommented parses",
          un is not None, err)
    un = un or {}
    for name, (i, value) in sorted(defaults.items()):
        check(f"example default '{name} = {value}' (line {i + 1}) is the real default",
              name in builtin and un.get(name) == builtin.get(name),
              f"uncommented it gives {un.get(name)!r}, the default is {builtin.get(name)!r}")
    # `# e.g.` lines are for settings with no fixed default (found at start-up, or none).
    for name in sorted(examples):
        check(f"example: '{name}' (shown as 'e.g.') has no fixed default",
              builtin.get(name) == "", f"its default is {builtin.get(name)!r}: write it as "
              f"'# {name} = {builtin.get(name)}'")

    # (b) Every setting, exactly once, and no others.
    rc, listed = help_settings()
    check("vitrined --help lists settings", rc == 0 and len(listed) > 10, f"rc={rc} {listed}")
    check("--help and --print-config know the same settings", set(listed) == set(builtin),
          f"help only: {sorted(set(listed) - set(builtin))}, "
          f"print-config only: {sorted(set(builtin) - set(listed))}")
    for name in listed:
        check(f"example lists '{name}'", name in names, f"add '# {name} = "
              f"{builtin.get(name, '')}' with a comment to deploy/vitrined.conf")
    unknown = sorted(set(names) - set(listed))
    check("example names no unknown setting", not unknown, unknown)
    dup = sorted({n for n in names if names.count(n) > 1})
    check("example lists each setting once", not dup, dup)

    # Production-minded: behind the proxy on loopback, the store where systemd puts it.
    host, _, port = as_is.get("listen", "").rpartition(":")
    check("example listens on loopback (nginx in front)", host.startswith("127."),
          as_is.get("listen"))
    check("example keeps the token out of the file", "token" not in active or not
          active["token"], "use VITRINED_TOKEN in /etc/vitrine/vitrined.env")
    return builtin, as_is


# ---- (c), (d): nginx ----------------------------------------------------------------------------

def nginx_parse(text):
    """A tree of nginx directives: [(name, [args], children or None)]."""
    tokens = re.findall(r'"(?:[^"\\]|\\.)*"|\'(?:[^\'\\]|\\.)*\'|[{};]|[^\s{};"\']+',
                        re.sub(r"(?m)#.*$", "", text))
    pos = 0

    def block():
        nonlocal pos
        out, words = [], []
        while pos < len(tokens):
            t = tokens[pos]
            pos += 1
            if t == ";":
                out.append((words[0], words[1:], None))
                words = []
            elif t == "{":
                children = block()
                out.append((words[0], words[1:], children))
                words = []
            elif t == "}":
                return out
            else:
                words.append(t.strip("\"'") if t[0] in "\"'" else t)
        return out

    return block()


def find(tree, name, args=None):
    return [d for d in tree if d[0] == name and (args is None or d[1] == args)]


def directive(chain, name):
    """The value of `name` in effect in the innermost block of chain (inherited outwards)."""
    for blk in reversed(chain):
        found = find(blk, name)
        if found:
            return found[-1][1]
    return None


def nginx_size(text):
    m = re.fullmatch(r"(\d+)([kKmMgG]?)", text or "")
    return int(m.group(1)) * 1024 ** " kmg".index((m.group(2) or " ").lower()) if m else None


def nginx_seconds(text):
    units = {"ms": 0.001, "s": 1, "m": 60, "h": 3600, "d": 86400, "w": 604800}
    parts = re.findall(r"(\d+)(ms|s|m|h|d|w)?", text or "")
    if not text or "".join(a + b for a, b in parts) != text:
        return None
    return sum(int(a) * units[b or "s"] for a, b in parts)


def check_nginx(builtin, as_is, tmp):
    with open(NGINX_EXAMPLE) as f:
        text = f.read()
    tree = nginx_parse(text)
    servers = find(tree, "server")
    check("nginx example: one server block", len(servers) == 1, len(servers))
    if not servers:
        return
    server = servers[0][2]
    locs = find(server, "location", ["/"])
    check("nginx example: a 'location /'", len(locs) == 1)
    chain = [tree, server] + ([locs[0][2]] if locs else [])

    def val(name):
        v = directive(chain, name)
        return v[0] if v else None

    max_upload = int(builtin.get("max-upload", "0"))
    got = nginx_size(val("client_max_body_size"))
    check("nginx client_max_body_size = max-upload", got == max_upload,
          f"{val('client_max_body_size')} = {got}, max-upload = {max_upload}")
    got = nginx_seconds(val("client_header_timeout"))
    check("nginx client_header_timeout = header-timeout",
          got == int(builtin.get("header-timeout", "-1")),
          f"{val('client_header_timeout')}, header-timeout = {builtin.get('header-timeout')}")
    idle = int(builtin.get("idle-timeout", "-1"))
    for name in ("client_body_timeout", "send_timeout", "proxy_send_timeout"):
        got = nginx_seconds(val(name))
        check(f"nginx {name} = idle-timeout", got == idle,
              f"{val(name)}, idle-timeout = {idle}")
    got = nginx_seconds(val("proxy_read_timeout"))
    conv = int(builtin.get("convert-timeout", "0"))
    check("nginx proxy_read_timeout >= convert-timeout", got is not None and got >= conv,
          f"{val('proxy_read_timeout')}, convert-timeout = {conv}")
    check("nginx proxy_request_buffering off (uploads stream)",
          val("proxy_request_buffering") == "off", val("proxy_request_buffering"))
    check("nginx proxy_buffering on (downloads)", val("proxy_buffering") in (None, "on"),
          val("proxy_buffering"))
    check("nginx sets X-Forwarded-For",
          any(d[1][:1] == ["X-Forwarded-For"] for blk in chain
              for d in find(blk, "proxy_set_header")))
    check("nginx proxy_http_version 1.1 (upstream keepalive)",
          val("proxy_http_version") == "1.1", val("proxy_http_version"))

    pass_to = val("proxy_pass") or ""
    ups = [u for u in find(tree, "upstream") if "http://" + u[1][0] == pass_to]
    check("nginx proxy_pass names an upstream block", len(ups) == 1, pass_to)
    if ups:
        up = ups[0][2]
        addrs = [d[1][0] for d in find(up, "server")]
        check("nginx upstream is the example's listen", addrs == [as_is.get("listen")],
              f"{addrs} vs listen = {as_is.get('listen')}")
        check("nginx upstream keepalive", bool(find(up, "keepalive")))
        kt = nginx_seconds((directive([up], "keepalive_timeout") or ["60s"])[0])
        check("nginx upstream keepalive_timeout < idle-timeout (nginx closes first)",
              kt is not None and kt < idle, f"{kt} vs idle-timeout = {idle}")
        conns = int(as_is.get("max-connections", "0"))
        ka = int(find(up, "keepalive")[0][1][0]) if find(up, "keepalive") else 0
        check("nginx upstream keepalive <= max-connections", ka <= conns, f"{ka} vs {conns}")
    lc = directive(chain, "limit_conn")
    if lc:
        check("nginx limit_conn per client = vitrined's default max-per-ip",
              lc[-1] == builtin.get("max-per-ip"), f"{lc} vs {builtin.get('max-per-ip')}")

    # (d) nginx -t on a minimal nginx.conf that includes the example.
    nginx = "/usr/sbin/nginx"
    if not os.path.exists(nginx):
        skip("nginx -t accepts the example", f"{nginx} is not installed")
        return
    d = os.path.join(tmp, "nginx")
    os.makedirs(os.path.join(d, "logs"))
    # The listen lines on a free loopback port: nginx -t binds them, and port 80 needs root
    # (or is taken by a real nginx). Everything else is tested as written.
    port = vtd.free_port()
    n = 0

    def relisten(m):
        nonlocal n
        n += 1
        return f"listen 127.0.0.1:{port};" if n == 1 else f"# (not tested) {m.group(0)}"

    copy = re.sub(r"(?m)^\s*listen\s+[^;]*;", relisten, text)
    with open(os.path.join(d, "vitrine.conf"), "w") as f:
        f.write(copy)
    rc, _, verbose = run([nginx, "-V"])
    temps = "".join(f"    {m}_temp_path {d}/{m}_temp;\n"
                    for m in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi")
                    if m in ("client_body", "proxy") or f"--without-http_{m}_module"
                    not in verbose)
    with open(os.path.join(d, "nginx.conf"), "w") as f:
        f.write(f"pid {d}/nginx.pid;\nerror_log {d}/error.log;\nevents {{}}\nhttp {{\n"
                f"    access_log {d}/access.log;\n{temps}    include {d}/vitrine.conf;\n}}\n")
    cmd = [nginx, "-t", "-p", d + "/", "-c", os.path.join(d, "nginx.conf")]
    rc, out, err = run(cmd + ["-e", os.path.join(d, "error.log")])
    if "invalid option" in err:  # nginx before 1.19.5 has no -e
        rc, out, err = run(cmd)
    check(f"nginx -t accepts the example (listen moved to 127.0.0.1:{port})",
          rc == 0 and "successful" in out + err, (out + err).strip())



# ---- (e): the systemd unit ----------------------------------------------------------------------

def read_unit():
    """[(section, key, value, lineno)], with continuation lines joined."""
    entries, section, pending, start = [], None, "", 0
    with open(UNIT) as f:
        for no, raw in enumerate(f, 1):
            line = raw.rstrip("\n")
            if not pending and (not line.strip() or line.lstrip()[:1] in "#;"):
                continue
            if not pending:
                start = no
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            line, pending = pending + line, ""
            s = line.strip()
            if s.startswith("[") and s.endswith("]"):
                section = s[1:-1]
            elif "=" in s:
                k, _, v = s.partition("=")
                entries.append((section, k.strip(), v.strip(), start))
            else:
                entries.append((section, None, s, start))
    return entries


def check_unit(builtin, as_is, tmp):
    entries = read_unit()
    bad = [(n, v) for s, k, v, n in entries if k is None or s is None]
    check("unit parses as INI (section, key=value)", not bad, bad)
    sections = {s for s, _, _, _ in entries}
    check("unit has [Unit], [Service], [Install]", {"Unit", "Service", "Install"} <= sections,
          sorted(s for s in sections if s))
    svc = {}
    for s, k, v, _ in entries:
        if s == "Service" and k:
            svc.setdefault(k, []).append(v)

    def one(k):
        return svc.get(k, [None])[-1]

    exe = shlex.split(one("ExecStart") or "")
    check("unit ExecStart runs vitrined", bool(exe) and os.path.basename(exe[0]) == "vitrined"
          and exe[0].startswith("/"), exe)
    cfgpath = exe[exe.index("--config") + 1] if "--config" in exe[:-1] else None
    check(f"unit ExecStart --config is {INSTALLED_CONFIG}, where the example goes",
          cfgpath == INSTALLED_CONFIG, exe)
    with open(EXAMPLE) as f:
        head = f.readline()
    check("example config names its installed path", INSTALLED_CONFIG in head, head.strip())
    with open(os.path.join(DEPLOY, "README.md")) as f:
        readme = f.read()
    check("README installs the example there", f"deploy/vitrined.conf {INSTALLED_CONFIG}"
          in readme)
    check("unit ExecStart is meson's default install path (/usr/local/bin)",
          exe[:1] == ["/usr/local/bin/vitrined"], exe[:1])

    state = one("StateDirectory")
    dyn = (one("DynamicUser") or "").lower() in ("yes", "true", "1", "on")
    check("unit runs as an unprivileged user (DynamicUser=yes or User=)", dyn or bool(one("User")))
    check("unit StateDirectory is the example's data", state is not None and
          as_is.get("data") == "/var/lib/" + state,
          f"StateDirectory={state}, data = {as_is.get('data')}")
    check("unit EnvironmentFile for the token",
          one("EnvironmentFile") == "-/etc/vitrine/vitrined.env", one("EnvironmentFile"))

    conns = int(as_is.get("max-connections", "0"))
    nofile = one("LimitNOFILE") or "0"
    nofile = int(nofile.split(":")[-1]) if nofile.split(":")[-1].isdigit() else 0
    check("unit LimitNOFILE >= 4 x max-connections + 64", nofile >= 4 * conns + 64,
          f"LimitNOFILE={one('LimitNOFILE')}, max-connections = {conns}")
    check("unit stops with SIGTERM to vitrined only (KillMode=mixed)",
          one("KillMode") == "mixed" and one("KillSignal") in (None, "SIGTERM", "TERM", "15"),
          f"KillMode={one('KillMode')} KillSignal={one('KillSignal')}")
    tss = nginx_seconds(one("TimeoutStopSec") or "")
    check("unit TimeoutStopSec set (seconds)", tss is not None and 5 <= tss <= 300,
          one("TimeoutStopSec"))
    check("unit Restart=on-failure", one("Restart") == "on-failure", one("Restart"))
    listen_port = int(as_is.get("listen", ":0").rpartition(":")[2] or 0)
    check("unit: no capabilities, so the example's port is >= 1024",
          one("CapabilityBoundingSet") == "" and listen_port >= 1024,
          f"CapabilityBoundingSet={one('CapabilityBoundingSet')!r} port {listen_port}")
    want = {
        "NoNewPrivileges": "yes", "ProtectSystem": "strict", "ProtectHome": "yes",
        "PrivateTmp": "yes", "PrivateDevices": "yes", "ProtectKernelTunables": "yes",
        "ProtectKernelModules": "yes", "ProtectKernelLogs": "yes",
        "ProtectControlGroups": "yes", "ProtectClock": "yes", "ProtectHostname": "yes",
        "RestrictNamespaces": "yes", "LockPersonality": "yes",
        "RestrictRealtime": "yes", "RestrictSUIDSGID": "yes",
        "SystemCallArchitectures": "native", "UMask": "0027",
    }
    wrong = {k: one(k) for k, v in want.items() if one(k) != v}
    # The renderer's llvmpipe JITs (writable+executable memory): the unit must not forbid it.
    if one("MemoryDenyWriteExecute") not in (None, "", "no"):
        wrong["MemoryDenyWriteExecute"] = one("MemoryDenyWriteExecute")
        want["MemoryDenyWriteExecute"] = "no (llvmpipe's JIT in vitrined-render)"
    check("unit hardening settings", not wrong, f"want {', '.join(f'{k}={want[k]}' for k in wrong)}"
          f"; have {wrong}")
    fams = set(" ".join(svc.get("RestrictAddressFamilies", [])).split())
    check("unit RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX",
          fams == {"AF_INET", "AF_INET6", "AF_UNIX"}, fams)
    check("unit SystemCallFilter allows @system-service",
          (svc.get("SystemCallFilter") or [""])[0] == "@system-service",
          svc.get("SystemCallFilter"))

    analyze = shutil.which("systemd-analyze")
    if not analyze:
        skip("systemd-analyze verify", "systemd-analyze is not installed")
        return svc
    # verify checks that ExecStart's binary exists: point it at the one being tested.
    d = os.path.join(tmp, "systemd")
    os.makedirs(d)
    copy = os.path.join(d, "vitrined.service")
    with open(UNIT) as f:
        text = f.read()
    with open(copy, "w") as f:
        f.write(re.sub(r"(?m)^ExecStart=\S+", "ExecStart=" + VITRINED, text))
    rc, out, err = run([analyze, "verify", "--man=no", "--generators=no", copy])
    if "unrecognized option" in err:
        rc, out, err = run([analyze, "verify", copy])
    ours = [line for line in (out + err).splitlines()
            if line.startswith(copy + ":") or "vitrined.service" in line and
            ("not executable" in line or "Unknown" in line or "Failed to parse" in line)]
    if ours:
        check("systemd-analyze verify: no complaint about the unit", False, "\n".join(ours))
    elif rc != 0:
        skip("systemd-analyze verify", f"it cannot run here (rc={rc}): "
             f"{(out + err).strip()[:300]}")
    else:
        check("systemd-analyze verify accepts the unit", True)
    rc, out, err = run([analyze, "security", "--offline=true", "--no-pager", copy])
    m = re.search(r"Overall exposure level for \S+: ([\d.]+)", out + err)
    if rc == 0 and m:
        check(f"systemd-analyze security: exposure {m.group(1)} <= 2.0 (OK)",
              float(m.group(1)) <= 2.0, (out + err)[-2000:])
    else:
        skip("systemd-analyze security --offline", f"rc={rc} {(out + err).strip()[:200]}")
    return svc


# ---- (f): the Containerfile ---------------------------------------------------------------------

def read_containerfile():
    """[(stage index, INSTRUCTION, rest)] with continuations joined, comments dropped."""
    out, stage, pending = [], -1, ""
    with open(CONTAINERFILE) as f:
        for raw in f:
            line = raw.rstrip("\n")
            if line.lstrip().startswith("#") or (not pending and not line.strip()):
                continue
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            line, pending = pending + line, ""
            instr, _, rest = line.strip().partition(" ")
            instr = instr.upper()
            if instr == "FROM":
                stage += 1
            out.append((stage, instr, rest.strip()))
    return out


def needed_packages():
    """Debian packages of the shared libraries vitrined and its worker link directly, or
    None where readelf/ldd/dpkg are missing."""
    worker = os.path.join(os.path.dirname(VITRINED), "vitrined-worker")
    if not (shutil.which("readelf") and shutil.which("ldd") and shutil.which("dpkg")):
        return None
    pkgs = {}
    for exe in (VITRINED, worker):
        rc, out, _ = run(["readelf", "-d", exe])
        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", out)
        rc, lout, _ = run(["ldd", exe])
        where = dict(re.findall(r"^\s*(\S+) => (\S+)", lout, re.M))
        for lib in needed:
            if re.match(r"lib[altu]san\.so", lib) or lib.startswith("libubsan"):
                continue  # a sanitizer build's runtime, not the shipped program's
            path = where.get(lib)
            if not path:
                continue
            cands = {path, os.path.realpath(path)}
            cands |= {p.replace("/usr/lib/", "/lib/", 1) for p in cands} | \
                {p.replace("/lib/", "/usr/lib/", 1) for p in cands if p.startswith("/lib/")}
            for p in cands:
                rc, out, _ = run(["dpkg", "-S", p])
                if rc == 0 and out.strip():
                    pkgs[lib] = out.split(":")[0].strip()
                    break
    return pkgs


def check_containerfile(builtin):
    ins = read_containerfile()
    stages = [r for s, i, r in ins if i == "FROM"]
    check("Containerfile: Debian 12 stages, build then run", len(stages) >= 2 and
          all(re.match(r"debian:(12|bookworm)\b", s) for s in stages), stages)
    last = len(stages) - 1
    run_stage = [(i, r) for s, i, r in ins if s == last]
    build = [(i, r) for s, i, r in ins if s < last]
    build_run = " ".join(r for i, r in build if i == "RUN")
    check("Containerfile: the build stage uses deploy/install-deps.sh",
          "deploy/install-deps.sh" in build_run and
          any(i == "COPY" and "deploy/install-deps.sh" in r for i, r in build))
    check("Containerfile: meson release build, installed",
          re.search(r"meson setup .*-Dbuildtype=release", build_run) is not None and
          "meson install" in build_run, build_run[-300:])

    srcs = [w for i, r in build if i == "COPY" for w in shlex.split(r)[:-1]
            if not w.startswith("--")]
    missing = [w for w in srcs if not os.path.exists(os.path.join(ROOT, w))]
    check("Containerfile: every COPY source exists in the tree", srcs and not missing, missing)
    # deploy/Containerfile.dockerignore (an allow list) must let every COPY source through.
    ignore = CONTAINERFILE + ".dockerignore"
    if os.path.exists(ignore):
        with open(ignore) as f:
            allow = [ln.strip()[1:].rstrip("/") for ln in f if ln.strip().startswith("!")]
        blocked = [w for w in srcs if not any(w.rstrip("/") == a or
                                              w.startswith(a + "/") for a in allow)]
        check("Containerfile.dockerignore lets every COPY source through", not blocked,
              blocked)

    env = {}
    for i, r in run_stage:
        if i == "ENV":
            parts = shlex.split(r)
            if parts and "=" not in parts[0]:
                env[parts[0]] = " ".join(parts[1:])
            else:
                env.update(p.split("=", 1) for p in parts)
    listen = env.get("VITRINED_LISTEN")
    check("Containerfile: ENV VITRINED_LISTEN", listen is not None, env)
    host, _, port = (listen or "").rpartition(":")
    exposed = [p.split("/")[0] for i, r in run_stage if i == "EXPOSE" for p in r.split()]
    check("Containerfile: EXPOSE is the listen port", exposed == [port],
          f"EXPOSE {exposed}, listen {listen}")
    hc = " ".join(r for i, r in run_stage if i == "HEALTHCHECK")
    m = re.search(r"curl\b.*?https?://[^/:\s\"]+:(\d+)(/[^\s\"?]*)", hc)
    check("Containerfile: HEALTHCHECK curls /api/models on the listen port",
          m is not None and m.group(1) == port and m.group(2) == "/api/models", hc)
    user = [r for i, r in run_stage if i == "USER"]
    check("Containerfile: runs as a non-root user", bool(user) and
          user[-1].split(":")[0] not in ("root", "0"), user)
    vols = " ".join(r for i, r in run_stage if i == "VOLUME")
    check("Containerfile: the store (VITRINED_DATA) is the volume",
          env.get("VITRINED_DATA") is not None and env.get("VITRINED_DATA") in
          re.findall(r"[^\s\[\]\",]+", vols),
          f"VOLUME {vols}, VITRINED_DATA {env.get('VITRINED_DATA')}")
    entry = " ".join(r for i, r in run_stage if i in ("ENTRYPOINT", "CMD"))
    check("Containerfile: runs /usr/local/bin/vitrined", "/usr/local/bin/vitrined" in entry, entry)

    # The container's settings, through the daemon itself.
    cenv = clean_env({k: v for k, v in env.items() if k.startswith("VITRINED_")})
    cfg, err = print_config(env=cenv)
    check("Containerfile: its ENV settings parse", cfg is not None and
          cfg.get("listen") == listen, err if cfg is None else cfg.get("listen"))
    with open(CONTAINERFILE) as f:
        text = f.read()
    if not host.startswith("127."):
        check("Containerfile: documents -e VITRINED_TOKEN and VITRINED_ALLOW_NO_TOKEN "
              "(a non-loopback listen needs one)",
              "VITRINED_TOKEN=" in text and "VITRINED_ALLOW_NO_TOKEN=" in text)
        # That requirement is real: without either, vitrined refuses (port 0, just in case).
        with tempfile.TemporaryDirectory() as d:
            rc, out, err = run([VITRINED, "--data", os.path.join(d, "data")],
                               env=dict(cenv, VITRINED_LISTEN=host + ":0"), timeout=10)
        check("vitrined refuses the container's listen without a token",
              rc == 2 and "token" in err, f"rc={rc} {err.strip()[:300]}")

    apt = " ".join(r for i, r in run_stage if i == "RUN")
    pkgs = needed_packages()
    if pkgs is None:
        skip("Containerfile runtime packages", "readelf, ldd or dpkg missing")
    else:
        missing = sorted({p for lib, p in pkgs.items() if p != "libc6" and
                          not re.search(r"(?<![\w.-])" + re.escape(p) + r"(?![\w.-])", apt)})
        check("Containerfile: the runtime stage installs the libraries vitrined links "
              f"({', '.join(sorted(set(pkgs.values())))})", not missing and bool(pkgs),
              f"missing {missing}")
        dev = re.findall(r"\S+-dev\b", apt)
        check("Containerfile: no -dev packages at run time", not dev, dev)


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


def main():
    if not os.access(VITRINED, os.X_OK):
        print(f"vitrined not found at {VITRINED} (set VITRINED)", flush=True)
        return 1
    with tempfile.TemporaryDirectory(prefix="check-deploy-") as tmp:
        builtin, as_is = check_example(tmp)
        check_nginx(builtin, as_is, tmp)
        svc = check_unit(builtin, as_is, tmp)
        check_containerfile(builtin)
        check_sandbox(svc, tmp)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
