// The natural warm-cloud microphysics (Kessler scheme, Eqs 4-6; libcloud/phase/microphysics.h):
// the formulas against hand-computed values, the saturation adjustment, water conservation,
// buoyancy, nothing when off, determinism, scenes without targets, checkpoints (the CPU/CUDA
// comparison is in tests/cuda/test_cuda_sim.cpp).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include <tbb/global_control.h>

#include "libcloud/core/error.h"
#include "libcloud/phase/microphysics.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/simulation.h"
#include "scene_util.h"
#include "testutil.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

ParamSet kesslerParams(const std::string& thetaOffset) {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    p.set("microphysics.kessler", "true");
    p.set("microphysics.theta_offset", thetaOffset);
    return p;
}

double meanY(const ParticleStore& P) {
    double s = 0;
    for (const Vec3f& x : P.x) s += x.y;
    return s / double(P.size());
}

// q_s'' (T) from Eq 5: q_s [a^2/(T-36)^4 - 2a/(T-36)^3], a = 17.25 (273 - 36).
double qsSecond(double T, double p) {
    const double a = 17.25 * (273.0 - 36.0), d = T - 36.0;
    const double qs = 380.16 / p * std::exp(17.25 * (T - 273.0) / d);
    return qs * (a * a / (d * d * d * d) - 2 * a / (d * d * d));
}

}  // namespace

TEST_CASE("Eq 5 and the standard atmosphere against hand-computed values", "[microphysics]") {
    // q_s = 380.16/p exp(17.25 (T-273)/(T-36)), p in Pa, kg/kg (computed in double by hand).
    CHECK(saturationMixingRatio(273.f, 1e5f) == Approx(3.8016e-3).epsilon(1e-6));
    CHECK(saturationMixingRatio(293.15f, 1e5f) == Approx(0.014689216).epsilon(1e-5));  // ~14.7 g/kg at 20 C
    CHECK(saturationMixingRatio(263.15f, 7e4f) == Approx(0.0025704425).epsilon(1e-5));
    // f of Eq 4 is (L/c_p) (dq_s/dT)/q_s: against a central difference of Eq 5.
    const float T = 285.f, p = 9e4f, L = 2.5e6f;
    const double dqs = (double(saturationMixingRatio(T + 0.01f, p)) - saturationMixingRatio(T - 0.01f, p)) / 0.02;
    CHECK(saturationFactor(T, L) == Approx(L / atmos::kCp * dqs / saturationMixingRatio(T, p)).epsilon(2e-3));

    KesslerParams k;  // T0 = 288.15 K, p0 = 101325 Pa, Gamma = 6.5 K/km
    k.altitude = 0.f;
    const AmbientState s0 = ambientAt(k, 0.f);
    CHECK(s0.T == Approx(288.15f));
    CHECK(s0.p == Approx(101325.f));
    CHECK(s0.exner == Approx(1.f));
    CHECK(s0.theta == Approx(288.15f));
    const AmbientState s1 = ambientAt(k, 1000.f);  // the standard atmosphere at 1 km: 281.65 K, 89,875 Pa
    CHECK(s1.T == Approx(281.65f).epsilon(1e-6));
    CHECK(s1.p == Approx(89874.6f).epsilon(1e-4));
    CHECK(s1.exner == Approx(std::pow(89870.77 / 101325.0, 287.05 / 1004.6)).epsilon(1e-5));
    CHECK(s1.theta > s0.theta);  // a stable atmosphere: theta grows with height (Gamma < g/c_p)
    k.heightScale = 100.f;       // one scene metre for 100 m of atmosphere
    CHECK(ambientAt(k, 10.f).p == Approx(s1.p).epsilon(1e-6));
}

TEST_CASE("Eq 4: a supersaturated parcel condenses to saturation, warmed by L C / c_p", "[microphysics]") {
    KesslerParams k;
    k.on = true;
    const float y = 0.3f;
    const AmbientState a = ambientAt(k, y);
    const float toMix = mixingRatioPerUnit(k);
    for (const float super : {1.02f, 1.1f, 1.3f}) {
        const float theta = a.theta + 1.f;
        const float T0 = a.exner * theta;
        const float qs0 = saturationMixingRatio(T0, a.p);
        const float v = super * qs0 / toMix, w = 0.5f;
        const KesslerResult r = kesslerApply(k, toMix, y, theta, w, v, 1.f / 60.f);
        const double C = double(v - r.vapor) * toMix;  // condensed, kg/kg
        const double T1 = double(a.exner) * r.theta, dT = T1 - T0;
        const double qv1 = double(r.vapor) * toMix, qs1 = saturationMixingRatio(float(T1), a.p);
        INFO("supersaturation " << super << ": C " << C << " kg/kg, dT " << dT << " K, q_v " << qv1 << ", q_s(T1) "
                                << qs1);
        CHECK(C > 0);
        CHECK(r.water + r.vapor == Approx(w + v).epsilon(1e-6));  // water moved, not made
        // theta rises by L/(c_p Pi) C, i.e. T by L C / c_p.
        CHECK(r.theta - theta == Approx(k.latentHeat / (atmos::kCp * a.exner) * C).epsilon(1e-3));
        // The linearised adjustment lands below q_s(T1) by at most 1/2 q_s''(T1) dT^2 (q_s is
        // convex), plus float rounding.
        const double bound = 0.5 * qsSecond(T1, a.p) * dT * dT + 1e-6 * qs1;
        CHECK(qv1 <= qs1 + 1e-6 * qs1);
        CHECK(qs1 - qv1 <= bound);
        CHECK(bound < 0.1 * (double(super) - 1.0) * qs0);  // small next to the excess removed (5.6% at 30%)
    }
    // Subsaturated: Eq 6 evaporates at most the liquid there, never past saturation.
    const float theta = a.theta, qs = saturationMixingRatio(a.exner * theta, a.p);
    const float v = 0.5f * qs / toMix, w = 0.1f;
    const KesslerResult dry = kesslerApply(k, toMix, y, theta, w, v, 1e3f);  // a huge step: all of the liquid goes
    CHECK(dry.water == Approx(0.f).margin(1e-6));
    CHECK(dry.water + dry.vapor == Approx(w + v).epsilon(1e-6));
    CHECK(dry.theta < theta);  // evaporation cools
    const KesslerResult slow = kesslerApply(k, toMix, y, theta, w, v, 1.f / 60.f);
    CHECK(slow.water > 0.98f * w);  // K_e = 1/s: about 1/120 of the liquid in one step at 50% RH
    CHECK(slow.water < w);
}

TEST_CASE("Kessler run: total water is conserved on every frame while vapor and liquid exchange", "[microphysics]") {
    ParamSet p = kesslerParams("1.5");
    p.set("microphysics.height_scale", "200");  // rising a few cm is a few metres of atmosphere
    p.set("particles.water", "0.5");
    p.set("particles.vapor", "9.6");  // near saturation at 1 km (g/m^3)
    SimSettings s = SimSettings::fromParams(p);
    Simulation sim(s, sampleSources({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.25f)}, s.spacing, 0.1f, 1));
    const Metrics m0 = sim.metrics(0.1f);
    REQUIRE(m0.hasTheta);
    double most = 0;
    for (int f = 0; f < 50; ++f) {
        sim.advanceFrame();
        const Metrics m = sim.metrics(0.1f);
        INFO("frame " << f + 1);
        CHECK(m.totalWater == Approx(m0.totalWater).epsilon(1e-6));
        CHECK(m.liquid + m.vapor == Approx(m0.liquid + m0.vapor).epsilon(1e-6));
        CHECK(m.finite);
        most = std::max(most, std::abs(m.liquid - m0.liquid));
    }
    INFO("liquid " << m0.liquid << " kg, largest change " << most << " kg");
    CHECK(most > 0.01 * m0.liquid);  // the exchange did happen
}

TEST_CASE("Buoyancy: a warm bubble rises, a cold one sinks", "[microphysics]") {
    auto rise = [](const std::string& offset) {
        ParamSet p = kesslerParams(offset);
        p.set("microphysics.ambient_humidity", "0");
        p.set("particles.water", "0");  // dry: buoyancy from theta alone
        p.set("particles.vapor", "0");
        SimSettings s = SimSettings::fromParams(p);
        Simulation sim(s, sampleSources({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.2f)}, s.spacing, 0.f, 1));
        const double y0 = meanY(sim.particles());
        for (int f = 0; f < 30; ++f) sim.advanceFrame();
        return meanY(sim.particles()) - y0;
    };
    const double warm = rise("2"), cold = rise("-2"), neutral = rise("0");
    // B = g 2 K / theta_a = 0.067 m/s^2 at 1 km; after N = 60 steps of dt from rest, explicit
    // Euler gives 1/2 B t^2 (1 + 1/N) = 3.4 cm.
    KesslerParams k;
    const double B = atmos::kGravity * 2.0 / ambientAt(k, 0.f).theta, expected = 0.5 * B * (1.0 + 1.0 / 60);
    INFO("mean height change over 1 s: +2 K " << warm << " m, -2 K " << cold << " m, 0 K " << neutral
                                              << " m; expected +-" << expected << " m");
    CHECK(warm == Approx(expected).epsilon(0.02));
    CHECK(cold == Approx(-expected).epsilon(0.02));
    CHECK(std::abs(neutral) < 0.002);
}

TEST_CASE("Microphysics off leaves no theta buffer and no stage, on makes both", "[microphysics][effects]") {
    auto run = [](bool on) {
        ParamSet p;
        p.set("particles.spacing", "0.05");
        if (on) p.set("microphysics.kessler", "true");
        SimSettings s = SimSettings::fromParams(p);
        Simulation sim(s, sampleSources({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.25f)}, s.spacing, 0.1f, 1));
        sim.step();
        const Metrics m = sim.metrics(0.1f);
        return std::make_tuple(sim.stageTimes().ms, sim.hasThetaBuffer(), sim.particles().theta.capacity(), m.hasTheta,
                               sim.bytes());
    };
    auto [offStages, offTheta, offCap, offMetric, offBytes] = run(false);
    auto [onStages, onTheta, onCap, onMetric, onBytes] = run(true);
    CHECK_FALSE(offTheta);
    CHECK(offCap == 0);
    CHECK_FALSE(offMetric);
    CHECK(offStages.count("microphysics") == 0);
    CHECK(onTheta);
    CHECK(onCap > 0);
    CHECK(onMetric);
    CHECK(onStages.count("microphysics") == 1);
    CHECK(onBytes >= offBytes + onCap * sizeof(float));
}

TEST_CASE("Microphysics: the same bits whatever the thread count", "[microphysics][determinism]") {
    auto run = [](int threads) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        ParamSet p = kesslerParams("1");
        p.set("microphysics.height_scale", "200");
        p.set("particles.vapor", "9.6");
        SimSettings s = SimSettings::fromParams(p);
        Simulation sim(s, sampleSources({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.3f)}, s.spacing, 0.2f, 7));
        for (int f = 0; f < 8; ++f) sim.advanceFrame();
        return sim.particles();
    };
    const ParticleStore a = run(1), b = run(2);
    REQUIRE(a.size() == b.size());
    REQUIRE(a.theta.size() == a.size());
    CHECK(std::memcmp(a.x.data(), b.x.data(), a.size() * sizeof(Vec3f)) == 0);
    CHECK(std::memcmp(a.v.data(), b.v.data(), a.size() * sizeof(Vec3f)) == 0);
    CHECK(std::memcmp(a.theta.data(), b.theta.data(), a.size() * sizeof(float)) == 0);
    CHECK(std::memcmp(a.water.data(), b.water.data(), a.size() * sizeof(float)) == 0);
    CHECK(std::memcmp(a.vapor.data(), b.vapor.data(), a.size() * sizeof(float)) == 0);
    CHECK(a.id == b.id);
}

TEST_CASE("Microphysics with phase transitions: theta follows condensed and merged particles", "[microphysics]") {
    Scene sc = testutil::quietScene({ShapeSpec::box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f))},
                                    {TargetSpec::at(0, ShapeSpec::sphere(Vec3f(0, 0.4f, 0), 0.5f))}, 8, 0.04f);
    sc.params.set("microphysics.kessler", "true");
    sc.params.set("microphysics.theta_offset", "1");
    RunSummary r = runScene(sc, RunOptions());
    REQUIRE(r.condensation);
    const Metrics& m0 = r.frames.front().metrics;
    for (const auto& f : r.frames) {
        INFO("frame " << f.frame);
        CHECK(f.metrics.hasTheta);
        CHECK(f.metrics.count + f.metrics.air == m0.count + m0.air);
        CHECK(f.metrics.totalWater == Approx(m0.totalWater).epsilon(1e-6));
        CHECK(f.metrics.meanTheta > 250.0);
        CHECK(f.metrics.meanTheta < 350.0);
    }
    CHECK(r.frames.back().metrics.count > m0.count);  // it grew, and theta kept up (else it would throw or read past)
}

TEST_CASE("A scene without a target runs with microphysics on and is refused without it", "[microphysics][scene]") {
    testutil::TempDir dir("kessler");
    const std::string text = R"({"sources": [{"sphere": {"center": [0, 0, 0], "radius": 0.2}}],
        "particles": {"spacing": 0.05}, "frames": 3, "output": {"vdb": false},
        "microphysics": {"kessler": true, "theta_offset": 2}})";
    const std::string path = dir / "free.json";
    testutil::writeText(path, text);
    Scene sc = loadScene(path);
    CHECK(sc.targets.empty());
    RunOptions o;
    o.outDir = dir / "out";
    RunSummary r = runScene(sc, o);
    REQUIRE(r.frames.size() == 4);
    CHECK(r.frames.back().metrics.meanTheta > r.frames.front().metrics.meanTheta - 1.0);
    const std::string csv = testutil::slurp(dir / "out/metrics.csv");
    CHECK(csv.find(",mean_theta,mean_height,") != std::string::npos);
    CHECK(csv.find(",liquid,vapor,") != std::string::npos);
    // Without the microphysics a target is required.
    Scene off = sc;
    off.params.set("microphysics.kessler", "false");
    CHECK_THROWS_AS(off.validate(), ValueError);
    testutil::writeText(dir / "bad.json", R"({"sources": [{"sphere": {"center": [0, 0, 0], "radius": 0.2}}]})");
    CHECK_THROWS_WITH(loadScene(dir / "bad.json"), Catch::Contains("targets"));
}

TEST_CASE("The warm-bubble scene runs through the CLI", "[microphysics][cli]") {
    testutil::TempDir dir("bubble");
    auto r = testutil::runCli(std::string("simulate '") + CLOUD_DATA_DIR + "/warm_bubble.json' --frames 4 -o '" +
                              (dir / "out") + "' --set output.vdb=false --device auto");
    INFO(r.out << r.err);
    CHECK(r.exitCode == 0);
    CHECK(r.out.find("microphysics") != std::string::npos);  // the stage table lists it
    CHECK(std::filesystem::exists(dir / "out/metrics.csv"));
}

TEST_CASE("A stopped Kessler run resumes to the same bits (theta in the checkpoint)", "[microphysics][checkpoint]") {
    testutil::TempDir dir("kessler-ckpt");
    auto scene = [] {
        Scene sc = testutil::quietScene({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.2f)}, {}, 6, 0.05f);
        sc.params.set("microphysics.kessler", "true");
        sc.params.set("microphysics.theta_offset", "2");
        sc.params.set("microphysics.height_scale", "200");
        sc.params.set("particles.vapor", "9.6");
        return sc;
    };
    RunOptions whole;
    whole.outDir = dir / "whole";
    RunSummary ref = runScene(scene(), whole);
    RunOptions part;
    part.outDir = dir / "part";
    part.stopAfterFrame = 3;
    CHECK_THROWS_AS(runScene(scene(), part), Interrupted);
    RunOptions again;
    again.outDir = dir / "part";
    again.resume = true;
    RunSummary res = runScene(scene(), again);
    REQUIRE(res.frames.size() == ref.frames.size());
    for (std::size_t f = 0; f < ref.frames.size(); ++f) {
        INFO("frame " << f);
        CHECK(res.frames[f].metrics.meanTheta == ref.frames[f].metrics.meanTheta);
        CHECK(res.frames[f].metrics.meanHeight == ref.frames[f].metrics.meanHeight);
        CHECK(res.frames[f].metrics.liquid == ref.frames[f].metrics.liquid);
        CHECK(res.frames[f].metrics.meanMomentum == ref.frames[f].metrics.meanMomentum);
    }
    CHECK(ref.frames.back().metrics.meanHeight > ref.frames.front().metrics.meanHeight);  // the warm bubble rose
}
