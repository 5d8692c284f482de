// bench/bench_frame.cpp - ms per frame and per frame stage of the CPU backend.
//   bench_frame [--threads N] [--frames F] [--stages] [particles...]
//   (default: all threads, 5 frames, 30000 100000 300000)
//   bench_frame --splat [--threads N] [--reps R] [particles...]
//   (default: all threads, 9 repeats, 5832 30000 100000)
//   bench_frame --splat --state DIR [--threads N] [--reps R]
// Whole frames (runScene, the VDB of every frame written to a temporary directory): a growth
// (a box of particles, a sphere target of 1.5 times its volume, condensation on) and a shrink
// (a sphere of 0.6 times, evaporation on), F frames each after frame 0; prints ms per frame
// (wall) and per stage, summed over the stages of each group: control (control, predict,
// fill guide), PBF (neighbours, density, colour normals, iterations, velocity, XSPH, vorticity,
// commit), phase (the round and the rest profile), splat (the splats and the overlap), metrics,
// write (the files on the writer's thread, overlapping the next frame), write wait (a frame
// waiting for the last frame's files before it hands over its own) and the rest.
// --stages: also every stage of each run, ms per frame, largest first (a stage that runs in
// several places of a step, e.g. neighbors or density, is their sum).
// --splat: the density splat alone (Simulation::splat at the frame's voxel of h/2) of a cube
// of particles at the paper's spacing (h = 2d), after 3 steps (so in the simulation's Morton
// order, and moved off the lattice). Prints the fastest and the median wall time of R
// repeats, the least CPU time (all threads; with --threads 1 the splat's work even on a loaded
// machine), the voxel count and a checksum of the voxels' coordinates and value bits (the same checksum
// before and after a change of schedule means the same voxels and bits); then the fastest of R
// overlap() calls on those voxels (the frame's IoU and coverage of the cube's target) and
// their values; last the fastest of R written frames' splats with water (the density, the
// liquid and the vapour) as three splats and as one pass of three fields (checked to give
// the same voxels and bits).
// --splat --state DIR: the density splat of the particles in DIR/checkpoint.cmck (a run's
// checkpoint, `output.checkpoint_every`) at its scene's h and voxel of h/2: a real cloud's
// thin parts and stray particles, which a cube has none of. Prints the same first columns.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <filesystem>
#include <map>

#include <tbb/global_control.h>

#include "bench/bench_cube.h"
#include "bench/bench_main.h"
#include "libcloud/core/hash.h"
#include "libcloud/core/params.h"
#include "libcloud/scene/checkpoint.h"
#include "libcloud/scene/scene.h"
#include "libcloud/pbf/simulation.h"
#include "vdb/run_scene.h"

using namespace cloud;

namespace {

/// FNV-1a over the voxels' coordinates and value bits, in output order.
uint64_t checksum(const SparseVoxels& v) {
    Fnv1a s;
    for (std::size_t i = 0; i < v.value.size(); ++i) {
        for (int a = 0; a < 3; ++a) s.word(uint32_t(v.ijk[i][a]));
        uint32_t bits;
        std::memcpy(&bits, &v.value[i], 4);
        s.word(bits);
    }
    return s.value;
}

/// The benchmarks' cube (bench_cube.h) after 3 steps.
std::unique_ptr<Simulation> cube(int count) {
    auto sim = cubeSimulation(SimSettings::fromParams(ParamSet()), count);
    for (int i = 0; i < 3; ++i) sim->step();
    return sim;
}

/// `reps` runs of `splat` (a SparseVoxels a run): wall and CPU ms of each into ms and cpu,
/// sorted; the last run's voxels.
template <class F>
SparseVoxels timedSplats(int reps, std::vector<double>& ms, std::vector<double>& cpu, const F& splat) {
    SparseVoxels v;
    for (int r = 0; r < reps; ++r) {
        const double c0 = StageTimes::processCpuMs();
        const auto t0 = std::chrono::steady_clock::now();
        v = splat();
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        cpu.push_back(StageTimes::processCpuMs() - c0);
    }
    std::sort(ms.begin(), ms.end());
    std::sort(cpu.begin(), cpu.end());
    return v;
}

void benchSplat(const std::vector<int>& counts, int threads, int reps) {
    std::printf(
        "| particles | threads | voxels | splat ms (best) | splat ms (median) | cpu ms (best) | checksum | overlap ms "
        "(best) | iou, coverage | 3 splats ms (best) | 1 pass of 3 ms (best) |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (int count : counts) {
        const std::unique_ptr<Simulation> sim = cube(count);
        const float vs = 0.5f * sim->settings().h;
        std::vector<double> ms, cpu;
        const SparseVoxels v = timedSplats(reps, ms, cpu, [&] { return sim->splat(SplatField::Density, vs); });
        // The frame's IoU and coverage of the cube's target (run_scene.cpp: the interior
        // sampled once a target).
        const TargetInterior interior = targetInterior(sim->target()->view(), vs);
        std::vector<double> oms;
        OverlapStats o;
        for (int r = 0; r < reps; ++r) {
            const auto t0 = std::chrono::steady_clock::now();
            o = overlap(v, 0.5f, interior);
            oms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        }
        std::sort(oms.begin(), oms.end());
        // A written frame with water: the density, the liquid and the vapour, as three splats
        // and as one pass (the same voxels and bits, checked here).
        const std::vector<SplatField> fields{SplatField::Density, SplatField::Liquid, SplatField::Vapor};
        double three = 1e30, pass = 1e30;
        for (int r = 0; r < reps; ++r) {
            auto t0 = std::chrono::steady_clock::now();
            std::vector<SparseVoxels> one;
            for (const SplatField f : fields) one.push_back(sim->splat(f, vs));
            auto t1 = std::chrono::steady_clock::now();
            const std::vector<SparseVoxels> all = sim->splat(fields, vs);
            auto t2 = std::chrono::steady_clock::now();
            three = std::min(three, std::chrono::duration<double, std::milli>(t1 - t0).count());
            pass = std::min(pass, std::chrono::duration<double, std::milli>(t2 - t1).count());
            for (int f = 0; f < 3; ++f)
                if (checksum(one[f]) != checksum(all[f]) || one[f].value.size() != all[f].value.size())
                    throw std::runtime_error("bench_frame --splat: the pass of 3 fields differs from its splats");
        }
        std::printf("| %zu | %d | %zu | %.2f | %.2f | %.2f | %016llx | %.2f | %.9g, %.9g | %.2f | %.2f |\n",
                    sim->particles().size(), threads, v.value.size(), ms.front(), ms[ms.size() / 2], cpu.front(),
                    (unsigned long long)checksum(v), oms.front(), o.iou, o.coverage, three, pass);
        std::fflush(stdout);
    }
}

/// The density splat of a checkpoint's particles (--state DIR), timed as benchSplat times a cube's.
void benchSplatState(const std::string& dir, int threads, int reps) {
    const Scene scene = sceneFromCheckpoint(dir);
    CheckpointInfo info;
    const std::unique_ptr<std::istream> is = openCheckpoint(scene, dir, scene.params.getInt("frames"), info);
    SimState state;
    ParticleStore P;
    AirParcels air;
    readSimState(*is, state, P, air, scene.params.getBool("microphysics.kessler"));
    const SimSettings S = SimSettings::fromParams(scene.params);
    const float vs = 0.5f * S.h;
    std::vector<double> ms, cpu;
    const SparseVoxels v = timedSplats(
        reps, ms, cpu, [&] { return splatDensity(P.x.data(), P.mass.data(), P.size(), S.h, vs, S.fluid.restDensity); });
    std::printf(
        "| state | frame | particles | threads | voxels | splat ms (best) | splat ms (median) | cpu ms (best) | "
        "checksum |\n|---|---|---|---|---|---|---|---|---|\n");
    std::printf("| %s | %d | %zu | %d | %zu | %.2f | %.2f | %.2f | %016llx |\n", dir.c_str(), int(info.frame), P.size(),
                threads, v.value.size(), ms.front(), ms[ms.size() / 2], cpu.front(), (unsigned long long)checksum(v));
}

/// Which column of the frame table a stage adds to.
const char* groupOf(const std::string& stage) {
    static const std::map<std::string, const char*> groups = {{"control", "control"},
                                                              {"predict", "control"},
                                                              {"control-particles", "control"},
                                                              {"sdf-medial", "control"},
                                                              {"fill-guide", "control"},
                                                              {"neighbors", "pbf"},
                                                              {"neighbors-filter", "pbf"},
                                                              {"density", "pbf"},
                                                              {"color-normal", "pbf"},
                                                              {"pbf", "pbf"},
                                                              {"velocity", "pbf"},
                                                              {"xsph", "pbf"},
                                                              {"vorticity", "pbf"},
                                                              {"commit", "pbf"},
                                                              {"phase", "phase"},
                                                              {"phase-neighbors", "phase"},
                                                              {"filled-rest", "phase"},
                                                              {"splat", "splat"},
                                                              {"metrics", "metrics"},
                                                              {"write", "write"},
                                                              {"write-wait", "write wait"}};
    auto it = groups.find(stage);
    return it == groups.end() ? "other" : it->second;
}

void benchFrames(const std::vector<int>& counts, int threads, int frames, bool stages) {
    const char* columns[] = {"control", "pbf", "phase", "splat", "metrics", "write", "write wait", "other"};
    std::printf(
        "| scene | particles (first, last) | threads | ms/frame | control | pbf | phase | splat | metrics | write "
        "| write wait | other |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    const std::string dir = (std::filesystem::temp_directory_path() / "bench_frame").string();
    for (int count : counts)
        for (const bool grow : {true, false}) {
            const float spacing = 0.04f, side = float(std::cbrt(double(count))) * spacing;
            const float volume = side * side * side * (grow ? 1.5f : 0.6f);
            Scene scene;
            scene.params.set("particles.spacing", "0.04");
            scene.params.set("frames", std::to_string(frames));
            scene.params.set("output.vdb", "true");
            scene.params.set(grow ? "phase.condensation" : "phase.evaporation", "on");
            scene.sources.push_back(
                ShapeSpec::box(Vec3f(-0.5f, 0.f, -0.5f) * side, Vec3f(0.5f * side, side, 0.5f * side)));
            scene.targets.push_back(TargetSpec::at(
                0, ShapeSpec::sphere(Vec3f(0.f, 0.5f * side, 0.f), float(std::cbrt(volume * 3.f / (4.f * kPi))))));
            RunOptions ro;
            ro.outDir = dir;
            std::filesystem::remove_all(dir);
            const RunSummary sum = runScene(scene, ro);
            std::map<std::string, double> ms, stage;
            double frameMs = 0;
            for (std::size_t f = 1; f < sum.frames.size(); ++f) {
                frameMs += sum.frames[f].msFrame;
                for (const auto& kv : sum.frames[f].msStage) {
                    ms[groupOf(kv.first)] += kv.second;
                    stage[kv.first] += kv.second;
                }
            }
            const double n = double(sum.frames.size() - 1);
            std::printf("| %s | %zu, %zu | %d | %.1f", grow ? "growth" : "shrink", sum.frames.front().metrics.count,
                        sum.frames.back().metrics.count, threads, frameMs / n);
            for (const char* c : columns) std::printf(" | %.1f", ms[c] / n);
            std::printf(" |\n");
            if (stages) {
                std::vector<std::pair<double, std::string>> by;
                for (const auto& kv : stage) by.emplace_back(kv.second / n, kv.first);
                std::sort(by.rbegin(), by.rend());
                std::printf("|   stages ms/frame:");
                for (const auto& [t, name] : by) std::printf(" %s %.2f,", name.c_str(), t);
                std::printf(" |\n");
            }
            std::fflush(stdout);
        }
    std::filesystem::remove_all(dir);
}

}  // namespace

int main(int argc, char** argv) {
    const char* usage =
        "[--threads T] [--frames F] [--stages] [COUNT ...]   whole frames by stage (default 30000 100000 300000)\n"
        "       bench_frame --splat [--threads T] [--reps R] [COUNT ...]   the density splat (default 5832 30000 "
        "100000)\n"
        "       bench_frame --splat --state DIR [--threads T] [--reps R]   the density splat of DIR's checkpoint\n";
    return cloud::bench::benchMain("bench_frame", usage, argc, argv, [&] {
        using cloud::bench::parseInt;
        std::vector<int> counts;
        int threads = 0, reps = 9, frames = 5;
        bool splat = false, stages = false;
        std::string state;
        for (int i = 1; i < argc; ++i) {
            if (!std::strcmp(argv[i], "--threads"))
                threads = parseInt("--threads", cloud::bench::valueOf(argc, argv, i), 1, 4096);
            else if (!std::strcmp(argv[i], "--reps"))
                reps = parseInt("--reps", cloud::bench::valueOf(argc, argv, i), 1, 100000);
            else if (!std::strcmp(argv[i], "--frames"))
                frames = parseInt("--frames", cloud::bench::valueOf(argc, argv, i), 1, 100000);
            else if (!std::strcmp(argv[i], "--splat"))
                splat = true;
            else if (!std::strcmp(argv[i], "--state"))
                state = cloud::bench::valueOf(argc, argv, i);
            else if (!std::strcmp(argv[i], "--stages"))
                stages = true;
            else
                counts.push_back(parseInt("particle count", argv[i], 8, 100000000));
        }
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0)
            limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
        else
            threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
        if (!state.empty() && !(splat && counts.empty()))
            throw std::invalid_argument("bench_frame: --state DIR goes with --splat and no particle counts");
        if (!state.empty()) {
            benchSplatState(state, threads, reps);
        } else if (splat) {
            if (counts.empty()) counts = {5832, 30000, 100000};
            benchSplat(counts, threads, reps);
        } else {
            if (counts.empty()) counts = {30000, 100000, 300000};
            benchFrames(counts, threads, frames, stages);
        }
        return 0;
    });
}
