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

# The HTTP API (fuzz_http.c and its parts): vitrined's own sources built with main() renamed
# (VTD_MAIN), two daemons run in threads of the target with temporary stores and a stub thumbnail
# renderer.
# Replayed over corpus_http/ in every build, like the converter's target.
fuzz_http_args = [
  '-DVTD_MAIN=vtd_main',
  '-DVTD_HAVE_THUMBNAILS=1', # the daemon's thumbnail paths; the renderer is a stub script
  '-DFUZZ_WORKER="@0@"'.format(vitrined_worker_exe.full_path()),
  '-DFUZZ_SOURCE_ROOT="@0@"'.format(meson.project_source_root()),
]
fuzz_http_deps = [vtd_daemon_dep, vtd_store_dep, vtd_mapcache_dep, mhd_dep, cjson_dep, thread_dep, m_dep,
                  zlib_dep]
# The target and its input driver (fuzz_http.c), the daemons and seeds, connections and answers,
# the requests and their bodies; fuzz_http.h is what they share.
fuzz_http_sources = files('fuzz_http.c', 'fuzz_http_daemons.c', 'fuzz_http_answers.c',
  'fuzz_http_request.c', 'fuzz_http_bodies.c')
fuzz_http_replay = executable('fuzz_http_replay', fuzz_http_sources, 'replay.c', vitrined_sources,
  c_args : fuzz_http_args,
  dependencies : fuzz_http_deps)
test('fuzz_http_replay', fuzz_http_replay,
  args : [meson.current_source_dir() / 'corpus_http'],
  env : test_env,
  suite : 'fuzz',
  timeout : 600,
  depends : [vitrined_worker_exe])

if get_option('fuzzing')
  executable('fuzz_http', fuzz_http_sources, vitrined_sources,
    c_args : fuzz_http_args + ['-fsanitize=fuzzer'],
    link_args : ['-fsanitize=fuzzer'],
    dependencies : fuzz_http_deps)
endif
