#!/usr/bin/env bash
# scripts/test.sh - set everything up, build, and run every test (GPU tests skip without a GPU).
# The ctest entry meshes_absent runs the tests of the optional meshes once more against an
# empty mesh folder, as a user's clone without scripts/fetch_meshes.sh has it: each must skip
# by name.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --no-tests=error --output-on-failure -j "${CLOUD_JOBS:-$(nproc)}"
