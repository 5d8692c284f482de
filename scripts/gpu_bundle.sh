#!/usr/bin/env bash
# scripts/gpu_bundle.sh - pack the GPU binaries, their non-system shared libraries and the
# device-side check script into .gpu/cuda/bundle.tar.xz (see ../shared/GPU.md), for one call
# of the device tool:
#   carry [".gpu/cuda"], command:
#   mkdir -p /tmp/g && tar -xJf .gpu/cuda/bundle.tar.xz -C /tmp/g && bash /tmp/g/gpu_check.sh
# Everything the check prints also comes back as $OUT/gpu-check.tgz (tests.txt, bench.txt, cli.txt, gpu.txt, ...).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
stage=.gpu/stage
rm -rf "$stage" && mkdir -p "$stage/lib" .gpu/cuda
cp "$BUILD/tests/cloud_cuda_tests" "$BUILD/bench/bench_gpu" "$BUILD/bench/bench_sim" "$BUILD/tools/cloudmorph" "$stage/"
cp scripts/gpu_check.sh "$stage/"
strip "$stage/cloud_cuda_tests" "$stage/bench_gpu" "$stage/bench_sim" "$stage/cloudmorph"
for b in cloud_cuda_tests bench_gpu bench_sim cloudmorph; do ldd "$stage/$b" | awk '/=> \//{print $3}'; done |
    grep -vE 'libc\.so|libm\.so|libstdc|libgcc_s|ld-linux' | sort -u | xargs -I{} cp -L {} "$stage/lib/"
tar -C "$stage" -cf - . | nice xz -T2 -3 >.gpu/cuda/bundle.tar.xz
rm -rf "$stage"
ls -la .gpu/cuda/bundle.tar.xz
