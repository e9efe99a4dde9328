#!/usr/bin/env bash
# Serial solves vs. handsynth.distributed on a two-node Ray cluster on this machine (loopback,
# one CPU per node): bench/distributed.sh [--tasks N] [--frames M] [--fingers LIST].
# Installs into its own venv (BENCH_VENV, default /var/tmp/handsynth-bench-ray): the package
# with its [ray] extra (`pip install ./crates/py[ray]`, a release build of the extension).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${BENCH_VENV:-/var/tmp/handsynth-bench-ray}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/handsynth-target}
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet "./crates/py[ray]"
exec "$venv/bin/python" bench/distributed.py "$@"
