# The vitrine CLI: convert and info from libvitrine; thumbnail from the server's renderer
# (a GL library of its own, so libvitrine stays free of GL) where thumbnails are built.
vitrine_exe = executable('vitrine', 'vitrine.c',
  dependencies : have_thumbnails ? [vitrine_dep, vtd_render_dep] : [vitrine_dep],
  c_args : have_thumbnails ? ['-DVT_HAVE_THUMBNAILS=1'] : [],
  install : true)
