#!/usr/bin/env python3
"""Generates the large hostile cases at test time (too big to commit).

    gen.py OUTDIR [NAME...]     writes OUTDIR/NAME/model.obj (and its MTL files)
    gen.py --list               prints the names

run_hostile.py imports this module and calls generate(name, dir) for each case whose entry in
expect.json has "generated": true. Every generator is deterministic.
"""
import math
import os
import sys

TRI = 'v 0 0 0\nv 1 0 0\nv 0 1 0\n'
TRIF = TRI + 'f 1 2 3\n'
MB = 1 << 20


def _write(d, name, text):
    path = os.path.join(d, name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', encoding='latin-1', newline='') as f:
        if isinstance(text, str):
            f.write(text)
        else:
            for part in text:
                f.write(part)


def _circle(n):
    for i in range(n):
        a = 2 * math.pi * i / n
        yield 'v %.7f %.7f 0\n' % (math.cos(a), math.sin(a))


def _polygon(pts):
    for x, y in pts:
        yield 'v %.6f %.6f 0\n' % (x, y)
    yield 'f ' + ' '.join(str(i + 1) for i in range(len(pts))) + '\n'


def _big_face(d, n, kw='f'):
    def parts():
        yield from _circle(n)
        yield kw + ' ' + ' '.join(map(str, range(1, n + 1))) + '\n'
    _write(d, 'model.obj', parts())


def spiral(n, turns):
    half = n // 2
    pts = []
    for i in range(half):
        t = i / (half - 1) * turns * 2 * math.pi
        r = 1 + t
        pts.append((r * math.cos(t), r * math.sin(t)))
    for i in reversed(range(n - half)):
        t = i / (n - half - 1) * turns * 2 * math.pi
        r = 1 + t + 1.5
        pts.append((r * math.cos(t), r * math.sin(t)))
    return pts


def comb(n):
    teeth = (n - 2) // 4
    pts = []
    for k in range(teeth):
        x = 2.0 * k
        pts += [(x, 0.0), (x, 10.0), (x + 1, 10.0), (x + 1, 0.5)]
    pts += [(2.0 * teeth, -1.0), (-1.0, -1.0)]
    return pts


def _chunked(d, bad=None, header='', face='f -3 -2 -1\n', eol='\n', mid=None):
    """300,000 blocks of three v and one relative face (about 14 MB, parsed in several chunks).
    bad: (block, line text) replaces that block's face line; mid: (block, text) is inserted
    before that block."""
    def parts():
        buf = [header]
        for k in range(300000):
            x = k % 1000
            if mid and k == mid[0]:
                buf.append(mid[1])
            buf.append('v %d 0 0\nv %d 0 0\nv %d 1 0\n' % (x, x + 1, x))
            if bad and k == bad[0]:
                buf.append(bad[1] + '\n')
            else:
                buf.append(face)
            if len(buf) > 4096:
                yield ''.join(buf).replace('\n', eol)
                buf = []
        yield ''.join(buf).replace('\n', eol)
    _write(d, 'model.obj', parts())


def _switches(d, header, switch, n):
    def parts():
        yield header
        buf = []
        for i in range(n):
            buf.append(switch(i))
            if len(buf) > 8192:
                yield ''.join(buf)
                buf = []
        yield ''.join(buf)
    _write(d, 'model.obj', parts())


def g_face_10000(d): _big_face(d, 10000)
def g_face_10001(d): _big_face(d, 10001)
def g_face_1000000(d): _big_face(d, 1000000)
def g_face_1000000_raised(d): _big_face(d, 1000000)
def g_line_10001(d): _big_face(d, 10001, 'l')


def g_line_10mb_comment(d):
    _write(d, 'model.obj', ['# ', 'x' * (10 * MB), '\n', TRIF])


def g_line_10mb_face(d):
    _write(d, 'model.obj', [TRI, 'f ', '1 2 3 ' * (10 * MB // 6), '\n'])


def g_line_10mb_raised(d):
    _write(d, 'model.obj', ['# ', 'x' * (10 * MB), '\n', TRIF])


def g_line_continuation_over_limit(d):
    _write(d, 'model.obj', [TRI, 'f 1 2 3 \\\n', '1 2 3 1 2 3 1 2 3 \\\n' * 60000, '1 2 3\n'])


def g_count_2m_v_no_faces(d):
    _switches(d, '', lambda i: 'v %d 0.5 1.25\n' % i, 2000000)


def g_count_v_over_limit(d):
    _switches(d, '', lambda i: 'v %d %d 0\n' % (i, i % 7), 20000)
    with open(os.path.join(d, 'model.obj'), 'a') as f:
        f.write('f 1 2 3\n')


def g_count_1m_usemtl_switches(d):
    _write(d, 'model.mtl', 'newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\n')
    _switches(d, 'mtllib model.mtl\n' + TRI, lambda i: 'usemtl %s\nf 1 2 3\n' % 'ab'[i & 1], 1000000)


def g_count_1m_g_switches(d):
    _switches(d, TRI, lambda i: 'g %s\nf 1 2 3\n' % ('left', 'right')[i & 1], 1000000)


def g_count_1m_o_unique(d):
    _switches(d, TRI, lambda i: 'o obj%d\nf 1 2 3\n' % i, 1000000)


def g_count_1m_g_empty(d):
    _switches(d, TRI, lambda i: 'g group%d\n' % i, 1000000)
    with open(os.path.join(d, 'model.obj'), 'a') as f:
        f.write('f 1 2 3\n')


def g_count_1m_s_switches(d):
    _switches(d, TRI, lambda i: ('s 1\nf 1 2 3\n', 's off\nf 1 2 3\n')[i & 1], 1000000)


def g_count_10k_mtllib_missing(d):
    _switches(d, '', lambda i: 'mtllib missing_%d.mtl\n' % i, 10000)
    with open(os.path.join(d, 'model.obj'), 'a') as f:
        f.write(TRIF)


def g_count_10k_mtllib_same(d):
    _write(d, 'model.mtl', 'newmtl m\nKd 1 0 0\n')
    _switches(d, '', lambda i: 'mtllib model.mtl\n', 10000)
    with open(os.path.join(d, 'model.obj'), 'a') as f:
        f.write('usemtl m\n' + TRIF)


def g_count_10k_mtllib_files(d):
    os.makedirs(os.path.join(d, 'mats'))
    for i in range(10000):
        with open(os.path.join(d, 'mats', 'm%d.mtl' % i), 'w') as f:
            f.write('newmtl m%d\nKd %g 0.5 0.5\n' % (i, (i % 100) / 100))
    _switches(d, '', lambda i: 'mtllib mats/m%d.mtl\n' % i, 10000)
    with open(os.path.join(d, 'model.obj'), 'a') as f:
        f.write(TRI + ''.join('usemtl m%d\nf 1 2 3\n' % i for i in range(10000)))


def _newmtl(d, n):
    _write(d, 'model.mtl', ''.join('newmtl m%d\nKd 0.5 0.5 %g\n' % (i, (i % 10) / 10) for i in range(n)))
    _write(d, 'model.obj', 'mtllib model.mtl\n' + TRI + ''.join('usemtl m%d\nf 1 2 3\n' % i for i in range(n)))


def g_count_10k_newmtl(d):
    _newmtl(d, 10000)


def g_count_10001_newmtl(d):
    _newmtl(d, 10001)
    # the error is in the MTL, at the 10,001st newmtl: make that line 10001
    _write(d, 'model.mtl', ''.join('newmtl m%d\n' % i for i in range(10001)))


def g_count_10k_usemtl_undefined(d):
    _write(d, 'model.obj', TRI + ''.join('usemtl u%d\nf 1 2 3\n' % i for i in range(10000)))


def g_concave_spiral_10000(d):
    _write(d, 'model.obj', _polygon(spiral(10000, 25)))


def g_concave_comb_9998(d):
    _write(d, 'model.obj', _polygon(comb(9998)))


def g_idx_chunked_rel_ok(d):
    _chunked(d)


def g_idx_chunked_rel_bad(d):
    _chunked(d, (240000, 'f -3 -2 -2000000'))


def g_idx_chunked_abs_bad(d):
    _chunked(d, (250000, 'f 1 2 999999999'))


def g_idx_chunked_nan(d):
    _chunked(d, (230000, 'v nan 0 0'))


def _fan(d, n, smooth):
    def parts():
        yield 'v 0 0 0\n'
        for i in range(n + 1):
            a = 2 * math.pi * i / (n + 1)
            yield 'v %.7f %.7f %.4f\n' % (math.cos(a), math.sin(a), 0.1 * (i % 3))
        if smooth:
            yield 's 1\n'
        for k in range(0, n, 65536):
            yield ''.join('f 1 %d %d\n' % (i + 2, i + 3) for i in range(k, min(n, k + 65536)))
    _write(d, 'model.obj', parts())


def g_count_fan_1m(d):
    _fan(d, 1000000, False)


def g_count_fan_1m_smooth(d):
    _fan(d, 1000000, True)


def _sparse(path, size):
    with open(path, 'wb') as f:
        f.truncate(size)


def g_count_obj_5gb_sparse(d):
    _sparse(os.path.join(d, 'model.obj'), 5 << 30)


def g_count_mtl_100mb_sparse(d):
    _write(d, 'model.obj', 'mtllib model.mtl\nusemtl m\n' + TRIF)
    _sparse(os.path.join(d, 'model.mtl'), 100 * MB)


def g_img_300mb_sparse(d):
    _write(d, 'model.obj', 'mtllib model.mtl\n' + TRI + 'vt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n')
    _write(d, 'model.mtl', 'newmtl m\nmap_Kd t.png\n')
    _sparse(os.path.join(d, 't.png'), 300 * MB)


def g_idx_chunked_state(d):
    _write(d, 'model.mtl', 'newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n')
    _chunked(d, header='mtllib model.mtl\no thing\ng body\nusemtl red\ns 1\n',
             mid=(200000, 'g lid\nusemtl blue\n'))


def g_idx_chunked_continuations(d):
    _chunked(d, face='f -3 \\\n-2 \\\n-1\n')


def g_line_cr_only_chunked(d):
    _chunked(d, eol='\r')


def g_line_cr_only_chunked_nan(d):
    _chunked(d, (230000, 'v nan 0 0'), eol='\r')


GENERATORS = {name[2:]: fn for name, fn in sorted(globals().items()) if name.startswith('g_') and callable(fn)}


def generate(name, d):
    os.makedirs(d, exist_ok=True)
    GENERATORS[name](d)


def main(argv):
    if len(argv) == 2 and argv[1] == '--list':
        print('\n'.join(GENERATORS))
        return 0
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    out = argv[1]
    names = argv[2:] or list(GENERATORS)
    for n in names:
        if n not in GENERATORS:
            print('gen.py: unknown case %s' % n, file=sys.stderr)
            return 2
        generate(n, os.path.join(out, n))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
