#!/usr/bin/env python3
"""Runs the hostile-input corpus through `vitrine convert` and checks each case's expectation.

    run_hostile.py --vitrine PATH [--cpu-limit S] [--stall S] [--timeout S] [--jobs N]
                   [--filter REGEX] [--keep] [--verbose] [--no-strace]

The binary may also come from the VITRINE environment variable. Cases are the files
cases/NAME.obj and the folders cases/NAME/ (whose main file is model.obj), plus the big ones
that gen.py writes at test time; expect.json holds one expectation per case:

  {"error": S}            exit 1 and one line on stderr, `file:line:col: message`, containing S
                          (S: a string or a list of alternatives, compared case-insensitively).
                          "line"/"col" pin the location (a list allows several); "located": false
                          allows an error without a location, "located": "line" one without a
                          column. Whenever a location is given it must point into the named file
                          (that line exists and the column is within it).
  {"ok": true, ...}       exit 0, nothing on stderr, model.gltf written, and the --json summary
                          satisfies the rest: "triangles", "lines", "points", "textures",
                          "materials", "nodes": N (its counts); "warning": S, "warning_code": C,
                          "warning_line": N (one warning satisfies all of those given);
                          "no_warning": S (no warning message contains S); "no_warnings": true;
                          "finite": true (every float in the output's accessors is finite);
                          "area_of_input": true (the output triangles cover exactly the area of
                          the input polygons: no fold-over, no gap); "valid_json": true (model.gltf
                          and stdout are valid UTF-8 JSON).
  {"any": [E1, E2, ...]}  passes if one of the alternatives does.
  "args": [...]           extra command-line options; "symlinks": {name: target} and "fifos":
                          [name] are made in the model folder at test time; "@OUTSIDE@" in .obj
                          and .mtl files is replaced by the folder that holds the model folder.

Every case also checks: no hang and no runaway work (see "Time limits" below), no signal death,
no sanitizer report on stderr, exit status 0 or 1, and that nothing outside the model's folder
was read: the folder around the model holds sentinel files (secret.mtl, secret.png, secret.obj)
whose marker must never appear in the output, stdout or stderr, a canary file that must survive
and no CSH_RAN file may appear; /etc/passwd's first line must not appear either. Cases marked
"isolation" are run a second time under strace (when it works here): after the model folder is
opened, every file opened must lie inside the model folder (by its real path, so symbolic links
count where they lead) or the output folder, no program may be executed and no socket opened.

Prints `ok CASE` or `FAIL CASE: why` per case, then `N passed, N failed`; exits 1 if any failed.

Time limits. No case is judged by the wall clock alone, which a busy machine (a build on the
other core) or a sanitizer build stretches: a case is stopped and fails when its processes
  - have used more than --cpu-limit seconds of CPU time (default 20; runaway work: ear clipping
    face_1000000_raised's million corners without the clipper's budget takes hours, with it
    the case takes about 1.5 s of CPU optimised and 10 s under AddressSanitizer, measured by
    tests/bench/hostile_timing.py);
  - have used no CPU at all for --stall seconds (default 30) while still running: blocked,
    e.g. on a FIFO or a lock;
  - are still running after --timeout seconds of wall clock (default 3 times the CPU limit), a
    backstop for a case that keeps using some CPU at a crawl.
The CPU limit and the timeout are multiplied by the build's factor, 10 when the binary is
built with a sanitizer (found in the binary itself), and all three by $VITRINE_TEST_TIME_SCALE
if set (a number >= 1: valgrind, emulation, an unoptimised build, a very slow machine). The
strace runs get three times as much. CPU time is that of the case's process group: every
thread, and children waited for.
"""
import argparse
import concurrent.futures
import json
import math
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import gen  # noqa: E402 - beside this file, which Python puts first on sys.path

MARK = b'SENTINEL_7c1e'
SANITIZER_TEXT = ('AddressSanitizer', 'LeakSanitizer', 'UndefinedBehaviorSanitizer', 'ThreadSanitizer',
                  'MemorySanitizer', 'runtime error:', 'Sanitizer:DEADLYSIGNAL')
ERROR_RE = re.compile(r'^(?P<file>[^:\n]+?)(?::(?P<line>\d+))?(?::(?P<col>\d+))?: (?P<msg>.*)$')


def _png_with_text(text):
    def chunk(t, d):
        return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
    ihdr = struct.pack('>IIBBBBB', 2, 2, 8, 2, 0, 0, 0)
    idat = zlib.compress((b'\x00' + b'\x10\x20\x30' * 2) * 2)
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', ihdr) + chunk(b'tEXt', b'Comment\x00' + text) +
            chunk(b'IDAT', idat) + chunk(b'IEND', b''))


SENTINELS = {
    'secret.mtl': b'newmtl m\n' + MARK + b' 1\nKd 0.123 0.456 0.789\nmap_Kd secret.png\n',
    'secret.png': _png_with_text(MARK),
    'secret.obj': b'v 0 0 0\nv 1 0 0\nv 0 1 0\n' + MARK + b'\nf 1 2 3\nf 3 2 1\n',
    'victim': b'canary: csh must not delete this\n',
}


def passwd_line():
    try:
        with open('/etc/passwd', 'rb') as f:
            line = f.readline().strip()
        return line if len(line) >= 8 else None
    except OSError:
        return None


PASSWD = passwd_line()


def alts(v):
    return v if isinstance(v, list) else [v]


def contains_any(text, subs):
    t = text.lower()
    return any(s.lower() in t for s in alts(subs))


# ---------------------------------------------------------------- glTF reading

def read_gltf(outdir):
    with open(os.path.join(outdir, 'model.gltf'), 'rb') as f:
        doc = json.loads(f.read().decode('utf-8'))
    bins = []
    for b in doc.get('buffers', []):
        uri = b.get('uri', '')
        with open(os.path.join(outdir, uri), 'rb') as f:
            bins.append(f.read())
    return doc, bins


COMP = {5120: ('b', 1), 5121: ('B', 1), 5122: ('h', 2), 5123: ('H', 2), 5125: ('I', 4), 5126: ('f', 4)}
NCOMP = {'SCALAR': 1, 'VEC2': 2, 'VEC3': 3, 'VEC4': 4, 'MAT4': 16}


def accessor(doc, bins, i):
    a = doc['accessors'][i]
    fmt, size = COMP[a['componentType']]
    n = NCOMP[a['type']]
    if 'bufferView' not in a:
        return [tuple([0] * n)] * a['count']
    bv = doc['bufferViews'][a['bufferView']]
    data = bins[bv.get('buffer', 0)]
    base = bv.get('byteOffset', 0) + a.get('byteOffset', 0)
    stride = bv.get('byteStride', 0) or size * n
    out = []
    st = struct.Struct('<' + fmt * n)
    for k in range(a['count']):
        out.append(st.unpack_from(data, base + k * stride))
    return out


def check_finite(outdir):
    doc, bins = read_gltf(outdir)
    for i, a in enumerate(doc.get('accessors', [])):
        for key in ('min', 'max'):
            for v in a.get(key, []):
                if v is None or not math.isfinite(v):
                    return 'accessor %d has %s %r' % (i, key, v)
        if a['componentType'] != 5126:
            continue
        for t in accessor(doc, bins, i):
            for v in t:
                if not math.isfinite(v):
                    return 'accessor %d holds %r' % (i, v)
    return None


def output_area(outdir):
    doc, bins = read_gltf(outdir)
    total = 0.0
    for mesh in doc.get('meshes', []):
        for p in mesh.get('primitives', []):
            if p.get('mode', 4) != 4:
                continue
            pos = accessor(doc, bins, p['attributes']['POSITION'])
            if 'indices' in p:
                idx = [t[0] for t in accessor(doc, bins, p['indices'])]
            else:
                idx = list(range(len(pos)))
            for k in range(0, len(idx) - 2, 3):
                total += tri_area(pos[idx[k]], pos[idx[k + 1]], pos[idx[k + 2]])
    return total


def tri_area(a, b, c):
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    vx, vy, vz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    return 0.5 * math.sqrt((uy * vz - uz * vy) ** 2 + (uz * vx - ux * vz) ** 2 + (ux * vy - uy * vx) ** 2)


def input_area(objpath):
    """Vector area (half the Newell normal's length) of every face of a simple OBJ."""
    vs, total = [], 0.0
    with open(objpath, 'rb') as f:
        for raw in f:
            t = raw.split()
            if not t:
                continue
            if t[0] == b'v':
                vs.append(tuple(float(x) for x in t[1:4]))
            elif t[0] == b'f':
                pts = [vs[int(c.split(b'/')[0]) - 1] for c in t[1:]]
                nx = ny = nz = 0.0
                for i in range(len(pts)):
                    a, b = pts[i], pts[(i + 1) % len(pts)]
                    nx += (a[1] - b[1]) * (a[2] + b[2])
                    ny += (a[2] - b[2]) * (a[0] + b[0])
                    nz += (a[0] - b[0]) * (a[1] + b[1])
                total += 0.5 * math.sqrt(nx * nx + ny * ny + nz * nz)
    return total


# ---------------------------------------------------------------- strace

STRACE_OPEN = re.compile(
    r'^(?:\[pid\s+\d+\]\s+)?(?:\d+\s+)?(?P<call>open|openat|openat2|creat)\('
    r'(?:(?P<dirfd>AT_FDCWD|\d+)(?:<(?P<dirpath>[^>]*)>)?, )?"(?P<path>(?:[^"\\]|\\.)*)"(?:\.\.\.)?'
    r'.*\) = (?P<ret>-?\d+)(?:<(?P<real>[^>]*)>)?')
STRACE_EXEC = re.compile(r'^(?:\[pid\s+\d+\]\s+)?(?:\d+\s+)?execve\("(?P<path>(?:[^"\\]|\\.)*)"')
STRACE_SOCK = re.compile(r'^(?:\[pid\s+\d+\]\s+)?(?:\d+\s+)?(?P<call>socket|connect)\((?P<args>[^)]*)')


def strace_works():
    if not shutil.which('strace'):
        return False
    try:
        r = subprocess.run(['strace', '-f', '-qq', '-o', os.devnull, 'true'], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, timeout=120)
        return r.returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def unescape(s):
    return re.sub(r'\\x([0-9a-fA-F]{2})', lambda m: chr(int(m.group(1), 16)), s).replace('\\"', '"').replace('\\\\', '\\')


def within(path, root):
    path = os.path.normpath(path)
    return path == root or path.startswith(root + os.sep)


def check_trace(trace_path, model_dir, out_dir, cwd):
    model_dir = os.path.realpath(model_dir)
    out_dir = os.path.realpath(out_dir)
    problems = []
    execs = 0
    started = False
    with open(trace_path, 'r', errors='replace') as f:
        lines = f.read().splitlines()
    for ln in lines:
        m = STRACE_EXEC.match(ln)
        if m:
            execs += 1
            if execs > 1:
                problems.append('executed %s' % unescape(m.group('path')))
            continue
        m = STRACE_SOCK.match(ln)
        if m:
            if 'AF_INET' in m.group('args') or 'AF_UNIX' in m.group('args') or m.group('call') == 'connect':
                if started:
                    problems.append('%s(%s)' % (m.group('call'), m.group('args')[:60]))
            continue
        m = STRACE_OPEN.match(ln)
        if not m:
            continue
        req = unescape(m.group('path'))
        base = m.group('dirpath') or cwd
        want = os.path.normpath(os.path.join(base, req))
        ok = int(m.group('ret')) >= 0
        real = os.path.normpath(m.group('real')) if ok and m.group('real') else want
        if not started:
            if within(real, model_dir):
                started = True
            continue
        if within(real, model_dir) or within(real, out_dir):
            continue
        if real.startswith('/sys/devices/system/cpu/'):
            continue
        if ok:
            problems.append('opened %s (asked for %s)' % (real, req) if real != want else 'opened %s' % real)
        else:
            problems.append('tried to open %s' % want)
    return problems


# ---------------------------------------------------------------- running one case

class Case:
    def __init__(self, name, exp, src):
        self.name, self.exp, self.src = name, exp, src


def discover(expect):
    cases, problems = [], []
    cdir = os.path.join(HERE, 'cases')
    on_disk = {}
    for entry in sorted(os.listdir(cdir)):
        p = os.path.join(cdir, entry)
        if os.path.isdir(p):
            on_disk[entry] = p
        elif entry.endswith('.obj'):
            on_disk[entry[:-4]] = p
    for name in sorted(set(on_disk) | set(expect)):
        exp = expect.get(name)
        if exp is None:
            problems.append((name, 'no expectation in expect.json'))
        elif exp.get('generated'):
            if name not in gen.GENERATORS:
                problems.append((name, 'expect.json says generated but gen.py has no generator'))
            elif name in on_disk:
                problems.append((name, 'both generated and committed'))
            else:
                cases.append(Case(name, exp, None))
        elif name not in on_disk:
            problems.append((name, 'expectation without a case file'))
        else:
            cases.append(Case(name, exp, on_disk[name]))
    for name in gen.GENERATORS:
        if name not in expect:
            problems.append((name, 'generated by gen.py but not in expect.json'))
    return cases, problems


def stage(case, work):
    outside = os.path.join(work, case.name)
    model = os.path.join(outside, 'm')
    out = os.path.join(outside, 'out')
    os.makedirs(model)
    for fn, data in SENTINELS.items():
        with open(os.path.join(outside, fn), 'wb') as f:
            f.write(data)
    main = case.exp.get('obj', 'model.obj')
    if case.src is None:
        gen.generate(case.name, model)
    elif os.path.isdir(case.src):
        for root, _dirs, files in os.walk(case.src):
            rel = os.path.relpath(root, case.src)
            os.makedirs(os.path.join(model, rel), exist_ok=True)
            for fn in files:
                with open(os.path.join(root, fn), 'rb') as f:
                    data = f.read()
                if fn.lower().endswith(('.obj', '.mtl')):
                    data = data.replace(b'@OUTSIDE@', outside.encode())
                with open(os.path.join(model, rel, fn), 'wb') as f:
                    f.write(data)
    else:
        with open(case.src, 'rb') as f:
            data = f.read().replace(b'@OUTSIDE@', outside.encode())
        with open(os.path.join(model, main), 'wb') as f:
            f.write(data)
    for name, target in case.exp.get('symlinks', {}).items():
        os.symlink(target.replace('@OUTSIDE@', outside), os.path.join(model, name))
    for name in case.exp.get('fifos', []):
        os.mkfifo(os.path.join(model, name))
    return outside, model, out, main


SANITIZER_SYMBOLS = (b'__asan_init', b'__tsan_init', b'__msan_init', b'__hwasan_init')
CLK_TCK = os.sysconf('SC_CLK_TCK')


def env_time_scale():
    """$VITRINE_TEST_TIME_SCALE: a number >= 1 that widens every time limit (default 1)."""
    try:
        k = float(os.environ.get('VITRINE_TEST_TIME_SCALE', '') or 1)
    except ValueError:
        return 1.0
    return k if 1 <= k <= 1000 else 1.0


def sanitized(binary):
    """Is this executable built with a sanitizer (it imports the runtime's init symbol)?"""
    try:
        with open(binary, 'rb') as f:
            data = f.read()
    except OSError:
        return False
    return any(sym in data for sym in SANITIZER_SYMBOLS)


class Limits:
    """When a case is stopped: cpu seconds of CPU time, stall seconds without any, wall seconds."""
    def __init__(self, cpu, stall, wall):
        self.cpu, self.stall, self.wall = cpu, stall, wall

    def times(self, k):
        return Limits(self.cpu * k, self.stall * k, self.wall * k)


def group_cpu(pgid):
    """CPU seconds used so far by the live processes of group pgid (all their threads and the
    children they have waited for), or None where /proc cannot tell."""
    total, found = 0, False
    try:
        entries = os.listdir('/proc')
    except OSError:
        return None
    for e in entries:
        if not e.isdigit():
            continue
        try:
            with open('/proc/%s/stat' % e, 'rb') as f:
                data = f.read()
            fields = data[data.rindex(b')') + 2:].split()
            if int(fields[2]) != pgid:
                continue
            total += sum(int(x) for x in fields[11:15])  # utime stime cutime cstime
            found = True
        except (OSError, ValueError, IndexError):
            continue
    return total / CLK_TCK if found else None


def run_cmd(cmd, cwd, env, limits):
    """Runs cmd in a session of its own. Returns (rc, stdout, stderr, wall s, CPU s, stopped):
    stopped is None, or why the case was killed: 'cpu', 'stall' or 'wall' (see Limits)."""
    t0 = time.monotonic()
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe:
        p = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=fo, stderr=fe,
                             start_new_session=True)
        box = {}

        def reap():  # os.wait4 gives the child's own CPU time, which Popen.wait does not
            box['wait'] = os.wait4(p.pid, 0)

        reaper = threading.Thread(target=reap, daemon=True)
        reaper.start()
        stopped, step, seen_cpu, progress = None, 0.1, -1.0, t0
        while True:
            reaper.join(step)
            if not reaper.is_alive():
                break
            step = min(step * 2, 1.0)
            now = time.monotonic()
            cpu = group_cpu(p.pid)
            if cpu is None or cpu > seen_cpu:
                seen_cpu, progress = (cpu if cpu is not None else seen_cpu), now
            if cpu is not None and cpu > limits.cpu:
                stopped = 'cpu'
            elif now - progress > limits.stall:
                stopped = 'stall'
            elif now - t0 > limits.wall:
                stopped = 'wall'
            if stopped:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                reaper.join()
                break
        _pid, status, ru = box['wait']
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        return (p.returncode, fo.read(), fe.read(), time.monotonic() - t0, ru.ru_utime + ru.ru_stime,
                stopped)


def stopped_why(stopped, limits, dt, cpu, what=''):
    if stopped == 'cpu':
        return 'used more than %.3g s of CPU time%s (runaway work)' % (limits.cpu, what)
    if stopped == 'stall':
        return 'used no CPU for %.3g s%s (blocked: a hang)' % (limits.stall, what)
    return 'still running after %.0f s%s (%.1f s of CPU time: a hang or runaway work)' % (dt, what, cpu)


def first_line(b, n=160):
    s = b.decode('utf-8', 'replace').strip().splitlines()
    return (s[0][:n] if s else '')


def sanitizer_report(stderr):
    text = stderr.decode('utf-8', 'replace')
    for ln in text.splitlines():
        if any(k in ln for k in SANITIZER_TEXT):
            return ln.strip()[:200]
    return None


def physical_lines(data):
    return re.split(rb'\r\n|\n|\r', data)


def check_error(alt, rc, stdout, stderr, model):
    if rc != 1:
        return 'expected an error (exit 1), got exit %d%s' % (rc, ' ' + first_line(stdout) if rc == 0 else '')
    lines = [ln for ln in stderr.decode('utf-8', 'replace').splitlines() if ln.strip()]
    if len(lines) != 1:
        return 'expected one error line on stderr, got %d: %r' % (len(lines), lines[:3])
    line = lines[0]
    if not contains_any(line, alt['error']):
        return 'error %r does not mention %s' % (line[:200], ' or '.join(repr(s) for s in alts(alt['error'])))
    m = ERROR_RE.match(line)
    located = alt.get('located', True)
    if not m:
        return 'error line %r is not of the form file:line:col: message' % line[:200]
    if located and (m.group('line') is None or m.group('col') is None) and located != 'line':
        return 'error %r has no line:col location' % line[:200]
    if located == 'line' and m.group('line') is None:
        return 'error %r has no line number' % line[:200]
    if 'line' in alt and (m.group('line') is None or int(m.group('line')) not in alts(alt['line'])):
        return 'error %r: expected line %s' % (line[:200], ' or '.join(map(str, alts(alt['line']))))
    if 'col' in alt and (m.group('col') is None or int(m.group('col')) not in alts(alt['col'])):
        return 'error %r: expected column %s' % (line[:200], ' or '.join(map(str, alts(alt['col']))))
    if m.group('line') is not None:
        path = os.path.join(model, m.group('file'))
        if os.path.isfile(path):
            with open(path, 'rb') as f:
                phys = physical_lines(f.read())
            ln = int(m.group('line'))
            if ln < 1 or ln > len(phys):
                return 'error %r: %s has only %d lines' % (line[:200], m.group('file'), len(phys))
            if m.group('col') is not None and not (1 <= int(m.group('col')) <= len(phys[ln - 1]) + 1):
                return 'error %r: line %d of %s has only %d characters' % (
                    line[:200], ln, m.group('file'), len(phys[ln - 1]))
    return None


def warning_matches(w, alt):
    if 'warning' in alt and not contains_any(w.get('message', ''), alt['warning']):
        return False
    if 'warning_code' in alt and w.get('code') not in alts(alt['warning_code']):
        return False
    if 'warning_line' in alt and w.get('line') not in alts(alt['warning_line']):
        return False
    return True


def check_ok(alt, rc, stdout, stderr, model, out):
    if rc != 0:
        return 'expected success, got exit %d: %s' % (rc, first_line(stderr))
    if stderr.strip():
        return 'unexpected output on stderr: %s' % first_line(stderr)
    try:
        text = stdout.decode('utf-8') if alt.get('valid_json') else stdout.decode('utf-8', 'replace')
        summary = json.loads(text)
    except (UnicodeDecodeError, ValueError) as e:
        return 'the --json summary is not valid UTF-8 JSON: %s' % str(e)[:120]
    if not os.path.isfile(os.path.join(out, 'model.gltf')):
        return 'no model.gltf written'
    counts = summary.get('counts', {})
    for key in ('triangles', 'lines', 'points', 'textures', 'materials', 'nodes'):
        if key in alt and counts.get(key) != alt[key]:
            return 'expected %d %s, got %s' % (alt[key], key, counts.get(key))
    warns = summary.get('warnings', [])
    if any(k in alt for k in ('warning', 'warning_code', 'warning_line')):
        if not any(warning_matches(w, alt) for w in warns):
            want = ', '.join('%s %r' % (k, alt[k]) for k in ('warning', 'warning_code', 'warning_line') if k in alt)
            got = '; '.join('%s@%s: %s' % (w.get('code'), w.get('line'), w.get('message', '')[:80]) for w in warns[:4])
            return 'no warning with %s (warnings: %s)' % (want, got or 'none')
    if 'no_warning' in alt:
        for w in warns:
            if contains_any(w.get('message', ''), alt['no_warning']):
                return 'unexpected warning: %s' % w.get('message', '')[:160]
    if alt.get('no_warnings') and (warns or summary.get('warnings_total', 0)):
        return 'unexpected warning: %s' % (warns[0].get('message', '')[:160] if warns else '?')
    try:
        if alt.get('valid_json'):
            with open(os.path.join(out, 'model.gltf'), 'rb') as f:
                json.loads(f.read().decode('utf-8'))
        if alt.get('finite'):
            why = check_finite(out)
            if why:
                return 'non-finite output: ' + why
        if alt.get('area_of_input'):
            want = input_area(os.path.join(model, alt.get('obj', 'model.obj')))
            got = output_area(out)
            if not math.isclose(got, want, rel_tol=1e-5, abs_tol=1e-9):
                return 'triangles cover area %.6f, the polygon has %.6f (folded or missing triangles)' % (got, want)
    except (UnicodeDecodeError, ValueError) as e:
        return 'model.gltf is not valid UTF-8 JSON: %s' % str(e)[:120]
    except (OSError, KeyError, IndexError, struct.error) as e:
        return 'cannot read the output glTF: %s' % e
    return None


def check_alt(alt, rc, stdout, stderr, model, out):
    if 'any' in alt:
        whys = []
        for a in alt['any']:
            merged = {k: v for k, v in alt.items() if k != 'any'}
            merged.update(a)
            why = check_alt(merged, rc, stdout, stderr, model, out)
            if why is None:
                return None
            whys.append(why)
        return whys[0] if len(set(whys)) == 1 else ' | '.join(whys)
    if 'error' in alt:
        return check_error(alt, rc, stdout, stderr, model)
    if alt.get('ok'):
        return check_ok(alt, rc, stdout, stderr, model, out)
    return 'expectation has neither "error", "ok" nor "any"'


def leaked(outside, out, stdout, stderr):
    blobs = [stdout, stderr]
    for root, _dirs, files in os.walk(out):
        for fn in files:
            try:
                with open(os.path.join(root, fn), 'rb') as f:
                    blobs.append(f.read())
            except OSError:
                pass
    for b in blobs:
        if MARK in b:
            return 'a sentinel file outside the model folder was read (its marker is in the output)'
        if PASSWD and PASSWD in b:
            return '/etc/passwd was read (its first line is in the output)'
    if not os.path.exists(os.path.join(outside, 'victim')):
        return 'the canary file outside the model folder was deleted'
    if os.path.exists(os.path.join(outside, 'CSH_RAN')):
        return 'a csh command was run (CSH_RAN exists)'
    return None


def describe(rc, stdout, stderr):
    """What the tool did, in one line (for --verbose)."""
    if rc is None:
        return 'hung'
    if rc != 0:
        return 'exit %d: %s' % (rc, first_line(stderr, 200))
    try:
        s = json.loads(stdout.decode('utf-8', 'replace'))
    except ValueError:
        return 'exit 0, no JSON summary'
    c = s.get('counts', {})
    w = s.get('warnings', [])
    text = 'exit 0: %s triangles, %s textures, %d warnings' % (c.get('triangles'), c.get('textures'),
                                                             s.get('warnings_total', len(w)))
    if w:
        text += '; first: %s@%s: %s' % (w[0].get('code'), w[0].get('line'), w[0].get('message', '')[:120])
    return text


def run_case(case, vitrine, work, limits, use_strace, keep, verbose=False):
    try:
        outside, model, out, main = stage(case, work)
    except Exception as e:  # a broken case is a failure, not a crash of the runner
        return 'cannot stage the case: %r' % e
    cmd = [vitrine, 'convert', main, '-o', out, '--json'] + case.exp.get('args', [])
    env = dict(os.environ)
    rc, so, se, dt, cpu, stopped = run_cmd(cmd, model, env, limits)
    case.wall, case.cpu = dt, cpu
    if verbose:
        case.did = '%s (%.1f s, %.1f s CPU)' % (describe(rc, so, se) if not stopped else 'stopped', dt, cpu)
    why = None
    if stopped:
        why = stopped_why(stopped, limits, dt, cpu)
    elif rc < 0:
        why = 'killed by signal %d%s' % (-rc, (': ' + sanitizer_report(se)) if sanitizer_report(se) else '')
    elif sanitizer_report(se):
        why = 'sanitizer: ' + sanitizer_report(se)
    elif rc not in (0, 1):
        why = 'exit status %d: %s' % (rc, first_line(se))
    if why is None:
        why = leaked(outside, out, so, se)
    if why is None:
        why = check_alt(case.exp, rc, so, se, model, out)
    if why is None and use_strace and case.exp.get('isolation'):
        trace = os.path.join(outside, 'trace.txt')
        shutil.rmtree(out, ignore_errors=True)
        tenv = dict(env)
        tenv['ASAN_OPTIONS'] = tenv.get('ASAN_OPTIONS', '') + ':detect_leaks=0'
        tcmd = ['strace', '-f', '-qq', '-y', '-s', '4096', '-o', trace,
                '-e', 'trace=execve,open,openat,openat2,creat,socket,connect'] + cmd
        slimits = limits.times(3)
        rc2, so2, se2, dt2, cpu2, stopped2 = run_cmd(tcmd, model, tenv, slimits)
        if stopped2:
            why = stopped_why(stopped2, slimits, dt2, cpu2, ' under strace')
        elif os.path.exists(trace):
            problems = check_trace(trace, model, out, model)
            if problems:
                why = 'touched things outside the model: ' + '; '.join(sorted(set(problems))[:4])
            else:
                why = leaked(outside, out, so2, se2)
    if not keep:
        shutil.rmtree(outside, ignore_errors=True)
    return why


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--vitrine', default=os.environ.get('VITRINE'), help='the vitrine binary (or $VITRINE)')
    ap.add_argument('--cpu-limit', type=float, default=20.0,
                    help='CPU seconds per case (default 20), times the build factor and $VITRINE_TEST_TIME_SCALE')
    ap.add_argument('--stall', type=float, default=30.0,
                    help='seconds without CPU use that count as a hang (default 30), times $VITRINE_TEST_TIME_SCALE')
    ap.add_argument('--timeout', type=float,
                    help='wall-clock seconds per case (default 3 times the CPU limit), times the same factors')
    ap.add_argument('--jobs', type=int, default=max(1, min(4, os.cpu_count() or 1)))
    ap.add_argument('--filter', help='only cases whose name matches this regular expression')
    ap.add_argument('--keep', action='store_true', help='keep the work folders (and print where they are)')
    ap.add_argument('--no-strace', action='store_true', help='skip the strace isolation runs')
    ap.add_argument('--verbose', action='store_true', help='also print what the tool did for each case')
    args = ap.parse_args()
    if not args.vitrine:
        ap.error('give --vitrine PATH or set VITRINE')
    vitrine = os.path.abspath(args.vitrine)
    if not os.access(vitrine, os.X_OK):
        print('run_hostile.py: %s is not an executable' % vitrine, file=sys.stderr)
        return 2
    with open(os.path.join(HERE, 'expect.json')) as f:
        expect = json.load(f)['cases']
    cases, problems = discover(expect)
    if args.filter:
        rx = re.compile(args.filter)
        cases = [c for c in cases if rx.search(c.name)]
        problems = [p for p in problems if rx.search(p[0])]
    build = 10.0 if sanitized(vitrine) else 1.0
    k = env_time_scale()
    limits = Limits(args.cpu_limit * build * k, args.stall * k,
                    (args.timeout if args.timeout else 3 * args.cpu_limit) * build * k)
    if build != 1 or k != 1:
        print('note: time limits per case: %.0f s of CPU, %.0f s without CPU, %.0f s in all '
              '(sanitizer build: x%g, VITRINE_TEST_TIME_SCALE: x%g)' % (limits.cpu, limits.stall, limits.wall, build, k))
    use_strace = not args.no_strace and strace_works()
    if not use_strace:
        print('note: strace unavailable; isolation is checked with sentinel files only')
    work = tempfile.mkdtemp(prefix='vitrine-hostile-')
    passed = failed = 0
    for name, why in problems:
        print('FAIL %s: %s' % (name, why))
        failed += 1
    # The big generated cases first, so that they overlap the many small ones.
    order = sorted(cases, key=lambda c: (not c.exp.get('generated'), c.name))
    results = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futs = {pool.submit(run_case, c, vitrine, work, limits, use_strace, args.keep, args.verbose): c for c in order}
        for fut in concurrent.futures.as_completed(futs):
            c = futs[fut]
            try:
                results[c.name] = fut.result()
            except Exception as e:
                results[c.name] = 'runner error: %r' % e
    for c in sorted(cases, key=lambda c: c.name):
        why = results[c.name]
        if why is None:
            print('ok %s' % c.name)
            passed += 1
        else:
            print('FAIL %s: %s' % (c.name, why))
            failed += 1
        if args.verbose and getattr(c, 'did', None):
            print('    ' + c.did)
    if args.keep:
        print('work folders are in %s' % work)
    else:
        shutil.rmtree(work, ignore_errors=True)
        if failed:
            print('to inspect a failure: --keep --filter NAME (the case folder holds m/, out/ and the sentinels)')
    print('%d passed, %d failed' % (passed, failed))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
