# node --test units for the pure parts of web/: math.js, gallery-files.js (which files an
# upload sends), and the library's modules under web/vitrine/ (the manifest read, batches and
# merges, the draw list, the camera), and the library's module graph (vitrine.js imports every
# module itself). No browser, no daemon. web/ has no package.json, so node reads its modules as
# ES modules by their syntax, which needs node 20.19 or later; the warning it prints about
# that is turned off.
if node.found() and node.version().version_compare('>=20.19')
  test('web-unit', node,
    args : ['--disable-warning=MODULE_TYPELESS_PACKAGE_JSON', '--test',
            files('math.test.mjs', 'gallery-files.test.mjs', 'gltf.test.mjs', 'batch.test.mjs',
                  'drawlist.test.mjs', 'camera.test.mjs', 'modules.test.mjs')],
    suite : 'web',
    timeout : 60)
  # web/math.js against libvitrine's transform.h (tests/unit/transform_dump prints the C side).
  test('web-transform-agree', node,
    args : ['--disable-warning=MODULE_TYPELESS_PACKAGE_JSON', '--test',
            files('transform_agree.test.mjs')],
    env : {'VITRINE_TRANSFORM_DUMP' : transform_dump_exe.full_path()},
    depends : transform_dump_exe,
    suite : 'web',
    timeout : 60)
  # web/vitrine/gltf.js's shading (its legacy fallback too) against libvitrine's shading.h.
  test('web-shading-agree', node,
    args : ['--disable-warning=MODULE_TYPELESS_PACKAGE_JSON', '--test',
            files('shading_agree.test.mjs')],
    env : {'VITRINE_SHADING_DUMP' : shading_dump_exe.full_path()},
    depends : shading_dump_exe,
    suite : 'web',
    timeout : 60)
endif
