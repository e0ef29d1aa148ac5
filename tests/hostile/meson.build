# Hostile-input corpus: every OBJ/MTL/texture attack class of shared/SECURITY.md, each with the
# behaviour a careful user wants (expect.json). The big cases are written by gen.py at test time.
# run_hostile.py stops a case on CPU time (20 s, times 10 for a sanitizer build), on 30 s without
# any CPU use, or after three times the CPU limit of wall clock; this limit is the backstop
# for the whole run: about 2 minutes under AddressSanitizer with the other core idle, 30 s
# optimised.
test('hostile_corpus', python3,
  args : [files('run_hostile.py'), '--vitrine', vitrine_exe.full_path()],
  env : test_env,
  suite : 'hostile',
  timeout : get_option('b_sanitize') != 'none' ? 1800 : 600,
  depends : vitrine_exe)
