// bench/bench_sim.cpp - ms per step and per stage of the CPU simulator.
//   bench_sim [--threads N] [--skin S] [--steps K] [--reps R] [--cpu-stages] [particles...]
//   (default: all threads, skins 0 and 0.2, 10 steps, 1 repeat, 25000 85000 100000)
// A cube of particles at the paper's spacing (m = 0.0512 g -> d = 3.71 cm), h = 2d, 4 PBF
// iterations, a target box 10% larger (so the control force is active), 3 warm-up steps,
// then K timed steps, R times over (the fastest repeat is printed: the machine is shared).
// Prints a Markdown table; "cpu ms/step" is the process's CPU time (all threads), which
// other load on the machine inflates less than the wall time; --cpu-stages prints the stages'
// CPU time too (with --threads 1, each stage's work, the best measure on a loaded machine).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include "bench/bench_cube.h"
#include "bench/bench_main.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/simulation.h"

using namespace cloud;

int main(int argc, char** argv) {
    const char* usage =
        "[--threads T] [--skin S] [--steps N] [--reps R] [--cpu-stages] [COUNT ...]   PBF steps of the benchmarks' "
        "cube (default 25000 85000 100000, skins 0 and 0.2 h)\n";
    return cloud::bench::benchMain("bench_sim", usage, argc, argv, [&] {
        using cloud::bench::parseInt;
        std::vector<int> counts;
        std::vector<std::string> skins = {"0", "0.2"};
        int threads = 0, steps = 10, reps = 1;
        bool cpuStages = false;
        for (int i = 1; i < argc; ++i) {
            if (!std::strcmp(argv[i], "--threads"))
                threads = parseInt("--threads", cloud::bench::valueOf(argc, argv, i), 1, 4096);
            else if (!std::strcmp(argv[i], "--skin"))
                skins = {cloud::bench::valueOf(argc, argv, i)};
            else if (!std::strcmp(argv[i], "--steps"))
                steps = parseInt("--steps", cloud::bench::valueOf(argc, argv, i), 1, 1000000);
            else if (!std::strcmp(argv[i], "--reps"))
                reps = parseInt("--reps", cloud::bench::valueOf(argc, argv, i), 1, 100000);
            else if (!std::strcmp(argv[i], "--cpu-stages"))
                cpuStages = true;
            else
                counts.push_back(parseInt("particle count", argv[i], 8, 100000000));
        }
        if (counts.empty()) counts = {25000, 85000, 100000};
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0)
            limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
        std::printf(
            "| particles | skin (h) | list entries/particle | rebuilds/step | ms/step | cpu ms/step | neighbors | "
            "density "
            "| color-normal | control | pbf (4 it) | velocity+commit |\n");
        std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (int count : counts)
            for (const std::string& skin : skins) {
                ParamSet p;
                p.set("fluid.skin", skin);
                SimSettings s = SimSettings::fromParams(p);
                const std::unique_ptr<Simulation> owned = cubeSimulation(s, count);
                Simulation& sim = *owned;
                for (int i = 0; i < 3; ++i) sim.step();
                double ms = 1e30, cpu = 1e30;
                long rebuilds = 0;
                StageTimes best;
                for (int rep = 0; rep < reps; ++rep) {
                    sim.stageTimes().clear();
                    const long rebuilds0 = sim.neighborRebuilds();
                    const double c0 = StageTimes::processCpuMs();
                    const auto t0 = std::chrono::steady_clock::now();
                    for (int i = 0; i < steps; ++i) sim.step();
                    const double t =
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
                        steps;
                    const double c = (StageTimes::processCpuMs() - c0) / steps;
                    if (cpuStages ? c < cpu : t < ms) {
                        ms = t, cpu = c, best = sim.stageTimes();
                        rebuilds = sim.neighborRebuilds() - rebuilds0;
                    }
                }
                auto st = [&](const char* n) {
                    const auto& m = cpuStages ? best.cpuMs : best.ms;
                    auto it = m.find(n);
                    return it == m.end() ? 0.0 : it->second / steps;
                };
                std::printf("| %zu | %s | %.1f | %.2f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n",
                            sim.particles().size(), skin.c_str(),
                            double(sim.grid().neighborCount()) / sim.particles().size(), double(rebuilds) / steps, ms,
                            cpu, st("neighbors") + st("neighbors-filter"), st("density"), st("color-normal"),
                            st("control"), st("pbf"), st("velocity") + st("commit"));
                std::fflush(stdout);
            }
        return 0;
    });
}
