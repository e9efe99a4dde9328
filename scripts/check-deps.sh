#!/usr/bin/env bash
# Checks that every workspace crate depends only on the handsynth crates ARCHITECTURE.md allows
# (direct normal, build and dev dependencies, via `cargo tree`), and that the library tiers
# (dualquat, kinematics, vision, synth) pull in no UI, CLI or binding crate: none as a direct
# normal, build or dev dependency, none anywhere in their normal and build trees. Optional
# dependencies and those of every target count (`--all-features --target all`). Exit 1 on a
# forbidden edge.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

declare -A allowed=(
    [handsynth-dualquat]=""
    [handsynth-kinematics]="handsynth-dualquat"
    [handsynth-vision]="handsynth-dualquat handsynth-kinematics"
    [handsynth-synth]="handsynth-dualquat handsynth-kinematics"
    [handsynth-viewer]="handsynth-dualquat handsynth-kinematics"
    [handsynth-py]="handsynth-dualquat handsynth-kinematics handsynth-synth handsynth-vision"
    [handsynth]="handsynth-dualquat handsynth-kinematics handsynth-synth handsynth-vision handsynth-viewer"
    [handsynth-e2e]="handsynth-dualquat handsynth-kinematics"
)

# Crates the library tiers must not depend on: UI (egui, eframe, wgpu), CLI (clap, indicatif,
# plotters), bindings (pyo3) and binaries' error handling (anyhow). What a dev-dependency pulls
# in itself is not checked: the benchmark harness (criterion) parses its command line with
# clap, and dev trees never reach a library's users.
banned="egui eframe wgpu clap indicatif plotters pyo3 anyhow"
declare -A no_banned=(
    [handsynth-dualquat]=1
    [handsynth-kinematics]=1
    [handsynth-vision]=1
    [handsynth-synth]=1
)

tree_opts=(-e normal,build,dev --all-features --target all --prefix none --format '{p}')

members=$(cargo metadata --format-version 1 --no-deps --offline 2>/dev/null \
    | python3 -c 'import json,sys; print("\n".join(p["name"] for p in json.load(sys.stdin)["packages"]))' \
    || cargo metadata --format-version 1 --no-deps \
    | python3 -c 'import json,sys; print("\n".join(p["name"] for p in json.load(sys.stdin)["packages"]))')

bad=0
for pkg in $members; do
    if [[ -z "${allowed[$pkg]+set}" ]]; then
        echo "check-deps: $pkg is not in ARCHITECTURE.md's table (add it there and here)" >&2
        bad=1
        continue
    fi
    deps=$(cargo tree -p "$pkg" --depth 1 "${tree_opts[@]}" \
        | awk 'NR > 1 {print $1}' | grep '^handsynth' | sort -u || true)
    for d in $deps; do
        [[ "$d" == "$pkg" ]] && continue
        if [[ " ${allowed[$pkg]} " != *" $d "* ]]; then
            echo "check-deps: forbidden edge $pkg -> $d (allowed: ${allowed[$pkg]:-none})" >&2
            bad=1
        fi
    done
    echo "check-deps: $pkg -> ${deps//$'\n'/, }"
    if [[ -n "${no_banned[$pkg]+set}" ]]; then
        direct=$(cargo tree -p "$pkg" --depth 1 "${tree_opts[@]}" | awk 'NR > 1 {print $1}')
        shipped=$(cargo tree -p "$pkg" "${tree_opts[@]/normal,build,dev/normal,build}" \
            | awk 'NR > 1 {print $1}')
        for b in $banned; do
            if grep -qx "$b" <<<"$direct"$'\n'"$shipped"; then
                echo "check-deps: forbidden dependency $pkg -> $b (no UI, CLI or binding crates" \
                    "in the library tiers; see ARCHITECTURE.md); reached through:" >&2
                cargo tree -p "$pkg" -e normal,build,dev --all-features --target all -i "$b" >&2
                bad=1
            fi
        done
    fi
done
exit $bad
