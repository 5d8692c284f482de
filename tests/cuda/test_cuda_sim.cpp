// CPU vs CUDA simulation: the first steps' positions to float rounding, per-frame metrics
// of whole scenes (run_scene on both backends), and the phase invariants on the CUDA path.
// Runs only where there is a device (test_cuda_main.cpp skips with exit 77 elsewhere).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <unistd.h>

#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/params.h"
#include "libcloud/geometry/shapes.h"
#include "tests/scene_util.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

/// A jittered lattice block of m^3 particles (deterministic).
ParticleStore block(int m, float d, float jitter) {
    ParticleStore P;
    uint32_t s = 12345;
    auto rnd = [&] {
        s = s * 1664525u + 1013904223u;
        return float(s >> 8) / float(1u << 24) - 0.5f;
    };
    for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
            for (int i = 0; i < m; ++i)
                P.x.push_back(Vec3f(float(i) + jitter * rnd(), float(j) + jitter * rnd(), float(k) + jitter * rnd()) *
                              d);
    return P;
}

Scene sceneOf(std::vector<ShapeSpec> sources, ShapeSpec target, int frames, float spacing) {
    TargetSpec t;
    t.shape = std::move(target);
    return testutil::quietScene(std::move(sources), {t}, frames, spacing);
}

RunSummary runOn(const Scene& sc, Backend b) {
    RunOptions o;
    o.backend = b;
    o.outDir = (std::filesystem::temp_directory_path() /
                ("cloudmorph-cuda-test-" + std::to_string(int(b)) + "-" + std::to_string(::getpid())))
                   .string();
    RunSummary r = runScene(sc, o);
    std::filesystem::remove_all(o.outDir);
    return r;
}

/// The phase invariants on every frame of a run: cloud + air count, total mass and total water.
void checkPhaseInvariants(const RunSummary& r) {
    const Metrics& m0 = r.frames.front().metrics;
    for (std::size_t k = 0; k < r.frames.size(); ++k) {
        const Metrics& m = r.frames[k].metrics;
        INFO("frame " << k);
        CHECK(m.count + m.air == m0.count + m0.air);
        CHECK(m.totalMass == Approx(m0.totalMass).epsilon(1e-6));
        CHECK(m.totalWater == Approx(m0.totalWater).epsilon(1e-6));
        CHECK(m.finite);
    }
}

double relDiff(double a, double b, double scale) { return std::abs(a - b) / std::max(scale, 1e-30); }

/// The worst per-frame differences of two runs of one scene (counts must match).
struct FrameDiffs {
    double rho = 0, mom = 0, momScale = 0, iou = 0;
};
FrameDiffs compareFrames(const RunSummary& a, const RunSummary& b, bool sameCount = true) {
    REQUIRE(a.frames.size() == b.frames.size());
    FrameDiffs d;
    for (const auto& f : a.frames) d.momScale = std::max(d.momScale, f.metrics.meanMomentum);
    for (std::size_t k = 0; k < a.frames.size(); ++k) {
        const Metrics &x = a.frames[k].metrics, &y = b.frames[k].metrics;
        INFO("frame " << k);
        if (sameCount) CHECK(x.count == y.count);
        CHECK(y.finite);
        d.rho = std::max(d.rho, relDiff(x.meanDensity, y.meanDensity, x.meanDensity));
        d.mom = std::max(d.mom, relDiff(x.meanMomentum, y.meanMomentum, d.momScale));
        d.iou = std::max(d.iou, std::abs(x.iou - y.iou));
    }
    return d;
}

/// How far the CPU moves from itself when every start position moves by about a float
/// rounding (particles.jitter raised by 1e-6 and by 2e-6 of the spacing, 2-6e-8 m at these
/// spacings): the worse of the two. A scene that starts on a lattice amplifies such a
/// difference through the PBF iterations and the phase thresholds, as it amplifies the
/// device's FMA rounding.
FrameDiffs roundingSpread(const Scene& sc, const RunSummary& cpu) {
    FrameDiffs worst;
    for (double dj : {1e-6, 2e-6}) {
        Scene moved = sc;
        moved.params.set("particles.jitter", std::to_string(moved.params.getFloat("particles.jitter") + dj));
        const FrameDiffs d = compareFrames(cpu, runOn(moved, Backend::Cpu), false);
        worst.rho = std::max(worst.rho, d.rho), worst.mom = std::max(worst.mom, d.mom);
        worst.iou = std::max(worst.iou, d.iou), worst.momScale = d.momScale;
    }
    return worst;
}

/// The device run b of scene sc tracks the CPU run a: each per-frame difference within twice
/// the CPU's own rounding spread, plus a floor (mean density 1e-4 relative, momentum 1e-3 of its
/// largest value, IoU 0.005: a few voxels). A pass that differs between the backends moves the
/// metrics systematically, beyond what rounding does.
void checkTracksCpu(const Scene& sc, const RunSummary& a, const RunSummary& b, const char* what) {
    const FrameDiffs d = compareFrames(a, b), s = roundingSpread(sc, a);
    std::printf(
        "%s, %zu particles, %zu frames: device against CPU: mean-density rel %.3g, momentum %.3g (of max %.3g), IoU "
        "%.3g; CPU against itself moved by rounding: %.3g, %.3g, %.3g\n",
        what, a.particles, a.frames.size(), d.rho, d.mom, d.momScale, d.iou, s.rho, s.mom, s.iou);
    CHECK(d.rho <= 2 * s.rho + 1e-4);
    CHECK(d.mom <= 2 * s.mom + 1e-3);
    CHECK(d.iou <= 2 * s.iou + 0.005);
}

/// at[id] = the index of the particle with that id (ids are 0..n-1 at the start; others: n).
std::vector<std::size_t> indexById(const ParticleStore& P) {
    std::vector<std::size_t> at(P.size(), P.size());
    for (std::size_t k = 0; k < P.size(); ++k)
        if (P.id[k] < at.size()) at[P.id[k]] = k;
    return at;
}

}  // namespace

TEST_CASE("CUDA: the first steps' positions agree with the CPU to float rounding", "[cuda][sim]") {
    ParamSet p;
    p.set("particles.spacing", "0.04");
    p.set("fluid.skin", GENERATE("0", "0.2"));
    const SimSettings s = SimSettings::fromParams(p);
    // 18^3 particles compressed by 10% (the PBF has work to do), pulled toward a sphere.
    ParticleStore P = block(18, 0.9f * s.spacing, 0.3f);
    auto target = std::make_shared<SdfField>(sphereSdfField(Vec3f(0.3f, 0.3f, 0.3f), 0.35f, 0.45f, 46));
    Simulation cpu(s, P);
    CudaSimulation gpu(s, P);
    cpu.setTarget(target);
    gpu.setTarget(target);
    // Tolerance: 1e-4 h (8e-6 m here). Both sides sum the same neighbours; what differs is
    // rounding: the order of the sums (the AVX2 host sums eight lanes at a time, the device one
    // neighbour at a time, libcloud/sph/lanes.h), FMA contraction on the device and expf within 2
    // ulps. Measured on the host for this block (PBF only, 4 steps): the 8-lane and the 1-lane
    // passes drift apart by up to 9.6e-7 m, and the 1-lane passes with every list reversed by
    // up to 1.4e-6 m (the corrections are ~5 cm a step here; the old 1e-5 h did not cover a
    // mere change of order). 1e-4 h leaves a factor ~6 above that; a missed neighbour or a
    // wrong term moves particles by millimetres.
    const double tol = 1e-4 * s.h;
    for (int step = 1; step <= 4; ++step) {
        cpu.step();
        gpu.step();
        const ParticleStore& a = cpu.particles();
        const ParticleStore& b = gpu.particles();
        REQUIRE(a.size() == b.size());
        // The device sorts particles as the CPU does (same Morton order, stable), but a particle
        // within rounding of a cell face may sort into the next cell on one side only: compare
        // particle by particle through the ids, and count the order differences.
        const std::vector<std::size_t> at = indexById(b);
        std::size_t reordered = 0;
        double worstX = 0, worstV = 0;
        for (std::size_t i = 0; i < a.size(); ++i) {
            REQUIRE(a.id[i] < at.size());
            const std::size_t j = at[a.id[i]];
            REQUIRE(j < b.size());
            reordered += j != i;
            worstX = std::max(worstX, double(length(a.x[i] - b.x[j])));
            worstV = std::max(worstV, double(length(a.v[i] - b.v[j])));
        }
        std::printf("first steps: skin %.1f step %d, %zu of %zu particles in another order\n", s.skin, step, reordered,
                    a.size());
        CHECK(reordered < a.size() / 100);  // a few at cell faces, not a different sort
        INFO("skin " << s.skin << ", step " << step << ": worst |dx| = " << worstX << " m (tolerance " << tol
                     << "), worst |dv| = " << worstV << " m/s");
        std::printf("first steps: skin %.1f step %d worst |dx| %.3g m, |dv| %.3g m/s\n", s.skin, step, worstX, worstV);
        CHECK(worstX <= tol);
        CHECK(worstV <= tol * s.fps * s.substeps);  // v = dx/dt: the same bound over dt
    }
    CHECK(cpu.neighborRebuilds() == gpu.neighborRebuilds());
}

TEST_CASE("CUDA: the device splat gives the CPU's voxels, the same bits twice", "[cuda][splat]") {
    ParamSet p;
    p.set("particles.spacing", "0.04");
    const SimSettings s = SimSettings::fromParams(p);
    // The same particles on both sides (no step: positions identical), voxels of h/2 and h/3.
    const ParticleStore P = block(20, s.spacing, 0.4f);
    Simulation cpu(s, P);
    CudaSimulation gpu(s, P);
    for (const float vs : {0.5f * s.h, s.h / 3.f}) {
        const SparseVoxels a = cpu.splat(SplatField::Density, vs), b = gpu.splat(SplatField::Density, vs),
                           c = gpu.splat(SplatField::Density, vs);
        INFO("voxel " << vs << " m: " << a.value.size() << " voxels on the CPU, " << b.value.size() << " on the GPU");
        // Same bricks in the same order, and the same voxels in them.
        REQUIRE(a.ijk == b.ijk);
        double worst = 0, total = 0;
        for (std::size_t k = 0; k < a.value.size(); ++k) {
            worst = std::max(worst, double(std::abs(a.value[k] - b.value[k])));
            total += b.value[k];
        }
        std::printf("splat %.4f m: %zu voxels, worst |cpu - gpu| %.3g (values up to ~1)\n", vs, a.value.size(), worst);
#if defined(__FMA__)
        // The same sums in the same order, each operation rounded alike (splat_step.h).
        CHECK(worst == 0);
#else
        CHECK(worst < 1e-5);  // a host without FMA rounds each product on its own
#endif
        CHECK(total > 0);
        // Deterministic: a gather in a fixed order, no atomics.
        CHECK(b.value == c.value);
    }
    const SparseVoxels wa = cpu.splat(SplatField::Liquid, 0.5f * s.h), wb = gpu.splat(SplatField::Liquid, 0.5f * s.h);
    REQUIRE(wa.ijk == wb.ijk);
#if defined(__FMA__)
    CHECK(wa.value == wb.value);
#else
    for (std::size_t k = 0; k < wa.value.size(); ++k) CHECK(wa.value[k] == Approx(wb.value[k]).margin(1e-5));
#endif
    // One pass of three fields: on each side every field's voxels and bits of its splat alone.
    const std::vector<SplatField> fields{SplatField::Vapor, SplatField::Density, SplatField::Liquid};
    const std::vector<SparseVoxels> cpuPass = cpu.splat(fields, 0.5f * s.h), gpuPass = gpu.splat(fields, 0.5f * s.h);
    REQUIRE(cpuPass.size() == 3);
    REQUIRE(gpuPass.size() == 3);
    for (int f = 0; f < 3; ++f) {
        const SparseVoxels one = gpu.splat(fields[f], 0.5f * s.h), cpuOne = cpu.splat(fields[f], 0.5f * s.h);
        INFO("field " << f << " of the pass: " << one.value.size() << " voxels alone on the GPU");
        CHECK(gpuPass[f].ijk == one.ijk);
        CHECK(gpuPass[f].value == one.value);
        CHECK(cpuPass[f].ijk == cpuOne.ijk);
        CHECK(cpuPass[f].value == cpuOne.value);
    }
}

TEST_CASE("CUDA: the PBF iterations replayed as a CUDA graph give the launches' bits", "[cuda][graphs]") {
    ParamSet p;
    p.set("particles.spacing", "0.04");
    SimSettings s = SimSettings::fromParams(p);
    const ParticleStore P = block(18, 0.9f * s.spacing, 0.3f);
    auto target = std::make_shared<SdfField>(sphereSdfField(Vec3f(0.3f, 0.3f, 0.3f), 0.35f, 0.45f, 46));
    CudaSimulation launched(s, P);
    s.cudaGraphs = true;
    CudaSimulation replayed(s, P);
    launched.setTarget(target);
    replayed.setTarget(target);
    const int steps = 12;
    for (int k = 0; k < steps; ++k) launched.step(), replayed.step();
    const ParticleStore &a = launched.particles(), &b = replayed.particles();
    REQUIRE(a.size() == b.size());
    CHECK(a.id == b.id);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
        differ +=
            std::memcmp(&a.x[i], &b.x[i], sizeof(Vec3f)) != 0 || std::memcmp(&a.v[i], &b.v[i], sizeof(Vec3f)) != 0;
    std::printf("graphs: %d steps, %ld captures, %ld rebuilds; %zu particles differ\n", steps, replayed.graphCaptures(),
                replayed.neighborRebuilds(), differ);
    CHECK(differ == 0);  // the same kernels in the same order: the same bits
    CHECK(replayed.graphCaptures() >= 1);
    // p and mass stay in place through a re-sort and n is fixed: captured once (again only if
    // the slots grew), replayed across the rebuilds.
    CHECK(replayed.graphCaptures() <= std::min(2L, replayed.neighborRebuilds()));
    CHECK(launched.graphCaptures() == 0);
}

TEST_CASE("CUDA: per-frame metrics agree with the CPU over 30 frames of a scene", "[cuda][sim]") {
    Scene sc = sceneOf({ShapeSpec::sphere(Vec3f(0, 0.3f, 0), 0.3f)},
                       ShapeSpec::box(Vec3f(-0.3f, 0.05f, -0.25f), Vec3f(0.3f, 0.55f, 0.25f)), 30, 0.03f);
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda);
    // Measured on an H200 (2026-12-25): the device 4.0e-3, 0.30, 0.013 from the CPU; the CPU
    // 7.6e-3, 0.32, 0.034 from itself with the start moved by rounding (the cloud is at rest:
    // its largest mean momentum is 8.6e-6, so the momentum's relative figures are noise).
    checkTracksCpu(sc, a, b, "30 frames");
}

TEST_CASE("CUDA: the arrival control (travel, fill guide, rest) tracks the CPU", "[cuda][sim][arrival]") {
    // A sphere beside a box target (control.approach = arrive, the default): the travel speed
    // and the fill guide are set by the shared frame loop from the downloaded particles; the
    // steering runs in the control pass of each backend.
    Scene sc = sceneOf({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.3f)},
                       ShapeSpec::box(Vec3f(0.36f, -0.25f, -0.25f), Vec3f(0.84f, 0.25f, 0.25f)), 40, 0.05f);
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda);
    REQUIRE(a.arrivals.size() == 1);
    REQUIRE(b.arrivals.size() == 1);
    CHECK(a.arrivals[0].speed == b.arrivals[0].speed);
    // The guide is built on the host from positions that agree to rounding (cell counts can
    // differ where a particle sits on a face). Measured on an H200 (2026-12-25): the device
    // 4.2e-4, 9.4e-5, 2.6e-3 from the CPU; the CPU 1.1e-3, 2.5e-4, 2.6e-3 from itself.
    checkTracksCpu(sc, a, b, "arrival");
}

namespace {

/// A sphere settling into a box for 20 frames with one parameter set (a pass that reads the
/// target per particle), on both backends, tracking as checkTracksCpu says.
void checkSettlingTracksCpu(const char* key, const char* value) {
    Scene sc = sceneOf({ShapeSpec::sphere(Vec3f(0, 0.3f, 0), 0.3f)},
                       ShapeSpec::box(Vec3f(-0.3f, 0.05f, -0.25f), Vec3f(0.3f, 0.55f, 0.25f)), 20, 0.04f);
    sc.params.set(key, value);
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda);
    checkTracksCpu(sc, a, b, (std::string(key) + " " + value).c_str());
}

}  // namespace

TEST_CASE("CUDA: partial cohesion toward the filled profile tracks the CPU", "[cuda][sim]") {
    // fluid.cohesion corrects under-density against the filled-target profile (the
    // "filled-rest" pass, one SDF sample a particle): the same pass bodies on both backends.
    // Measured on an H200 (2026-12-25): the device 1.3e-3 (density) and 4.5e-3 (IoU) from the
    // CPU; the CPU 1.8e-3 and 0.027 from itself.
    checkSettlingTracksCpu("fluid.cohesion", "0.1");
}

TEST_CASE("CUDA: over-density against the surface profile tracks the CPU", "[cuda][sim]") {
    // fluid.surface_rest: the "surface-rest" pass (one SDF sample a particle) and the lambda
    // pass reading its array; the same pass bodies on both backends, inside the CUDA graph.
    checkSettlingTracksCpu("fluid.surface_rest", "0.8");
}

TEST_CASE("CUDA: phase transitions conserve count, mass and water and track the CPU", "[cuda][phase]") {
    // Growth: a small box source, a larger sphere target, condensation on (the device round).
    Scene sc = sceneOf({ShapeSpec::box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f))},
                       ShapeSpec::sphere(Vec3f(0, 0.4f, 0), 0.5f), 20, 0.04f);
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda);
    REQUIRE(b.condensation);
    const Metrics& m0 = b.frames.front().metrics;
    REQUIRE(m0.air > 0);
    checkPhaseInvariants(b);
    std::size_t worstCount = 0;
    for (std::size_t k = 0; k < b.frames.size(); ++k) {
        const Metrics& m = b.frames[k].metrics;
        const std::size_t c = a.frames[k].metrics.count;
        worstCount = std::max(worstCount, c > m.count ? c - m.count : m.count - c);
    }
    std::printf("phase: %zu -> %zu (cpu %zu) particles over 20 frames; worst count difference %zu\n", m0.count,
                b.frames.back().metrics.count, a.frames.back().metrics.count, worstCount);
    // Sites are thresholds on densities that agree to rounding: a particle at the threshold
    // may flip, so the counts may differ by a few particles in ten thousand.
    CHECK(double(worstCount) <= 0.01 * double(a.frames.back().metrics.count));
}

TEST_CASE("CUDA: evaporation and the exchange on the device: invariants, same result twice, tracks the CPU",
          "[cuda][phase]") {
    // Shrink with both controls on (libcloud/phase/phase_step.h on the device): merges, air parcels
    // made from merged pairs and condensed again elsewhere, the budget's exchange.
    Scene sc = sceneOf({ShapeSpec::sphere(Vec3f(0, 0.4f, 0), 0.5f)},
                       ShapeSpec::box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f)), 20, 0.04f);
    sc.params.set("phase.condensation", "on");
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda), c = runOn(sc, Backend::Cuda);
    REQUIRE(b.evaporation);
    REQUIRE(b.condensation);
    const Metrics& m0 = b.frames.front().metrics;
    checkPhaseInvariants(b);
    std::size_t evaporated = 0, worstCount = 0;
    for (std::size_t k = 0; k < b.frames.size(); ++k) {
        const Metrics& m = b.frames[k].metrics;
        INFO("frame " << k);
        // No float atomics and a fixed order everywhere: two device runs agree exactly.
        CHECK(m.count == c.frames[k].metrics.count);
        CHECK(m.meanDensity == c.frames[k].metrics.meanDensity);
        CHECK(m.iou == c.frames[k].metrics.iou);
        evaporated += m.evaporated;
        const std::size_t cc = a.frames[k].metrics.count;
        worstCount = std::max(worstCount, cc > m.count ? cc - m.count : m.count - cc);
    }
    std::printf("shrink, both controls: %zu -> %zu (cpu %zu), %zu evaporated on the device; worst count diff %zu\n",
                m0.count, b.frames.back().metrics.count, a.frames.back().metrics.count, evaporated, worstCount);
    CHECK(evaporated > 0);
    CHECK(double(worstCount) <= 0.02 * double(a.frames.back().metrics.count));
    CHECK(std::abs(b.frames.back().metrics.iou - a.frames.back().metrics.iou) < 0.03);
}

TEST_CASE("CUDA: the Kessler microphysics conserves water and tracks the CPU", "[cuda][microphysics]") {
    // A warm, near-saturated bubble without a target (libcloud/phase/microphysics.h): it rises and
    // condenses on both backends with the same pass body.
    Scene sc = testutil::quietScene({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.3f)}, {}, 20, 0.04f);
    sc.params.set("microphysics.kessler", "true");
    sc.params.set("microphysics.theta_offset", "2");
    sc.params.set("microphysics.height_scale", "200");
    sc.params.set("particles.vapor", "9.6");
    sc.params.set("particles.jitter", "0.1");
    const RunSummary a = runOn(sc, Backend::Cpu), b = runOn(sc, Backend::Cuda);
    REQUIRE(a.frames.size() == b.frames.size());
    const Metrics& m0 = b.frames.front().metrics;
    REQUIRE(m0.hasTheta);
    double worstTheta = 0, worstLiquid = 0, worstHeight = 0, exchanged = 0;
    for (std::size_t k = 0; k < b.frames.size(); ++k) {
        const Metrics &x = a.frames[k].metrics, &y = b.frames[k].metrics;
        INFO("frame " << k);
        CHECK(y.hasTheta);
        CHECK(y.finite);
        CHECK(y.count == x.count);
        CHECK(y.totalWater == Approx(m0.totalWater).epsilon(1e-6));
        worstTheta = std::max(worstTheta, std::abs(x.meanTheta - y.meanTheta));
        worstLiquid = std::max(worstLiquid, relDiff(x.liquid, y.liquid, x.liquid));
        worstHeight = std::max(worstHeight, std::abs(x.meanHeight - y.meanHeight));
        exchanged = std::max(exchanged, std::abs(y.liquid - m0.liquid));
    }
    const Metrics &x = a.frames.back().metrics, &y = b.frames.back().metrics;
    std::printf(
        "kessler: %zu particles, 20 frames: mean height %.5f -> cpu %.5f gpu %.5f m; worst |d theta| %.3g K, "
        "liquid rel %.3g, height %.3g m\n",
        a.particles, m0.meanHeight, x.meanHeight, y.meanHeight, worstTheta, worstLiquid, worstHeight);
    CHECK(y.meanHeight > m0.meanHeight + 0.005);  // it rose on the device too
    // and liquid and vapor exchanged (as the CPU's Kessler run checks; here the start is
    // below saturation, so liquid evaporates: -1.4% by frame 20 on both backends)
    CHECK(exchanged > 0.01 * m0.liquid);
    // expf/powf within 2 ulps and FMA on the device: means over ~1,800 particles. Measured
    // on an H200 (2026-12-25): 7.0e-8 K, 1.3e-8 relative and 2.3e-8 m.
    CHECK(worstTheta < 1e-3);
    CHECK(worstLiquid < 1e-3);
    CHECK(worstHeight < 1e-4);
}

TEST_CASE("CUDA: a run that does not fit says how many particles would", "[cuda][memory]") {
    const CudaDeviceInfo dev = queryCudaDevices();
    const std::size_t fit = CudaSimulation::particlesThatFit(dev.freeMemory);
    REQUIRE(fit > 1000000);
    ParamSet p;
    const SimSettings s = SimSettings::fromParams(p);
    ParticleStore P;
    P.x.assign(fit + fit / 4, Vec3f(0, 0, 0));  // host only: the check comes before any device allocation
    try {
        CudaSimulation sim(s, std::move(P));
        FAIL("no ResourceError");
    } catch (const ResourceError& e) {
        const std::string msg = e.what();
        INFO(msg);
        CHECK(msg.find("particles fit") != std::string::npos);
        std::printf("out of memory message: %s\n", msg.c_str());
    }
}
