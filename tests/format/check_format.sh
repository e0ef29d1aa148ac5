#!/bin/sh
# Every C source and header of the project (git's list, the fuzz corpora aside) as the repo's
# .clang-format lays it out: prints the files that differ and exits 1 when there are any.
set -u
cd "${VITRINE_SOURCE_ROOT:-$(dirname "$0")/../..}" || exit 2
command -v clang-format >/dev/null || { echo "clang-format missing (apt-get install clang-format)"; exit 77; }
command -v git >/dev/null && [ -e .git ] || { echo "not a git checkout: nothing to list"; exit 77; }
bad=0
n=0
for f in $(git ls-files '*.c' '*.h' | grep -v '^tests/fuzz/corpus'); do
    n=$((n + 1))
    if ! clang-format --dry-run --Werror "$f" >/dev/null 2>&1; then
        echo "not formatted: $f (clang-format -i $f)"
        bad=$((bad + 1))
    fi
done
echo "$n files checked, $bad not formatted"
[ "$bad" -eq 0 ]
