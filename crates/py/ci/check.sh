#!/usr/bin/env bash
# The Python package's CI check (called from .ci/run): a fresh venv, the README's install
# command, then the pytest suite and the example. Fails loudly on any failure, and also when
# pytest collects no tests (its exit code 5) or reports fewer tests than expected.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
cd "$root"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/handsynth-target}
venv="$CARGO_TARGET_DIR/py-venv"
report="$CARGO_TARGET_DIR/py-junit.xml"
py=${PYTHON:-python3}

t0=$(date +%s)
"$py" -m venv --clear "$venv"
# The README's install command (maturin is fetched by pip as the PEP 517 backend) with the
# package's [test] extra: every test dependency, one list in crates/py/pyproject.toml
# (pytest, mypy, opencv for test_calibrate, mujoco + yourdfpy + pillow for test_consumers,
# whose render's offscreen GL is EGL: Debian libegl1 with libegl-mesa0, ezc3d + opensim for
# test_mocap, and the [ray] extra for test_distributed's two-node Ray cluster on loopback).
"$venv/bin/python" -m pip install --quiet "./crates/py[test]"
# HANDSYNTH_REQUIRE_RAY=1 makes a missing Ray a failure in test_distributed.py, not a skip.
export HANDSYNTH_REQUIRE_RAY=1
cargo build --quiet -p handsynth --bin handsynth
export HANDSYNTH_BIN="$CARGO_TARGET_DIR/debug/handsynth"
t1=$(date +%s)
echo "python: fresh venv + pip install ./crates/py[test]: $((t1 - t0)) s"

# Run from the repository root; the Python source lives under crates/py/python/, so
# the installed package is what gets imported (test_stubs checks the path).
rm -f "$report"
set +e
"$venv/bin/python" -m pytest crates/py/tests -q -p no:cacheprovider --junitxml="$report"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "python: pytest collected no tests (exit code 5): failing" >&2
    exit 1
elif [ "$rc" -ne 0 ]; then
    echo "python: pytest failed (exit code $rc)" >&2
    exit "$rc"
fi
"$venv/bin/python" - "$report" <<'PY'
import sys
import xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
suites = [root] if root.tag == "testsuite" else list(root)
n = sum(int(s.get("tests", 0)) for s in suites)
bad = sum(int(s.get("failures", 0)) + int(s.get("errors", 0)) for s in suites)
skipped = sum(int(s.get("skipped", 0)) for s in suites)
print(f"python: {n} tests, {bad} failed, {skipped} skipped or expected failures (xfail)")
if n < 70 or bad:
    sys.exit("python: too few tests ran or some failed")
PY
t2=$(date +%s)
echo "python: pytest: $((t2 - t1)) s"

# The example prints the recovered error and exits 3 when it is outside the solver's
# tolerance: the default strategy recovers its subject, so any non-zero exit (a miss, a
# crash, an exception) fails CI.
set +e
"$venv/bin/python" crates/py/examples/pipeline.py --quiet
ex=$?
set -e
if [ "$ex" -eq 0 ]; then
    echo "python: example ok ($(( $(date +%s) - t2 )) s)"
else
    echo "python: examples/pipeline.py failed (exit code $ex; 3: recovered error outside the solver's tolerance)" >&2
    exit 1
fi
