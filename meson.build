project('vitrine', 'c',
  version : '0.1.0', # written only here: vitrine/version.h is generated, package.json checked
  license : 'MIT',
  meson_version : '>= 1.0.0',
  default_options : [
    'c_std=gnu11',
    'warning_level=3',
    'werror=true',
    'buildtype=debugoptimized',
    'b_ndebug=if-release',
  ])

cc = meson.get_compiler('c')
add_project_arguments(
  cc.get_supported_arguments([
    '-Wshadow', '-Wstrict-prototypes', '-Wmissing-prototypes',
    '-Wpointer-arith', '-Wformat=2', '-Wvla', '-Wimplicit-fallthrough',
    '-Wno-unused-parameter',
  ]),
  language : 'c')

if get_option('fuzzing')
  # Coverage for libFuzzer in every object; the fuzz target itself links the fuzzer.
  add_project_arguments('-fsanitize=fuzzer-no-link', language : 'c')
endif

m_dep = cc.find_library('m', required : false)
thread_dep = dependency('threads')
cjson_dep = dependency('libcjson')
zlib_dep = dependency('zlib')
stb_dep = dependency('stb')
# meshoptimizer (libmeshoptimizer-dev) ships no pkg-config file, only CMake's: found directly.
meshopt_dep = cc.find_library('meshoptimizer', has_headers : ['meshoptimizer.h'])

subdir('converter')
subdir('server')
subdir('converter/tools')
subdir('tests')

# The viewer's static files and its shaders, served by vitrined from PREFIX/share/vitrine.
install_subdir('web', install_dir : get_option('datadir') / 'vitrine')
install_subdir('shaders', install_dir : get_option('datadir') / 'vitrine')
