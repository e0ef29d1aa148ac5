"""check_deploy.py (c), (d): deploy/nginx/vitrine.conf's limits match the daemon's defaults, its
upstream is the example's listen, and `nginx -t` accepts it where nginx exists."""
import os
import re

from vitrine_test import vtd
from vitrine_test.deploy import NGINX_EXAMPLE, check, skip, run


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
