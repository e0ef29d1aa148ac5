"""What check_deploy.py's parts (tests/integration/deploy_*.py) share: the paths of deploy/'s
files and of vitrined, their one Checks, skip, a command run in a clean environment,
`vitrined --print-config` as a dict, vitrined's sizes."""
import os
import re
import subprocess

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
