test('corpus', python3,
  args : [files('run_corpus.py')],
  env : test_env,
  suite : 'corpus',
  timeout : 600,
  depends : vitrine_exe)
