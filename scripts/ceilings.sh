# scripts/ceilings.sh - sourced by scripts/arrival.sh and scripts/outside.sh.
# ceilings CLI SCENE DIR: the lattice-fill ceiling of each target of SCENE, a run of one frame
# whose source is the target filled on the lattice (scripts/arrival_report.py --ceiling-scenes),
# into DIR/NAME.K (NAME: the scene's file name without .json).
ceilings() {
    local cli=$1 scene=$2 dir=$3 name k cscene
    name=$(basename "$scene" .json)
    mkdir -p "$dir"
    python3 scripts/arrival_report.py --ceiling-scenes "$scene" "$dir/$name" | while read -r k cscene; do
        "$cli" simulate "$cscene" --frames 1 -q -o "$dir/$name.$k" --set output.vdb=false \
            --set phase.condensation=off --set phase.evaporation=off
        rm -f "$cscene"
    done
}
