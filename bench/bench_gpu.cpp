// bench/bench_gpu.cpp - the CUDA simulation: ms per frame and per stage, the bandwidth of the
// heaviest kernels against the card's copy bandwidth, and the largest particle count that fits.
//   bench_gpu [--cpu] [--fit] [--graphs] [--sdf] [particles...]   (default 100000 1000000 10000000)
// --graphs adds a row per count with cuda.graphs on (the PBF iterations replayed as one graph).
// --sdf times the target read as a dense array and as NanoVDB trees (cuda/sdf_layouts.h) at
// each count's particle positions after the warm-up, with the bench's 96^3 field and a 256^3
// one of the same sphere.
// The scene is bench_sim's: a cube lattice at the paper's spacing (m = 0.0512 g -> d = 3.71 cm),
// h = 2d, 4 PBF iterations, 2 substeps a frame, Verlet skin 0.2 h, pulled toward a sphere
// (analytic dense SDF, 96^3) so that the control force acts and the cloud moves. 3 warm-up
// frames, then 10 timed frames. Times are device times from CUDA events (per stage) and host
// wall time around whole frames after a synchronise (ms/frame). --cpu adds the CPU simulator
// for the smallest count on the same machine. --fit also builds and steps a cloud of the
// largest count the estimate says fits.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/error.h"
#include "libcloud/core/params.h"
#include "libcloud/geometry/shapes.h"
#include "libcloud/pbf/simulation.h"
#include "cuda/sdf_layouts.h"
#include "vdb/nano_field.h"

using namespace cloud;

namespace {

struct Setup {
    SimSettings s;
    ParticleStore P;
    std::shared_ptr<SdfField> target;
};

Setup makeSetup(std::size_t count) {
    Setup u;
    ParamSet p;
    u.s = SimSettings::fromParams(p);
    const int m = int(std::round(std::cbrt(double(count))));
    u.P.x.reserve(std::size_t(m) * m * m);
    for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
            for (int i = 0; i < m; ++i) u.P.x.push_back(Vec3f(float(i), float(j), float(k)) * u.s.spacing);
    const float L = m * u.s.spacing;
    // A sphere of the cube's volume: the cloud has to flow into it.
    const float r = L * std::cbrt(3.f / (4.f * kPi));
    u.target = std::make_shared<SdfField>(sphereSdfField(Vec3f(0.5f, 0.5f, 0.5f) * L, r, 1.5f * r, 96));
    return u;
}

double wallMs(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

const char* kStages[] = {"neighbors", "neighbors-filter", "density", "color-normal", "control",
                         "pbf",       "velocity",         "commit"};

/// The two layouts at one count's positions, for the bench's 96^3 field and a 256^3 one.
std::string sdfLayoutRows(const Setup& u, const std::vector<Vec3f>& x) {
    std::string rows;
    for (int res : {96, 256}) {
        std::shared_ptr<const SdfField> f = u.target;
        if (res != u.target->n[0]) {
            const SdfFieldView t = u.target->view();
            const float r = 0.5f * (t.boxMax().x - t.boxMin().x) / 1.5f;  // makeSetup's: half-width 1.5 r
            f = std::make_shared<SdfField>(sphereSdfField((t.boxMin() + t.boxMax()) * 0.5f, r, 1.5f * r, res));
        }
        const NanoSdfBytes nano = toNanoSdf(*f);
        const SdfLayoutTiming t = timeSdfLayouts(*f, nano, x, u.s.control, u.s.fluid.restDensity, u.s.dt(), 20);
        char buf[512];
        std::snprintf(buf, sizeof buf, "| %zu | %d^3 | %.1f | %.1f | %.4f | %.4f | %.4f | %.4f | %.2f | %zu |\n",
                      x.size(), res, t.denseBytes / 1e6, t.nanoBytes / 1e6, t.denseSampleMs, t.nanoSampleMs,
                      t.denseControlMs, t.nanoControlMs, t.nanoControlMs / t.denseControlMs, t.mismatches);
        rows += buf;
    }
    return rows;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        bool withCpu = false, fit = false, graphs = false, sdf = false;
        std::vector<std::size_t> counts;
        for (int i = 1; i < argc; ++i) {
            if (!std::strcmp(argv[i], "--cpu"))
                withCpu = true;
            else if (!std::strcmp(argv[i], "--fit"))
                fit = true;
            else if (!std::strcmp(argv[i], "--graphs"))
                graphs = true;
            else if (!std::strcmp(argv[i], "--sdf"))
                sdf = true;
            else
                counts.push_back(std::size_t(std::atof(argv[i])));
        }
        if (counts.empty()) counts = {100000, 1000000, 10000000};
        const CudaDeviceInfo dev = queryCudaDevices();
        if (dev.count == 0) CLOUD_THROW(CudaError, "bench_gpu: no CUDA device (" << dev.whyNone << ")");
        const double copyGBs = measureCopyBandwidth(std::size_t(1) << 30);
        std::printf("device: %s, %.1f GiB (%.1f GiB free); device-to-device copy %.0f GB/s (read + write)\n\n",
                    dev.name.c_str(), dev.totalMemory / double(1ull << 30), dev.freeMemory / double(1ull << 30),
                    copyGBs);
        const int warm = 3, frames = 10;
        std::printf("| particles | graphs | ms/frame (wall) | ms/frame (stages) | rebuilds/step | entries/particle |");
        for (const char* s : kStages) std::printf(" %s |", s);
        std::printf("\n|---|---|---|---|---|---|");
        for (std::size_t k = 0; k < sizeof kStages / sizeof *kStages; ++k) std::printf("---|");
        std::printf("\n");
        std::vector<std::string> kernelRows, sdfRows;
        std::vector<std::pair<std::size_t, bool>> runs;
        for (std::size_t count : counts) {
            runs.push_back({count, false});
            if (graphs) runs.push_back({count, true});
        }
        for (const auto& run : runs) {
            const std::size_t count = run.first;
            Setup u = makeSetup(count);
            u.s.cudaGraphs = run.second;
            CudaSimulation sim(u.s, std::move(u.P));
            sim.setTarget(u.target);
            for (int f = 0; f < warm; ++f) sim.advanceFrame();
            sim.synchronize();
            // Whole frames without per-stage events (what a run costs) ...
            sim.setStageTiming(false);
            const long r0 = sim.neighborRebuilds(), s0 = sim.stepCount();
            auto t0 = std::chrono::steady_clock::now();
            for (int f = 0; f < frames; ++f) sim.advanceFrame();
            sim.synchronize();
            const double msFrame = wallMs(t0) / frames;
            const double rebuilds = double(sim.neighborRebuilds() - r0) / double(sim.stepCount() - s0);
            // ... and with them, for the split.
            sim.setStageTiming(true);
            sim.stageTimes().clear();
            for (int f = 0; f < frames; ++f) sim.advanceFrame();
            double total = 0;
            for (const auto& kv : sim.stageTimes().ms) total += kv.second;
            const std::size_t n = sim.particles().size();
            std::printf("| %zu | %s | %.3f | %.3f | %.2f | %.1f |", n, run.second ? "on" : "off", msFrame,
                        total / frames, rebuilds, double(sim.neighborCount()) / n);
            for (const char* s : kStages) {
                auto it = sim.stageTimes().ms.find(s);
                std::printf(" %.3f |", it == sim.stageTimes().ms.end() ? 0.0 : it->second / frames);
            }
            std::printf("\n");
            std::fflush(stdout);
            if (run.second) continue;  // the kernels are the same with graphs
            if (sdf) sdfRows.push_back(sdfLayoutRows(u, sim.particles().x));
            for (const KernelProfile& k : sim.profileKernels(20)) {
                char buf[256];
                std::snprintf(buf, sizeof buf, "| %zu | %s | %.4f | %.3f | %.0f | %.0f%% |", n, k.name.c_str(), k.ms,
                              k.compulsoryGB * 1e3, k.gbPerS(), 100.0 * k.gbPerS() / copyGBs);
                kernelRows.push_back(buf);
            }
        }
        std::printf("\nHeaviest kernels (per launch; compulsory bytes = every array read or written once):\n\n");
        std::printf(
            "| particles | kernel | ms | compulsory MB | GB/s | of copy bandwidth |\n|---|---|---|---|---|---|\n");
        for (const auto& r : kernelRows) std::printf("%s\n", r.c_str());
        if (sdf) {
            std::printf(
                "\nThe target on the device: dense arrays vs NanoVDB trees (same voxels, same sampler; ms per "
                "launch at the particles' positions after the warm-up; 'differing' = particles whose control "
                "output differs in any bit):\n\n| particles | field | dense MB | NanoVDB MB | sample dense | "
                "sample NanoVDB | control dense | control NanoVDB | NanoVDB / dense (control) | differing |\n"
                "|---|---|---|---|---|---|---|---|---|---|\n");
            for (const auto& r : sdfRows) std::printf("%s", r.c_str());
        }
        if (withCpu) {
            Setup u = makeSetup(counts.front());
            Simulation sim(u.s, std::move(u.P));
            sim.setTarget(u.target);
            for (int f = 0; f < warm; ++f) sim.advanceFrame();
            auto t0 = std::chrono::steady_clock::now();
            for (int f = 0; f < 3; ++f) sim.advanceFrame();
            std::printf("\nCPU simulator, same scene, %zu particles, this host: %.1f ms/frame\n",
                        sim.particles().size(), wallMs(t0) / 3);
        }
        const CudaDeviceInfo now = queryCudaDevices();
        const std::size_t most = CudaSimulation::particlesThatFit(now.freeMemory);
        std::printf(
            "\nLargest count that fits (estimate, %zu B a particle at 64 neighbour slots, %.1f GiB free): %zu\n",
            CudaSimulation::bytesPerParticle(), now.freeMemory / double(1ull << 30), most);
        if (fit) {
            const std::size_t tryCount = std::size_t(0.95 * double(most));
            Setup u = makeSetup(tryCount);
            const std::size_t n = u.P.size();
            CudaSimulation sim(u.s, std::move(u.P));
            sim.setTarget(u.target);
            auto t0 = std::chrono::steady_clock::now();
            sim.advanceFrame();
            sim.synchronize();
            const double first = wallMs(t0);
            t0 = std::chrono::steady_clock::now();
            sim.advanceFrame();
            sim.synchronize();
            std::printf(
                "Checked: %zu particles (95%% of it) ran; first frame %.0f ms, second %.0f ms; device buffers "
                "%.1f GiB\n",
                n, first, wallMs(t0), sim.bytes() / double(1ull << 30));
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_gpu: %s\n", e.what());
        return 1;
    }
}
