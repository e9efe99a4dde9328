#!/usr/bin/env bash
# Issue 3, must-show 3: handsynth-synth's structured LM vs scipy's least_squares ('lm' =
# MINPACK lmdif with finite differences, the thesis's solver; 'trf' with the sparse Jacobian
# pattern) on the same problems from the same initial states. Everything on one core.
# Usage: bench/synth_peer.sh [SUBJECTS] [CAP_SECONDS] [CAP_FACTOR]   (defaults 3, 60 and 0)
# A scipy run is capped at the larger of CAP_SECONDS and CAP_FACTOR times our time on the same
# instance (the default strategy's on the nominal starts). PEER_ONLY="full hand:50" (comma-separated
# problem:m) limits the instances.
# Output: the per-run log on stdout and the summary table in bench/data/synth_peer/table.md.
set -euo pipefail
cd "$(dirname "$0")/.."
SUBJECTS="${1:-3}"
CAP="${2:-60}"
CAP_FACTOR="${3:-0}"
DIR=bench/data/synth_peer
VENV=bench/.venv-synth
mkdir -p "$DIR"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --upgrade pip
    "$VENV/bin/pip" install --quiet numpy scipy
fi
export RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
cargo run --release -p handsynth-synth --example peer_problems -- "$DIR/problems.json" "$SUBJECTS"
"$VENV/bin/python" bench/synth_peer.py "$DIR/problems.json" --cap "$CAP" --cap-factor "$CAP_FACTOR" --markdown "$DIR/table.md"
