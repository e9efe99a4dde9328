#!/usr/bin/env bash
# Checks that every workspace crate depends only on the handsynth crates ARCHITECTURE.md allows
# (direct normal, build and dev dependencies, via `cargo tree`). Exit 1 on a forbidden edge.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

declare -A allowed=(
    [handsynth-dualquat]=""
    [handsynth-kinematics]="handsynth-dualquat"
    [handsynth-vision]="handsynth-dualquat"
    [handsynth-synth]="handsynth-dualquat handsynth-kinematics"
    [handsynth-viewer]="handsynth-dualquat handsynth-kinematics handsynth-synth handsynth-vision"
    [handsynth-py]="handsynth-dualquat handsynth-kinematics handsynth-synth handsynth-vision"
    [handsynth]="handsynth-dualquat handsynth-kinematics handsynth-synth handsynth-vision handsynth-viewer"
    [handsynth-e2e]="handsynth-dualquat handsynth-kinematics"
)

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
    deps=$(cargo tree -p "$pkg" --depth 1 -e normal,build,dev --prefix none --format '{p}' \
        | awk 'NR > 1 {print $1}' | grep '^handsynth' | sort -u || true)
    for d in $deps; do
        [[ "$d" == "$pkg" ]] && continue
        if [[ " ${allowed[$pkg]} " != *" $d "* ]]; then
            echo "check-deps: forbidden edge $pkg -> $d (allowed: ${allowed[$pkg]:-none})" >&2
            bad=1
        fi
    done
    echo "check-deps: $pkg -> ${deps//$'\n'/, }"
done
exit $bad
