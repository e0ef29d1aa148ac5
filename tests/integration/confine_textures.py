"""Textures are decoded and encoded anew in the confined converter: the real vitrined (port 0,
temp data directory) stores, serves and renders only image files it wrote itself.

An upload with a PNG that carries text chunks and bytes after IEND, a palette-like PNG, a JPEG
with a comment, an Exif block and bytes after EOI, a GIF named .png and a PNG cut short: the
stored PNGs and JPEG are not the uploaded bytes, hold nothing but image data (no text chunks, no
comments, nothing after the end), the PNGs decode to the uploaded pixels; the GIF and the cut
PNG are per-texture warnings, stored nowhere and named by no manifest; the thumbnail renders."""
import base64
import json
import os
import struct
import sys
import zlib

from vitrine_test import png
from vitrine_test.vtd import Checks, Daemon, json_body, upload_multipart

checks = Checks()
check = checks.check
HAS_THUMBNAILS = os.environ.get("VITRINED_HAS_THUMBNAILS", "1") == "1"


def chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def make_png(w, h, channels, pixel, extra=()):
    """A PNG of w x h pixels (pixel(x, y) -> tuple of channels), filter None, with the chunks
    in extra (kind, body) after IHDR."""
    ctype = {3: 2, 4: 6}[channels]
    raw = b"".join(b"\0" + bytes(c for x in range(w) for c in pixel(x, y)) for y in range(h))
    out = png.SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))
    for kind, body in extra:
        out += chunk(kind, body)
    return out + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def chunks(data):
    """[(kind, body)] of a PNG, and the number of bytes after IEND."""
    pos, out = 8, []
    while pos + 12 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        out.append((kind, data[pos + 8:pos + 8 + n]))
        pos += 12 + n
        if kind == b"IEND":
            break
    return out, len(data) - pos


def decode_any(data):
    """Rows of RGBA tuples of a PNG, palette ones included (png.py reads greyscale/RGB/RGBA)."""
    parts, _ = chunks(data)
    w, h, depth, ctype, _, _, il = struct.unpack(">IIBBBBB", dict(parts)[b"IHDR"])
    if ctype != 3:
        img = png.decode(data)
        rows = []
        for y in range(h):
            r = img.rows[y]
            c = img.channels
            rows.append([tuple(r[x * c:(x + 1) * c]) + ((255,) if c == 3 else ())
                         for x in range(w)])
        return rows
    assert depth == 8 and not il
    pal = dict(parts)[b"PLTE"]
    trns = dict(parts).get(b"tRNS", b"")
    raw = zlib.decompress(b"".join(b for k, b in parts if k == b"IDAT"))
    rows = []
    for y in range(h):
        line = raw[y * (w + 1):(y + 1) * (w + 1)]
        assert line[0] == 0, "palette rows are written unfiltered"
        rows.append([tuple(pal[i * 3:i * 3 + 3]) + ((trns[i] if i < len(trns) else 255),)
                     for i in line[1:]])
    return rows


def jpeg_segments(data):
    """The markers of a JPEG up to its scan, and the number of bytes after its last EOI."""
    pos, markers = 2, []
    while pos + 4 <= len(data) and data[pos] == 0xFF:
        m = data[pos + 1]
        n = struct.unpack(">H", data[pos + 2:pos + 4])[0]
        markers.append((m, data[pos + 4:pos + 2 + n]))
        pos += 2 + n
        if m == 0xDA:
            break
    end = data.rfind(b"\xff\xd9")
    return markers, len(data) - end - 2 if end >= 0 else -1


# A 16x16 baseline JPEG (a red-to-magenta gradient) as a camera would not write it: with a
# comment, an Exif block and bytes after its end.
JPEG = base64.b64decode(
    "/9j/4AAQSkZJRgABAQAAAQABAAD/2wCEAAgGBgcGBQgHBwcJCQgKDBQNDAsLDBkSEw8UHRofHh0aHBwgJC4nICIs"
    "IxwcKDcpLDAxNDQ0Hyc5PTgyPC4zNDIBCQkJDAsMGA0NGDIhHCEyMjIyMjIyMjIyMjIyMjIyMjIyMjIyMjIyMjIy"
    "MjIyMjIyMjIyMjIyMjIyMjIyMjIyMv/AABEIABAAEAMBIgACEQEDEQH/xAGiAAABBQEBAQEBAQAAAAAAAAAAAQID"
    "BAUGBwgJCgsQAAIBAwMCBAMFBQQEAAABfQECAwAEEQUSITFBBhNRYQcicRQygZGhCCNCscEVUtHwJDNicoIJChYX"
    "GBkaJSYnKCkqNDU2Nzg5OkNERUZHSElKU1RVVldYWVpjZGVmZ2hpanN0dXZ3eHl6g4SFhoeIiYqSk5SVlpeYmZqi"
    "o6Slpqeoqaqys7S1tre4ubrCw8TFxsfIycrS09TV1tfY2drh4uPk5ebn6Onq8fLz9PX29/j5+gEAAwEBAQEBAQEB"
    "AQAAAAAAAAECAwQFBgcICQoLEQACAQIEBAMEBwUEBAABAncAAQIDEQQFITEGEkFRB2FxEyIygQgUQpGhscEJIzNS"
    "8BVictEKFiQ04SXxFxgZGiYnKCkqNTY3ODk6Q0RFRkdISUpTVFVWV1hZWmNkZWZnaGlqc3R1dnd4eXqCg4SFhoeI"
    "iYqSk5SVlpeYmZqio6Slpqeoqaqys7S1tre4ubrCw8TFxsfIycrS09TV1tfY2dri4+Tl5ufo6ery8/T19vf4+fr/"
    "2gAMAwEAAhEDEQA/AMyAdK04B0qhAOlacA6V41XDn2Vdn//Z")
COMMENT = b"secret-jpeg-comment"
EXIF = b"Exif\0\0" + b"MM\0*\0\0\0\x08" + b"secret-exif" + b"\0" * 16


def hostile_jpeg():
    com = b"\xff\xfe" + struct.pack(">H", len(COMMENT) + 2) + COMMENT
    app1 = b"\xff\xe1" + struct.pack(">H", len(EXIF) + 2) + EXIF
    return JPEG[:2] + app1 + com + JPEG[2:] + b"TRAILING-JPEG-GARBAGE"


def gradient(x, y):
    return (x * 8 % 256, y * 10 % 256, (x * y * 3) % 256)  # more than 256 colours


def quarters(x, y):  # four colours, one of them half transparent
    return [(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (255, 255, 0, 128)][
        (x >= 8) + 2 * (y >= 8)]


def main():
    gradient_png = make_png(32, 24, 3, gradient,
                            [(b"tEXt", b"Comment\0secret-png-text"),
                             (b"zzZz", b"private chunk, safe to copy")]) + b"TRAILING-PNG-GARBAGE"
    quarters_png = make_png(16, 16, 4, quarters, [(b"tEXt", b"Author\0secret-author")])
    gif = (b"GIF89a\x01\x00\x01\x00\x80\x00\x00\xff\x00\x00\x00\x00\x00!\xf9\x04\x01\x00\x00"
           b"\x00\x00,\x00\x00\x00\x00\x01\x00\x01\x00\x00\x02\x02D\x01\x00;")
    cut_png = make_png(32, 24, 3, gradient)
    cut_png = cut_png[:len(cut_png) // 2]
    names = ["gradient", "quarters", "photo", "gif", "cut"]
    files = {"gradient.png": gradient_png, "quarters.png": quarters_png,
             "photo.jpg": hostile_jpeg(), "gif.png": gif, "cut.png": cut_png}
    mtl = "".join(f"newmtl {n}\nKd 0.5 0.5 0.5\nmap_Kd {f}\n" for n, f in
                  zip(names, ["gradient.png", "quarters.png", "photo.jpg", "gif.png", "cut.png"]))
    obj = ["mtllib m.mtl"]
    for i, n in enumerate(names):
        x = i * 1.5
        obj += [f"v {x} 0 0", f"v {x + 1} 0 0", f"v {x + 1} 1 0", f"v {x} 1 0"]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    for i, n in enumerate(names):
        b = i * 4
        obj += [f"o {n}", f"usemtl {n}", f"f {b + 1}/1 {b + 2}/2 {b + 3}/3 {b + 4}/4"]
    upload = [("m.obj", ("\n".join(obj) + "\n").encode()), ("m.mtl", mtl.encode())]
    upload += list(files.items())

    with Daemon(args=["--quiet"]) as d:
        st, h, body = upload_multipart(d, upload)
        m = json_body(body) or {}
        if not check("an upload with five textures (two of them broken): 201", st == 201,
                     (st, body[:400])):
            return checks.done()
        mid = m["id"]
        folder = os.path.join(d.data, "models", mid)
        gltf = json.load(open(os.path.join(folder, "model.gltf")))
        uris = sorted(i.get("uri") for i in gltf.get("images", []))
        check("the manifest names three images: the PNGs and the JPEG",
              uris == ["gradient.png", "photo.jpg", "quarters.png"], uris)
        warnings = " | ".join(w.get("message", "") for w in m.get("warnings", []))
        check("the GIF named .png is a texture warning naming it",
              any(w.get("code") == "texture" and "gif.png" in w.get("message", "")
                  for w in m.get("warnings", [])), warnings)
        check("the PNG cut short is a texture warning naming it",
              any(w.get("code") == "texture" and "cut.png" in w.get("message", "")
                  for w in m.get("warnings", [])), warnings)
        stored = sorted(f for f in os.listdir(folder) if f.endswith((".png", ".jpg", ".gif")))
        check("only those three are stored beside the model (no GIF, no cut PNG)",
              stored == ["gradient.png", "photo.jpg", "quarters.png"], stored)

        def served(name):
            st, h, got = d.request("GET", f"/api/models/{mid}/textures/{name}")
            return got if st == 200 else b""

        g = served("gradient.png")
        parts, after = chunks(g)
        check("gradient.png: served, and not the uploaded bytes", g and g != gradient_png,
              len(g))
        check("gradient.png: only IHDR, IDAT and IEND chunks (its text and private chunks "
              "are gone)", {k for k, _ in parts} <= {b"IHDR", b"IDAT", b"IEND"},
              [k for k, _ in parts])
        check("gradient.png: nothing after IEND, no byte of the upload's text",
              after == 0 and b"secret" not in g and b"TRAILING" not in g, after)
        want = [[gradient(x, y) + (255,) for x in range(32)] for y in range(24)]
        check("gradient.png: the uploaded pixels, exactly", decode_any(g) == want)
        check("gradient.png: the file on disk is the one served",
              open(os.path.join(folder, "gradient.png"), "rb").read() == g)

        q = served("quarters.png")
        parts, after = chunks(q)
        kinds = [k for k, _ in parts]
        check("quarters.png (4 colours): an indexed PNG with its transparency (PLTE, tRNS)",
              q != quarters_png and kinds[:1] == [b"IHDR"] and b"PLTE" in kinds and
              b"tRNS" in kinds and dict(parts)[b"IHDR"][9] == 3, kinds)
        check("quarters.png: nothing after IEND, no text chunk",
              after == 0 and b"secret" not in q and b"tEXt" not in kinds, kinds)
        want = [[quarters(x, y) for x in range(16)] for y in range(16)]
        check("quarters.png: the uploaded pixels and alpha, exactly", decode_any(q) == want)
        check(f"quarters.png: no larger than the upload ({len(q)} <= {len(quarters_png)})",
              len(q) <= len(quarters_png))

        j = served("photo.jpg")
        markers, after = jpeg_segments(j) if j[:2] == b"\xff\xd8" else ([], -1)
        kinds = [mk for mk, _ in markers]
        check("photo.jpg: a JPEG, not the uploaded bytes", j[:3] == b"\xff\xd8\xff" and
              j != hostile_jpeg(), j[:4])
        check("photo.jpg: baseline (SOF0), 16x16",
              any(mk == 0xC0 and struct.unpack(">HH", b[1:5]) == (16, 16) for mk, b in markers),
              kinds)
        check("photo.jpg: no comment, no Exif block, no byte of either",
              0xFE not in kinds and 0xE1 not in kinds and b"secret" not in j, kinds)
        check("photo.jpg: ends at its EOI marker (the trailing bytes are gone)",
              after == 0 and b"TRAILING" not in j, after)
        st, h, _ = d.request("GET", f"/api/models/{mid}/textures/photo.jpg")
        check("photo.jpg is served as image/jpeg", h.get("content-type") == "image/jpeg", h)

        if HAS_THUMBNAILS:
            st, h, body = d.request("GET", f"/api/models/{mid}/thumbnail.png?w=128")
            check("the thumbnail renders (200, a PNG), the broken textures left out",
                  st == 200 and body[:8] == png.SIGNATURE, (st, body[:200]))
            # One quad faced head-on, with the JPEG (reds) and, beside it, with nothing: the
            # renderer drew the re-encoded JPEG, not the grey of a dropped texture.
            quad = ("mtllib q.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\n"
                    "vt 1 1\nvt 0 1\nusemtl q\nf 1/1 2/2 3/3 4/4\n").encode()
            centres = {}
            for tex, data in (("photo.jpg", hostile_jpeg()), ("gif.png", gif)):
                st, h, body = upload_multipart(d, [("q.obj", quad), (tex, data), (
                    "q.mtl", f"newmtl q\nKd 1 1 1\nmap_Kd {tex}\n".encode())])
                qid = (json_body(body) or {}).get("id")
                st, h, body = d.request("GET", f"/api/models/{qid}/thumbnail.png?w=64&yaw=0&"
                                        "pitch=0&bg=000000")
                centres[tex] = png.decode(body).pixel(32, 32) if st == 200 else None
            red = centres.get("photo.jpg") or (0, 0, 0)
            grey = centres.get("gif.png") or (0, 0, 0)
            check("the re-encoded JPEG is drawn (the quad is red), the GIF is not (grey)",
                  red[0] > red[1] + 60 and red[0] > red[2] + 60 and
                  max(grey) - min(grey) < 12 and max(grey) > 60, centres)
        else:
            print("skip the thumbnails: this build has none")
        check("the daemon is still up", d.proc.poll() is None)
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
