# Every vitrine/transform.h result for a fixed table of inputs, as JSON: tests/web's
# transform_agree checks web/math.js against it. No cmocka needed, so built before the check.
transform_dump_exe = executable('transform_dump', 'transform_dump.c', dependencies : vitrine_dep)
# vitrine/shading.h's results for a table of materials: tests/web's shading_agree checks
# web/vitrine/gltf.js's legacy fallback and its reading of extras.vitrine against them.
shading_dump_exe = executable('shading_dump', 'shading_dump.c',
  dependencies : [vitrine_dep, cjson_dep])

# Unit tests: one cmocka executable per module. Each test_*.c includes unit_util.c.
# Optional, so that building and running needs no test tools (deploy/install-deps.sh --test
# installs it).
cmocka_dep = dependency('cmocka', required : false)
if not cmocka_dep.found()
  message('cmocka not found: the unit tests are not built (deploy/install-deps.sh --test)')
  subdir_done()
endif

unit_modules = [
  'numparse',
  'obj_read',
  'obj_statements',
  'obj_faces',
  'obj_limits',
  'obj_threads',
  'triangulate',
  'normals',
  'dedup',
  'mtl',
  'fileset',
  'gltf_files',
  'gltf_write',
  'gltf_materials',
  'gltfdoc',
  'store',
  'mapcache',
  'primitive',
  'transform',
]

# Time limits are hang backstops, not speed checks (a test that guards against runaway work
# checks a work counter or CPU time, see unit_util.c): wide enough for AddressSanitizer at -O0
# on a machine whose other core is busy (the slowest, unit_obj_threads, takes 7 s under ASan;
# the OBJ tests in one program took 15 s there, 2 s optimised).
unit_timeout = (get_option('b_sanitize') != 'none' or get_option('buildtype') == 'debug') ? 600 : 120

foreach mod : unit_modules
  exe = executable('unit_' + mod, 'test_' + mod + '.c',
    dependencies : [vitrine_internal_dep, cmocka_dep] + (mod == 'store' ? [vtd_store_dep] : [])
      + (mod == 'mapcache' ? [vtd_mapcache_dep] : []),
    extra_files : 'unit_util.c')
  test('unit_' + mod, exe, suite : 'unit', env : test_env, timeout : unit_timeout)
endforeach

# Timings of the big-polygon cases (tests/bench/unit_timing.c): a benchmark, built here because
# it needs the library's internals, never run by `meson test`.
executable('bench_unit_timing', '../bench/unit_timing.c', dependencies : vitrine_internal_dep)
