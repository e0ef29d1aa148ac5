# vitrined's parts. So far: the model store (crash-safe publishing, openat-only file access).
vtd_store_lib = static_library('vtd_store', 'store.c',
  dependencies : vitrine_dep)
vtd_store_dep = declare_dependency(
  include_directories : include_directories('.'),
  link_with : vtd_store_lib,
  dependencies : vitrine_dep)

mhd_dep = dependency('libmicrohttpd')
vitrined_exe = executable('vitrined', 'vitrined.c',
  dependencies : [vtd_store_dep, mhd_dep, cjson_dep, thread_dep],
  install : true)
