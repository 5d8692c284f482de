#!/usr/bin/env bash
# scripts/setup.sh - install what cloudmorph needs on Debian 12, skipping what is present.
# Idempotent: run it as often as you like. Needs root (or sudo) only when something is missing.
#   --with-mitsuba   also pip-install Mitsuba 3 and numpy into .venv-mitsuba/ (Debian 12's Python is
#                    externally managed, PEP 668), for the .vol renderer handoff test
#   --with-blender   also apt-install Blender (about 0.5 GB, for the Blender script test)
#   --with-python    also apt-install python3 (scripts/reproduce.sh writes its report with it)
set -euo pipefail

PACKAGES=(
    build-essential cmake ninja-build pkg-config
    libopenvdb-dev libnanovdb-dev libboost-iostreams-dev libtbb-dev libeigen3-dev
    libassimp-dev libembree-dev catch2 nlohmann-json3-dev libcli11-dev libpng-dev
)
WITH_MITSUBA=0
WITH_BLENDER=0
WITH_PYTHON=0
for arg in "$@"; do
    case "$arg" in
        --with-mitsuba) WITH_MITSUBA=1 ;;
        --with-blender) WITH_BLENDER=1 ;;
        --with-python) WITH_PYTHON=1 ;;
        *) echo "setup.sh: unknown option '$arg' (expected --with-mitsuba, --with-blender, --with-python)" >&2; exit 2 ;;
    esac
done
[ "$WITH_BLENDER" = 1 ] && PACKAGES+=(blender)
[ "$WITH_PYTHON" = 1 ] && PACKAGES+=(python3)
[ "$WITH_MITSUBA" = 1 ] && PACKAGES+=(python3 python3-venv)

missing=()
for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "setup.sh: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get -o DPkg::Lock::Timeout=900 update -q
    $SUDO apt-get -o DPkg::Lock::Timeout=900 install -y -q --no-install-recommends "${missing[@]}"
else
    echo "setup.sh: all packages present"
fi
if [ "$WITH_MITSUBA" = 1 ]; then
    venv="$(cd "$(dirname "$0")/.." && pwd)/.venv-mitsuba"
    if ! "$venv/bin/python" -c "import mitsuba, numpy" 2>/dev/null; then
        python3 -m venv "$venv"
        "$venv/bin/python" -m pip install -q mitsuba numpy
    fi
    echo "setup.sh: Mitsuba 3 in $venv (tests/test_renderers.sh uses it)"
fi
# nvcc is optional: the CUDA backend builds when it is found (CUDA 13 lives in /usr/local/cuda).
if command -v nvcc >/dev/null 2>&1 || [ -x /usr/local/cuda/bin/nvcc ]; then
    echo "setup.sh: nvcc found, the CUDA backend will be built"
else
    echo "setup.sh: nvcc not found, building the CPU (TBB) backend only"
fi
