#!/usr/bin/env bash
# scripts/test.sh - set everything up, build, and run every test (GPU tests skip without a GPU).
# Then the tests of the optional meshes (ctest label "meshes") once more against an empty mesh
# folder, as a user's clone without scripts/fetch_meshes.sh has it: each must pass or report
# "skipped: NAME not found", none may fail.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --no-tests=error --output-on-failure -j "${CLOUD_JOBS:-$(nproc)}"
empty=$(mktemp -d)
trap 'rm -rf "$empty"' EXIT
echo "test.sh: the tests of the optional meshes again, with CLOUD_MESH_DIR=$empty (empty)"
CLOUD_MESH_DIR="$empty" ctest --no-tests=error --output-on-failure -L meshes -j "${CLOUD_JOBS:-$(nproc)}"
