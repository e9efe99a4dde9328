#!/usr/bin/env bash
# Builds the viewer's web bundle into OUTDIR (default: out/web): index.html plus pkg/ with
# the wasm-bindgen JS glue and handsynth_viewer_bg.wasm. Any static server can serve OUTDIR.
#
# Needs: rustup target wasm32-unknown-unknown, and wasm-bindgen-cli of EXACTLY the version
# of the wasm-bindgen crate in Cargo.lock (0.2.130):
#   cargo install wasm-bindgen-cli --version 0.2.130   # without --locked (a crate its lockfile names is missing from the mirror)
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
if ! command -v wasm-bindgen >/dev/null; then
    echo "build-web: wasm-bindgen not found; install it with: cargo install wasm-bindgen-cli --version $want" >&2
    exit 1
fi
have="$(wasm-bindgen --version | awk '{print $2}')"
if [ "$have" != "$want" ]; then
    echo "build-web: wasm-bindgen CLI is $have but Cargo.toml pins wasm-bindgen $want; run: cargo install wasm-bindgen-cli --version $want" >&2
    exit 1
fi

flag=(--release); dir=release
if [ "$profile" = dev ]; then flag=(); dir=debug; fi
( cd "$here" && cargo build "${flag[@]}" --lib -p handsynth-viewer --target wasm32-unknown-unknown )

wasm="$target_dir/wasm32-unknown-unknown/$dir/handsynth_viewer.wasm"
mkdir -p "$out/pkg"
wasm-bindgen "$wasm" --out-dir "$out/pkg" --target web --no-typescript
cp "$here/crates/viewer/web/index.html" "$out/index.html"
echo "build-web: wrote $out ($(du -sh "$out/pkg/handsynth_viewer_bg.wasm" | cut -f1) wasm)"
