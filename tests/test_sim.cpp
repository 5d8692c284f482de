// The simulator: PBF relaxation, the control force's convergence (the paper's Fig 16),
// merging sources, target switches, determinism, and effects that cost nothing when off.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include <tbb/global_control.h>

#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/params.h"
#include "libcloud/geometry/shapes.h"
#include "libcloud/pbf/simulation.h"
#include "scene_util.h"
#include "sdf_util.h"
#include "testutil.h"
#include "vdb/grid_io.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

ShapeSpec box(Vec3f lo, Vec3f hi) { return ShapeSpec::box(lo, hi); }
ShapeSpec sphere(Vec3f c, float r) { return ShapeSpec::sphere(c, r); }

Scene makeScene(std::vector<ShapeSpec> sources, std::vector<TargetSpec> targets, int frames, float spacing) {
    return testutil::quietScene(std::move(sources), std::move(targets), frames, spacing);
}

TargetSpec at(int frame, ShapeSpec s) { return TargetSpec::at(frame, std::move(s)); }

}  // namespace

TEST_CASE("Lattice calibration: a full rest lattice sums to rho0 exactly", "[sim]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    SimSettings s = SimSettings::fromParams(p);
    CHECK(latticeDensity(s.spacing, s.h, s.mass) == Approx(1.0).epsilon(1e-5));
    // Uncalibrated, the lattice sum is off by a few percent (METHOD.md's warning).
    CHECK(std::abs(s.latticeRho / 1.0 - 1.0) > 0.005);
}

TEST_CASE("PBF relaxes a block compressed to 1.5 rho0 within a few steps", "[sim][pbf]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    SimSettings s = SimSettings::fromParams(p);
    const float d = s.spacing / std::cbrt(1.5f);  // 1.5x the particles per volume
    ParticleStore P;
    const int m = 14;
    for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
            for (int i = 0; i < m; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * d);
    Simulation sim(s, std::move(P));
    auto meanC = [&]() {
        sim.metrics(0.1f);
        double c = 0;
        for (float r : sim.densities()) c += std::max(0.f, r / s.fluid.restDensity - 1.f);
        return c / sim.densities().size();
    };
    const double c0 = meanC();
    REQUIRE(c0 > 0.3);
    for (int i = 0; i < 4; ++i) sim.step();
    const double c1 = meanC();
    INFO("mean C before " << c0 << ", after 4 steps " << c1);
    CHECK(c1 < 0.02);
    CHECK(sim.metrics(0.1f).finite);
}

TEST_CASE("A step after the metrics starts from their densities, unless the particles were changed", "[sim][pbf]") {
    // The metrics compute the lists and densities at x that the next step starts from, once
    // for both: the same bits as a step without metrics before it. Particles changed through
    // particles() in between have their densities computed again.
    ParamSet p;
    p.set("particles.spacing", "0.05");
    // Eq 15 unsaturated and without its dead zone: the drive follows every density.
    p.set("control.density_unit", "0.1");
    p.set("control.alpha", "10");
    p.set("control.dead_zone", "0");
    p.set("control.approach", "printed");
    const SimSettings s = SimSettings::fromParams(p);
    ParticleStore P;
    const float d = s.spacing / std::cbrt(1.3f);
    for (int k = 0; k < 10; ++k)
        for (int j = 0; j < 10; ++j)
            for (int i = 0; i < 10; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * d);
    // A target around the moved particles (444 + f: the lattice's middle): the control force
    // reads their densities at x.
    const auto target = std::make_shared<SdfField>(
        testutil::analyticField(Vec3f(-0.2f, -0.2f, -0.2f), Vec3f(0.6f, 0.6f, 0.6f), 0.02f,
                                [](const Vec3f& q) { return length(q - Vec3f(0.2f, 0.2f, 0.2f)) - 0.15f; }));
    auto run = [&](bool metrics, bool move) {
        Simulation sim(s, P);
        sim.setTarget(target);
        for (int f = 0; f < 3; ++f) {
            if (metrics) sim.metrics(0.1f);
            if (move) {  // by id: a rebuild re-sorts the particles
                ParticleStore& q = sim.particles();
                const auto at = std::find(q.id.begin(), q.id.end(), uint32_t(444 + f)) - q.id.begin();
                q.x[at] += Vec3f(0.3f * d, 0.f, 0.f);
            }
            sim.step();
        }
        // In id order (the two runs re-sort at different steps).
        std::vector<Vec3f> x(sim.particles().size());
        for (std::size_t i = 0; i < x.size(); ++i) x[sim.particles().id[i]] = sim.particles().x[i];
        return x;
    };
    auto same = [](const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
        return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Vec3f)) == 0;
    };
    CHECK(same(run(true, false), run(false, false)));
    CHECK(same(run(true, true), run(false, true)));
    CHECK(!same(run(false, true), run(false, false)));
}

TEST_CASE("fluid.cohesion pulls an under-dense block together: the unilateral constraint leaves it", "[sim][pbf]") {
    auto meanRho = [](const std::string& cohesion) {
        ParamSet p;
        p.set("particles.spacing", "0.05");
        p.set("fluid.cohesion", cohesion);
        SimSettings s = SimSettings::fromParams(p);
        const float d = s.spacing / std::cbrt(0.7f);  // 0.7x the particles per volume
        ParticleStore P;
        for (int k = 0; k < 12; ++k)
            for (int j = 0; j < 12; ++j)
                for (int i = 0; i < 12; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * d);
        Simulation sim(s, std::move(P));
        for (int i = 0; i < 10; ++i) sim.step();
        const Metrics m = sim.metrics(0.1f);
        CHECK(m.finite);
        return m.meanDensity;
    };
    const double off = meanRho("0"), on = meanRho("0.3");
    INFO("mean rho/rho0 after 10 steps: cohesion 0 " << off << ", cohesion 0.3 " << on);
    CHECK(on > off + 0.05);
}

TEST_CASE("Sphere to cube of equal volume: the paper's control reaches IoU 0.9 and settles, the potential does not",
          "[sim][control]") {
    const float R = 0.45f;
    const float a = std::cbrt(4.f / 3.f * kPi) * R / 2.f;  // half edge of the equal-volume cube
    const int frames = 240;
    auto run = [&](const std::string& controller) {
        Scene sc =
            makeScene({sphere(Vec3f(0, 0, 0), R)}, {at(0, box(Vec3f(-a, -a, -a), Vec3f(a, a, a)))}, frames, 0.04f);
        sc.params.set("control.controller", controller);
        sc.params.set("control.approach", "printed");  // Eqs 15-17 as the paper prints them
        sc.params.set("control.surface_offset", "0");
        sc.params.set("fluid.surface_rest", "1");  // the paper's PBF: rho0 everywhere
        // The control alone: the lattice counts of the two shapes differ by a few percent,
        // which phase.auto_tolerance would otherwise make up by condensation.
        sc.params.set("phase.condensation", "off");
        sc.params.set("phase.evaporation", "off");
        return runScene(sc, RunOptions());
    };
    // Mean momentum over the last 40 frames, over its peak (the paper's Fig 16).
    auto tailOverPeak = [&](const RunSummary& r) {
        double peak = 0, tail = 0;
        for (const auto& f : r.frames) peak = std::max(peak, f.metrics.meanMomentum);
        for (int f = frames - 39; f <= frames; ++f) tail += r.frames[f].metrics.meanMomentum / 40;
        return tail / peak;
    };
    RunSummary paper = run("paper");
    RunSummary pot = run("potential");
    const auto& first = paper.frames.front().metrics;
    const auto& last = paper.frames.back().metrics;
    const double tpPaper = tailOverPeak(paper), tpPot = tailOverPeak(pot);
    INFO("particles " << paper.particles << ", IoU " << first.iou << " -> paper " << last.iou << ", potential "
                      << pot.frames.back().metrics.iou << "; late momentum / peak: paper " << tpPaper << ", potential "
                      << tpPot);
    CHECK(first.iou < 0.75);
    CHECK(last.iou >= 0.9);
    CHECK(last.leakage < 0.01);
    CHECK(pot.frames.back().metrics.iou < last.iou - 0.2);
    // The paper's control settles (not yet to the issue's 2% of the peak: see docs/READINGS.md),
    // the geometric potential alone keeps the cloud moving.
    CHECK(tpPaper < 0.35);
    CHECK(tpPot > 2 * tpPaper);
    for (const auto& f : paper.frames) CHECK(f.metrics.finite);
}

TEST_CASE("Sphere to cube with XSPH 0.2 and alpha 0.24: IoU 0.9, then the momentum stays below 2% of its peak",
          "[sim][control][slow]") {
    // The issue's Fig 16 criterion on bench/scenes/sphere_to_cube_rest.json (600 frames,
    // 5,904 particles). With the defaults the cloud keeps ~29% of its peak momentum (the
    // standing compression of docs/READINGS.md); the XSPH filter removes that relative
    // motion, and a 1.5x drive keeps the fill above IoU 0.9 despite it. Measured on
    // 2026-12-15: IoU 0.9 at frame 127 (best 0.904), below 2% from frame 505 to 1200.
    Scene sc = loadScene(std::string(CLOUD_SOURCE_DIR) + "/bench/scenes/sphere_to_cube_rest.json");
    sc.params.set("control.approach", "printed");  // the paper's Eqs 15-17 (Fig 16)
    sc.params.set("output.vdb", "false");
    sc.params.set("output.metrics", "false");
    testutil::TempDir dir("rest");
    RunOptions o;
    o.outDir = dir / "out";
    const RunSummary r = runScene(sc, o);
    REQUIRE(r.frames.size() == 601);
    double peak = 0;
    for (const auto& f : r.frames) peak = std::max(peak, f.metrics.meanMomentum);
    std::size_t reached = r.frames.size(), settled = 0;
    double best = 0;
    for (std::size_t k = 0; k < r.frames.size(); ++k) {
        const Metrics& m = r.frames[k].metrics;
        REQUIRE(m.finite);
        best = std::max(best, m.iou);
        if (reached == r.frames.size() && m.iou >= 0.9) reached = k;
        if (m.meanMomentum >= 0.02 * peak) settled = k + 1;  // the last frame at or above 2%, + 1
    }
    INFO("IoU 0.9 at frame " << reached << " (best " << best << "), momentum below 2% of its peak from frame "
                             << settled << " on; final IoU " << r.frames.back().metrics.iou);
    CHECK(reached < 200);
    // Below 2% of the peak after the fill, and staying there for the last 50 frames at least.
    CHECK(settled > reached);
    CHECK(settled <= 550);
    CHECK(r.frames.back().metrics.iou > 0.88);
    CHECK(r.frames.back().metrics.leakage < 0.01);
}

TEST_CASE("Two sources merge into one target", "[sim][control]") {
    Scene sc = makeScene({sphere(Vec3f(-0.25f, 0, 0), 0.2f), sphere(Vec3f(0.25f, 0, 0), 0.2f)},
                         {at(0, sphere(Vec3f(0, 0, 0), 0.252f))}, 300, 0.04f);
    // Equal volumes: the count is conserved (the lattice counts differ by 3%, which
    // phase.auto_tolerance would make up by condensation).
    sc.params.set("phase.condensation", "off");
    RunSummary r = runScene(sc, RunOptions());
    const auto& first = r.frames.front().metrics;
    double best = 0;
    for (const auto& f : r.frames) {
        best = std::max(best, f.metrics.iou);
        CHECK(f.metrics.count == first.count);
    }
    INFO("IoU " << first.iou << " -> best " << best);
    CHECK(first.iou < 0.3);
    CHECK(best > 0.7);  // 0.93 with the arrival steering (the printed Eqs 15-17 cap travel near 6.5 cm/s)
}

TEST_CASE("A target switch continues without a jump in positions", "[sim][control]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    p.set("sdf.resolution", "40");
    SimSettings s = SimSettings::fromParams(p);
    ParticleStore P = sampleSources({sphere(Vec3f(0, 0, 0), 0.3f)}, s.spacing, 0.f, 1);
    TargetCache cache(sdfSettingsFromParams(p));
    auto a = cache.get(box(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f)));
    auto b = cache.get(sphere(Vec3f(0.2f, 0, 0), 0.32f));
    Simulation sim(s, std::move(P));
    sim.setTarget(a);
    auto positions = [&]() {
        std::unordered_map<uint32_t, Vec3f> m;
        for (std::size_t i = 0; i < sim.particles().size(); ++i) m[sim.particles().id[i]] = sim.particles().x[i];
        return m;
    };
    auto maxStep = [](const std::unordered_map<uint32_t, Vec3f>& u, const std::unordered_map<uint32_t, Vec3f>& v) {
        float worst = 0;
        for (const auto& kv : u) worst = std::max(worst, length(kv.second - v.at(kv.first)));
        return worst;
    };
    for (int f = 0; f < 20; ++f) sim.advanceFrame();
    auto p0 = positions();
    sim.advanceFrame();
    auto p1 = positions();
    sim.setTarget(b);  // the switch: only the target changes
    sim.advanceFrame();
    auto p2 = positions();
    const float before = maxStep(p0, p1), across = maxStep(p1, p2);
    // A frame's displacement is bounded by what the control acceleration can add in a frame:
    // under the arrival steering responseRate (u* - u), at most 2 responseRate times the
    // largest steered speed; under the printed control alpha + beta.
    const ControlParams& c = s.control;
    const float aMax = c.approach == Approach::Arrive ? 2.f * c.responseRate * std::max(c.approachSpeed, c.fillSpeed)
                                                      : c.alpha + c.beta;
    const float dtFrame = 1.f / s.fps, bound = before + aMax * dtFrame * dtFrame * 2;
    INFO("max displacement: frame before " << before << " m, across the switch " << across << " m");
    CHECK(across <= bound);
    CHECK(across < 0.5f * s.spacing);
    CHECK(sim.particles().size() == p0.size());
}

TEST_CASE("Same seed, same frames: every voxel bit for bit, whatever the thread count", "[sim][determinism]") {
    testutil::TempDir dir("det");
    auto runOnce = [&](const std::string& out, int threads, bool overlapWrite = true) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        Scene sc = makeScene({sphere(Vec3f(0, 0, 0), 0.3f)},
                             {at(0, box(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f)))}, 4, 0.05f);
        sc.params.set("particles.jitter", "0.2");
        sc.params.set("particles.seed", "7");
        sc.params.set("output.vdb", "true");
        sc.params.set("output.overlap_write", overlapWrite ? "true" : "false");
        RunOptions o;
        o.outDir = out;
        runScene(sc, o);
    };
    runOnce(dir / "a", 2);
    runOnce(dir / "b", 1);
    runOnce(dir / "c", 2, false);  // the frame files written in line instead of beside the next frame
    for (int f = 0; f <= 4; ++f)
        for (const char* other : {"b", "c"}) {
            INFO("frame " << f << ", run " << other);
            auto ga = readGrids(framePath(dir / "a", "cloud", f));
            auto gb = readGrids(framePath(dir / other, "cloud", f));
            REQUIRE(ga.size() == 1);
            REQUIRE(gb.size() == 1);
            auto a = openvdb::gridPtrCast<openvdb::FloatGrid>(ga[0]);
            auto b = openvdb::gridPtrCast<openvdb::FloatGrid>(gb[0]);
            REQUIRE(a);
            REQUIRE(b);
            CHECK(a->getName() == "density");
            CHECK(a->getGridClass() == openvdb::GRID_FOG_VOLUME);
            CHECK(a->transform() == b->transform());
            CHECK(a->activeVoxelCount() == b->activeVoxelCount());
            for (auto m = a->beginMeta(); m != a->endMeta(); ++m) {
                INFO("metadata " << m->first);
                REQUIRE((*b)[m->first]);
                CHECK((*b)[m->first]->str() == m->second->str());
            }
            std::size_t differ = 0;
            auto acc = b->getConstAccessor();
            for (auto it = a->cbeginValueOn(); it; ++it)
                differ += !acc.isValueOn(it.getCoord()) || acc.getValue(it.getCoord()) != *it;
            CHECK(differ == 0);
        }
}

TEST_CASE("Effects a scene does not use run no stage and allocate nothing", "[sim][effects]") {
    auto run = [](bool on) {
        ParamSet p;
        p.set("particles.spacing", "0.05");
        if (on) p.set("fluid.xsph", "0.01"), p.set("fluid.vorticity", "0.01"), p.set("fluid.scorr", "true");
        SimSettings s = SimSettings::fromParams(p);
        ParticleStore P = sampleSources({sphere(Vec3f(0, 0, 0), 0.25f)}, s.spacing, 0.1f, 1);
        Simulation sim(s, std::move(P));
        sim.step();
        return std::make_tuple(sim.stageTimes().ms, sim.hasXsphBuffers(), sim.hasVorticityBuffers(), sim.bytes());
    };
    auto [offStages, offX, offV, offBytes] = run(false);
    auto [onStages, onX, onV, onBytes] = run(true);
    CHECK_FALSE(offX);
    CHECK_FALSE(offV);
    CHECK(offStages.count("xsph") == 0);
    CHECK(offStages.count("vorticity") == 0);
    CHECK(offStages.count("control") == 0);  // no target: no control stage either
    CHECK(onX);
    CHECK(onV);
    CHECK(onStages.count("xsph") == 1);
    CHECK(onStages.count("vorticity") == 1);
    CHECK(onBytes > offBytes);
}

TEST_CASE("The colour-field normal is computed and held only where the control reads it", "[sim][effects]") {
    auto run = [](const char* key, const char* value) {
        ParamSet p;
        p.set("particles.spacing", "0.05");
        if (key) p.set(key, value);
        SimSettings s = SimSettings::fromParams(p);
        Simulation sim(s, sampleSources({sphere(Vec3f(0, 0, 0), 0.25f)}, s.spacing, 0.1f, 1));
        SdfSettings ss;
        ss.resolution = 32;
        sim.setTarget(buildTargetField(box(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f)), ss));
        sim.step();
        return std::make_tuple(sim.stageTimes().ms.count("color-normal"), sim.hasNormalBuffer(), sim.bytes(),
                               sim.particles().size());
    };
    // The arrival steering with Eq 16 off inside (the default) reads no normal.
    const auto [offStage, offBuffer, offBytes, n] = run(nullptr, nullptr);
    CHECK(offStage == 0);
    CHECK_FALSE(offBuffer);
    for (auto [key, value] : {std::pair{"control.inside_drive", "1"}, std::pair{"control.approach", "printed"}}) {
        INFO(key << " = " << value);
        const auto [onStage, onBuffer, onBytes, m] = run(key, value);
        CHECK(onStage == 1);
        CHECK(onBuffer);
        CHECK(onBytes >= offBytes + m * sizeof(Vec3f));
    }
}

TEST_CASE("The per-particle memory estimate is what a simulation holds", "[sim][effects]") {
    // The estimate (run_scene's particles.max_memory check) reads the same buffer tables as
    // bytes(): after a step the solver holds about n x bytesPerParticle(stride) at the stride
    // its lists have (vector growth and the cell table's power-of-two size put it above).
    ParamSet p;
    p.set("particles.spacing", "0.05");
    SimSettings s = SimSettings::fromParams(p);
    ParticleStore P = sampleSources({sphere(Vec3f(0, 0, 0), 0.4f)}, s.spacing, 0.1f, 1);
    const std::size_t n = P.size();
    Simulation sim(s, std::move(P));
    sim.step();
    const unsigned stride = sim.grid().neighbors().stride;  // 96 here: a jittered lattice's rows grow
    const double ratio = double(sim.bytes()) / (double(n) * double(Simulation::bytesPerParticle(stride)));
    INFO(n << " particles: " << sim.bytes() << " B held, " << Simulation::bytesPerParticle(stride)
           << " B a particle at " << stride << " slots");
    CHECK(ratio > 0.9);
    CHECK(ratio < 1.3);
    CHECK(Simulation::bytesPerParticle(96) - Simulation::bytesPerParticle(64) == 2 * 4 * 32);
    // The device's estimate: its state, scratch and grid tables, the cell table and the lists.
    // (The scratch, 52 B, holds no colour-field normal under the default control.)
    CHECK(CudaSimulation::bytesPerParticle(64) == 52 + 52 + 40 + 16 + 2 * 4 * 64);
    CHECK(CudaSimulation::phaseBytesPerParticle() == 56 + 27 + 74);
    CHECK(CudaSimulation::bytesPerAirParcel() == 2 * 24);
}

TEST_CASE("On a target filled at rest, the filled-profile drive vanishes where the printed one does not",
          "[sim][control]") {
    // A box filled on the source lattice is the state the control aims for. Eq 15 with rho0
    // everywhere still drives its whole surface layer (its density is low only because the
    // kernel reaches past the surface); with the filled profile it is at rest.
    // Half edge 0.28 m = 7 d: the outermost lattice layer lies d/2 inside, as on average.
    const ShapeSpec target = box(Vec3f(-0.28f, -0.28f, -0.28f), Vec3f(0.28f, 0.28f, 0.28f));
    SdfSettings ss;
    ss.resolution = 48;
    auto field = buildTargetField(target, ss);
    auto driven = [&](const std::string& profile, float deadZone) {
        ParamSet p;
        p.set("particles.spacing", "0.04");
        p.set("control.rest_profile", profile);
        p.set("control.dead_zone", std::to_string(deadZone));
        p.set("control.approach", "printed");  // Eq 15 itself (arrive keeps it off inside)
        SimSettings s = SimSettings::fromParams(p);
        Simulation sim(s, sampleSources({target}, s.spacing, 0.f, 1));
        sim.setTarget(field);
        sim.metrics(0.1f);
        const SdfFieldView v = field->view();
        std::size_t n = 0;
        const auto& P = sim.particles();
        for (std::size_t i = 0; i < P.size(); ++i) {
            const SdfSample q = v.sample(P.x[i]);
            const Vec3f f = controlForce(s.control, q.phi, q.grad, sim.densities()[i], Vec3f(0, 0, 0), Vec3f(0, 0, 0));
            n += length(f) > 0.01f * s.control.alpha;
            if (profile == "filled" && length(f) > 0.01f * s.control.alpha) {
                // Only edges and corners (two or three coordinates in the outer layer), where
                // the half-space profile over-estimates the density: they are pushed into
                // the edge, which fills it.
                int outer = 0;
                for (int a = 0; a < 3; ++a) outer += std::fabs(P.x[i][a]) > 0.25f;
                CHECK(outer >= 2);
            }
        }
        return double(n) / double(P.size());
    };
    const double printed = driven("constant", 0.1f), filled = driven("filled", 0.1f);
    INFO("fraction driven: constant rho0 " << printed << ", filled profile " << filled);
    CHECK(printed > 0.3);  // the surface layer: 1,016 of 2,744 particles
    CHECK(filled < 0.07);  // the edges: 152
}

TEST_CASE("Device cuda without a device is a typed error: device auto says it picked the CPU", "[sim][device]") {
    const CudaDeviceInfo dev = queryCudaDevices();
    if (dev.count > 0) {
        WARN("a CUDA device is present (" << dev.name << "): the no-device path is not checked here");
        return;
    }
    ParamSet p;
    ParticleStore P;
    P.x.assign(10, Vec3f(0, 0, 0));
    CHECK_THROWS_AS(CudaSimulation(SimSettings::fromParams(p), P), CudaError);
    testutil::TempDir dir("device");
    const std::string common =
        R"( --source '{"sphere": {"center": [0,0,0], "radius": 0.1}}' --target '{"sphere": {"center": [0,0,0], "radius": 0.1}}' --frames 1 --spacing 0.03 --set output.vdb=false)";
    auto r = testutil::runCli("simulate" + common + " --device cuda -o '" + (dir / "a") + "'");
    INFO(r.err);
    CHECK(r.exitCode != 0);
    CHECK(r.err.find("--device cuda: no CUDA device") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir / "a"));
    auto a = testutil::runCli("simulate" + common + " --device auto -o '" + (dir / "b") + "'");
    INFO(a.err);
    CHECK(a.exitCode == 0);
    CHECK(a.err.find("device auto -> cpu") != std::string::npos);
}

TEST_CASE("A missing CUDA driver or GPU is named as such", "[sim][device]") {
    CHECK(cudaUnavailableReason(kCudaErrorInsufficientDriver,
                                "CUDA driver version is insufficient for CUDA runtime version", 13000) ==
          "no NVIDIA driver for CUDA 13.0 is loaded: none is installed, or it is older");
    CHECK(cudaUnavailableReason(kCudaErrorNoDevice, "no CUDA-capable device is detected", 12080) ==
          "the NVIDIA driver sees no GPU");
    CHECK(cudaUnavailableReason(999, "unknown error", 13000) == "CUDA runtime: unknown error");
    CHECK(cudaUnavailableReason(999, nullptr, 13000) == "CUDA runtime: unknown error");
    // This machine's own reason, whatever it is, never reads as an old driver alone.
    const CudaDeviceInfo dev = queryCudaDevices();
    if (dev.count == 0) CHECK(dev.whyNone.find("insufficient") == std::string::npos);
}

TEST_CASE("Eq 17's damping: zero at rest, quadratic at low speed as printed, linear with damping_speed=linear",
          "[control]") {
    ControlParams c;
    c.approach = Approach::Printed;
    c.velocityUnit = 0.1f;
    const Vec3f g(1, 0, 0), n(0, 0, 0);
    // Far from any drive: phi = 0 gives zero drive, so only the damping acts.
    auto damp = [&](float speed) { return -controlForce(c, 0.f, g, 1.f, n, Vec3f(speed, 0, 0)).x; };
    CHECK(damp(0.f) == 0.f);
    // Printed: S(|u|^2/unit^2) ~ |u|^2/(2 unit^2) for small u, so halving u quarters the force.
    CHECK(damp(0.01f) / damp(0.005f) == Approx(4.0).epsilon(2e-3));
    c.linearDamping = true;
    CHECK(damp(0.01f) / damp(0.005f) == Approx(2.0).epsilon(2e-3));
    // Both saturate at beta.
    CHECK(damp(100.f) == Approx(c.beta).epsilon(1e-4));
    c.linearDamping = false;
    CHECK(damp(100.f) == Approx(c.beta).epsilon(1e-4));
}

TEST_CASE("The metrics' block sums equal a plain serial sum, whatever the thread count", "[sim][metrics]") {
    // libcloud/scene/metrics_step.h sums in blocks of 256, then the block sums in blocks of 256:
    // 2 levels at this count plus a partial last block, so a skipped or doubled element shows.
    const std::size_t n = 3 * 256 * 256 + 17, na = 1000;
    ParticleStore P;
    AirParcels air;
    std::vector<float> rho(n);
    uint32_t s = 99;
    auto rnd = [&] {
        s = s * 1664525u + 1013904223u;
        return float(s >> 8) / float(1u << 24);
    };
    for (std::size_t i = 0; i < n; ++i) {
        P.x.push_back(Vec3f(rnd(), rnd(), rnd()) * 2.f - Vec3f(1, 1, 1));
        P.v.push_back(Vec3f(rnd(), rnd(), rnd()) - Vec3f(0.5f, 0.5f, 0.5f));
        P.p.push_back(P.x.back());
        P.mass.push_back(1e-4f * (1 + rnd()));
        P.water.push_back(rnd());
        P.vapor.push_back(rnd());
        P.id.push_back(uint32_t(i));
        rho[i] = 0.5f + rnd();
    }
    for (std::size_t a = 0; a < na; ++a) {
        air.x.push_back(Vec3f(rnd(), rnd(), rnd()));
        air.mass.push_back(1e-4f);
        air.vapor.push_back(rnd());
        air.id.push_back(uint32_t(n + a));
    }
    auto target = std::make_shared<SdfField>(sphereSdfField(Vec3f(0, 0, 0), 0.6f, 1.f, 24));
    const float h = 0.1f, rho0 = 1.f, eta = 0.1f;
    double q = 0, below = 0, mom = 0, mass = 0, water = 0, inside = 0, leak = 0;
    for (std::size_t i = 0; i < n; ++i) {
        q += rho[i] / rho0;
        below += rho[i] / rho0 < 1.0 - eta;
        mom += P.mass[i] * double(length(P.v[i]));
        mass += P.mass[i];
        water += double(P.water[i] + P.vapor[i]) * P.mass[i] / rho0;
        const float phi = target->view().sample(P.x[i]).phi;
        inside += phi < 0.f;
        leak += phi > h;
    }
    for (std::size_t a = 0; a < na; ++a) mass += air.mass[a], water += double(air.vapor[a]) * air.mass[a] / rho0;
    Metrics first;
    for (int threads : {1, 2}) {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
        const Metrics m = metricsOf(P, rho.data(), air, PhaseStats(), target.get(), h, rho0, eta);
        INFO(threads << " threads");
        CHECK(m.count == n);
        CHECK(m.air == na);
        CHECK(m.meanDensity == Approx(q / n).epsilon(1e-12));
        CHECK(m.fracBelow == Approx(below / n).epsilon(1e-12));
        CHECK(m.meanMomentum == Approx(mom / n).epsilon(1e-9));
        CHECK(m.totalMass == Approx(mass).epsilon(1e-12));
        CHECK(m.totalWater == Approx(water).epsilon(1e-12));
        CHECK(m.leakage == Approx(leak / n).epsilon(1e-12));
        CHECK(inside > 0.1 * n);
        CHECK(m.finite);
        if (threads == 1)
            first = m;
        else {
            CHECK(m.meanDensity == first.meanDensity);  // the same bits
            CHECK(m.totalWater == first.totalWater);
            CHECK(m.profileDensity == first.profileDensity);
        }
    }
    P.v[n - 1].x = std::nanf("");  // the last particle of the partial block counts too
    CHECK_FALSE(metricsOf(P, rho.data(), air, PhaseStats(), target.get(), h, rho0, eta).finite);
}
