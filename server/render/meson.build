# The thumbnail renderer, a library of its own: libvitrine (its public headers only), EGL and
# OpenGL ES, nothing of the daemon's. The vitrine CLI (`vitrine thumbnail`) and vitrined-render
# (../renderd.c) link it; vitrined never does. Only where EGL and OpenGL ES are found: without
# them have_thumbnails is false and vitrined answers 501 for thumbnails.
egl_dep = dependency('egl', required : get_option('thumbnails'))
gles_dep = dependency('glesv2', required : get_option('thumbnails'))
have_thumbnails = egl_dep.found() and gles_dep.found()
if have_thumbnails
  shaders_h = custom_target('shaders.h',
    input : files('../../shaders/mesh.vert', '../../shaders/mesh.frag'),
    output : 'shaders.h',
    command : [find_program('python3'), files('../../shaders/embed.py'), '@OUTPUT@',
               'vtr_mesh_vert=@INPUT0@', 'vtr_mesh_frag=@INPUT1@'])
  vitrine_render_inc = include_directories('include')
  vitrine_render_lib = static_library('vitrine_render',
    'render.c', 'render_load.c', 'render_scene.c', shaders_h,
    include_directories : vitrine_render_inc,
    dependencies : [vitrine_dep, egl_dep, gles_dep, cjson_dep, m_dep])
  vitrine_render_dep = declare_dependency(
    include_directories : vitrine_render_inc,
    link_with : vitrine_render_lib,
    dependencies : [vitrine_dep, egl_dep, gles_dep, cjson_dep, m_dep])
endif
