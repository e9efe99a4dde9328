#!/usr/bin/env bash
# Synthesis II benchmarks (BENCHMARKS.md, "Synthesis II"):
#   must-show 1: the hybrid GA from a random start (no anatomical prior), full hand, m = 27,
#                noise-free, 10 seeds (each a different random generic subject and GA seed),
#                600 s limit each, population 20, 60 LM iterations per individual;
#   must-show 5: the index+middle sub-problem (m = 45), 10 seeds, distinct exact solutions
#                after a fixed budget (--keep-going equivalent: stop at the time limit).
# Usage: bench/ga_random_start.sh [OUTDIR] [full|im|prior|all]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-bench/out}
what=${2:-all}
mkdir -p "$out"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/handsynth-target}
cargo build --release -q -p handsynth-synth --example ga_experiment
bin=$CARGO_TARGET_DIR/release/examples/ga_experiment
run() { "$bin" "$@" | grep --line-buffered '^RESULT'; }
if [[ $what == full || $what == all ]]; then
  for seed in 1 2 3 4 5 6 7 8 9 10; do
    run index,middle,third,fourth,thumb 27 20 60 "$seed" 100000 600 random
  done | tee "$out/ga_full.txt"
fi
if [[ $what == im || $what == all ]]; then
  for seed in 1 2 3 4 5 6 7 8 9 10; do
    run index,middle 45 20 60 "$seed" 100000 60 random keep
  done | tee "$out/ga_im.txt"
fi
if [[ $what == prior || $what == all ]]; then
  for seed in 1 2 3 4 5 6 7 8 9 10; do
    run index,middle,third,fourth,thumb 27 20 60 "$seed" 100000 600 prior
  done | tee "$out/ga_prior.txt"
fi
