#!/usr/bin/env bash
# scripts/fuzz.sh - fuzz the input front ends (scene parser, mesh loader, VDB reader) with
# libFuzzer for a bounded time each. Installs clang and its runtime if missing, builds into
# build-fuzz/ with AddressSanitizer and UBSan, starts from fuzz/corpus/, and reports findings
# (crash inputs land in build-fuzz/findings/; add them to fuzz/corpus/ once fixed: the corpus
# test runs every file there in CI).
#   FUZZ_SECONDS=60 bash scripts/fuzz.sh [scene obj ply stl vdb]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
need=()
for p in clang libclang-rt-14-dev; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ "${#need[@]}" -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -q && $SUDO apt-get install -y -q --no-install-recommends "${need[@]}"
fi
SECONDS_EACH="${FUZZ_SECONDS:-60}"
targets=("$@"); [ "${#targets[@]}" -gt 0 ] || targets=(scene obj ply stl vdb)
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g -O1"
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCLOUD_BUILD_FUZZ=ON -DCLOUD_BUILD_CUDA=OFF -DCLOUD_BUILD_TESTS=OFF -DCLOUD_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz --target $(printf 'fuzz_%s ' "${targets[@]}")
mkdir -p build-fuzz/findings
status=0
for t in "${targets[@]}"; do
    case "$t" in scene) seeds=fuzz/corpus/scene ;; vdb) seeds=fuzz/corpus/vdb ;; *) seeds=fuzz/corpus/mesh ;; esac
    work=$(mktemp -d); cp "$seeds"/* "$work"/
    echo "== fuzz_$t for ${SECONDS_EACH}s"
    if ! ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 ./build-fuzz/fuzz/fuzz_$t "$work" -max_total_time="$SECONDS_EACH" \
        -rss_limit_mb=3072 -malloc_limit_mb=3072 -timeout=20 -max_len=65536 \
        -artifact_prefix=build-fuzz/findings/"$t"- -print_final_stats=1 2>build-fuzz/findings/"$t".log; then
        echo "fuzz_$t: FINDING (see build-fuzz/findings/$t.log)"; tail -30 build-fuzz/findings/"$t".log; status=1
    else
        grep -E "stat::number_of_executed_units|cov:" build-fuzz/findings/"$t".log | tail -2
        echo "fuzz_$t: clean"
    fi
    rm -rf "$work"
done
exit $status
