# The real daemon on port 0 with a temp data directory, driven over HTTP.
integration_env = test_env
integration_env.set('VITRINED', vitrined_exe.full_path())
integration_env.set('VITRINED_WORKER_BIN', vitrined_worker_exe.full_path())
integration_env.set('VITRINED_NOTHUMBS', vitrined_nothumbs_exe.full_path())
integration_env.set('VITRINED_HAS_THUMBNAILS', have_thumbnails ? '1' : '0')
# For the tests that run the thumbnail renderer (Mesa's llvmpipe keeps allocations past exit,
# PLATFORM.md): no leak report.
integration_noleaks_env = integration_env
integration_noleaks_env.set('ASAN_OPTIONS', 'halt_on_error=1:abort_on_error=1:detect_leaks=0')
integration_deps = [vitrined_exe, vitrined_worker_exe, vitrine_exe, vitrined_nothumbs_exe]
if have_thumbnails
  integration_deps += [vitrined_render_exe]
endif

# One test() per group of behaviour. script: the file; group: its `--group` (a file with groups
# runs one per test, and the table must name each of its groups once: checked below); name:
# the test's, the group's by default; timeout in seconds; leaks : false runs under
# integration_noleaks_env; thumbnails : true only where this build has them, in both suites.
integration_tests = [
  # run_server.py runs these seven groups (the groups themselves are server_*.py's). api:
  # uploads by multipart, raw OBJ and zip (and gzip in each), listing, paging, metadata, files
  # with ETag/Range/gzip, delete, the viewer's static files, the request log.
  {'script' : 'run_server.py', 'group' : 'api', 'timeout' : 300},
  # Hostile requests (traversal, oversize, bombs, malformed multipart...), each with its
  # documented status and the store unchanged.
  {'script' : 'run_server.py', 'group' : 'hostile-requests', 'timeout' : 300},
  # Tokens: writes need it when set; a non-loopback address needs one (or allow-no-token).
  {'script' : 'run_server.py', 'group' : 'tokens', 'timeout' : 120},
  # Configuration: defaults, file < environment < command line, errors that say where.
  {'script' : 'run_server.py', 'group' : 'config', 'timeout' : 120},
  # A converter that crashes, hangs, runs past its CPU time or memory; its clean environment;
  # Landlock; 503 busy when no converter is free.
  {'script' : 'run_server.py', 'group' : 'converter-isolation', 'timeout' : 300},
  # --seed; SIGTERM with a conversion in flight: exits promptly, nothing half-written stays.
  {'script' : 'run_server.py', 'group' : 'startup-shutdown', 'timeout' : 300},
  # Every corpus OBJ uploaded by multipart, raw and zip, served byte-identical to
  # `vitrine convert` and valid per the Khronos validator.
  {'script' : 'run_server.py', 'group' : 'corpus-uploads', 'timeout' : 600},
  # SIGKILL during uploads, restart, nothing partial, every 201 intact.
  {'name' : 'crash-safety', 'script' : 'crash_safety.py', 'timeout' : 600},
  # Concurrent uploads and downloads; slow-header clients do not starve others.
  {'name' : 'load', 'script' : 'load.py', 'timeout' : 600},
  # deploy/: the example config parses, nginx accepts its example, the unit's settings match.
  {'name' : 'deploy', 'script' : 'check_deploy.py', 'timeout' : 120},
  # Thumbnails over HTTP with the real renderer: PNG, ETag/304, the disk cache, the default
  # thumbnail after upload, every bad parameter, a missing model, a renderer that hangs or dies.
  {'name' : 'thumbnails', 'script' : 'thumbnails.py', 'timeout' : 600, 'leaks' : false,
   'thumbnails' : true},
  # Issue 14, finding 5. Every texture decoded and encoded anew at upload: the stored PNGs and
  # JPEG are not the uploaded bytes, carry no chunk, comment or byte beyond the image, decode to
  # the same pixels; a GIF named .png and a cut PNG are warnings; the thumbnail draws the rest.
  {'name' : 'confine-textures', 'script' : 'confine_textures.py', 'timeout' : 300,
   'leaks' : false},
  # The renderer confined: no_new_privs, no token, Landlock; the same renderer asked to write
  # into the store, the shader cache or /tmp, or to read outside the store, is refused (EACCES).
  {'name' : 'confine-renderer', 'script' : 'confine_renderer.py', 'timeout' : 300,
   'leaks' : false, 'thumbnails' : true},
  # GET /api/primitives/{type}.gltf|.bin: every type fetched as a client would and validated.
  {'name' : 'primitives', 'script' : 'primitives.py', 'timeout' : 300},
  # Scenes: the API, the document checks, scene.gltf (instancing, extras, validator).
  {'name' : 'scenes', 'script' : 'scenes.py', 'timeout' : 300},
  # POST /api/boards with the example board: counts, bottom parts, placeholders, traces, scene.
  {'name' : 'boards', 'script' : 'boards.py', 'timeout' : 300},
  # CORS: none by default; cors-origins lets listed origins read the API, nothing else.
  {'name' : 'cors', 'script' : 'cors.py', 'timeout' : 300},
  # Hardening (issue 14), findings 2 and 4: a scene's thumbnail views are trimmed to
  # thumbnail-cache; a big compose runs on the pool, GET / answered meanwhile, SIGTERM at once.
  {'name' : 'hardening-scenes', 'script' : 'hardening.py', 'group' : 'scenes', 'timeout' : 300},
  # Finding 1: every web file and shader by its name and odd page routes, the daemon alive after.
  {'name' : 'hardening-routes', 'script' : 'hardening.py', 'group' : 'routes', 'timeout' : 300},
  # Finding 3: primitive-vertices bounds a GET, repeats come from the cache, clients that do not
  # read hold at most response-memory.
  {'name' : 'hardening-primitives', 'script' : 'hardening.py', 'group' : 'primitives',
   'timeout' : 300},
  # Finding 7: without a token Host must be an address, localhost or a server-name; cross-site
  # writes are refused.
  {'name' : 'hardening-host-and-origin', 'script' : 'hardening.py', 'group' : 'host-and-origin',
   'timeout' : 300},
  # Finding 9: a body trickled or a response read slower than min-rate is cut off after
  # min-rate-seconds; a client at a normal pace is not.
  {'name' : 'hardening-slow-clients', 'script' : 'hardening.py', 'group' : 'slow-clients',
   'timeout' : 300},
  # Abuse (issue 14): GET / stays fast while every heavy route runs; RSS, descriptors and disk
  # stay under their ceilings while 480 connections send the worst anonymous requests. One test:
  # both halves load the machine, and run side by side neither would measure its own load.
  {'name' : 'abuse', 'script' : 'abuse.py', 'timeout' : 900},
]

groups_listed = {} # script: its groups in table order
foreach t : integration_tests
  if 'group' in t
    groups_listed += {t['script'] : groups_listed.get(t['script'], []) + [t['group']]}
  endif
  if t.get('thumbnails', false) and not have_thumbnails
    continue
  endif
  test(t.get('name', t.get('group', '')), python3,
    args : [files(t['script'])] + ('group' in t ? ['--group', t['group']] : []),
    env : t.get('leaks', true) ? integration_env : integration_noleaks_env,
    suite : t.get('thumbnails', false) ? ['integration', 'thumbnails'] : 'integration',
    timeout : t['timeout'],
    depends : integration_deps)
endforeach

# Every check runs exactly once across the tests: each file's groups, as it lists them, are the
# table's. (run_command's files are watched: editing a script reconfigures.)
foreach script, listed : groups_listed
  r = run_command(python3, files(script), '--list-groups', check : true,
    env : {'PYTHONPATH' : test_pythonpath, 'PYTHONDONTWRITEBYTECODE' : '1'})
  if r.stdout().strip().split('\n') != listed
    error('tests/integration/@0@ has the groups @1@, the table above @2@: add or remove test()s'
      .format(script, r.stdout().strip().split('\n'), listed))
  endif
endforeach
