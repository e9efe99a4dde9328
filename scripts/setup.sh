#!/usr/bin/env bash
# Installs everything the README's commands, the tests and the CI scripts need on a fresh
# Debian 12 machine, and nothing that is already there (idempotent; a second run only checks,
# in a few seconds):
#
#   apt     Debian packages: the C toolchain and fontconfig headers the build needs (plotters'
#           fonts), Python 3 with venv and pip, Mesa's software Vulkan/GL drivers (the viewer's
#           tests), chromium, Xvfb and ImageMagick (the viewer's window and browser tests),
#           poppler-utils (pdftoppm), librsvg2-bin (rsvg-convert) and EGL with Mesa's
#           libegl-mesa0 (headless MuJoCo renders, MUJOCO_GL=egl).
#   rust    Rust >= the workspace's rust-version (rustup, the stable toolchain) with rustfmt and
#           clippy.
#   web     the wasm32-unknown-unknown target and wasm-bindgen-cli of exactly the version the
#           root Cargo.toml pins (the web viewer; scripts/build-web.sh runs this part itself).
#
# Usage: scripts/setup.sh [PART...]   (default: apt rust web)
#        scripts/setup.sh --check [PART...]   lists what is missing, installs nothing; exit 1
#                                             when something is.
#        scripts/setup.sh --print-tools       the commands this script makes available (for
#                                             scripts/check-readme.sh).
# Needs root or sudo for the apt part. SETUP_APT_PACKAGES_EXTRA adds packages to the apt part.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# Debian packages, each with the reason it is needed.
APT_PACKAGES=(
    build-essential     # cc for the *-sys crates, the linker
    pkg-config          # yeslogic-fontconfig-sys finds fontconfig through it
    libfontconfig1-dev  # plotters' text (the report's and solve's plots)
    curl ca-certificates git
    python3 python3-venv python3-pip     # crates/py (pip install ./crates/py), CI venvs
    mesa-vulkan-drivers libvulkan1 libegl1 libgl1 libxkbcommon-x11-0 libxcursor1 libxrandr2
    libxi6 libx11-xcb1  # the viewer: lavapipe for its wgpu tests and window
    chromium            # scripts/test-web.sh (headless, WebGL2 and WebGPU)
    xvfb xauth          # scripts/test-native-viewer.sh, `handsynth view` without a display
    imagemagick         # screenshots of the Xvfb window (import)
    poppler-utils       # pdftoppm: rasterising printed marker sheets
    librsvg2-bin        # rsvg-convert: rasterising the SVG marker sheets
    libegl-mesa0        # headless MuJoCo renders: MUJOCO_GL=egl (scripts/render-mujoco.py,
                        # test_consumers.py) on Mesa's EGL (libegl1 above pulls it in too)
)
# Commands the parts provide (what scripts/check-readme.sh accepts as installed by setup).
TOOLS_APT=(cc gcc make pkg-config curl git python3 pip3 chromium Xvfb xvfb-run xauth import convert pdftoppm rsvg-convert)
TOOLS_RUST=(cargo rustc rustup rustfmt cargo-fmt cargo-clippy)
TOOLS_WEB=(wasm-bindgen)

say() { echo "setup: $*"; }
check_only=0
missing=()

# The packages of APT_PACKAGES (and SETUP_APT_PACKAGES_EXTRA) not installed.
apt_missing() {
    local p out=()
    # shellcheck disable=SC2206
    local all=("${APT_PACKAGES[@]}" ${SETUP_APT_PACKAGES_EXTRA:-})
    for p in "${all[@]}"; do
        grep -q "install ok installed" <<<"$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" || out+=("$p")
    done
    echo "${out[@]}"
}

part_apt() {
    command -v dpkg-query >/dev/null || { say "not a Debian system (no dpkg-query): install the equivalents of: ${APT_PACKAGES[*]}" >&2; return 1; }
    local need
    read -r -a need <<<"$(apt_missing)"
    if [ ${#need[@]} -eq 0 ]; then say "apt: all ${#APT_PACKAGES[@]} packages present"; return 0; fi
    if [ "$check_only" = 1 ]; then missing+=("apt: ${need[*]}"); return 0; fi
    local sudo=""
    if [ "$(id -u)" != 0 ]; then
        command -v sudo >/dev/null || { say "apt: need root or sudo to install: ${need[*]}" >&2; return 1; }
        sudo=sudo
    fi
    say "apt: installing ${need[*]}"
    $sudo apt-get update -q
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${need[@]}"
}

# The workspace's rust-version (root Cargo.toml), e.g. 1.95.
rust_wanted() { sed -n 's/^rust-version = "\([0-9.]*\)"$/\1/p' "$here/Cargo.toml" | sed -n 1p; }

# 0 when version $1 >= version $2 (dotted numbers).
version_ge() { [ "$(printf '%s\n%s\n' "$2" "$1" | sort -V | sed -n 1p)" = "$2" ]; }

part_rust() {
    local want have
    want="$(rust_wanted)"
    [ -n "$want" ] || { say "rust: no rust-version in $here/Cargo.toml" >&2; return 1; }
    if ! command -v rustup >/dev/null && [ -x "$HOME/.cargo/bin/rustup" ]; then
        export PATH="$HOME/.cargo/bin:$PATH"
    fi
    if ! command -v rustup >/dev/null; then
        if command -v cargo >/dev/null; then
            have="$(rustc --version | awk '{print $2}')"
            version_ge "$have" "$want" || { say "rust: rustc $have < $want and no rustup to update it" >&2; return 1; }
            say "rust: rustc $have (not managed by rustup; rustfmt/clippy/wasm32 must come with it)"
            return 0
        fi
        if [ "$check_only" = 1 ]; then missing+=("rust: rustup (Rust >= $want)"); return 0; fi
        say "rust: installing rustup and the stable toolchain"
        curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
        export PATH="$HOME/.cargo/bin:$PATH"
    fi
    have="$(rustc --version 2>/dev/null | awk '{print $2}' || true)"
    if [ -z "$have" ] || ! version_ge "${have%%-*}" "$want"; then
        if [ "$check_only" = 1 ]; then missing+=("rust: rustc ${have:-none} < $want"); return 0; fi
        say "rust: rustc ${have:-none} < $want: rustup update stable"
        rustup toolchain install stable --profile minimal
        rustup default stable
    fi
    local c installed
    installed="$(rustup component list --installed 2>/dev/null || true)"
    for c in rustfmt clippy; do
        if ! grep -q "^$c" <<<"$installed"; then
            if [ "$check_only" = 1 ]; then missing+=("rust: component $c"); continue; fi
            rustup component add "$c"
        fi
    done
    say "rust: $(rustc --version)"
}

# The exact wasm-bindgen pin of the root Cargo.toml (`wasm-bindgen = "=X.Y.Z"`).
wasm_bindgen_wanted() { sed -n 's/^wasm-bindgen = "=\([0-9.]*\)"$/\1/p' "$here/Cargo.toml"; }

part_web() {
    local want have
    if ! command -v cargo >/dev/null && [ -x "$HOME/.cargo/bin/cargo" ]; then
        export PATH="$HOME/.cargo/bin:$PATH"
    fi
    if ! command -v cargo >/dev/null; then
        if [ "$check_only" = 1 ]; then missing+=("web: cargo (the rust part first)"); return 0; fi
        say "web: no cargo (run scripts/setup.sh rust first)" >&2
        return 1
    fi
    if command -v rustup >/dev/null; then
        if ! grep -qx wasm32-unknown-unknown <<<"$(rustup target list --installed)"; then
            if [ "$check_only" = 1 ]; then missing+=("web: rustup target wasm32-unknown-unknown")
            else rustup target add wasm32-unknown-unknown; fi
        fi
    fi
    want="$(wasm_bindgen_wanted)"
    [ -n "$want" ] || { say "web: no exact wasm-bindgen pin in $here/Cargo.toml" >&2; return 1; }
    have="$(wasm-bindgen --version 2>/dev/null | awk '{print $2}' || true)"
    if [ "$have" != "$want" ]; then
        if [ "$check_only" = 1 ]; then missing+=("web: wasm-bindgen-cli $want (have: ${have:-none})"); return 0; fi
        # Not --locked: a crate that wasm-bindgen-cli 0.2.130's own lockfile names is missing
        # from the registry mirror, so its dependencies are resolved afresh (as
        # scripts/ci-viewer.sh does). The build takes about half an hour on two cores.
        say "web: installing wasm-bindgen-cli $want (have: ${have:-none}; a long build)"
        cargo install wasm-bindgen-cli --version "$want"
    fi
    [ "$check_only" = 1 ] || say "web: $(wasm-bindgen --version), target wasm32-unknown-unknown"
}

parts=()
for a in "$@"; do
    case "$a" in
        --check) check_only=1 ;;
        --print-tools) printf '%s\n' "${TOOLS_APT[@]}" "${TOOLS_RUST[@]}" "${TOOLS_WEB[@]}"; exit 0 ;;
        apt|rust|web) parts+=("$a") ;;
        -h|--help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) say "unknown part '$a' (parts: apt rust web; options: --check, --print-tools)" >&2; exit 2 ;;
    esac
done
[ ${#parts[@]} -gt 0 ] || parts=(apt rust web)
for p in "${parts[@]}"; do "part_$p"; done
if [ "$check_only" = 1 ]; then
    if [ ${#missing[@]} -gt 0 ]; then printf 'setup: missing: %s\n' "${missing[@]}"; exit 1; fi
    say "nothing missing (${parts[*]})"
fi
