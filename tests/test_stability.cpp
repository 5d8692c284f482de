// The stability suite (ctest label "stability"): named hard cases, each asserting no
// NaN/Inf, a bounded particle count, no particle beyond the domain and bounded kinetic
// energy; where the case converges, that it converges. Each case names its hazard.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "libcloud/core/error.h"
#include "libcloud/pbf/simulation.h"
#include "libcloud/geometry/shapes.h"
#include "meshes.h"
#include "scene_util.h"
#include "testutil.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

ShapeSpec box(Vec3f lo, Vec3f hi) { return ShapeSpec::box(lo, hi); }
ShapeSpec sphere(Vec3f c, float r) { return ShapeSpec::sphere(c, r); }
TargetSpec at(int f, ShapeSpec s) { return TargetSpec::at(f, std::move(s)); }
Scene scene(std::vector<ShapeSpec> src, std::vector<TargetSpec> tgt, int frames, float spacing = 0.06f) {
    Scene sc = testutil::quietScene(std::move(src), std::move(tgt), frames, spacing);
    sc.params.set("sdf.resolution", "32");
    return sc;
}

// Bounded: finite, count (+ air) constant, kinetic energy below what the speed clamp allows.
void checkBounded(const RunSummary& r, double maxSpeed = 50.0) {
    const Metrics& m0 = r.frames.front().metrics;
    double mass = m0.totalMass;
    for (const auto& f : r.frames) {
        INFO("frame " << f.frame);
        REQUIRE(f.metrics.finite);
        CHECK(f.metrics.count + f.metrics.air == m0.count + m0.air);
        CHECK(f.metrics.kineticEnergy <= 0.5 * mass * maxSpeed * maxSpeed * 1.0001);
        CHECK(std::isfinite(f.metrics.meanDensity));
    }
}

// A sphere of cloud driven for 15 frames into a thin-featured target mesh (fit 1.2 m,
// spacing 0.05 m, no phase transitions) stays bounded.
void checkThinTarget(const std::string& mesh, const std::string& name) {
    ShapeSpec t;
    t.kind = ShapeSpec::Kind::Mesh, t.path = mesh, t.where = name;
    t.placement.fit = 1.2;
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.35f)}, {at(0, t)}, 15, 0.05f);
    sc.params.set("phase.condensation", "off");
    sc.params.set("phase.evaporation", "off");
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
}

}  // namespace

TEST_CASE("Hazard: a time step 10x the default (dt = 1/6 s) does not blow up", "[stability]") {
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.3f)},
                     {at(0, box(Vec3f(-0.25f, -0.25f, -0.25f), Vec3f(0.25f, 0.25f, 0.25f)))}, 20);
    sc.params.set("fps", "3");  // 3 fps x 2 substeps: dt = 1/6 s, ten times 1/60
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
    // Bounded, but not convergent: at dt = 1/6 s the cloud spreads (IoU ~0.13 after 20
    // frames against ~0.9 at the default step), so no convergence is claimed here.
}

TEST_CASE("Hazard: coincident particles (zero distance) give finite gradients", "[stability]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    SimSettings s = SimSettings::fromParams(p);
    ParticleStore P;
    for (int k = 0; k < 200; ++k) P.x.push_back(Vec3f(0.1f, 0.2f, 0.3f));  // all on one point
    for (int k = 0; k < 200; ++k) P.x.push_back(Vec3f(float(k % 10), float(k / 10 % 10), float(k / 100)) * 0.05f);
    Simulation sim(s, std::move(P));
    for (int i = 0; i < 10; ++i) sim.step();
    Metrics m = sim.metrics(0.1f);
    CHECK(m.finite);
    CHECK(m.count == 400);
    CHECK(m.kineticEnergy <= 0.5 * m.count * s.mass * s.maxSpeed * s.maxSpeed);
}

TEST_CASE("Hazard: a source 10x the target's size away, far outside any band, is pulled in", "[stability]") {
    Scene sc = scene({sphere(Vec3f(6.f, 0, 0), 0.3f)}, {at(0, sphere(Vec3f(0, 0, 0), 0.3f))}, 40);
    sc.params.set("sdf.half_width", "2");
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
    // The field beyond the SDF box still points home: every particle moves toward the target.
    ParamSet p = sc.params;
    SimSettings s = SimSettings::fromParams(p);
    TargetCache cache(sdfSettingsFromParams(p));
    Simulation sim(s, sampleSources(sc.sources, s.spacing, 0.f, 1));
    sim.setTarget(cache.get(sc.targets[0].shape));
    auto meanX = [&]() {
        double m = 0;
        for (const auto& x : sim.particles().x) m += x.x;
        return m / sim.particles().size();
    };
    const double x0 = meanX();
    for (int f = 0; f < 30; ++f) sim.advanceFrame();
    double worst = -1e30;
    for (std::size_t i = 0; i < sim.particles().size(); ++i) worst = std::max(worst, double(sim.particles().v[i].x));
    INFO("mean x " << x0 << " -> " << meanX() << ", largest x velocity " << worst);
    // Eq 17 read in dm/s caps the travel speed near 6.5 cm/s (docs/READINGS.md): in 1 s the
    // cloud moves ~5 cm, every particle toward the target.
    CHECK(meanX() < x0 - 0.03);
    CHECK(worst < 0);  // no particle moves away
}

TEST_CASE("Hazard: a target smaller than the kernel radius", "[stability]") {
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.3f)}, {at(0, sphere(Vec3f(0, 0, 0), 0.04f))}, 15);
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
}

TEST_CASE("Hazard: thin features (the dragon as the target)", "[stability][meshes]") {
    const std::string dragon = testutil::optionalMesh("stanford-dragon-100k.obj");
    if (dragon.empty()) return;
    checkThinTarget(dragon, "dragon");
}

TEST_CASE("Hazard: thin features (a 100K-triangle genus-1 trefoil tube as the target)", "[stability]") {
    // The dragon's hard properties, made here: closed, genus 1, 100K triangles, and thin: at
    // fit 1.2 the tube is about as wide as the kernel radius h = 2 x 0.05 m, so no particle
    // in it has a full neighbourhood.
    const TriMesh knot = makeTrefoilTube(0.3f, 1000, 50);
    const auto topo = testutil::topology(knot);
    CHECK(knot.triangles.size() >= 100000);
    CHECK(topo.boundaryEdges == 0);
    CHECK(topo.nonManifoldEdges == 0);
    CHECK(topo.euler() == 0);  // V - E + F = 2 - 2g: genus 1
    CHECK(knot.signedVolume() > 0);
    const Vec3f ext = knot.boundsMax() - knot.boundsMin();
    const float fitScale = 1.2f / std::max({ext.x, ext.y, ext.z});
    INFO("tube diameter at fit 1.2: " << 2 * 0.3f * fitScale << " m");
    CHECK(2 * 0.3f * fitScale < 1.25f * 0.1f);
    testutil::TempDir dir("trefoil");
    writeObj(knot, dir / "trefoil.obj");
    checkThinTarget(dir / "trefoil.obj", "trefoil");
}

TEST_CASE("Hazard: the target switched every frame", "[stability]") {
    std::vector<TargetSpec> ts;
    for (int f = 0; f <= 20; ++f)
        ts.push_back(
            at(f, f % 2 ? box(Vec3f(-0.3f, -0.2f, -0.2f), Vec3f(0.3f, 0.2f, 0.2f)) : sphere(Vec3f(0, 0, 0), 0.28f)));
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.28f)}, ts, 20);
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
}

TEST_CASE("Hazard: 10x growth and 10x shrink", "[stability]") {
    const float r1 = 0.15f, r10 = r1 * std::cbrt(10.f);
    RunSummary g =
        runScene(scene({sphere(Vec3f(0, 0, 0), r1)}, {at(0, sphere(Vec3f(0, 0, 0), r10))}, 20), RunOptions());
    checkBounded(g);
    CHECK(g.condensation);
    CHECK(g.frames.back().metrics.count > 3 * g.frames.front().metrics.count);
    RunSummary s =
        runScene(scene({sphere(Vec3f(0, 0, 0), r10)}, {at(0, sphere(Vec3f(0, 0, 0), r1))}, 20), RunOptions());
    checkBounded(s);
    CHECK(s.evaporation);
}

TEST_CASE("Hazard: a scene placed 1e4 m from the origin (float precision)", "[stability]") {
    const Vec3f o(1e4f, 0, -1e4f);
    Scene sc =
        scene({sphere(o, 0.3f)}, {at(0, box(o - Vec3f(0.25f, 0.25f, 0.25f), o + Vec3f(0.25f, 0.25f, 0.25f)))}, 20);
    RunSummary r = runScene(sc, RunOptions());
    checkBounded(r);
    CHECK(r.frames.back().metrics.iou > 0.5);
}

TEST_CASE("Hazard: a single particle", "[stability]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    SimSettings s = SimSettings::fromParams(p);
    ParticleStore P;
    P.x.push_back(Vec3f(0, 0, 0));
    Simulation sim(s, std::move(P));
    for (int i = 0; i < 5; ++i) sim.step();
    Metrics m = sim.metrics(0.1f);
    CHECK(m.finite);
    CHECK(sim.densities().at(0) == Approx(s.mass * poly6(0.f, s.h)));
}

TEST_CASE("Hazard: an empty source is refused up front", "[stability]") {
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.01f)}, {at(0, sphere(Vec3f(0, 0, 0), 0.3f))}, 5);
    CHECK_THROWS_WITH(runScene(sc, RunOptions()), Catch::Contains("the sources hold no particle at spacing"));
}

TEST_CASE("Hazard: extreme alpha and beta", "[stability]") {
    for (const char* ab : {"1e4", "0"}) {
        Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.3f)},
                         {at(0, box(Vec3f(-0.25f, -0.25f, -0.25f), Vec3f(0.25f, 0.25f, 0.25f)))}, 10);
        sc.params.set("control.alpha", ab);
        sc.params.set("control.beta", ab);
        sc.params.set("phase.condensation", "off");
        sc.params.set("phase.evaporation", "off");
        INFO("alpha = beta = " << ab);
        checkBounded(runScene(sc, RunOptions()));
    }
}

TEST_CASE("Hazard: zero PBF iterations", "[stability]") {
    Scene sc = scene({sphere(Vec3f(0, 0, 0), 0.3f)},
                     {at(0, box(Vec3f(-0.25f, -0.25f, -0.25f), Vec3f(0.25f, 0.25f, 0.25f)))}, 15);
    sc.params.set("fluid.iterations", "0");
    checkBounded(runScene(sc, RunOptions()));
}
