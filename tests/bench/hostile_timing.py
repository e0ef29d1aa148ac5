#!/usr/bin/env python3
"""Times every hostile case (tests/hostile) through `vitrine convert` and prints a table.

    tests/bench/hostile_timing.py [--vitrine PATH] [--filter REGEX] [--runs N] [--top N]

A benchmark, not a test: it never fails on slow numbers. The hostile suite itself
(tests/hostile/run_hostile.py) stops a case only on CPU time (--cpu-limit, 20 s, times 10 for a
sanitizer build), on a stall without any CPU use, or on a wall-clock backstop three times the
CPU limit, so that a busy machine cannot fail it; this script measures what those limits leave
unmeasured. Cases run one at a time, each staged as the suite stages it (same arguments, same
generated inputs); only the convert run is timed, not staging or the suite's checks.

Columns: wall s and CPU s (user + system, every thread: os.wait4) are medians of --runs runs
(default 1); RSS MiB is the peak resident set; "of limit" is CPU time as a share of the
suite's CPU limit for this binary; exit is the last run's status. Sorted by CPU time, slowest
last; --top N prints only the N slowest. The binary defaults to $VITRINE, else
build/converter/tools/vitrine. Run with the other core idle for numbers worth comparing.

Reference (2 cores, shared VM, idle, one case at a time, 2026-12-19): face_1000000_raised
1.3 s wall / 1.2 s CPU optimised, 11 s / 10 s under AddressSanitizer+UBSan (-O0); no other
case reaches 2 s of CPU optimised.
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'hostile'))
sys.dont_write_bytecode = True
import run_hostile  # noqa: E402


def time_one(cmd, cwd):
    t0 = time.monotonic()
    with open(os.devnull, 'wb') as null:
        p = subprocess.Popen(cmd, cwd=cwd, stdin=subprocess.DEVNULL, stdout=null, stderr=null,
                             start_new_session=True)
        _pid, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return time.monotonic() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, p.returncode


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    default = os.environ.get('VITRINE') or os.path.join(HERE, '..', '..', 'build', 'converter', 'tools', 'vitrine')
    ap.add_argument('--vitrine', default=default)
    ap.add_argument('--filter', help='only cases whose name matches this regular expression')
    ap.add_argument('--runs', type=int, default=1)
    ap.add_argument('--top', type=int, help='print only the N slowest cases')
    args = ap.parse_args()
    vitrine = os.path.abspath(args.vitrine)
    if not os.access(vitrine, os.X_OK):
        print('hostile_timing.py: %s is not an executable' % vitrine, file=sys.stderr)
        return 2
    with open(os.path.join(HERE, '..', 'hostile', 'expect.json')) as f:
        expect = json.load(f)['cases']
    cases, _problems = run_hostile.discover(expect)
    if args.filter:
        rx = re.compile(args.filter)
        cases = [c for c in cases if rx.search(c.name)]
    build = 10.0 if run_hostile.sanitized(vitrine) else 1.0
    limit = 20.0 * build * run_hostile.env_time_scale()
    rows = []
    work = tempfile.mkdtemp(prefix='vitrine-hostile-timing-')
    try:
        for i, c in enumerate(sorted(cases, key=lambda c: c.name)):
            print('[%d/%d] %s' % (i + 1, len(cases), c.name), file=sys.stderr, flush=True)
            _outside, model, out, main_file = run_hostile.stage(c, work)
            cmd = [vitrine, 'convert', main_file, '-o', out, '--json'] + c.exp.get('args', [])
            walls, cpus, rss, rc = [], [], 0.0, None
            for _ in range(max(1, args.runs)):
                shutil.rmtree(out, ignore_errors=True)
                w, cpu, m, rc = time_one(cmd, model)
                walls.append(w)
                cpus.append(cpu)
                rss = max(rss, m)
            rows.append((statistics.median(cpus), statistics.median(walls), rss, rc, c.name))
            shutil.rmtree(os.path.join(work, c.name), ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    rows.sort()
    if args.top:
        rows = rows[-args.top:]
    print('# %s (%s build); CPU limit per case in the suite: %.0f s; median of %d run(s)' % (
        vitrine, 'sanitizer' if build != 1 else 'plain', limit, max(1, args.runs)))
    print('%-40s %8s %8s %8s %8s %5s' % ('case', 'wall s', 'CPU s', 'RSS MiB', 'of limit', 'exit'))
    for cpu, wall, rss, rc, name in rows:
        print('%-40s %8.2f %8.2f %8.0f %7.1f%% %5d' % (name, wall, cpu, rss, 100 * cpu / limit, rc))
    return 0


if __name__ == '__main__':
    sys.exit(main())
