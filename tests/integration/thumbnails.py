"""Thumbnails over HTTP: the real vitrined (port 0, temp data directory) with its real renderer
(vitrined-render, EGL surfaceless on llvmpipe).

Content type and size, ETag and 304, the disk cache (a second request renders nothing), the
default thumbnail made right after an upload, every bad parameter (400 JSON), a missing model
(404), a renderer that hangs (SIGSTOP: the timeout kills it, 503, the next request succeeds),
one that dies mid-render (SIGKILL: 503, restarted) or while idle (the next job restarts it), a
corrupt model (500 JSON, nothing crashes), a renderer that cannot start (503), the per-model
cache bound, and a build without thumbnails (501)."""
import os
import signal
import sys
import threading
import time

from vitrine_test import png
from vitrine_test.vtd import (Checks, Daemon, json_body, sample_files, upload_multipart,
                              wait_until)

checks = Checks()
check = checks.check


def get(d, path, headers=None, method="GET"):
    return d.request(method, path, headers=headers)


def renderer_pids(d):
    """The daemon's vitrined-render children."""
    out = []
    task_dir = f"/proc/{d.proc.pid}/task"
    for t in os.listdir(task_dir):
        try:
            kids = open(f"{task_dir}/{t}/children").read().split()
        except OSError:
            continue
        for k in kids:
            try:
                cmd = open(f"/proc/{k}/cmdline", "rb").read()
            except OSError:
                continue
            if b"vitrined-render" in cmd:
                out.append(int(k))
    return out


def is_error(st, body, status, code):
    b = json_body(body) or {}
    return st == status and b.get("error") == code and bool(b.get("message"))


def thumbs_dir(d, mid):
    return os.path.join(d.data, "models", mid, "thumbs")


def pngs(d, mid):
    p = thumbs_dir(d, mid)
    return sorted(f for f in os.listdir(p) if f.endswith(".png")) if os.path.isdir(p) else []


def upload_sample(d):
    st, h, body = upload_multipart(d, sample_files())
    m = json_body(body) or {}
    if st != 201:
        raise RuntimeError(f"upload failed: {st} {body[:300]}")
    return m["id"]


def main():
    with Daemon(args=["--quiet"]) as d:
        mid = upload_sample(d)
        # The default thumbnail is made after the upload without anyone asking for it.
        made = wait_until(lambda: len(pngs(d, mid)) == 1, timeout=30)
        check("after an upload the default thumbnail is rendered before anyone asks", made,
              pngs(d, mid))
        base = f"/api/models/{mid}/thumbnail.png"
        st, h, body = get(d, base)
        check("GET thumbnail.png: 200 image/png, a PNG of 512x512",
              st == 200 and h.get("content-type") == "image/png" and
              body[:8] == png.SIGNATURE and png.size(body) == (512, 512), (st, h))
        etag = h.get("etag")
        check("it has an ETag and a Cache-Control", bool(etag) and "max-age" in
              h.get("cache-control", ""), h)
        st2, h2, body2 = get(d, base, {"If-None-Match": etag})
        check("If-None-Match with its ETag: 304, no body", st2 == 304 and body2 == b"", st2)
        st3, h3, body3 = get(d, base, method="HEAD")
        check("HEAD: 200, the PNG's length, no body",
              st3 == 200 and h3.get("content-length") == str(len(body)) and body3 == b"", h3)
        img = png.decode(body)
        bg = img.pixel(0, 0)
        check("the default background is the viewer's (#edf0f2)",
              max(abs(a - b) for a, b in zip(bg, (0xed, 0xf0, 0xf2))) <= 1, bg)
        share = len(png.covered(img, bg)) / (512 * 512)
        check(f"the model fills a fair part of the frame ({share * 100:.0f}%)", 0.1 < share < 0.9,
              share)

        # Another view: rendered once, then served from the disk cache.
        view = base + "?w=320&h=200&yaw=-60&pitch=10&bg=202830"
        st, h, body = get(d, view)
        check("w=320&h=200: a 320x200 PNG", st == 200 and png.size(body) == (320, 200), st)
        img = png.decode(body)
        check("bg=202830: the corners are that colour",
              all(img.pixel(x, y) == (0x20, 0x28, 0x30) for x, y in
                  [(0, 0), (319, 0), (0, 199), (319, 199)]), img.pixel(0, 0))
        files = pngs(d, mid)
        st, h2, body2 = get(d, view)
        check("the same view again: the same bytes and ETag, no new file",
              st == 200 and body2 == body and h2.get("etag") == h.get("etag") and
              pngs(d, mid) == files, (len(files), pngs(d, mid)))
        # yaw 300 is yaw -60: one image.
        st, h3, body3 = get(d, base + "?w=320&h=200&yaw=300&pitch=10&bg=%23202830")
        check("yaw=300 and bg=#202830 name the same image as yaw=-60 and bg=202830",
              st == 200 and h3.get("etag") == h.get("etag") and pngs(d, mid) == files, st)
        st, h, body = get(d, base + "?w=64")
        check("w alone: a square", st == 200 and png.size(body) == (64, 64), st)
        st, h, b1 = get(d, base + "?w=96&yaw=0")
        st2, h, b2 = get(d, base + "?w=96&yaw=90")
        check("yaw turns the model: yaw=0 and yaw=90 differ",
              st == st2 == 200 and png.compare(png.decode(b1), png.decode(b2))[0] > 2, (st, st2))

        # Identical requests at once: one render, every client gets it.
        results = []

        def fetch():
            results.append(get(d, base + "?w=200&yaw=12.5&pitch=40"))
        threads = [threading.Thread(target=fetch) for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        check("six identical requests at once: all 200 with the same bytes",
              len(results) == 6 and all(r[0] == 200 and r[2] == results[0][2] for r in results),
              [r[0] for r in results])

        # Every bad parameter: 400 with a JSON message, nothing rendered.
        before = pngs(d, mid)
        for q in ["w=15", "w=2049", "w=abc", "w=", "w=-5", "w=1e3", "w=512.0", "h=0", "h=99999",
                  "yaw=nan", "yaw=inf", "yaw=-inf", "yaw=abc", "yaw=", "pitch=1e400",
                  "pitch=0x10", "yaw=1e10", "bg=12345", "bg=zzzzzz", "bg=%2312345g", "bg=1234567",
                  "bg=", "size=512", "W=512", "w=64&x=1"]:
            st, h, body = get(d, f"{base}?{q}")
            check(f"?{q}: 400 JSON bad_parameter", is_error(st, body, 400, "bad_parameter"),
                  (st, body[:200]))
        check("no bad request rendered anything", pngs(d, mid) == before)

        # A missing model, an id of the wrong shape.
        st, h, body = get(d, "/api/models/" + "a" * 26 + "/thumbnail.png")
        check("a model that does not exist: 404 JSON", is_error(st, body, 404, "not_found"), st)
        st, h, body = get(d, "/api/models/nope/thumbnail.png")
        check("an id of the wrong shape: 404 JSON", is_error(st, body, 404, "not_found"), st)
        st, h, body = d.request("POST", base, body=b"")
        check("POST thumbnail.png: 405", st == 405, st)

        # A renderer that dies in the middle of a job: 503 renderer_crashed, then restarted.
        pid = renderer_pids(d)[0]
        os.kill(pid, signal.SIGSTOP)
        answer = []
        t = threading.Thread(target=lambda: answer.append(get(d, base + "?w=100&yaw=2")))
        t.start()
        time.sleep(0.5)  # the job is in its pipe now
        os.kill(pid, signal.SIGKILL)
        t.join(30)
        st, h, body = answer[0] if answer else (None, {}, b"")
        check("a renderer killed mid-render: 503 renderer_crashed naming the signal",
              is_error(st, body, 503, "renderer_crashed") and b"KILL" in body, (st, body[:200]))
        st, h, body = get(d, base + "?w=100&yaw=2")
        check("the same request again succeeds", st == 200 and png.size(body) == (100, 100), st)
        check("the daemon is still up", d.proc.poll() is None)

        # One that died while idle: vitrined notices within a second and starts another.
        pid = renderer_pids(d)[0]
        os.kill(pid, signal.SIGSEGV)
        check("a renderer that died while idle is replaced by itself",
              wait_until(lambda: renderer_pids(d) and pid not in renderer_pids(d), timeout=30),
              renderer_pids(d))
        wait_until(lambda: "starting another" in d.log(), timeout=10)
        st, h, body = get(d, base + "?w=100&yaw=3")
        if not check("a renderer that died idle: the next request still succeeds", st == 200,
                     (st, body[:300])):
            print("     the daemon's log ends:\n" + d.log()[-4000:])
        check("the log says why the failed render failed",
              "died drawing this thumbnail (signal KILL)" in d.log(), d.log()[-1500:])

        # A model whose files were damaged on disk: an error, not a crash.
        mid2 = upload_sample(d)
        wait_until(lambda: len(pngs(d, mid2)) == 1, timeout=30)
        binp = os.path.join(d.data, "models", mid2, "model.bin")
        with open(binp, "r+b") as f:
            f.truncate(100)
        # The renderer keeps a loaded model while its manifest is unchanged (stored models
        # never change): touch the manifest so that it reads the damaged buffer.
        gltf = os.path.join(d.data, "models", mid2, "model.gltf")
        os.utime(gltf, (time.time() + 5, time.time() + 5))
        st, h, body = get(d, f"/api/models/{mid2}/thumbnail.png?w=128")
        check("a model whose buffer was cut short: 500 render_failed naming the problem",
              is_error(st, body, 500, "render_failed") and b"shorter" in body, (st, body[:300]))
        st, h, body = get(d, f"/api/models/{mid}/thumbnail.png?w=128")
        check("and the renderer still draws the others", st == 200, st)

        # Delete: the cached thumbnails go with the model.
        st, _, _ = d.request("DELETE", f"/api/models/{mid2}")
        check("DELETE removes the model and its thumbnails",
              st == 200 and not os.path.exists(os.path.join(d.data, "models", mid2)), st)

    # A hung renderer: stopped, the job times out (3 s here), it is killed and started again.
    # (A daemon of its own: the other tests keep the default timeout, which a loaded machine
    # needs for a new renderer's first draw.)
    with Daemon(args=["--thumbnail-timeout", "3", "--quiet"]) as d:
        mid = upload_sample(d)
        wait_until(lambda: len(pngs(d, mid)) == 1, timeout=30)
        base = f"/api/models/{mid}/thumbnail.png"
        pids = renderer_pids(d)
        check("one renderer process runs", len(pids) == 1, pids)
        os.kill(pids[0], signal.SIGSTOP)
        t0 = time.monotonic()
        st, h, body = get(d, base + "?w=100&yaw=1")
        took = time.monotonic() - t0
        check(f"a renderer that hangs: 503 render_timeout after the timeout ({took:.1f} s)",
              is_error(st, body, 503, "render_timeout") and 2.5 < took < 20 and
              h.get("retry-after"), (st, body[:200], took))
        st, h, body = get(d, base + "?w=100&yaw=1")
        new = renderer_pids(d)
        check("the next request succeeds on a new renderer",
              st == 200 and png.size(body) == (100, 100) and new and new[0] != pids[0], (st, new))

    # The cache bound: many views of one model keep at most thumbnail-cache bytes (plus the
    # default one, which is never removed).
    with Daemon(args=["--thumbnail-cache", "60K", "--quiet"]) as d:
        mid = upload_sample(d)
        wait_until(lambda: len(pngs(d, mid)) == 1, timeout=30)
        default = pngs(d, mid)[0]
        for yaw in range(0, 360, 30):
            get(d, f"/api/models/{mid}/thumbnail.png?w=256&yaw={yaw}")
        kept = pngs(d, mid)
        paths = [os.path.join(thumbs_dir(d, mid), f) for f in kept if f != default]
        newest = max(paths, key=os.path.getmtime)
        size = sum(os.path.getsize(p) for p in paths if p != newest)
        check(f"thumbnail-cache 60K: {len(kept)} files kept, {size} bytes besides the default "
              "and the one just rendered (neither is removed)",
              default in kept and size <= 60 * 1024 and 1 < len(kept) < 13, (kept, size))
        st, h, body = get(d, f"/api/models/{mid}/thumbnail.png?w=256&yaw=0")
        check("an evicted view is rendered again on request", st == 200, st)

    # Thumbnails of the models already stored are made at start.
    with Daemon(args=["--quiet"]) as d:
        mid = upload_sample(d)
        wait_until(lambda: len(pngs(d, mid)) == 1, timeout=30)
        data = d.data
        d.stop()
        for f in pngs(d, mid):
            os.unlink(os.path.join(thumbs_dir(d, mid), f))
        d2 = Daemon(data=data, args=["--quiet"]).start()
        try:
            check("at start, a stored model without a default thumbnail gets one",
                  wait_until(lambda: len(pngs(d2, mid)) == 1, timeout=30), pngs(d2, mid))
        finally:
            d2.stop()

    # A renderer that cannot start: thumbnails answer 503 with the reason, the rest works.
    with Daemon(args=["--renderer", "/bin/false", "--quiet"]) as d:
        mid = upload_sample(d)
        st, h, body = get(d, f"/api/models/{mid}/thumbnail.png")
        check("a renderer that cannot start: 503 renderer_unavailable with the reason",
              is_error(st, body, 503, "renderer_unavailable") and b"exited" in body,
              (st, body[:300]))
        st, _, _ = get(d, f"/api/models/{mid}")
        check("and the rest of the API still answers", st == 200, st)

    # A build without EGL: 501 with a message.
    nothumbs = os.environ.get("VITRINED_NOTHUMBS")
    if nothumbs and os.path.exists(nothumbs):
        from vitrine_test import vtd
        saved = vtd.VITRINED
        vtd.VITRINED = nothumbs
        try:
            with Daemon(args=["--quiet"]) as d:
                mid = upload_sample(d)
                st, h, body = get(d, f"/api/models/{mid}/thumbnail.png")
                check("a build without thumbnails: 501 JSON not_implemented",
                      is_error(st, body, 501, "not_implemented"), (st, body[:200]))
                st, h, body = get(d, f"/api/models/{mid}/thumbnail.png?w=1")
                check("... after checking the parameters (400 first)",
                      is_error(st, body, 400, "bad_parameter"), st)
        finally:
            vtd.VITRINED = saved
    else:
        print("skip the no-thumbnails build: VITRINED_NOTHUMBS is not set")
    return checks.done()


if __name__ == "__main__":
    sys.exit(main())
