#!/usr/bin/env bash
# Vitrine converter benchmark: OBJ -> glTF, vitrine versus peer converters.
# This is a benchmark, not a test: it never fails on slow numbers, only on bad usage.
#
# Usage: tests/bench/run.sh [--vitrine PATH] [--size small|full] [--runs N]
#                           [--slow SECONDS] [--cache DIR] [--validate]
#
#   --vitrine PATH  converter binary (default: build/converter/tools/vitrine)
#   --size          full (default): ~2,000,000-triangle torus, ~168 MB OBJ (and ~109 MB
#                   without normals); small: ~20,000 triangles, for a quick check
#   --runs N        runs per tool and input (default 3); the median wall time is reported
#   --slow S        a tool whose first run takes longer than S seconds (default 20) is run
#                   only once on that input, to keep a full run under ~5 minutes
#   --cache DIR     where the generated OBJ files live (default /tmp/vitrine-bench)
#   --validate      validate vitrine's output once per input with tests/tools/validate-gltf.mjs
#
# Needs (installs nothing; says what is missing): python3, GNU time (/usr/bin/time,
# Debian package `time`), node + `npm ci` (gltfpack, obj2gltf, gltf-validator),
# `assimp` (Debian package `assimp-utils`). A missing or failing tool is shown as such in
# the table.
#
# What runs, per input (each timed with `/usr/bin/time -f '%e %M'`, output into a fresh
# empty temp dir, page cache warmed with `cat IN >/dev/null` before each tool):
#   vitrine              vitrine convert IN -o DIR               (DIR/model.gltf + model.bin)
#   gltfpack -noq -kv    gltfpack -noq -kv -i IN -o DIR/out.gltf
#       -noq: float output without quantization or extensions, like vitrine's;
#       -kv: keep vertex attributes even if unused (no material uses the texcoords, so
#       gltfpack would drop TEXCOORD_0 otherwise). The like-for-like peer.
#   gltfpack -noq -kv -gn 180   (no-normals input only)
#       gltfpack 1.3 generates no normals unless told: `-gn A` generates them where absent
#       with crease angle A degrees. 180 = fully smooth (no creases), which is what a
#       smooth-normal generator does; on this torus -gn 60 gives the same normals in about
#       the same time. This is the fair peer for the no-normals input (the plain row writes no
#       NORMAL at all, so it does less work than vitrine).
#   obj2gltf -s          obj2gltf -s -i IN -o DIR/out.gltf
#       -s (--separate) writes out.gltf + a .bin like vitrine, instead of embedding the
#       buffer as base64 in the JSON. obj2gltf has no normal generation.
#   assimp               assimp export IN DIR/out.gltf -fgltf2
#   assimp -gsn          (no-normals input only) same with -gsn: generate smooth normals.
#
# Notes: the npm gltfpack is the WebAssembly build run by node (node_modules/.bin, not
# npx, which adds ~0.45 s per call); the native gltfpack is faster. Peak RSS is GNU time's
# %M (max RSS of the process tree's largest process), in MiB. MB/s = OBJ bytes / 1e6 /
# median wall seconds. Ratios: "speedup" = peer wall / vitrine wall (>1: vitrine faster),
# "RSS ratio" = vitrine RSS / peer RSS (<1: vitrine smaller).
# Target: vitrine at least 4x faster than `gltfpack -noq -kv` with at most half its peak
# RSS (on the no-normals input, against `gltfpack -noq -kv -gn 180`).

set -u

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
VITRINE="$ROOT/build/converter/tools/vitrine"
SIZE=full
RUNS=3
SLOW=20
CACHE=${VITRINE_BENCH_CACHE:-/tmp/vitrine-bench}
VALIDATE=0

usage() {
    sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'
    exit "${1:-2}"
}

while [ $# -gt 0 ]; do
    case "$1" in
        --vitrine) [ $# -ge 2 ] || usage; VITRINE=$2; shift 2 ;;
        --vitrine=*) VITRINE=${1#*=}; shift ;;
        --size) [ $# -ge 2 ] || usage; SIZE=$2; shift 2 ;;
        --size=*) SIZE=${1#*=}; shift ;;
        --runs) [ $# -ge 2 ] || usage; RUNS=$2; shift 2 ;;
        --runs=*) RUNS=${1#*=}; shift ;;
        --slow) [ $# -ge 2 ] || usage; SLOW=$2; shift 2 ;;
        --slow=*) SLOW=${1#*=}; shift ;;
        --cache) [ $# -ge 2 ] || usage; CACHE=$2; shift 2 ;;
        --cache=*) CACHE=${1#*=}; shift ;;
        --validate) VALIDATE=1; shift ;;
        -h|--help) usage 0 ;;
        *) echo "run.sh: unknown argument: $1" >&2; usage ;;
    esac
done
case "$SIZE" in small|full) ;; *) echo "run.sh: --size must be small or full" >&2; exit 2 ;; esac
case "$RUNS" in ''|*[!0-9]*|0) echo "run.sh: --runs must be a positive integer" >&2; exit 2 ;; esac
case "$SLOW" in ''|*[!0-9.]*) echo "run.sh: --slow must be a number of seconds" >&2; exit 2 ;; esac
case "$VITRINE" in /*) ;; *) VITRINE="$PWD/$VITRINE" ;; esac

# --- prerequisites ---------------------------------------------------------------------
missing=""
command -v python3 >/dev/null 2>&1 || { echo "run.sh: python3 is required (apt-get install python3)" >&2; exit 1; }
if ! /usr/bin/time -f '%e %M' true >/dev/null 2>&1; then
    echo "run.sh: GNU time is required at /usr/bin/time: apt-get install time" >&2
    exit 1
fi
GLTFPACK="$ROOT/node_modules/.bin/gltfpack"
OBJ2GLTF="$ROOT/node_modules/.bin/obj2gltf"
if ! command -v node >/dev/null 2>&1; then
    missing="$missing
  node: apt-get install nodejs npm, then npm ci (in $ROOT)"
elif [ ! -x "$GLTFPACK" ] || [ ! -x "$OBJ2GLTF" ]; then
    missing="$missing
  gltfpack/obj2gltf: run npm ci (in $ROOT)"
fi
ASSIMP=$(command -v assimp 2>/dev/null || true)
[ -n "$ASSIMP" ] || missing="$missing
  assimp: apt-get install assimp-utils"
[ -x "$VITRINE" ] || missing="$missing
  vitrine ($VITRINE): meson setup build -Dbuildtype=release && ninja -C build, or --vitrine PATH"
if [ -n "$missing" ]; then
    echo "run.sh: missing (those rows will say so):$missing" >&2
fi

# --- inputs ----------------------------------------------------------------------------
mapfile -t INPUTS < <(python3 "$ROOT/tests/bench/gen_obj.py" --size "$SIZE" --cache "$CACHE")
if [ "${#INPUTS[@]}" -ne 2 ] || [ ! -f "${INPUTS[0]}" ] || [ ! -f "${INPUTS[1]}" ]; then
    echo "run.sh: generating the inputs failed" >&2
    exit 1
fi

WORK=$(mktemp -d "${TMPDIR:-/tmp}/vitrine-bench-run.XXXXXX") || exit 1
cleanup() { rm -rf "$WORK"; }
trap cleanup EXIT
trap 'exit 130' INT TERM
RESULTS="$WORK/results.tsv"
: >"$RESULTS"

# bench LABEL INPUT OUTFILE(relative to out dir) CMD... ; "{IN}" and "{OUT}" in CMD are
# replaced by the input path and the (fresh, empty) output directory.
bench() {
    local label=$1 in=$2 outfile=$3
    shift 3
    local name times="" rss="" status=ok n=0 i a tf log t m rc
    name=$(basename "$in" .obj)
    printf '  %-28s %-24s' "$label" "$name" >&2
    cat "$in" >/dev/null
    for ((i = 1; i <= RUNS; i++)); do
        rm -rf "$WORK/out"
        mkdir -p "$WORK/out"
        local cmd=()
        for a in "$@"; do
            a=${a//\{IN\}/$in}
            cmd+=("${a//\{OUT\}/$WORK/out}")
        done
        tf="$WORK/time.txt"
        log="$WORK/log-$n.txt"
        /usr/bin/time -f '%e %M' -o "$tf" "${cmd[@]}" >"$log" 2>&1 </dev/null
        rc=$?
        read -r t m < <(tail -n 1 "$tf")
        if [ "$rc" -ne 0 ]; then
            status="FAIL(rc=$rc)"
            echo " $status: ${cmd[*]}" >&2
            tail -n 5 "$log" | sed 's/^/      /' >&2
            break
        fi
        if [ ! -s "$WORK/out/$outfile" ]; then
            status="FAIL(no $outfile)"
            echo " $status: ${cmd[*]}" >&2
            tail -n 5 "$log" | sed 's/^/      /' >&2
            break
        fi
        if [ "$VALIDATE" = 1 ] && [ "$label" = vitrine ] && [ "$i" = 1 ]; then
            node "$ROOT/tests/tools/validate-gltf.mjs" "$WORK/out/$outfile" >"$WORK/validate.txt" 2>&1 ||
                status="INVALID"
        fi
        n=$i
        times="$times${times:+,}$t"
        rss="$rss${rss:+,}$m"
        printf ' %6ss' "$t" >&2
        # A very slow tool runs once (keeps a full run within a few minutes).
        if awk -v t="$t" -v s="$SLOW" 'BEGIN { exit !(t > s) }'; then
            [ "$RUNS" -gt 1 ] && printf ' (slow: 1 run)' >&2
            break
        fi
    done
    case $status in ok | INVALID) echo >&2 ;; esac
    if [ -s "$WORK/validate.txt" ]; then
        sed -e "s|^$WORK/out/|validate: |" -e 's/^/      /' "$WORK/validate.txt" >&2
        rm -f "$WORK/validate.txt"
    fi
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$label" "$name" "$(stat -c %s "$in")" "$status" "$n" "$times" "$rss" >>"$RESULTS"
    rm -rf "$WORK/out"
}

skip() { # skip LABEL INPUT WHY
    printf '  %-28s %-24s %s\n' "$1" "$(basename "$2" .obj)" "$3" >&2
    printf '%s\t%s\t%s\t%s\t0\t\t\n' "$1" "$(basename "$2" .obj)" "$(stat -c %s "$2")" "$3" >>"$RESULTS"
}

echo "Vitrine OBJ->glTF benchmark, size=$SIZE, runs=$RUNS, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC')" >&2
for in in "${INPUTS[@]}"; do
    printf '  input %s: %.1f MB\n' "$in" "$(awk -v b="$(stat -c %s "$in")" 'BEGIN { print b / 1e6 }')" >&2
done
if [ -x "$GLTFPACK" ] && command -v node >/dev/null 2>&1; then
    echo "  $("$GLTFPACK" -v 2>&1 | head -n 1) (npm, WebAssembly), obj2gltf $("$OBJ2GLTF" --version 2>&1 | head -n 1), node $(node --version)" >&2
fi
[ -n "$ASSIMP" ] && echo "  assimp $("$ASSIMP" version 2>&1 | grep -i -m 1 'version' | sed 's/.*[Vv]ersion *//' | cut -d' ' -f1)" >&2

NN_IN=${INPUTS[1]}
for in in "${INPUTS[@]}"; do
    if [ -x "$VITRINE" ]; then
        bench vitrine "$in" model.gltf "$VITRINE" convert "{IN}" -o "{OUT}"
    else
        skip vitrine "$in" "missing"
    fi
    if [ -x "$GLTFPACK" ] && command -v node >/dev/null 2>&1; then
        bench "gltfpack -noq -kv" "$in" out.gltf "$GLTFPACK" -noq -kv -i "{IN}" -o "{OUT}/out.gltf"
        if [ "$in" = "$NN_IN" ]; then
            bench "gltfpack -noq -kv -gn 180" "$in" out.gltf "$GLTFPACK" -noq -kv -gn 180 -i "{IN}" -o "{OUT}/out.gltf"
        fi
        bench "obj2gltf -s" "$in" out.gltf "$OBJ2GLTF" -s -i "{IN}" -o "{OUT}/out.gltf"
    else
        skip "gltfpack -noq -kv" "$in" "missing (npm ci)"
        [ "$in" = "$NN_IN" ] && skip "gltfpack -noq -kv -gn 180" "$in" "missing (npm ci)"
        skip "obj2gltf -s" "$in" "missing (npm ci)"
    fi
    if [ -n "$ASSIMP" ]; then
        bench assimp "$in" out.gltf "$ASSIMP" export "{IN}" "{OUT}/out.gltf" -fgltf2
        if [ "$in" = "$NN_IN" ]; then
            bench "assimp -gsn" "$in" out.gltf "$ASSIMP" export "{IN}" "{OUT}/out.gltf" -fgltf2 -gsn
        fi
    else
        skip assimp "$in" "missing (apt-get install assimp-utils)"
        [ "$in" = "$NN_IN" ] && skip "assimp -gsn" "$in" "missing (apt-get install assimp-utils)"
    fi
done

echo >&2
python3 - "$RESULTS" <<'EOF'
import statistics, sys

rows = []
with open(sys.argv[1]) as f:
    for line in f:
        label, name, size, status, n, times, rss = line.rstrip("\n").split("\t")
        r = {"tool": label, "input": name, "size": int(size), "status": status, "n": int(n)}
        if status in ("ok", "INVALID") and times:
            r["wall"] = statistics.median(float(x) for x in times.split(","))
            r["rss"] = statistics.median(int(x) for x in rss.split(",")) / 1024.0
        rows.append(r)

vit = {r["input"]: r for r in rows if r["tool"] == "vitrine" and "wall" in r}
hdr = ("tool", "input", "runs", "wall s", "MB/s", "RSS MiB", "speedup", "RSS ratio")
fmt = "%-26s %-22s %4s %8s %7s %8s %8s %9s"
print(fmt % hdr)
print("-" * 98)
for r in rows:
    if "wall" not in r:
        print("%-26s %-22s %4s  %s" % (r["tool"], r["input"], "-", r["status"]))
        continue
    mbs = r["size"] / 1e6 / r["wall"] if r["wall"] > 0 else float("inf")
    v = vit.get(r["input"])
    if v and r["wall"] > 0 and v["wall"] > 0:
        speed = "%.2fx" % (r["wall"] / v["wall"])
        rssr = "%.2f" % (v["rss"] / r["rss"])
    elif v:
        speed, rssr = "n/a", "%.2f" % (v["rss"] / r["rss"])
    else:
        speed = rssr = "-"
    note = "" if r["status"] == "ok" else "  " + r["status"]
    print(fmt % (r["tool"], r["input"], r["n"], "%.2f" % r["wall"], "%.0f" % mbs,
                 "%.0f" % r["rss"], speed, rssr) + note)
print()
print("speedup = peer wall / vitrine wall; RSS ratio = vitrine peak RSS / peer peak RSS;")
print("wall = median of the runs; MB/s = OBJ MB (1e6 bytes) / wall.")

# Target: >= 4x faster than gltfpack -noq -kv, <= 0.5x its peak RSS (no-normals input:
# against the normal-generating gltfpack row).
for inp, v in vit.items():
    ref = "gltfpack -noq -kv -gn 180" if inp.endswith("-nonormals") else "gltfpack -noq -kv"
    p = next((r for r in rows if r["tool"] == ref and r["input"] == inp and "wall" in r), None)
    if p is None:
        continue
    s = p["wall"] / v["wall"] if v["wall"] > 0 else float("inf")
    q = v["rss"] / p["rss"]
    ok = s >= 4.0 and q <= 0.5
    print("target on %-22s vs %-26s speedup %5.2fx (>= 4), RSS ratio %.2f (<= 0.5): %s"
          % (inp, ref + ":", s, q, "MET" if ok else "NOT MET"))
EOF
