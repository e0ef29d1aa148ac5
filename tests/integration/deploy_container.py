"""check_deploy.py (f): deploy/Containerfile's EXPOSE matches its listen setting and the health
check's port, the runtime stage installs the packages of the libraries vitrined links, a token
is documented."""
import os
import re
import shlex
import shutil
import tempfile

from vitrine_test.deploy import ROOT, CONTAINERFILE, VITRINED, check, skip, clean_env, run, print_config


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
