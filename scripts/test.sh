#!/usr/bin/env bash
# scripts/test.sh - set everything up, build, and run every test (GPU tests skip without a GPU).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --no-tests=error --output-on-failure -j "${CLOUD_JOBS:-$(nproc)}"
