#!/usr/bin/env bash
# scripts/run_default.sh - set everything up, build, and run the main job on the default
# scene in data/ (CPU where there is no GPU). Output goes to out/default/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/tools/cloudmorph simulate data/default.json -o out/default --device auto "$@"
