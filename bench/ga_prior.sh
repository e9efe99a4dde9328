#!/usr/bin/env bash
# Issue 4, must-show 2: the hybrid GA with the anatomical start (--init nominal: the nominal
# hand's prior, seeds, and Synthesis I's LM fit as an exact seed) on 10 generic subjects at
# m = 27, noise-free; seed s = subject s = GA seed s. Prints one line per seed and the count
# of runs whose best solution is the subject (every axis within 1e-6 rad / 1e-6 mm).
# Usage: bench/ga_prior.sh [TIME_PER_RUN=90s] [M=27] [SEEDS=10]
set -euo pipefail
cd "$(dirname "$0")/.."
T=${1:-90s}; M=${2:-27}; N=${3:-10}
: "${CARGO_TARGET_DIR:=/var/tmp/handsynth-target}"; export CARGO_TARGET_DIR
cargo build --release -q -p handsynth
H="$CARGO_TARGET_DIR/release/handsynth"
W=$(mktemp -d); trap 'rm -rf "$W"' EXIT
ok=0
for s in $(seq 1 "$N"); do
  "$H" gen-data --subject --seed "$s" --poses "$M" -o "$W/t$s.json" >/dev/null 2>&1
  start=$(date +%s.%N)
  "$H" solve -S ga "$W/t$s.json" -o "$W/ga$s" --init nominal -T "$T" --seed "$s" --solutions 1 > "$W/log$s" 2>&1 || true
  end=$(date +%s.%N)
  line=$(grep -m1 "from the truth" "$W/log$s" || echo "no exact solution")
  d=$(echo "$line" | sed -n 's/.*from the truth max \([0-9.e+-]*\) rad \/ \([0-9.e+-]*\) mm.*/\1 \2/p')
  rec=no
  if [ -n "$d" ] && python3 -c "import sys; a,b=map(float,sys.argv[1:]); sys.exit(0 if a<1e-6 and b<1e-6 else 1)" $d; then rec=yes; ok=$((ok+1)); fi
  printf 'seed %2d: subject recovered %-3s  %s  (%.1f s)  %s\n' "$s" "$rec" "$(grep -m1 -o 'seeding: LM fit at RMS [0-9.e+-]* mm' "$W/log$s" || true)" "$(echo "$end - $start" | bc)" "$(grep -m1 -o '[A-Za-z]* after [0-9]* generations' "$W/log$s" || true)"
done
echo "recovered $ok / $N (m = $M, $T per run)"
