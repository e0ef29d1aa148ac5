"""check_deploy.py (e): deploy/vitrined.service runs vitrined with the example's installed path,
the store is its StateDirectory, the hardening is there; `systemd-analyze verify` and
`security --offline` where systemd-analyze works."""
import os
import re
import shlex
import shutil

from vitrine_test.deploy import DEPLOY, EXAMPLE, UNIT, VITRINED, INSTALLED_CONFIG, check, skip, run
from deploy_nginx import nginx_seconds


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
