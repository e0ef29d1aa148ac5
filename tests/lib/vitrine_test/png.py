"""A small PNG reader for the tests (8-bit greyscale, RGB or RGBA, not interlaced: what
stb_image_write and browsers write), and image comparisons on what it reads."""
import struct
import zlib

SIGNATURE = b"\x89PNG\r\n\x1a\n"


class Image:
    def __init__(self, width, height, channels, rows):
        self.width = width
        self.height = height
        self.channels = channels
        self.rows = rows  # list of bytes, top row first

    def pixel(self, x, y):
        c = self.channels
        row = self.rows[y]
        px = row[x * c:(x + 1) * c]
        return tuple(px[:3]) if c >= 3 else (px[0],) * 3


def size(data):
    """(width, height) from the IHDR, without decoding."""
    if data[:8] != SIGNATURE or data[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", data[16:24])


def decode(data):
    if data[:8] != SIGNATURE:
        raise ValueError("not a PNG")
    pos, idat, ihdr = 8, [], None
    while pos + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if zlib.crc32(kind + body) != struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]:
            raise ValueError(f"bad CRC in {kind!r}")
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + n
    if not ihdr:
        raise ValueError("no IHDR")
    w, h, depth, ctype, _, _, interlace = ihdr
    channels = {0: 1, 2: 3, 6: 4}.get(ctype)
    if depth != 8 or not channels or interlace:
        raise ValueError(f"unsupported PNG: depth {depth} colour type {ctype} interlace {interlace}")
    raw = zlib.decompress(b"".join(idat))
    stride = w * channels
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        c = channels
        if f == 1:
            for i in range(c, stride):
                line[i] = (line[i] + line[i - c]) & 255
        elif f == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 255
        elif f == 3:
            for i in range(stride):
                left = line[i - c] if i >= c else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:
            for i in range(stride):
                a = line[i - c] if i >= c else 0
                b = prev[i]
                cc = prev[i - c] if i >= c else 0
                p = a + b - cc
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - cc)
                pred = a if pa <= pb and pa <= pc else b if pb <= pc else cc
                line[i] = (line[i] + pred) & 255
        elif f != 0:
            raise ValueError(f"bad filter {f} in row {y}")
        rows.append(bytes(line))
        prev = line
    return Image(w, h, channels, rows)


def compare(a, b, threshold=16):
    """(mean absolute difference per channel, fraction of pixels where some channel differs
    by more than threshold), over RGB."""
    if (a.width, a.height) != (b.width, b.height):
        raise ValueError(f"sizes differ: {a.width}x{a.height} vs {b.width}x{b.height}")
    total, far, n = 0, 0, a.width * a.height
    for y in range(a.height):
        ra, rb, ca, cb = a.rows[y], b.rows[y], a.channels, b.channels
        for x in range(a.width):
            pa, pb = ra[x * ca:x * ca + 3], rb[x * cb:x * cb + 3]
            d0, d1, d2 = abs(pa[0] - pb[0]), abs(pa[1] - pb[1]), abs(pa[2] - pb[2])
            total += d0 + d1 + d2
            if d0 > threshold or d1 > threshold or d2 > threshold:
                far += 1
    return total / (3 * n), far / n


def covered(img, bg, tol=12):
    """The set of pixel indices that differ from the background colour by more than tol."""
    out = set()
    for y in range(img.height):
        row, c = img.rows[y], img.channels
        for x in range(img.width):
            p = row[x * c:x * c + 3]
            if abs(p[0] - bg[0]) > tol or abs(p[1] - bg[1]) > tol or abs(p[2] - bg[2]) > tol:
                out.add(y * img.width + x)
    return out
