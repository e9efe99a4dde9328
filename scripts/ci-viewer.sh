#!/usr/bin/env bash
# CI section for the viewer (called from .ci/run): installs what it needs when missing,
# then runs the viewer's cargo tests (unit + egui_kittest UI tests + the offscreen wgpu
# render), the native window smoke test under Xvfb, and the browser test (WebGL2 and WebGPU).
#
# Installs, each only if missing: Debian chromium, xvfb, imagemagick, Mesa Vulkan (lavapipe);
# the wasm32-unknown-unknown rustup target; wasm-bindgen-cli of the exact Cargo.lock version;
# a Python venv with playwright + pillow (Playwright drives Debian's chromium; it downloads
# no browser).
# Persistent state lives outside the clone, under $HANDSYNTH_CI_CACHE
# (default /var/tmp/handsynth-ci): the cargo target dir and the venv.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cache="${HANDSYNTH_CI_CACHE:-/var/tmp/handsynth-ci}"
export CARGO_TARGET_DIR="${VIEWER_TARGET_DIR:-$cache/target-viewer}"
mkdir -p "$cache"
step() { echo; echo "=== viewer: $* ($(date -u +%H:%M:%S))"; }

step "system packages"
need=()
command -v chromium >/dev/null || need+=(chromium)
command -v Xvfb >/dev/null || need+=(xvfb xauth)
command -v import >/dev/null || need+=(imagemagick)
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || need+=(mesa-vulkan-drivers libvulkan1 libegl1 libgl1 libxkbcommon-x11-0 libxcursor1 libxrandr2 libxi6 libx11-xcb1)
if [ ${#need[@]} -gt 0 ]; then
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${need[@]}"
else
    echo "all present"
fi

step "wasm target and wasm-bindgen-cli"
grep -qx wasm32-unknown-unknown <<<"$(rustup target list --installed)" || rustup target add wasm32-unknown-unknown
# The exact pin in the root Cargo.toml (`wasm-bindgen = "=X.Y.Z"`); the CLI must match it.
want="$(sed -n 's/^wasm-bindgen = "=\([0-9.]*\)"$/\1/p' "$here/Cargo.toml")"
[ -n "$want" ] || { echo "$0: no exact wasm-bindgen pin in Cargo.toml" >&2; exit 1; }
have="$(wasm-bindgen --version 2>/dev/null | awk '{print $2}' || true)"
if [ "$have" != "$want" ]; then
    # Not --locked: the mirror lacks a crate the lockfile of 0.2.130 names (ECOSYSTEM.md).
    cargo install wasm-bindgen-cli --version "$want"
fi
wasm-bindgen --version

step "python venv for the browser test"
venv="$cache/venv-web"
if ! "$venv/bin/python" -c "import playwright, PIL" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet playwright pillow
fi
export PYTHON="$venv/bin/python"

if [ "${VIEWER_SKIP_CARGO_TEST:-0}" != 1 ]; then
    step "cargo test -p handsynth-viewer (unit, kittest UI, offscreen wgpu render)"
    ( cd "$here" && cargo test -p handsynth-viewer )
fi

step "native window under Xvfb"
( cd "$here" && cargo build --release -p handsynth-viewer --bin handsynth-viewer-native )
SKIP_BUILD=1 "$here/scripts/test-native-viewer.sh" "$cache/viewer-native.png"

step "browser (WebGL2 and WebGPU)"
OUTDIR="$cache/web" SHOTS="$cache/web-shots" "$here/scripts/test-web.sh"
step "done"
