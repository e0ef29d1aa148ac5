# vitrined's parts: the model store (crash-safe publishing, openat-only file access), the
# daemon, and the conversion worker it runs in a limited child process.
zip_dep = dependency('libzip')

vtd_store_lib = static_library('vtd_store', 'store.c', 'store_fs.c', 'store_scenes.c',
  dependencies : vitrine_dep)
vtd_store_dep = declare_dependency(
  include_directories : include_directories('.'),
  link_with : vtd_store_lib,
  dependencies : vitrine_dep)

# What confines vitrined's children (Landlock, rlimits): linked by vitrined-worker and
# vitrined-render, each with its own policy.
vtd_confine_lib = static_library('vtd_confine', 'confine.c')
vtd_confine_dep = declare_dependency(
  include_directories : include_directories('.'),
  link_with : vtd_confine_lib)

vitrined_worker_exe = executable('vitrined-worker', 'worker.c',
  dependencies : [vtd_confine_dep, vtd_store_dep, cjson_dep, zip_dep, zlib_dep, thread_dep],
  install : true,
  install_dir : get_option('libexecdir'))

vtd_mapcache_lib = static_library('vtd_mapcache', 'mapcache.c', dependencies : thread_dep)
vtd_mapcache_dep = declare_dependency(
  include_directories : include_directories('.'),
  link_with : vtd_mapcache_lib,
  dependencies : thread_dep)

# The thumbnail renderer (render/: the vitrine_render library, which sets have_thumbnails) and
# its long-lived process, vitrined-render (renderd.c).
subdir('render')
if have_thumbnails
  vitrined_render_exe = executable('vitrined-render', 'renderd.c',
    dependencies : [vitrine_render_dep, vtd_confine_dep, vtd_store_dep],
    install : true,
    install_dir : get_option('libexecdir'))
endif

mhd_dep = dependency('libmicrohttpd')
# The daemon's modules (see daemon.h), built once for vitrined, vitrined-nothumbs and the HTTP
# fuzzer; only vitrined.c (start-up) differs between them.
vtd_daemon_lib = static_library('vtd_daemon',
  'http.c', 'routes.c', 'conns.c', 'api_models.c', 'upload.c', 'api_scenes.c', 'api_prims.c',
  'api_thumbs.c', 'web.c', 'config.c', 'jobs.c', 'catalog.c', 'thumbs.c', 'scene_check.c', 'board_pos.c', 'scene_compose.c', 'board.c',
  'offload.c', 'primcache.c',
  dependencies : [vtd_store_dep, vtd_mapcache_dep, mhd_dep, cjson_dep, thread_dep, m_dep])
vtd_daemon_dep = declare_dependency(
  include_directories : include_directories('.'),
  link_with : vtd_daemon_lib,
  dependencies : [vtd_store_dep, vtd_mapcache_dep, mhd_dep, cjson_dep, thread_dep, m_dep])
vitrined_sources = files('vitrined.c')
vitrined_exe = executable('vitrined', vitrined_sources,
  dependencies : vtd_daemon_dep,
  c_args : (have_thumbnails ? ['-DVTD_HAVE_THUMBNAILS=1'] : []) + [
    '-DVTD_WEB_INSTALLED="@0@"'.format(get_option('prefix') / get_option('datadir') / 'vitrine' / 'web'),
    '-DVTD_WEB_SOURCE="@0@"'.format(meson.project_source_root() / 'web'),
    '-DVTD_LIBEXECDIR="@0@"'.format(get_option('prefix') / get_option('libexecdir')),
  ],
  install : true)

# vitrined as a machine without EGL builds it (thumbnails answer 501): for the tests, which
# check that answer and the gallery's placeholder on a machine that has EGL. Not installed.
vitrined_nothumbs_exe = executable('vitrined-nothumbs', vitrined_sources,
  dependencies : vtd_daemon_dep,
  c_args : [
    '-DVTD_WEB_SOURCE="@0@"'.format(meson.project_source_root() / 'web'),
    '-DVTD_LIBEXECDIR="@0@"'.format(get_option('prefix') / get_option('libexecdir')),
  ],
  install : false)
