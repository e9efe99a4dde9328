#!/usr/bin/env bash
# Fuzzes every file parser of the `handsynth` binary with cargo-fuzz (libFuzzer): the targets
# of fuzz/ (fuzz/README.md), each on its committed seed corpus fuzz/corpus/<target>.
#
# Usage: bench/fuzz.sh [-t SECONDS] [-j PARALLEL] [--seeds] [TARGET...]
#   -t SECONDS   time per target (libFuzzer -max_total_time), default 60
#   -j PARALLEL  targets run at the same time, default 1
#   --seeds      rewrite fuzz/corpus/<target> from the library's own writers, then stop
#   TARGET...    some of: thesis task_json model_json urdf camera_yaml camera_xml camera_json
#                image labels checkpoint (default: all)
# Environment: FUZZ_TARGET_DIR (build folder, default /var/tmp/handsynth-fuzz-target),
#   FUZZ_OUT (findings and logs, default a fresh /var/tmp/handsynth-fuzz-out.XXXX, kept),
#   FUZZ_SANITIZER (none, the default: the parsers are safe Rust, and ASan would inflate the
#   memory figures; `address` for the unsafe code of dependencies), FUZZ_NICE (nice level,
#   default 0).
#
# Installs what it needs when missing: the nightly toolchain (rustup, profile minimal) and
# cargo-fuzz (crates.io). Each target runs with -timeout=10 -rss_limit_mb=1024, stops at its
# first finding, and saves it as OUT/artifacts/<target>/{crash,timeout,oom}-*. Prints one line
# per target: executions, crashes (panics and aborts, stack overflows included), timeouts
# (an input over 10 s), OOMs (over 1024 MB), peak RSS (libFuzzer's and the process's), the
# slowest input. Exit status 1 when any target had a finding or did not run.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

ALL=(thesis task_json model_json urdf camera_yaml camera_xml camera_json image labels checkpoint)
SECONDS_PER=60
PAR=1
SEEDS=0
TARGETS=()
while [ $# -gt 0 ]; do
  case "$1" in
    -t) SECONDS_PER=$2; shift 2 ;;
    -j) PAR=$2; shift 2 ;;
    --seeds) SEEDS=1; shift ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) TARGETS+=("$1"); shift ;;
  esac
done
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=("${ALL[@]}")
for t in "${TARGETS[@]}"; do
  case " ${ALL[*]} " in *" $t "*) ;; *) echo "fuzz.sh: no target '$t' (targets: ${ALL[*]})" >&2; exit 2 ;; esac
done
case "$SECONDS_PER" in ''|*[!0-9]*) echo "fuzz.sh: -t wants whole seconds, got '$SECONDS_PER'" >&2; exit 2 ;; esac
case "$PAR" in ''|*[!0-9]*|0) echo "fuzz.sh: -j wants a positive count, got '$PAR'" >&2; exit 2 ;; esac

: "${FUZZ_TARGET_DIR:=/var/tmp/handsynth-fuzz-target}"
: "${FUZZ_SANITIZER:=none}"
: "${FUZZ_NICE:=0}"

# --- tools -------------------------------------------------------------------------------
if ! command -v rustup >/dev/null 2>&1; then
  echo "fuzz.sh: rustup is not installed; cargo-fuzz needs a nightly toolchain through rustup" >&2
  exit 2
fi
if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  echo "fuzz.sh: installing the nightly toolchain (rustup toolchain install nightly --profile minimal)" >&2
  if ! rustup toolchain install nightly --profile minimal >&2; then
    echo "fuzz.sh: cannot install a nightly toolchain on this machine (offline?); libFuzzer needs one, so nothing was fuzzed" >&2
    exit 2
  fi
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz.sh: installing cargo-fuzz (cargo install cargo-fuzz --locked)" >&2
  if ! cargo install cargo-fuzz --locked >&2; then
    echo "fuzz.sh: cannot install cargo-fuzz from crates.io; nothing was fuzzed" >&2
    exit 2
  fi
fi

# --- build -------------------------------------------------------------------------------
echo "fuzz.sh: building the fuzz targets ($(rustup run nightly rustc --version), sanitizer $FUZZ_SANITIZER) in $FUZZ_TARGET_DIR" >&2
ONE=()
[ ${#TARGETS[@]} -eq 1 ] && ONE=("${TARGETS[0]}")
nice -n "$FUZZ_NICE" cargo +nightly fuzz build --fuzz-dir fuzz -s "$FUZZ_SANITIZER" \
  --target-dir "$FUZZ_TARGET_DIR" "${ONE[@]}" >&2
BIN="$FUZZ_TARGET_DIR/$(rustc -vV | sed -n 's/^host: //p')/release"

# --- seeds -------------------------------------------------------------------------------
if [ "$SEEDS" = 1 ]; then
  for t in "${TARGETS[@]}"; do
    rm -rf "fuzz/corpus/$t"
    scratch=$(mktemp -d)
    TMPDIR="$scratch" HANDSYNTH_FUZZ_SEEDS="$ROOT/fuzz/corpus/$t" "$BIN/$t" >/dev/null 2>&1 || {
      rm -rf "$scratch"; echo "fuzz.sh: $t could not write its seeds" >&2; exit 1; }
    rm -rf "$scratch"
    # The committed fixtures too, where they are files of this kind.
    case "$t" in
      thesis) { cat fixtures/thesis/indexFK.txt; printf '\n%%%%\n'; cat fixtures/thesis/axes.txt
                printf '\n%%%%\n'; cat fixtures/thesis/anglesTest.txt; } > "fuzz/corpus/$t/fixture_thesis" ;;
      camera_yaml) cp fixtures/sequence/camera.yml "fuzz/corpus/$t/fixture_camera.yml" ;;
      labels) cp fixtures/sequence/labels.json "fuzz/corpus/$t/fixture_labels.json" ;;
      task_json) cp fixtures/sequence/truth.json "fuzz/corpus/$t/fixture_truth.json" ;;
    esac
    echo "fuzz.sh: fuzz/corpus/$t: $(ls "fuzz/corpus/$t" | wc -l) seeds, $(du -sk "fuzz/corpus/$t" | cut -f1) KB" >&2
  done
  exit 0
fi

# --- runs --------------------------------------------------------------------------------
OUT=${FUZZ_OUT:-$(mktemp -d /var/tmp/handsynth-fuzz-out.XXXX)}
mkdir -p "$OUT"
echo "fuzz.sh: ${#TARGETS[@]} target(s), ${SECONDS_PER} s each, $PAR at a time; logs and findings in $OUT" >&2

fuzz_one() {
  local t=$1 work="$OUT/work/$t" art="$OUT/artifacts/$t" log="$OUT/$t.log"
  mkdir -p "$work/corpus" "$work/tmp" "$art"
  # New inputs go to the first (scratch) corpus folder; the committed seeds stay as they are.
  set +e
  TMPDIR="$work/tmp" nice -n "$FUZZ_NICE" /usr/bin/time -f 'max_rss_kb %M' -o "$work/time" \
    "$BIN/$t" "$work/corpus" "fuzz/corpus/$t" -timeout=10 -rss_limit_mb=1024 \
    -max_total_time="$SECONDS_PER" -print_final_stats=1 -artifact_prefix="$art/" >"$log" 2>&1
  local rc=$?
  set -e
  rm -rf "$work/tmp"
  local stat execs rss slow crashes timeouts ooms pr
  stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
  execs=$(stat number_of_executed_units); rss=$(stat peak_rss_mb); slow=$(stat slowest_unit_time_sec)
  crashes=$(find "$art" -name 'crash-*' | wc -l)
  timeouts=$(find "$art" -name 'timeout-*' | wc -l)
  ooms=$(find "$art" -name 'oom-*' | wc -l)
  pr=$(sed -n 's/^max_rss_kb //p' "$work/time" 2>/dev/null | tail -1)
  local verdict=ok
  if [ "$crashes$timeouts$ooms" != 000 ]; then verdict=FINDING
  elif [ "$rc" != 0 ] || [ -z "$execs" ]; then verdict="FAILED (exit $rc, see $log)"; fi
  printf '%-12s %4ss  execs %10s  crashes %s  timeouts %s  ooms %s  peak_rss %5s MB (process %5s MB)  slowest %ss  %s\n' \
    "$t" "$SECONDS_PER" "${execs:-?}" "$crashes" "$timeouts" "$ooms" "${rss:-?}" \
    "$(( ${pr:-0} / 1024 ))" "${slow:-?}" "$verdict" | tee "$OUT/$t.summary"
  if [ "$verdict" != ok ]; then
    find "$art" -type f | sed 's/^/    finding: /'
    grep -m3 -E "panicked at|ERROR: libFuzzer|overflowed its stack|SUMMARY" "$log" | sed 's/^/    /' || true
  fi
}

running=0
for t in "${TARGETS[@]}"; do
  fuzz_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$PAR" ]; then wait -n || true; running=$((running - 1)); fi
done
wait

echo "fuzz.sh: summary ($OUT)"
bad=0
for t in "${TARGETS[@]}"; do
  if [ -f "$OUT/$t.summary" ]; then cat "$OUT/$t.summary"; else echo "$t: no result"; bad=1; fi
  grep -q ' ok$' "$OUT/$t.summary" 2>/dev/null || bad=1
done
exit "$bad"
