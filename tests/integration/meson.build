# The real daemon on port 0 with a temp data directory, driven over HTTP.
integration_env = test_env
integration_env.set('VITRINED', vitrined_exe.full_path())
integration_env.set('VITRINED_WORKER_BIN', vitrined_worker_exe.full_path())
integration_deps = [vitrined_exe, vitrined_worker_exe, vitrine_exe]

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
