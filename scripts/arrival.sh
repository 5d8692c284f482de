#!/usr/bin/env bash
# scripts/arrival.sh - the arrival suite: every scene of bench/scenes/arrival/ run with the
# defaults (control.approach = arrive), with the printed Eqs 15-17 and PBF (control.approach =
# printed, control.surface_offset = 0, fluid.surface_rest = 1), with Madill & Mould's control
# particles and with the surface profile at 0.8 (fluid.surface_rest 0.8, control.surface_steer
# inward), plus each target's lattice-fill ceiling (the target filled on the lattice at the same
# spacing, splatted the same way); then docs/ARRIVAL.md from the metrics
# (scripts/arrival_report.py) with preview contact sheets.
#   bash scripts/arrival.sh [SCENE.json ...]      (default: every scene of the suite)
# Environment: CLOUD_CLI (default build/tools/cloudmorph), ARRIVAL_OUT (default out/arrival),
# ARRIVAL_READINGS (default "arrive printed cp profile"), ARRIVAL_REPORT (default docs/ARRIVAL.md),
# CLOUD_MESH_DIR (the optional test meshes, scripts/fetch_meshes.sh; scenes that need a
# missing mesh are reported as skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
CLI=${CLOUD_CLI:-build/tools/cloudmorph}
OUT=${ARRIVAL_OUT:-out/arrival}
READINGS=${ARRIVAL_READINGS:-arrive printed cp profile}
REPORT=${ARRIVAL_REPORT:-docs/ARRIVAL.md}
source scripts/ceilings.sh
[ -x "$CLI" ] || { echo "arrival.sh: $CLI not found (build first: bash scripts/build.sh)" >&2; exit 2; }
command -v python3 >/dev/null || { echo "arrival.sh: python3 is needed for the report (bash scripts/setup.sh --with-python)" >&2; exit 2; }
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=(bench/scenes/arrival/*.json)
mkdir -p "$OUT" docs/images/arrival
for scene in "${scenes[@]}"; do
    name=$(basename "$scene" .json)
    # A scene whose meshes are missing is skipped (and said so in the report).
    if ! python3 scripts/arrival_report.py --check-meshes "$scene"; then
        mkdir -p "$OUT/skipped" && touch "$OUT/skipped/$name"
        continue
    fi
    rm -f "$OUT/skipped/$name"
    frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['frames'])" "$scene")
    for reading in $READINGS; do
        case $reading in
            arrive) sets=(--set output.vdb_every=$((frames / 4)) --set output.target_sdf=true) ;;
            printed) sets=(--set control.approach=printed --set control.surface_offset=0 --set fluid.surface_rest=1 --set output.vdb=false) ;;
            cp) sets=(--set control.controller=control-particles --set output.vdb=false) ;;
            profile) sets=(--set fluid.surface_rest=0.8 --set control.surface_steer=inward --set output.vdb=false) ;;
            *) echo "arrival.sh: unknown reading '$reading' (expected arrive, printed, cp, profile)" >&2; exit 2 ;;
        esac
        dir="$OUT/$reading/$name"
        mkdir -p "$OUT/$reading"
        echo "arrival.sh: $name ($reading)"
        "$CLI" simulate "$scene" -o "$dir" "${sets[@]}" >"$dir.log" 2>&1 || { echo "arrival.sh: $name ($reading) failed:"; tail -5 "$dir.log"; exit 1; }
        if [ "$reading" = arrive ]; then
            "$CLI" render "$dir"/cloud.*.vdb --target "$dir/target.0.vdb" --view front --size 160 --columns 5 \
                -o "docs/images/arrival/$name.png" >/dev/null
            rm -f "$dir"/cloud.*.vdb
        fi
    done
    # The ceiling of each target: a run of one frame whose source is the target.
    ceilings "$CLI" "$scene" "$OUT/ceiling"
done
python3 scripts/arrival_report.py --report "$OUT" bench/scenes/arrival/*.json >"$REPORT.tmp.md"
mv "$REPORT.tmp.md" "$REPORT"
echo "arrival.sh: $REPORT"
