#!/usr/bin/env bash
# Builds the viewer's web bundle into OUTDIR (default: out/web): index.html plus pkg/ with
# the wasm-bindgen JS glue and handsynth_viewer_bg.wasm. Any static server can serve OUTDIR.
#
# Installs what it needs when missing, through `scripts/setup.sh web` (as scripts/ci-viewer.sh
# does): the rustup target wasm32-unknown-unknown, and wasm-bindgen-cli of EXACTLY the version
# the root Cargo.toml pins (`wasm-bindgen = "=0.2.130"`), installed without --locked (a crate
# its lockfile names is missing from the registry mirror); that first install is a long build
# (about half an hour on two cores). SETUP=0 skips the install and only checks.
# Do not run Debian's wasm-opt (binaryen 108) on the output: it breaks wasm-bindgen 0.2.130.
#
# Env: CARGO_TARGET_DIR (default target/), PROFILE (release|dev, default release).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$here/out/web}"
profile="${PROFILE:-release}"
target_dir="${CARGO_TARGET_DIR:-$here/target}"

# The exact pin in the root Cargo.toml (`wasm-bindgen = "=X.Y.Z"`); the CLI must match it.
want="$(sed -n 's/^wasm-bindgen = "=\([0-9.]*\)"$/\1/p' "$here/Cargo.toml")"
[ -n "$want" ] || { echo "$0: no exact wasm-bindgen pin in Cargo.toml" >&2; exit 1; }
have="$(wasm-bindgen --version 2>/dev/null | awk '{print $2}' || true)"
if [ "$have" != "$want" ] || ! grep -qx wasm32-unknown-unknown <<<"$(rustup target list --installed 2>/dev/null)"; then
    if [ "${SETUP:-1}" = 0 ]; then
        echo "build-web: need wasm-bindgen-cli $want (have: ${have:-none}) and the wasm32-unknown-unknown target; run: scripts/setup.sh web" >&2
        exit 1
    fi
    "$here/scripts/setup.sh" web
    command -v wasm-bindgen >/dev/null || export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$PATH"
fi
have="$(wasm-bindgen --version | awk '{print $2}')"
[ "$have" = "$want" ] || { echo "build-web: wasm-bindgen CLI is $have after setup, Cargo.toml pins $want" >&2; exit 1; }

flag=(--release); dir=release
if [ "$profile" = dev ]; then flag=(); dir=debug; fi
( cd "$here" && cargo build "${flag[@]}" --lib -p handsynth-viewer --target wasm32-unknown-unknown )

wasm="$target_dir/wasm32-unknown-unknown/$dir/handsynth_viewer.wasm"
mkdir -p "$out/pkg"
wasm-bindgen "$wasm" --out-dir "$out/pkg" --target web --no-typescript
cp "$here/crates/viewer/web/index.html" "$out/index.html"
echo "build-web: wrote $out ($(du -sh "$out/pkg/handsynth_viewer_bg.wasm" | cut -f1) wasm)"
