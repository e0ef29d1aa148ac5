# The C sources as .clang-format lays them out (clang-format from Debian's clang-format).
test('clang-format', find_program('sh'),
  args : [files('check_format.sh')],
  env : test_env,
  suite : 'format',
  timeout : 300)
