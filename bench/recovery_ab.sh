#!/usr/bin/env bash
# Issue 3, must-show 1, two versions of the solver side by side: the `recovery` example of
# commit BASE (default: the one before the LM linear-algebra change) and of the working tree,
# each on one thread and one core (taskset), the same subject at the same time, so that both see
# the same load on a shared machine; one subject after another. Prints per subject both
# versions' attempts and seconds and their ratio, then each version's count and median.
# Usage: bench/recovery_ab.sh [M=50] [SUBJECTS=20] [BASE=1eb7ca8]
# Env: FROM (first subject, default 0); BASE_ENV / NEW_ENV: space-separated VAR=VALUE settings
# of the `recovery` example for each side (e.g. BASE_ENV=PLAINPRIOR=1 with BASE_BIN and
# NEW_BIN the same binary: one version, two option sets).
set -euo pipefail
cd "$(dirname "$0")/.."
M=${1:-50}; N=${2:-20}; BASE=${3:-1eb7ca8}
: "${CARGO_TARGET_DIR:=/var/tmp/handsynth-target}"; export CARGO_TARGET_DIR
W=$(mktemp -d); trap 'git worktree remove --force "$W/base" >/dev/null 2>&1 || true; rm -rf "$W"' EXIT
# BASE_BIN / NEW_BIN: already built binaries of the two versions (skip the builds).
if [ -n "${BASE_BIN:-}" ]; then cp "$BASE_BIN" "$W/old"; else
  git worktree add -q --detach "$W/base" "$BASE"
  (cd "$W/base" && CARGO_TARGET_DIR="$CARGO_TARGET_DIR-ab-base" cargo build --release -q -p handsynth-synth --example recovery)
  cp "$CARGO_TARGET_DIR-ab-base/release/examples/recovery" "$W/old"
fi
if [ -n "${NEW_BIN:-}" ]; then cp "$NEW_BIN" "$W/new"; else
  cargo build --release -q -p handsynth-synth --example recovery
  cp "$CARGO_TARGET_DIR/release/examples/recovery" "$W/new"
fi
field() { sed -E "s/.*recovered ([a-z]+).* attempts ([0-9]+).*time ([0-9.]+) s.*/\\$1/" "$2"; }
FROM=${FROM:-0}
read -r -a base_env <<< "${BASE_ENV:-}"
read -r -a new_env <<< "${NEW_ENV:-}"
for s in $(seq "$FROM" $((FROM + N - 1))); do
  env "${base_env[@]}" FIRST=$s RAYON_NUM_THREADS=1 taskset -c 0 "$W/old" "$M" 1 | grep '^subject' > "$W/o$s" &
  env "${new_env[@]}" FIRST=$s RAYON_NUM_THREADS=1 taskset -c 1 "$W/new" "$M" 1 | grep '^subject' > "$W/n$s" &
  wait
  printf 'subject %2d: base %-5s %s attempt(s) %8.3f s | new %-5s %s attempt(s) %8.3f s | base/new %.2f\n' "$s" \
    "$(field 1 "$W/o$s")" "$(field 2 "$W/o$s")" "$(field 3 "$W/o$s")" \
    "$(field 1 "$W/n$s")" "$(field 2 "$W/n$s")" "$(field 3 "$W/n$s")" \
    "$(echo "$(field 3 "$W/o$s") / $(field 3 "$W/n$s")" | bc -l)"
done
for v in o n; do
  python3 - "$W" "$v" "$N" "$FROM" <<'EOF'
import re, statistics, sys
w, v, n, first = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
rows = [open(f"{w}/{v}{s}").read() for s in range(first, first + n)]
t = [float(re.search(r"time ([0-9.]+) s", r).group(1)) for r in rows]
ok = sum("recovered true" in r for r in rows)
print(f"{'base' if v == 'o' else 'new '}: recovered {ok} / {n}, median {statistics.median(t):.3f} s, total {sum(t):.1f} s")
EOF
done
