#!/usr/bin/env bash
# scripts/reproduce.sh - the paper's comparisons, reproduced: every scene of
# bench/scenes/repro/ with every controller (paper, potential, control-particles,
# sdf-medial), then docs/REPRODUCTION.md with tables, SVG plots and preview images.
#
#   bash scripts/reproduce.sh            # builds if needed; ~7 min on 2 cores (409 s measured)
#   FRAMES=20 bash scripts/reproduce.sh  # a quick smoke run (the report says so)
#
# Runs go to out/repro/CASE/CONTROLLER/ (metrics.csv, the first and last frames' VDBs, the
# target SDF, coverage.csv, run.log); images to docs/images/repro/. Everything runs under `nice`.
#
# The scenes read optional public meshes that are not in the repository (the Stanford terms
# forbid shipping them): from $CLOUD_MESH_DIR, else ../shared/data/meshes beside the clone.
# `bash scripts/fetch_meshes.sh DIR` downloads them; without them this exits 77 ("skipped").
set -euo pipefail
cd "$(dirname "$0")/.."
CLI="${CLOUDMORPH:-./build/tools/cloudmorph}"
MESH_DIR="${CLOUD_MESH_DIR:-../shared/data/meshes}"
for m in cumulus-humilis-procedural.obj cumulus-congestus-procedural.obj stanford-dragon-100k.obj \
    stanford-bunny-watertight.obj; do
    if [ ! -f "$MESH_DIR/$m" ]; then
        echo "reproduce: skipped: $m not found in $MESH_DIR (scripts/fetch_meshes.sh)" >&2
        exit 77
    fi
done
bash scripts/setup.sh --with-python >/dev/null  # python3 writes the report
[ -x "$CLI" ] || CLOUD_JOBS="${CLOUD_JOBS:-2}" bash scripts/build.sh
OUT="${OUT:-out/repro}"
IMG="docs/images/repro"
SCENES=(cloud_to_cloud dragon_to_bunny box_to_cloud two_boxes_to_cloud)
CONTROLLERS=(paper potential control-particles sdf-medial)
EXTRA=()
[ -n "${FRAMES:-}" ] && EXTRA+=(--frames "$FRAMES")
mkdir -p "$OUT" "$IMG"

# Thin parts of each target, as boxes in fractions of the target's interior bounding box
# (x, y, z; y up). The bunny (Y-up after up_axis z; its face looks toward -x): the ears are
# the top fifth of the front 60 %, the front paws the bottom fifth of the front 40 %.
regions() {
    case "$1" in
        dragon_to_bunny) echo "whole=0,0,0,1,1,1 ears=0,0.8,0,0.6,1,1 front-paws=0,0,0,0.4,0.2,1" ;;
        *) echo "whole=0,0,0,1,1,1 top-quarter=0,0.75,0,1,1,1 base-rim=0,0,0,1,0.15,1" ;;
    esac
}

start=$(date +%s)
# Each case: NAME SCENE [--set k=v ...]. The last repeats scene 1 without phase transitions,
# so that the control forces are compared on equal particle counts.
CASES=(
    "cloud_to_cloud cloud_to_cloud"
    "dragon_to_bunny dragon_to_bunny"
    "box_to_cloud box_to_cloud"
    "two_boxes_to_cloud two_boxes_to_cloud"
    "cloud_to_cloud_nophase cloud_to_cloud --set phase.condensation=off --set phase.evaporation=off"
)
for case in "${CASES[@]}"; do
    read -r -a words <<<"$case"
    name="${words[0]}"
    s="${words[1]}"
    sets=("${words[@]:2}")
    csvs=()
    for c in "${CONTROLLERS[@]}"; do
        d="$OUT/$name/$c"
        rm -rf "$d"
        mkdir -p "$OUT/$name"
        echo "reproduce: $name with $c" >&2
        # Frame files: frame 0 and the last only (vdb_every beyond the frame count).
        nice "$CLI" simulate "bench/scenes/repro/$s.json" -o "$d" --device cpu "${EXTRA[@]}" "${sets[@]}" \
            --set "control.controller=$c" --set output.vdb_every=100000 --set output.target_sdf=true \
            --set output.checkpoint_every=0 >"$d.log"
        mv "$d.log" "$d/run.log"
        final=$(ls "$d"/cloud.*.vdb | sort | tail -1)
        args=()
        for r in $(regions "$s"); do args+=(--region "$r"); done
        nice "$CLI" coverage "$final" --target "$d/target.0.vdb" "${args[@]}" >"$d/coverage.csv"
        nice "$CLI" render "$final" -o "$IMG/${name}_${c}.png" --target "$d/target.0.vdb" --size 192 >/dev/null
        if [ "$c" = paper ]; then
            nice "$CLI" render "$d/cloud.0000.vdb" -o "$IMG/${name}_initial.png" --target "$d/target.0.vdb" \
                --size 192 >/dev/null
        fi
        csvs+=("$d/metrics.csv")
    done
    labels=()
    for c in "${CONTROLLERS[@]}"; do labels+=(--label "$c"); done
    nice "$CLI" plot "${csvs[@]}" "${labels[@]}" -o "$IMG/${name}_metrics.svg" --title "$name" \
        --y iou coverage leakage mean_density mean_momentum count >/dev/null
done
elapsed=$(( $(date +%s) - start ))
"$CLI" params control. >"$OUT/params_control.txt"
python3 scripts/reproduction_report.py --out "$OUT" --images "$IMG" --elapsed "$elapsed" \
    --frames "${FRAMES:-}" --cli "$CLI" >docs/REPRODUCTION.md.tmp
mv docs/REPRODUCTION.md.tmp docs/REPRODUCTION.md
echo "reproduce: docs/REPRODUCTION.md written (${elapsed} s of runs)" >&2
