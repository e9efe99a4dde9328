#!/usr/bin/env bash
# Native smoke test of the viewer window: runs handsynth-viewer-native under Xvfb (wgpu on
# Mesa lavapipe, or GL with WGPU_BACKEND=gl), grabs the screen with ImageMagick's `import`,
# and checks that the nominal hand's orange is drawn in the 3D view (and absent with
# --empty, the negative control). Both processes are stopped by their PIDs.
#
# Usage: scripts/test-native-viewer.sh [SCREENSHOT.png]
# Env: CARGO_TARGET_DIR (default target/), PYTHON (with pillow; default .venv-web/bin/python),
#      SKIP_BUILD=1, BIN (the viewer binary; default the release build, e.g.
#      BIN=$CARGO_TARGET_DIR/debug/handsynth-viewer-native after `cargo test -p handsynth-viewer`).
# Needs: xvfb, imagemagick, mesa-vulkan-drivers (apt).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$here/target}"
shot="${1:-$here/out/viewer-native.png}"
PYTHON="${PYTHON:-$here/.venv-web/bin/python}"
if [ "${SKIP_BUILD:-0}" != 1 ] && [ -z "${BIN:-}" ]; then
    ( cd "$here" && cargo build --release -p handsynth-viewer --bin handsynth-viewer-native )
fi
bin="${BIN:-$target_dir/release/handsynth-viewer-native}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
mkdir -p "$(dirname "$shot")"

disp=":$((90 + RANDOM % 100))"
Xvfb "$disp" -screen 0 1280x800x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
app=""
cleanup() { [ -n "$app" ] && kill "$app" 2>/dev/null; kill "$xvfb" 2>/dev/null || true; }
trap cleanup EXIT
sleep 1

grab() { # grab ARGS... OUT: run the viewer with ARGS, screenshot to OUT, stop it
    local out="${@: -1}"; local args=("${@:1:$#-1}")
    DISPLAY="$disp" "$bin" "${args[@]}" >"$out.log" 2>&1 &
    app=$!
    for _ in $(seq 60); do
        grep -q "renderer:" "$out.log" 2>/dev/null && break
        kill -0 "$app" 2>/dev/null || { cat "$out.log" >&2; echo "viewer exited early" >&2; exit 1; }
        sleep 0.5
    done
    sleep 3
    DISPLAY="$disp" import -window root "$out"
    kill "$app"; wait "$app" 2>/dev/null || true; app=""
    grep "renderer:" "$out.log" || true
}
export RUST_LOG="${RUST_LOG:-info}"
grab "$shot"
grab --empty "${shot%.png}-empty.png"

"$PYTHON" - "$shot" "${shot%.png}-empty.png" <<'PY'
import sys
from PIL import Image
def orange(path):
    img = Image.open(path).convert("RGB")
    w, h = img.size
    # The 3D view: right of the side panel, between the top and bottom bars.
    box = img.crop((300, 40, w - 240, h - 60))
    return sum(1 for r, g, b in box.getdata() if abs(r - 255) <= 40 and abs(g - 140) <= 40 and b <= 40)
full, empty = orange(sys.argv[1]), orange(sys.argv[2])
print(f"native viewer: {full} orange pixels with the nominal hand, {empty} without a model")
if full < 500:
    sys.exit("FAIL: the hand was not drawn in the native window")
if empty > 50:
    sys.exit("FAIL: orange pixels without a model: the check cannot tell")
print("native viewer: ok")
PY
