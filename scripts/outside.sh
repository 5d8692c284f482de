#!/usr/bin/env bash
# scripts/outside.sh - the pairs outside the arrival suite (bench/scenes/outside/, docs/READINGS.md:
# pairs a user might try first, and five large growths), arrive-only with the defaults, judged
# against their lattice-fill ceilings as docs/ARRIVAL.md judges the suite.
#   bash scripts/outside.sh [--set key=value ...]      -> $OUTSIDE_OUT/report.md
# Environment: CLOUD_CLI (default build/tools/cloudmorph), OUTSIDE_OUT (default out/outside),
# CLOUD_MESH_DIR (the test meshes; scenes whose meshes are missing are skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
CLI=${CLOUD_CLI:-build/tools/cloudmorph}
OUT=${OUTSIDE_OUT:-out/outside}
source scripts/ceilings.sh
[ -x "$CLI" ] || { echo "outside.sh: $CLI not found (build first: bash scripts/build.sh)" >&2; exit 2; }
command -v python3 >/dev/null || { echo "outside.sh: python3 is needed for the report (bash scripts/setup.sh --with-python)" >&2; exit 2; }
mkdir -p "$OUT/arrive" "$OUT/ceiling"
scenes=()
for scene in bench/scenes/outside/*.json; do
    name=$(basename "$scene" .json)
    python3 scripts/arrival_report.py --check-meshes "$scene" || { echo "outside.sh: $name skipped (meshes missing)"; continue; }
    scenes+=("$scene")
    echo "outside.sh: $name"
    "$CLI" simulate "$scene" -o "$OUT/arrive/$name" --set output.vdb=false "$@" >"$OUT/arrive/$name.log" 2>&1 ||
        { echo "outside.sh: $name failed:"; tail -5 "$OUT/arrive/$name.log"; exit 1; }
    [ -f "$OUT/ceiling/$name.0/metrics.csv" ] || ceilings "$CLI" "$scene" "$OUT/ceiling"
done
[ ${#scenes[@]} -gt 0 ] || { echo "outside.sh: no scene has its meshes (set CLOUD_MESH_DIR)" >&2; exit 2; }
python3 scripts/arrival_report.py --report "$OUT" "${scenes[@]}" >"$OUT/report.md"
grep "All five criteria met:" "$OUT/report.md"
