"""What the Python test suites share, found through PYTHONPATH (tests/meson.build sets it to
tests/lib for every test):

- vitrine_test.vtd: the real vitrined on port 0 with a temp data directory, HTTP requests,
  upload bodies, counted checks, and test files split into groups (one meson test() each);
- vitrine_test.png: a small PNG reader and image comparisons.

By hand: PYTHONPATH=tests/lib python3 tests/integration/cors.py (the binaries default to
build/; VITRINED, VITRINE... name others)."""
