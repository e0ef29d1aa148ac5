# vitrine/version.h from project()'s version: written into the build's converter/include/vitrine/,
# which include_directories('include') (vitrine_inc, so every user of vitrine_dep) searches
# beside the source folder.
vt_version = meson.project_version().split('.')
if vt_version.length() != 3
  error('the project version must be MAJOR.MINOR.PATCH, not ' + meson.project_version())
endif
configure_file(input : 'version.h.in', output : 'version.h',
  configuration : {
    'VT_VERSION_STRING' : meson.project_version(),
    'VT_VERSION_MAJOR' : vt_version[0].to_int(),
    'VT_VERSION_MINOR' : vt_version[1].to_int(),
    'VT_VERSION_PATCH' : vt_version[2].to_int(),
  })
