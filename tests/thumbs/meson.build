# Thumbnails with real EGL (llvmpipe here): golden images of corpus models and a fixture
# rendered by `vitrine thumbnail`. Only where this build has thumbnails.
if have_thumbnails
  thumbs_env = test_env
  # Mesa's llvmpipe keeps allocations past exit (PLATFORM.md): no leak report from GL runs.
  thumbs_env.set('ASAN_OPTIONS', 'halt_on_error=1:abort_on_error=1:detect_leaks=0')
  thumbs_tests = [
    # Golden images: corpus models and a fixture, each within its tolerance of tests/thumbs/golden.
    ['golden', 'run_golden.py'],
    # vitrine thumbnail on broken and hostile glTF files and bad arguments: clear errors.
    ['cli', 'run_cli.py'],
  ]
  foreach t : thumbs_tests
    test(t[0], python3,
      args : [files(t[1])],
      env : thumbs_env,
      suite : 'thumbnails',
      timeout : 300,
      depends : [vitrine_exe])
  endforeach
endif
