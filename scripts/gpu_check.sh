#!/usr/bin/env bash
# scripts/gpu_check.sh - runs ON THE DEVICE from the unpacked bundle (scripts/gpu_bundle.sh):
# the GPU tests, bench_gpu at 100K/1M/10M with the fit check, and `simulate --device auto`.
# Shorter runs: TESTS_S, BENCH_S (time limits, s), BENCH_ARGS (bench_gpu's arguments),
# PHASE_DEVICES ("cuda cpu" by default).
# Each part has its own time limit and runs even when an earlier one failed.
REPO=$PWD  # the device tool starts in the repository's root
cd "$(dirname "$0")"
BIN=$PWD
export LD_LIBRARY_PATH=$PWD/lib
# The device tool returns at most 8 files: the parts are written to a work folder and come
# back as one archive, $OUT/gpu-check.tgz.
FINAL=${OUT:-/tmp/gpu-out}
OUT=$(mktemp -d)
mkdir -p "$FINAL"
trap 'tar -czf "$FINAL/gpu-check.tgz" -C "$OUT" .' EXIT
nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.mem --format=csv | tee "$OUT/gpu.txt"
timeout ${TESTS_S:-170} ./cloud_cuda_tests -d yes >"$OUT/tests.txt" 2>&1
rc=$?
tail -40 "$OUT/tests.txt"
if [ $rc -ne 0 ]; then
    # Name the failing launch, and look for memory errors in the smallest test.
    CLOUD_CUDA_SYNC=1 timeout 40 ./cloud_cuda_tests "CUDA: the first steps*" >"$OUT/sync.txt" 2>&1
    tail -15 "$OUT/sync.txt"
    S=$(ls /usr/local/cuda*/bin/compute-sanitizer 2>/dev/null | head -1)
    if [ -n "$S" ]; then
        timeout 60 "$S" --print-limit 3 ./cloud_cuda_tests "CUDA: the first steps*" >"$OUT/san.txt" 2>&1
        tail -25 "$OUT/san.txt"
    fi
fi
timeout ${BENCH_S:-180} ./bench_gpu ${BENCH_ARGS:---cpu --fit} >"$OUT/bench.txt" 2>&1
cat "$OUT/bench.txt"
D=$(mktemp -d)
timeout 40 ./cloudmorph simulate --source '{"sphere": {"center": [0,0,0], "radius": 0.3}}' \
    --target '{"box": {"min": [-0.3,-0.3,-0.3], "max": [0.3,0.3,0.3]}}' --frames 10 --spacing 0.02 \
    --set output.vdb=false -o "$D/a" >"$OUT/cli.txt" 2>&1
tail -22 "$OUT/cli.txt"
# Phase transitions on the device: growth to ~100K particles (bench/scenes/growth_100k.json),
# CUDA then CPU on the same machine, 12 frames each, stage tables.
for dev in ${PHASE_DEVICES:-cuda cpu}; do
    (cd "$REPO" && timeout 60 "$BIN/cloudmorph" simulate bench/scenes/growth_100k.json --device $dev --frames 12 \
        --set output.vdb=false -o "$D/g-$dev") >"$OUT/phase-$dev.txt" 2>&1
    tail -30 "$OUT/phase-$dev.txt"
    cp "$D/g-$dev/metrics.csv" "$OUT/phase-$dev-metrics.csv" 2>/dev/null
done
