#!/usr/bin/env bash
# Browser test of the web viewer: builds the bundle (scripts/build-web.sh), serves it on
# 127.0.0.1 with python's http.server (stopped by its PID afterwards), and runs
# crates/viewer/tests/web/test_web.py in headless Debian chromium through Playwright-Python,
# once with WebGL2 forced and once with WebGPU.
#
# Env: PYTHON (a python with playwright and pillow; default: .venv-web/bin/python, created
#      if missing), SKIP_BUILD=1 (reuse OUTDIR), OUTDIR (default out/web), SHOTS (screenshot
#      folder, default out/web-shots), PORT (default: a free one).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${OUTDIR:-$here/out/web}"
shots="${SHOTS:-$here/out/web-shots}"

if [ -z "${PYTHON:-}" ]; then
    venv="$here/.venv-web"
    if [ ! -x "$venv/bin/python" ]; then
        python3 -m venv "$venv"
        "$venv/bin/pip" install --quiet playwright pillow
    fi
    PYTHON="$venv/bin/python"
fi

if [ "${SKIP_BUILD:-0}" != 1 ]; then
    "$here/scripts/build-web.sh" "$out"
fi
[ -f "$out/pkg/handsynth_viewer_bg.wasm" ] || { echo "test-web: no bundle in $out" >&2; exit 1; }

port="${PORT:-$("$PYTHON" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}"
"$PYTHON" -m http.server "$port" --bind 127.0.0.1 --directory "$out" >/dev/null 2>&1 &
server=$!
trap 'kill "$server" 2>/dev/null || true' EXIT
for _ in $(seq 50); do
    "$PYTHON" -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$port/index.html')" 2>/dev/null && break
    sleep 0.1
done
mkdir -p "$shots"
"$PYTHON" "$here/crates/viewer/tests/web/test_web.py" "http://127.0.0.1:$port/index.html" --shots "$shots" "$@"
