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
  'obj',
  'triangulate',
  'normals',
  'dedup',
  'mtl',
  'fileset',
  'gltf',
  'store',
  'mapcache',
  'primitive',
]

foreach mod : unit_modules
  exe = executable('unit_' + mod, 'test_' + mod + '.c',
    dependencies : [vitrine_dep, cmocka_dep] + (mod == 'store' ? [vtd_store_dep] : [])
      + (mod == 'mapcache' ? [vtd_mapcache_dep] : []),
    extra_files : 'unit_util.c')
  test('unit_' + mod, exe, suite : 'unit', env : test_env, timeout : 60)
endforeach
