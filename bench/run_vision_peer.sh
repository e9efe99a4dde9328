#!/usr/bin/env bash
# Peer comparison of handsynth-vision with OpenCV (pose accuracy per simulation cell and
# detection time per frame), on identical inputs exported from Rust.
# Usage: bench/run_vision_peer.sh [DIR]   (default DIR: bench/data/vision)
set -euo pipefail
cd "$(dirname "$0")/.."
DIR="${1:-bench/data/vision}"
VENV=bench/.venv-vision
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --upgrade pip
    "$VENV/bin/pip" install --quiet opencv-python-headless numpy
fi
cargo run --release -p handsynth-vision --example export_vision_data -- "$DIR"
"$VENV/bin/python" bench/vision_peer.py "$DIR"
