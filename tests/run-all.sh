#!/bin/sh
# Builds Vitrine three ways and runs every test suite:
#   build/       gcc, debugoptimized: unit, corpus, hostile, fuzz replay, integration
#   build-asan/  gcc with AddressSanitizer + UBSan (halt_on_error=1): the same suites
#   build-rel/   release (-DNDEBUG): the hostile corpus, the corpus and the server again, as
#                shipped
#   build-noegl/ -Dthumbnails=disabled, as a machine without EGL builds it: it must build, and
#                the unit suite runs (the 501 answers are tested by vitrined-nothumbs above)
# Prints "N passed, N failed" over all of them and exits non-zero on any failure.
set -u
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
status=0
total_pass=0
total_fail=0

run() { # name, build dir, setup options..., -- meson test options...
    name=$1 dir=$2
    shift 2
    setup=
    while [ $# -gt 0 ] && [ "$1" != "--" ]; do setup="$setup $1"; shift; done
    shift
    echo "=== $name: meson setup $dir$setup"
    # shellcheck disable=SC2086
    if [ ! -f "$dir/build.ninja" ]; then
        meson setup "$dir" $setup >"$dir.setup.log" 2>&1 || { cat "$dir.setup.log"; status=1; return; }
    else
        meson configure "$dir" $setup >/dev/null 2>&1
    fi
    if ! ninja -C "$dir" -j "$jobs" >"$dir.ninja.log" 2>&1; then
        cat "$dir.ninja.log"; echo "build failed: $dir"; status=1; return
    fi
    out=$(meson test -C "$dir" --print-errorlogs --num-processes "$jobs" "$@" 2>&1)
    rc=$?
    echo "$out" | grep -vE '^(ninja: |\[[0-9]+/[0-9]+\] )' | grep -E 'OK|FAIL|SKIP|TIMEOUT|ERROR|Ok:|Fail:|Skipped:|^ *[a-z_]+\.(c|py):|^(ok|FAIL) ' | grep -v '^ok ' | head -200
    ok=$(echo "$out" | sed -n 's/^Ok: *\([0-9]*\).*/\1/p' | tail -1)
    fail=$(echo "$out" | sed -n 's/^Fail: *\([0-9]*\).*/\1/p' | tail -1)
    to=$(echo "$out" | sed -n 's/^Timeout: *\([0-9]*\).*/\1/p' | tail -1)
    total_pass=$((total_pass + ${ok:-0}))
    total_fail=$((total_fail + ${fail:-0} + ${to:-0}))
    [ "$rc" -eq 0 ] || status=1
}

if [ ! -d node_modules/gltf-validator ]; then
    echo "node_modules missing: run npm ci first"; exit 1
fi

run "gcc" build -Dbuildtype=debugoptimized -- 
run "asan+ubsan" build-asan -Db_sanitize=address,undefined -Db_lundef=false -Dbuildtype=debug -- --timeout-multiplier 3
run "release" build-rel -Dbuildtype=release -Db_ndebug=true -- --suite hostile --suite corpus --suite integration
run "no thumbnails" build-noegl -Dthumbnails=disabled -- --suite unit

echo "meson test suites: $total_pass passed, $total_fail failed"
if [ "$status" -ne 0 ] && [ "$total_fail" -eq 0 ]; then total_fail=1; fi
echo "$total_pass passed, $total_fail failed"
exit $status
