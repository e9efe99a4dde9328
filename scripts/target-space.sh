#!/usr/bin/env bash
# Keeps the persistent cargo target dir from filling its disk. A persistent CARGO_TARGET_DIR
# saves CI a cold build, but every changed commit leaves its old test binaries and incremental
# caches behind, and a full disk makes the next build fail half-way ("No space left on device").
#
# Usage: scripts/target-space.sh [TARGET_DIR]   (default: $CARGO_TARGET_DIR)
# Needs HANDSYNTH_FREE_GB free (default 25) on the target dir's filesystem. When less is free it
# removes, in this order, until enough is free:
#   1. incremental caches (CI builds with CARGO_INCREMENTAL=0 and never reads them);
#   2. the debug tree, then the release tree (a cold build, but one that finishes).
# Single stale files are not removed: cargo trusts a registry crate's fingerprint without
# looking for its output, so a half-pruned tree can fail to link.
# It never touches anything outside TARGET_DIR.
set -euo pipefail
target="${1:-${CARGO_TARGET_DIR:?set CARGO_TARGET_DIR or pass the target dir}}"
need_gb="${HANDSYNTH_FREE_GB:-25}"
mkdir -p "$target"

free_gb() { df -Pk "$target" | awk 'NR == 2 { print int($4 / 1048576) }'; }
report() { echo "target-space: $1: $(free_gb) GiB free, target dir $(du -sh "$target" 2>/dev/null | cut -f1)"; }

report "before"
if [ "$(free_gb)" -ge "$need_gb" ]; then
    exit 0
fi

echo "target-space: under $need_gb GiB free: removing incremental caches"
find "$target" -maxdepth 3 -type d -name incremental -prune -exec rm -rf {} +
report "after incremental"
if [ "$(free_gb)" -ge "$need_gb" ]; then
    exit 0
fi

echo "target-space: removing the debug tree (a cold debug build follows)"
rm -rf "$target/debug"
report "after debug"
if [ "$(free_gb)" -ge "$need_gb" ]; then
    exit 0
fi

echo "target-space: still short: removing the release tree"
rm -rf "$target/release"
report "after"
if [ "$(free_gb)" -lt "$need_gb" ]; then
    echo "target-space: warning: only $(free_gb) GiB free on $(df -P "$target" | awk 'NR == 2 { print $6 }');" \
         "the build may run out of space" >&2
fi
