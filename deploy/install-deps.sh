#!/bin/sh
# Installs what Vitrine needs on Debian 12 from Debian's packages (and npm for the tests).
#   deploy/install-deps.sh          build and run
#   deploy/install-deps.sh --test   also the test tools (cmocka, clang for the fuzzer,
#                                   clang-format for the format check, node,
#                                   nginx to check deploy/'s example, chromium for the
#                                   browser suite: Debian's, driven by npm's playwright-core)
#   deploy/install-deps.sh --bench  also the benchmarks' peers (wrk, nginx, f3d under Xvfb)
set -eu
SUDO=
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi

# Thumbnails: EGL and OpenGL ES headers, and Mesa's drivers (libgl1-mesa-dri: nothing depends on
# it, and without it EGL cannot start llvmpipe; see ../shared/PLATFORM.md).
BUILD="gcc meson ninja-build pkg-config libcjson-dev zlib1g-dev libstb-dev libmicrohttpd-dev libzip-dev libmeshoptimizer-dev libegl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri"
TEST="libcmocka-dev clang clang-format python3 time strace nginx-light chromium"
BENCH="wrk nginx-light python3 time f3d xvfb"

pkgs=$BUILD
if [ "${1:-}" = "--test" ]; then
    pkgs="$pkgs $TEST"
    # Node runs the Khronos glTF validator; Debian's nodejs and npm will do where none is.
    command -v node >/dev/null 2>&1 || pkgs="$pkgs nodejs"
    command -v npm >/dev/null 2>&1 || pkgs="$pkgs npm"
elif [ "${1:-}" = "--bench" ]; then
    pkgs="$pkgs $BENCH"
fi

missing=
for p in $pkgs; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"
done
# A node/npm found on PATH but not from Debian counts as present.
if [ -n "$missing" ]; then
    echo "installing:$missing"
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    # shellcheck disable=SC2086
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
fi
