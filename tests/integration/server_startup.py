"""How the daemon is started, three groups: tokens (writes need the token when one is set;
loopback-only without one), config (defaults, and file < environment < command line, with errors
that say where), startup-shutdown (seeding; SIGTERM with a conversion in flight). Run by
run_server.py (`--group NAME`)."""
import os
import signal
import subprocess
import tempfile
import time

from vitrine_test import vtd
from vitrine_test.server import (check, jb, store_state, convert_path, get, upload_raw, raw_socket,
                                 status_of, worker_pids, big_obj, in_background)


# ---- Tokens and addresses ---------------------------------------------------------------------

def token_tests():
    sample = vtd.sample_files()
    with vtd.Daemon(args=["--token", "s3cret-token"]) as d:
        data = d.data
        st, h, body = vtd.upload_multipart(d, sample)
        check("token set, none sent: 401 with WWW-Authenticate, nothing stored",
              st == 401 and "bearer" in h.get("www-authenticate", "").lower() and
              (jb(body) or {}).get("error") == "token" and store_state(data) == {}, f"{st} {h}")
        for auth in ("Bearer wrong", "Bearer s3cret", "Bearer s3cret-token-x", "Basic czNjcmV0",
                     "s3cret-token", "Bearer "):
            st, h, body = vtd.upload_multipart(d, sample, headers={"Authorization": auth})
            check(f"token {auth!r}: 401, nothing stored", st == 401 and store_state(data) == {},
                  st)
        r = raw_socket(d.port, b"POST /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/obj"
                               b"\r\nContent-Length: 100000000\r\nExpect: 100-continue\r\n\r\n")
        check("a wrong token is answered before the body (no 100 Continue)",
              status_of(r) == 401 and b"100 Continue" not in r, r[:100])
        st, h, body = vtd.upload_multipart(d, sample,
                                           headers={"Authorization": "Bearer s3cret-token"})
        mid = (jb(body) or {}).get("id", "")
        check("the right token: 201", st == 201, st)
        st, h, body = get(d, f"/api/models/{mid}/model.gltf")
        check("reading needs no token", st == 200, st)
        st, h, body = d.request("DELETE", f"/api/models/{mid}")
        check("DELETE without the token: 401, the model stays",
              st == 401 and mid in vtd.list_ids(d), st)
        st, h, body = d.request("DELETE", f"/api/models/{mid}",
                                headers={"Authorization": "Bearer s3cret-token"})
        check("DELETE with it: 200", st == 200, st)

    r = subprocess.run([vtd.VITRINED, "--listen", "0.0.0.0:0", "--data", "/nonexistent/x"],
                       capture_output=True, text=True, timeout=30)
    check("a non-loopback address without a token: refuses to start (exit 2), says why",
          r.returncode == 2 and "token" in r.stderr and "allow-no-token" in r.stderr, r.stderr)
    for extra in (["--allow-no-token"], ["--token", "t"]):
        d = vtd.Daemon(listen="0.0.0.0:0", args=extra)
        try:
            d.start()
            st, _, _ = d.request("GET", "/api/models")
            check(f"0.0.0.0 with {extra[0]}: starts and serves", st == 200, st)
        except RuntimeError as e:
            check(f"0.0.0.0 with {extra[0]}: starts and serves", False, e)
        finally:
            d.cleanup()


def config_tests():
    with tempfile.TemporaryDirectory(prefix="vt-conf-") as t:
        conf = os.path.join(t, "v.conf")
        open(conf, "w").write("# a comment\nworkers = 3\nmax-upload = 1G  # inline\n"
                              "queue = 7\nheader-timeout = 4\n")

        def effective(args, env=None):
            e = {k: v for k, v in os.environ.items() if not k.startswith("VITRINED_")}
            e.update(env or {})
            r = subprocess.run([vtd.VITRINED] + args + ["--print-config"], capture_output=True,
                               text=True, env=e, timeout=30)
            return r.returncode, dict(l.split(" = ", 1) for l in r.stdout.splitlines()
                                      if " = " in l), r.stderr

        rc, cfg, _ = effective([])
        check("defaults: loopback 8080, ./data, 2 workers, 256 MiB uploads",
              rc == 0 and cfg.get("listen") == "127.0.0.1:8080" and cfg.get("data") == "./data"
              and cfg.get("workers") == "2" and cfg.get("max-upload") == str(256 << 20), cfg)
        rc, cfg, _ = effective(["--config", conf])
        check("config file values apply",
              cfg.get("workers") == "3" and cfg.get("max-upload") == str(1 << 30) and
              cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--config", conf], {"VITRINED_WORKERS": "5"})
        check("environment beats the file", cfg.get("workers") == "5" and
              cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--config", conf, "--workers", "6"], {"VITRINED_WORKERS": "5"})
        check("the command line beats the environment", cfg.get("workers") == "6", cfg)
        rc, cfg, _ = effective([], {"VITRINED_CONFIG": conf})
        check("VITRINED_CONFIG names the file", cfg.get("queue") == "7", cfg)
        rc, cfg, _ = effective(["--token=abc", "--quiet"])
        check("--name=value and boolean flags; the token is never printed",
              cfg.get("token") == "(set)" and cfg.get("quiet") == "yes", cfg)
        open(conf, "a").write("workerz = 2\n")
        rc, cfg, err = effective(["--config", conf])
        check("an unknown setting in the file: exit 2 naming file:line",
              rc == 2 and f"{conf}:6" in err and "workerz" in err, err)
        rc, cfg, err = effective(["--workers", "0"])
        check("an out-of-range value: exit 2 with the range", rc == 2 and "1 to 64" in err, err)
        rc, cfg, err = effective([], {"VITRINED_MAX_UPLOAD": "lots"})
        check("a bad environment value: exit 2 naming the variable",
              rc == 2 and "VITRINED_MAX_UPLOAD" in err, err)
        rc, cfg, err = effective(["--bogus"])
        check("an unknown flag: exit 2", rc == 2 and "--bogus" in err, err)


# ---- Start-up and shutdown --------------------------------------------------------------------

def lifecycle_tests():
    seed = os.path.join(vtd.SAMPLE_DIR, "vase.obj")
    with tempfile.TemporaryDirectory(prefix="vitrined-") as tmp:
        data = os.path.join(tmp, "data")
        d = vtd.Daemon(data=data, args=["--seed", seed]).start()
        ids = vtd.list_ids(d)
        st, _, got = d.request("GET", f"/api/models/{ids[0]}/model.gltf") if ids else (0, {}, b"")
        ref, _ = convert_path(seed)
        check("--seed publishes the sample into an empty store",
              len(ids) == 1 and st == 200 and got == ref["model.gltf"], ids)
        d.stop()
        d = vtd.Daemon(data=data, args=["--seed", seed]).start()
        check("--seed does nothing when the store has models", len(vtd.list_ids(d)) == 1, "")
        # SIGTERM with a conversion in flight: it is ended, nothing half-written survives.
        t, box = in_background(upload_raw, d, big_obj())
        vtd.wait_until(lambda: worker_pids(d.proc.pid), 20, 0.005)
        for p in worker_pids(d.proc.pid):
            os.kill(p, signal.SIGSTOP)
        t0 = time.time()
        rc = d.stop()
        t.join(30)
        check("SIGTERM during a conversion: exits 0 promptly", rc == 0 and time.time() - t0 < 15,
              rc)
        st = box.get("result", (0,))[0]
        check("the upload in flight is answered 503 or cut, never 201", st in (0, 503),
              box)
        check("nothing of it stays: one model, tmp empty", len(store_state(data)) == 1 and
              os.listdir(os.path.join(data, "tmp")) == [], store_state(data))
        d.cleanup()
