# Unit tests: one cmocka executable per module. Each test_*.c includes unit_util.c.
cmocka_dep = dependency('cmocka')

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
]

foreach mod : unit_modules
  exe = executable('unit_' + mod, 'test_' + mod + '.c',
    dependencies : [vitrine_dep, cmocka_dep] + (mod == 'store' ? [vtd_store_dep] : []),
    extra_files : 'unit_util.c')
  test('unit_' + mod, exe, suite : 'unit', env : test_env, timeout : 60)
endforeach
