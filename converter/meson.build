vitrine_inc = include_directories('include')
# The version, written once in project(): vitrine/version.h, generated into the build's
# converter/include/vitrine/, which vitrine_inc searches too.
subdir('include/vitrine')

# Our own stb_image/stb_image_write build (see stb_impl.c): only the headers from Debian.
stb_headers = stb_dep.partial_dependency(compile_args : true, includes : true)
stb_lib = static_library('vt_stb', 'src/stb_impl.c',
  include_directories : vitrine_inc,
  dependencies : [stb_headers, zlib_dep],
  override_options : ['warning_level=0', 'werror=false'],
  c_args : ['-w'],
  pic : true)

libvitrine_sources = files(
  'src/closed.c',
  'src/dedup.c',
  'src/fileset.c',
  'src/gltf.c',
  'src/gltfdoc.c',
  'src/gltfdoc_read.c',
  'src/gltfdoc_merge.c',
  'src/indices.c',
  'src/mesh.c',
  'src/model.c',
  'src/mtl.c',
  'src/normals.c',
  'src/numparse.c',
  'src/obj.c',
  'src/obj_faces.c',
  'src/obj_read.c',
  'src/obj_statements.c',
  'src/font.c',
  'src/primitive.c',
  'src/primitive_shapes.c',
  'src/shading.c',
  'src/threads.c',
  'src/transform.c',
  'src/triangulate.c',
  'src/util.c',
)

libvitrine = static_library('vitrine', libvitrine_sources,
  include_directories : vitrine_inc,
  dependencies : [cjson_dep, zlib_dep, m_dep, thread_dep, meshopt_dep],
  link_with : stb_lib,
  pic : true)

# For libvitrine's users: its public headers (include/vitrine/) only.
vitrine_dep = declare_dependency(
  include_directories : vitrine_inc,
  link_with : [libvitrine, stb_lib],
  dependencies : [cjson_dep, zlib_dep, m_dep, thread_dep, meshopt_dep])

# For the unit tests and benchmarks that test the internals (internal.h, stb_impl.h): nothing
# else may include src/.
vitrine_internal_dep = declare_dependency(
  include_directories : include_directories('src'),
  dependencies : vitrine_dep)

# The vitrine CLI is built in tools/, after server/: `vitrine thumbnail` uses server/render/.
