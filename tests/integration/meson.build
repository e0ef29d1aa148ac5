integration_env = test_env
integration_env.set('VITRINED', vitrined_exe.full_path())
test('server', python3,
  args : [files('run_server.py')],
  env : integration_env,
  suite : 'integration',
  timeout : 120,
  depends : [vitrined_exe, vitrine_exe])
