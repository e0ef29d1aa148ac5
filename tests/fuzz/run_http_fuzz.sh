#!/bin/bash
# Fuzzes vitrined's HTTP API (fuzz_http, built with -Dfuzzing=true) for a while, one job, and
# appends the run's wall and CPU time to BUILD/fuzz-http.log.
#
#   tests/fuzz/run_http_fuzz.sh BUILD SECONDS [extra libFuzzer flags]
#
# The working corpus is BUILD/fuzz-http-corpus (started from tests/fuzz/corpus_http), findings
# go to BUILD/fuzz-http-artifacts/. To fold new inputs back into the kept corpus:
#   BUILD/tests/fuzz/fuzz_http -merge=1 tests/fuzz/corpus_http BUILD/fuzz-http-corpus
# A finding replays with: BUILD/tests/fuzz/fuzz_http FILE (or fuzz_http_replay FILE).
set -eu
build=${1:?usage: run_http_fuzz.sh BUILD SECONDS [libFuzzer flags]}
seconds=${2:?usage: run_http_fuzz.sh BUILD SECONDS [libFuzzer flags]}
shift 2
here=$(cd "$(dirname "$0")" && pwd)
corpus=$build/fuzz-http-corpus
artifacts=$build/fuzz-http-artifacts
mkdir -p "$corpus" "$artifacts"
[ -n "$(ls -A "$corpus")" ] || cp "$here"/corpus_http/* "$corpus"/
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:abort_on_error=1:detect_leaks=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
start=$(date -u +%FT%TZ)
rc=0
# GNU time: the fuzzer's CPU with its children's (converters, the stub renderer).
/usr/bin/time -f '%e %U %S' -o "$build"/.fuzz-http-time \
    "$build"/tests/fuzz/fuzz_http -max_total_time="$seconds" -dict="$here"/http.dict \
    -rss_limit_mb=4096 -timeout=20 -max_len=4096 -artifact_prefix="$artifacts"/ "$@" "$corpus" \
    2>"$build"/fuzz-http-last.txt || rc=$?
read -r wall user sys < <(tail -1 "$build"/.fuzz-http-time)
cpu=$(echo "$user + $sys" | bc)
printf '%s wall=%.0fs cpu=%ss rc=%s %s\n' "$start" "$wall" "$cpu" "$rc" "$*" >>"$build"/fuzz-http.log
# The stores of harnesses that are gone (a crash leaves its own behind).
for d in /dev/shm/vitrine-fuzz-http-* /tmp/vitrine-fuzz-http-*; do
    [ -d "$d" ] || continue
    p=${d#*vitrine-fuzz-http-}
    p=${p%%-*}
    kill -0 "$p" 2>/dev/null || rm -rf "$d"
done
tail -5 "$build"/fuzz-http-last.txt
awk '{for (i = 1; i <= NF; i++) if ($i ~ /^cpu=/) { sub("cpu=", "", $i); sub("s", "", $i); t += $i } }
     END { printf "fuzz_http: %.1f CPU-minutes in %s so far\n", t / 60, FILENAME }' "$build"/fuzz-http.log
exit $rc
