# The vitrine CLI: convert and info from libvitrine; thumbnail from the renderer library
# (server/render/: GL, so libvitrine stays free of it) where thumbnails are built.
vitrine_exe = executable('vitrine', 'vitrine.c',
  dependencies : have_thumbnails ? [vitrine_dep, vitrine_render_dep] : [vitrine_dep],
  c_args : have_thumbnails ? ['-DVT_HAVE_THUMBNAILS=1'] : [],
  install : true)
