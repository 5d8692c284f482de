// bench/bench_frame.cpp - ms per frame stage of the CPU backend.
//   bench_frame --splat [--threads N] [--reps R] [particles...]
//   (default: all threads, 9 repeats, 5832 30000 100000)
// --splat: the density splat alone (Simulation::splat at the frame's voxel of h/2) of a cube
// of particles at the paper's spacing (h = 2d), after 3 steps (so in the simulation's Morton
// order, and moved off the lattice). Prints the fastest and the median wall time of R
// repeats, the least CPU time (all threads; with --threads 1 the splat's work even on a loaded
// machine), the voxel count and a checksum of the voxels' coordinates and value bits (the same checksum
// before and after a change of schedule means the same voxels and bits).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include "bench/bench_cube.h"
#include "libcloud/params.h"
#include "libcloud/simulation.h"

using namespace cloud;

namespace {

/// FNV-1a over the voxels' coordinates and value bits, in output order.
uint64_t checksum(const SparseVoxels& v) {
    uint64_t s = 1469598103934665603ull;
    auto mix = [&](uint32_t w) {
        for (int b = 0; b < 4; ++b) s = (s ^ ((w >> (8 * b)) & 0xFFu)) * 1099511628211ull;
    };
    for (std::size_t i = 0; i < v.value.size(); ++i) {
        for (int a = 0; a < 3; ++a) mix(uint32_t(v.ijk[i][a]));
        uint32_t bits;
        std::memcpy(&bits, &v.value[i], 4);
        mix(bits);
    }
    return s;
}

/// The benchmarks' cube (bench_cube.h) after 3 steps.
std::unique_ptr<Simulation> cube(int count) {
    auto sim = cubeSimulation(SimSettings::fromParams(ParamSet()), count);
    for (int i = 0; i < 3; ++i) sim->step();
    return sim;
}

void benchSplat(const std::vector<int>& counts, int threads, int reps) {
    std::printf("| particles | threads | voxels | splat ms (best) | splat ms (median) | cpu ms (best) | checksum |\n");
    std::printf("|---|---|---|---|---|---|---|\n");
    for (int count : counts) {
        const std::unique_ptr<Simulation> sim = cube(count);
        const float vs = 0.5f * sim->settings().h;
        std::vector<double> ms, cpu;
        SparseVoxels v;
        for (int r = 0; r < reps; ++r) {
            const double c0 = StageTimes::processCpuMs();
            const auto t0 = std::chrono::steady_clock::now();
            v = sim->splat(SplatField::Density, vs);
            ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
            cpu.push_back(StageTimes::processCpuMs() - c0);
        }
        std::sort(ms.begin(), ms.end());
        std::sort(cpu.begin(), cpu.end());
        std::printf("| %zu | %d | %zu | %.2f | %.2f | %.2f | %016llx |\n", sim->particles().size(), threads,
                    v.value.size(), ms.front(), ms[ms.size() / 2], cpu.front(), (unsigned long long)checksum(v));
        std::fflush(stdout);
    }
}

}  // namespace

int main(int argc, char** argv) {
    std::vector<int> counts;
    int threads = 0, reps = 9;
    bool splat = false;
    for (int i = 1; i < argc; ++i) {
        const bool more = i + 1 < argc;
        if (!std::strcmp(argv[i], "--threads") && more)
            threads = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--reps") && more)
            reps = std::max(1, std::atoi(argv[++i]));
        else if (!std::strcmp(argv[i], "--splat"))
            splat = true;
        else
            counts.push_back(std::atoi(argv[i]));
    }
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
    else
        threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
    if (splat) {
        if (counts.empty()) counts = {5832, 30000, 100000};
        benchSplat(counts, threads, reps);
    }
    return 0;
}
