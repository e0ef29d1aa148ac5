# The fuzz target is built two ways: with libFuzzer (clang, -Dfuzzing=true) to fuzz, and with
# a plain main() that replays the corpus, so every finding stays a regression test.
fuzz_replay = executable('fuzz_replay', 'fuzz_convert.c', 'replay.c',
  dependencies : vitrine_dep)
test('fuzz_replay', fuzz_replay,
  args : [meson.current_source_dir() / 'corpus'],
  env : test_env,
  suite : 'fuzz',
  timeout : 300)

if get_option('fuzzing')
  executable('fuzz_convert', 'fuzz_convert.c',
    dependencies : vitrine_dep,
    c_args : ['-fsanitize=fuzzer'],
    link_args : ['-fsanitize=fuzzer'])
endif
