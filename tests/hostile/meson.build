# Hostile-input corpus: every OBJ/MTL/texture attack class of shared/SECURITY.md, each with the
# behaviour a careful user wants (expect.json). The big cases are written by gen.py at test time.
test('hostile_corpus', python3,
  args : [files('run_hostile.py'), '--vitrine', vitrine_exe.full_path()],
  env : test_env,
  suite : 'hostile',
  timeout : 600,
  depends : vitrine_exe)
