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

Each part in its own file: deploy_config.py (a, b), deploy_nginx.py (c, d), deploy_unit.py (e),
deploy_container.py (f), deploy_sandbox.py (g); what they share is tests/lib/vitrine_test/deploy.py.

Run: PYTHONPATH=tests/lib VITRINED=build/server/vitrined python3 tests/integration/check_deploy.py
"""
import os
import sys
import tempfile

from vitrine_test.deploy import VITRINED, checks
from deploy_config import check_example
from deploy_nginx import check_nginx
from deploy_unit import check_unit
from deploy_container import check_containerfile
from deploy_sandbox import check_sandbox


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
