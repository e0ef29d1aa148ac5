# Test suites: unit (cmocka), corpus (../shared/corpus + glTF validator), hostile (tests/hostile),
# fuzz (replay of the fuzz corpus), integration, thumbnails (thumbs/), browser, web. Each lives in
# its own folder; what they share in Python is tests/lib/vitrine_test.
python3 = find_program('python3')
node = find_program('node', required : false)

corpus_dir = get_option('corpus_dir')
if corpus_dir == ''
  corpus_dir = meson.project_source_root() / '..' / 'shared' / 'corpus'
endif

test_env = environment()
test_env.set('VITRINE', vitrine_exe.full_path())
test_env.set('VITRINE_SOURCE_ROOT', meson.project_source_root())
test_env.set('VITRINE_CORPUS', corpus_dir)
test_env.set('ASAN_OPTIONS', 'halt_on_error=1:abort_on_error=1:detect_leaks=1')
test_env.set('UBSAN_OPTIONS', 'halt_on_error=1:print_stacktrace=1')
# The Python harness (tests/lib/vitrine_test: the daemon, HTTP, checks, PNG) for every suite.
test_pythonpath = meson.project_source_root() / 'tests' / 'lib'
test_env.prepend('PYTHONPATH', test_pythonpath)
test_env.set('PYTHONDONTWRITEBYTECODE', '1') # no __pycache__ in the source tree

# The version is written once, in meson.build (vitrine/version.h is generated from it); npm's
# package.json and package-lock.json repeat it, and the built vitrine prints it.
test('package_json_has_meson_version', python3,
  args : [files('tools/check_version.py'), meson.project_version(), meson.project_source_root()],
  env : test_env,
  suite : 'unit',
  timeout : 30,
  depends : vitrine_exe)

foreach d : ['format', 'unit', 'corpus', 'hostile', 'fuzz', 'integration', 'thumbs', 'browser', 'web']
  if import('fs').exists(d / 'meson.build')
    subdir(d)
  endif
endforeach
