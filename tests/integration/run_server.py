#!/usr/bin/env python3
"""Integration tests of vitrined: the real daemon on port 0 with a temp data directory. Seven
groups of unrelated behaviour, each a meson test (`--group NAME`; all of them with no argument):

- api: uploads by multipart, raw OBJ and zip (and gzip in each), listing and paging,
  metadata, files with ETag / Range / gzip, delete, static viewer files, leftover stages
  removed at start, the request log, a restart;
- hostile-requests: each with its documented status and the store unchanged;
- tokens: writes need the token when one is set; loopback-only without a token;
- config: defaults, and file < environment < command line, with errors that say where;
- converter-isolation: a converter that crashes, hangs, runs past its CPU time or its memory;
  its environment; Landlock;
- startup-shutdown: seeding; SIGTERM with a conversion in flight;
- corpus-uploads (../shared/corpus): every OBJ uploaded three ways, the served model.gltf/.bin
  byte-identical to what `vitrine convert` writes, and valid per the Khronos validator.

The groups live in server_api.py, server_hostile.py, server_startup.py (tokens, config,
startup-shutdown), server_converter.py and server_corpus.py; what they share in
tests/lib/vitrine_test/server.py.

By hand: PYTHONPATH=tests/lib python3 tests/integration/run_server.py [--group api]"""
import sys

from server_api import api_tests
from server_converter import isolation_tests
from server_corpus import corpus_tests
from server_hostile import hostile_tests
from server_startup import config_tests, lifecycle_tests, token_tests
from vitrine_test import vtd
from vitrine_test.server import C


# One meson test() each (tests/integration/meson.build), in this order when run by hand.
GROUPS = {
    "api": api_tests,
    "hostile-requests": hostile_tests,
    "tokens": token_tests,
    "config": config_tests,
    "converter-isolation": isolation_tests,
    "startup-shutdown": lifecycle_tests,
    "corpus-uploads": corpus_tests,
}


def main():
    return vtd.run_groups(GROUPS, C)


if __name__ == "__main__":
    sys.exit(main())
