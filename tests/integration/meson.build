# The real daemon on port 0 with a temp data directory, driven over HTTP.
integration_env = test_env
integration_env.set('VITRINED', vitrined_exe.full_path())
integration_env.set('VITRINED_WORKER_BIN', vitrined_worker_exe.full_path())
integration_env.set('VITRINED_NOTHUMBS', vitrined_nothumbs_exe.full_path())
integration_env.set('VITRINED_HAS_THUMBNAILS', have_thumbnails ? '1' : '0')
integration_deps = [vitrined_exe, vitrined_worker_exe, vitrine_exe, vitrined_nothumbs_exe]
if have_thumbnails
  integration_deps += [vitrined_render_exe]
endif

# API, uploads of the corpus (multipart, raw, zip), hostile requests, configuration.
test('server', python3,
  args : [files('run_server.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 900,
  depends : integration_deps)

# SIGKILL during uploads, restart, nothing partial, every 201 intact.
test('crash-safety', python3,
  args : [files('crash_safety.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 600,
  depends : integration_deps)

# Concurrent uploads and downloads; slow-header clients do not starve others.
test('load', python3,
  args : [files('load.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 600,
  depends : integration_deps)

# deploy/: the example config parses, nginx accepts its example, the unit's settings match.
test('deploy', python3,
  args : [files('check_deploy.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 120,
  depends : integration_deps)

# Thumbnails over HTTP with the real renderer: PNG, ETag/304, the disk cache, the default
# thumbnail after upload, every bad parameter, a missing model, a renderer that hangs or dies.
if have_thumbnails
  thumbs_integration_env = integration_env
  thumbs_integration_env.set('ASAN_OPTIONS', 'halt_on_error=1:abort_on_error=1:detect_leaks=0')
  test('thumbnails', python3,
    args : [files('thumbnails.py')],
    env : thumbs_integration_env,
    suite : ['integration', 'thumbnails'],
    timeout : 600,
    depends : integration_deps)
endif

# Issue 14, finding 5. Every texture decoded and encoded anew at upload: the stored PNGs and
# JPEG are not the uploaded bytes, carry no chunk, comment or byte beyond the image, decode to
# the same pixels; a GIF named .png and a cut PNG are warnings; the thumbnail draws the rest.
confine_env = integration_env
confine_env.set('ASAN_OPTIONS', 'halt_on_error=1:abort_on_error=1:detect_leaks=0')
test('confine-textures', python3,
  args : [files('confine_textures.py')],
  env : confine_env,
  suite : 'integration',
  timeout : 300,
  depends : integration_deps)
# The renderer confined: no_new_privs, no token, Landlock; the same renderer asked to write
# into the store, the shader cache or /tmp, or to read outside the store, is refused (EACCES).
if have_thumbnails
  test('confine-renderer', python3,
    args : [files('confine_renderer.py')],
    env : confine_env,
    suite : ['integration', 'thumbnails'],
    timeout : 300,
    depends : integration_deps)
endif

# GET /api/primitives/{type}.gltf|.bin: every type fetched as a client would and validated.
test('primitives', python3,
  args : [files('primitives.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 300,
  depends : integration_deps)

# Scenes: the API, the document checks, scene.gltf (instancing, extras, validator).
test('scenes', python3,
  args : [files('scenes.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 300,
  depends : integration_deps)

# POST /api/boards with the example board: counts, bottom parts, placeholders, traces, scene.
test('boards', python3,
  args : [files('boards.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 300,
  depends : integration_deps)

# CORS: none by default; cors-origins lets listed origins read the API, nothing else.
test('cors', python3,
  args : [files('cors.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 300,
  depends : integration_deps)

# Hardening (issue 14): every web file and odd page route, primitive bounds and the response
# memory budget, Host and cross-site writes, slow bodies and slow readers.
test('hardening', python3,
  args : [files('hardening.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 600,
  depends : integration_deps)

# Abuse (issue 14): GET / stays fast while every heavy route runs; RSS, descriptors and disk
# stay under their ceilings while 480 connections send the worst anonymous requests.
test('abuse', python3,
  args : [files('abuse.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 900,
  depends : integration_deps)
