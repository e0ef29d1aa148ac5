#!/usr/bin/env python3
"""The version is written once, in meson.build's project(): vitrine/version.h is generated from
it, npm's package.json and package-lock.json cannot be, so this checks that they say the same,
and that the built `vitrine --version` (from the generated header) does.

    check_version.py VERSION SOURCE_ROOT   (meson passes meson.project_version(); $VITRINE)"""
import json
import os
import subprocess
import sys


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    want, root = sys.argv[1:]
    got = {}
    with open(os.path.join(root, "package.json")) as f:
        got["package.json"] = json.load(f).get("version")
    with open(os.path.join(root, "package-lock.json")) as f:
        lock = json.load(f)
    got["package-lock.json"] = lock.get("version")
    got["package-lock.json packages[\"\"]"] = lock.get("packages", {}).get("", {}).get("version")
    vitrine = os.environ.get("VITRINE")
    if vitrine:
        r = subprocess.run([vitrine, "--version"], capture_output=True, text=True, timeout=30)
        got["vitrine --version"] = r.stdout.strip().removeprefix("vitrine ")
    failed = 0
    for where, version in got.items():
        ok = version == want
        failed += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {where}: {version!r}" +
              ("" if ok else f", meson.build's project() says {want!r}"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
