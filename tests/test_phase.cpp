// Phase-transition control: conservation on every frame, growth that stops when the target
// is full, evaporation of an over-dense cloud, determinism, and nothing when not needed.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

#include <tbb/global_control.h>

#include "libcloud/core/params.h"
#include "libcloud/pbf/passes.h"
#include "libcloud/phase/phase.h"
#include "libcloud/phase/phase_step.h"
#include "libcloud/pbf/simulation.h"
#include "tests/phase_util.h"
#include "tests/sdf_util.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

ShapeSpec box(Vec3f lo, Vec3f hi) { return ShapeSpec::box(lo, hi); }
ShapeSpec sphere(Vec3f c, float r) { return ShapeSpec::sphere(c, r); }

/// Offsets in [-amp/2, amp/2) from a linear congruential sequence seeded with r (m).
struct Jitter {
    uint32_t r;
    float amp;
    float operator()() {
        r = r * 1664525u + 1013904223u;
        return amp * (float(r >> 8) / float(1u << 24) - 0.5f);
    }
};

Scene growthScene(int frames) {
    Scene sc;
    sc.sources = {box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f))};
    TargetSpec t;
    t.shape = sphere(Vec3f(0, 0.4f, 0), 0.5f);
    sc.targets = {t};
    sc.params.set("frames", std::to_string(frames));
    sc.params.set("particles.spacing", "0.04");
    sc.params.set("sdf.resolution", "48");
    sc.params.set("output.vdb", "false");
    sc.params.set("output.metrics", "false");
    return sc;
}

/// 12^3 particles on a lattice 1.4 times denser than the spacing's (positions only).
ParticleStore overDenseLattice(const SimSettings& s) {
    const float d = s.spacing / std::cbrt(1.4f);
    ParticleStore P;
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * d);
    return P;
}

/// overDenseLattice as a round reads it: p = x, at rest, every particle water, ids in order.
ParticleStore readyLattice(const SimSettings& s) {
    ParticleStore P = overDenseLattice(s);
    const std::size_t n = P.size();
    P.p = P.x;
    P.v.assign(n, Vec3f(0, 0, 0));
    P.mass.assign(n, s.mass), P.water.assign(n, s.mass), P.vapor.assign(n, 0.f);
    for (uint32_t i = 0; i < n; ++i) P.id.push_back(i);
    return P;
}

/// Evaporation alone, at the settings' kernel, spacing and units.
PhaseSettings evaporationOnly(const SimSettings& s) {
    PhaseSettings ph;
    ph.evaporate = true;
    ph.h = s.h, ph.spacing = s.spacing, ph.restDensity = s.fluid.restDensity;
    ph.densityUnit = s.control.densityUnit;
    return ph;
}

void checkConserved(const RunSummary& r) {
    const Metrics& m0 = r.frames.front().metrics;
    for (const auto& f : r.frames) {
        INFO("frame " << f.frame);
        CHECK(f.metrics.count + f.metrics.air == m0.count + m0.air);
        CHECK(f.metrics.totalMass == Approx(m0.totalMass).epsilon(1e-6));
        CHECK(f.metrics.totalWater == Approx(m0.totalWater).epsilon(1e-6));
        CHECK(f.metrics.finite);
    }
}

}  // namespace

TEST_CASE("Growth: condensation fills the target and stops near its particle count", "[phase]") {
    RunSummary r = runScene(growthScene(60), RunOptions());
    REQUIRE(r.condensation);
    CHECK_FALSE(r.evaporation);
    const double target = double(r.targetParticles.at(0));
    const auto& first = r.frames.front().metrics;
    REQUIRE(first.air > 0);
    REQUIRE(first.count < 0.5 * target);  // the source holds less than half of it
    checkConserved(r);
    std::size_t most = 0;
    for (const auto& f : r.frames) most = std::max(most, f.metrics.count);
    INFO("source " << first.count << ", target " << target << ", most " << most << ", final "
                   << r.frames.back().metrics.count << ", IoU " << r.frames.back().metrics.iou);
    CHECK(double(most) >= 0.99 * target);  // issue #17: the count within 1% of the fill
    CHECK(double(most) <= 1.10 * target);
    CHECK(r.frames.back().metrics.iou > 0.8);
    CHECK(r.frames.back().msStage.count("phase") == 1);
}

TEST_CASE("A growth of 4.6x in place reaches its count: air parcels condense beside their lattice points", "[phase]") {
    // A disordered cloud at rest comes within phase.min_distance (0.6 d) of nearly every
    // lattice point, where the air parcels lie: condensing there alone, this growth stops at
    // 98% of its fill (4,150 of 4,224).
    Scene sc;
    sc.sources = {sphere(Vec3f(0, 0, 0), 0.3f)};
    TargetSpec t;
    t.shape = sphere(Vec3f(0, 0, 0), 0.5f);
    sc.targets = {t};
    sc.params.set("frames", "60");
    sc.params.set("particles.spacing", "0.05");
    sc.params.set("output.vdb", "false");
    sc.params.set("output.metrics", "false");
    const RunSummary cell = runScene(sc, RunOptions());
    sc.params.set("phase.air_spots", "point");
    const RunSummary point = runScene(sc, RunOptions());
    const double fill = double(cell.targetParticles.at(0));
    const Metrics &mc = cell.frames.back().metrics, &mp = point.frames.back().metrics;
    INFO("fill " << fill << ": cell spots " << mc.count << " (IoU " << mc.iou << ", mean " << mc.meanDensity
                 << "), lattice points only " << mp.count << " (IoU " << mp.iou << ")");
    REQUIRE(cell.frames.front().metrics.count < 0.25 * fill);
    checkConserved(cell);
    CHECK(double(mc.count) >= 0.99 * fill);
    CHECK(double(mc.count) <= fill);
    CHECK(double(mp.count) < 0.99 * fill);
    CHECK(mc.meanDensity < 1.0);
    CHECK(mc.iou > 0.9);
}

TEST_CASE("Evaporation merges an over-dense cloud toward rest density, conserving everything", "[phase]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    p.set("fluid.iterations", "0");  // leave the over-density to the phase control alone
    SimSettings s = SimSettings::fromParams(p);
    Simulation sim(s, overDenseLattice(s));
    PhaseSettings ph;
    ph.evaporate = true;
    ph.h = s.h, ph.spacing = s.spacing, ph.restDensity = s.fluid.restDensity;
    ph.densityUnit = s.control.densityUnit;
    sim.enablePhaseTransitions(ph, AirParcels());
    Metrics m0 = sim.metrics(0.1f);
    double above0 = m0.fracAbove;
    for (int f = 0; f < 10; ++f) {
        sim.advanceFrame();
        Metrics m = sim.metrics(0.1f);
        INFO("frame " << f);
        CHECK(m.count + m.air == m0.count + m0.air);
        CHECK(m.totalMass == Approx(m0.totalMass).epsilon(1e-6));
        CHECK(m.totalWater == Approx(m0.totalWater).epsilon(1e-6));
    }
    Metrics m = sim.metrics(0.1f);
    INFO("count " << m0.count << " -> " << m.count << ", over-dense fraction " << above0 << " -> " << m.fracAbove);
    CHECK(m.count < m0.count);
    CHECK(m.air == m0.count - m.count);
    CHECK(m.fracAbove < 0.5 * above0);
}

TEST_CASE("A phase round reuses its workspace: rounds of the same size allocate nothing", "[phase][effects]") {
    // The over-dense lattice of the test above, one evaporation round on a fresh copy of it
    // each time: every round compacts, appends air and commits, with the same sizes.
    ParamSet p;
    p.set("particles.spacing", "0.05");
    const SimSettings s = SimSettings::fromParams(p);
    const ParticleStore P0 = readyLattice(s);
    const std::size_t n = P0.size();
    NeighborGrid g;
    const std::vector<float> rho = testutil::exactDensities(g, P0, s.h);
    const PhaseSettings ph = evaporationOnly(s);
    PhaseWorkspace ws;
    std::vector<std::size_t> growths, counts;
    ParticleStore P;  // the simulation's state: kept, as Simulation keeps its own
    AirParcels air;
    for (int round = 0; round < 5; ++round) {
        P = P0;
        air.x.clear(), air.mass.clear(), air.vapor.clear(), air.id.clear();
        uint32_t nextId = uint32_t(n);
        const PhaseStats st =
            applyPhaseTransitions(ws, ph, P, air, rho.data(), g.neighbors(), SdfFieldView(), s.dt(), 0, nextId);
        INFO("round " << round);
        REQUIRE(st.evaporated > 0);
        CHECK(air.size() == st.evaporated);
        growths.push_back(ws.growths());
        counts.push_back(P.size());
    }
    INFO("growths per round: " << growths[0] << " " << growths[1] << " " << growths[2] << " " << growths[4]);
    CHECK(counts[4] == counts[0]);    // the same round each time
    CHECK(growths[0] > 10);           // the first round sizes the scratch and one spare store
    CHECK(growths[4] == growths[1]);  // from the second round (the other spare store) on: none
}

TEST_CASE("Phase transitions are identical whatever the thread count", "[phase][determinism]") {
    auto run = [](int threads) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        Scene sc = growthScene(12);
        sc.params.set("particles.jitter", "0.1");
        RunSummary r = runScene(sc, RunOptions());
        return r.frames.back().metrics;
    };
    Metrics a = run(1), b = run(2);
    CHECK(a.count == b.count);
    CHECK(a.air == b.air);
    CHECK(a.meanDensity == b.meanDensity);  // bit for bit
    CHECK(a.meanMomentum == b.meanMomentum);
    CHECK(a.iou == b.iou);
}

TEST_CASE("A condensation round computing every air spot's density first gives the lazy round's bits",
          "[phase][determinism]") {
    // The device computes each air spot's cloud density before the cells run (a cell is one
    // thread there); the host when a site first tries the spot. A jittered ball at rest inside
    // a larger ball target, air parcels on the target's lattice points: both orders on the
    // host, compared bit for bit, cell spots included.
    ParamSet p;
    p.set("particles.spacing", "0.05");
    const SimSettings s = SimSettings::fromParams(p);
    const float d = s.spacing;
    const SdfField target = testutil::analyticField(Vec3f(-0.5f, -0.5f, -0.5f), Vec3f(0.5f, 0.5f, 0.5f), 0.025f,
                                                    [](const Vec3f& q) { return length(q) - 0.35f; });
    ParticleStore P0;
    AirParcels air0;
    Jitter jitter{7, 0.2f * d};
    for (int k = -7; k <= 7; ++k)
        for (int j = -7; j <= 7; ++j)
            for (int i = -7; i <= 7; ++i) {
                const Vec3f q = Vec3f(float(i), float(j), float(k)) * d;
                if (length(q) < 0.27f) {
                    P0.x.push_back(q + Vec3f(jitter(), jitter(), jitter()));
                } else if (length(q) < 0.35f) {
                    air0.x.push_back(q), air0.mass.push_back(s.mass), air0.vapor.push_back(0.8f * s.mass);
                    air0.id.push_back(uint32_t(air0.id.size()));
                }
            }
    prepareParticles(s, P0);
    P0.p = P0.x;
    for (uint32_t i = 0; i < P0.size(); ++i) P0.id.push_back(i);
    NeighborGrid g;
    const std::vector<float> rho = testutil::exactDensities(g, P0, s.h);
    PhaseSettings ph = phaseSettingsFromParams(p, s);
    ph.condense = true;
    auto round = [&](bool eager, ParticleStore& P, AirParcels& air) {
        P = P0, air = air0;
        PhaseWorkspace ws;
        ws.setEagerAirMemo(eager);
        uint32_t nextId = uint32_t(P0.size());
        return applyPhaseTransitions(ws, ph, P, air, rho.data(), g.neighbors(), target.view(), s.dt(), 0, nextId);
    };
    ParticleStore lazyP, eagerP;
    AirParcels lazyAir, eagerAir;
    const PhaseStats a = round(false, lazyP, lazyAir), b = round(true, eagerP, eagerAir);
    INFO(P0.size() << " particles, " << air0.size() << " parcels: condensed " << a.condensed << " and " << b.condensed);
    REQUIRE(a.condensed > 100);
    CHECK(b.condensed == a.condensed);
    REQUIRE(eagerP.size() == lazyP.size());
    REQUIRE(eagerAir.size() == lazyAir.size());
    CHECK(std::memcmp(eagerP.x.data(), lazyP.x.data(), lazyP.size() * sizeof(Vec3f)) == 0);
    CHECK(std::memcmp(eagerP.v.data(), lazyP.v.data(), lazyP.size() * sizeof(Vec3f)) == 0);
    CHECK(eagerP.mass == lazyP.mass);
    CHECK(eagerP.water == lazyP.water);
    CHECK(eagerP.id == lazyP.id);
    CHECK(eagerAir.id == lazyAir.id);
}

TEST_CASE("A trial's cloud density: the answer and the sum of a plain pass over the cells within h", "[phase]") {
    // cloudDensityWithin reads the cells within the minimum distance first and may stop on
    // their terms alone; a plain pass sums the cells within h in the grid's order and stops at
    // the first overlap or once past the bound. Both must agree on every trial, and a trial
    // within the bound must carry the plain pass's sum bit for bit. Spots on and off a
    // jittered lattice, bounds that each answer takes a share of.
    using namespace phase_detail;
    ParamSet p;
    p.set("particles.spacing", "0.05");
    const SimSettings s = SimSettings::fromParams(p);
    const float d = s.spacing, h = s.h, md = 0.6f * d, md2 = md * md;
    std::vector<Vec3f> x;
    std::vector<float> mass;
    Jitter jitter{5, 0.4f * d};
    for (int k = -6; k <= 6; ++k)
        for (int j = -6; j <= 6; ++j)
            for (int i = -6; i <= 6; ++i)
                if ((i * 7 + j * 3 + k) % 5 != 0) {  // holes, so that some spots are free
                    x.push_back(Vec3f(float(i), float(j), float(k)) * d + Vec3f(jitter(), jitter(), jitter()));
                    mass.push_back(s.mass * (1.f + 0.1f * float(x.size() % 3)));
                }
    NeighborGrid g;
    g.build(x.data(), x.size(), h);
    SortedPoints c;
    c.grid = g.grid();
    std::vector<Vec3f> sp(x.size());
    std::vector<float> sm(x.size());
    for (std::size_t k = 0; k < x.size(); ++k) sp[k] = x[c.grid.order[k]], sm[k] = mass[c.grid.order[k]];
    c.p = sp.data(), c.mass = sm.data();
    int within = 0, overlap = 0, past = 0;
    for (int t = 0; t < 6000; ++t) {
        const Vec3f qa = Vec3f(float(t % 9 - 4), float(t / 9 % 9 - 4), float(t / 81 % 9 - 4)) * d +
                         Vec3f(jitter(), jitter(), jitter()) * float(t % 3);
        const float bound = s.fluid.restDensity * (0.3f + 0.3f * float(t % 9));
        // The plain pass.
        float want = s.mass * poly6(0.f, h);
        bool ok = !(want > bound), hit = false;
        c.grid.forCellsWithin(qa, h, [&](int, uint32_t b) {
            for (uint32_t k = c.grid.cellStart[b]; ok && k < c.grid.cellStart[b + 1]; ++k) {
                const float d2 = length2(sp[k] - qa);
                want += sm[k] * poly6(d2, h);
                hit |= d2 < md2;
                ok = d2 >= md2 && !(want > bound);
            }
        });
        float got = 0.f;
        const bool answer = cloudDensityWithin(c, qa, s.mass, h, md2, bound, got);
        REQUIRE(answer == ok);
        if (ok) {
            REQUIRE(std::memcmp(&got, &want, sizeof(float)) == 0);
            ++within;
        } else {
            (hit ? overlap : past) += 1;
        }
    }
    INFO(within << " within, " << overlap << " overlapping, " << past << " past the bound");
    CHECK(within > 300);
    CHECK(overlap > 300);
    CHECK(past > 300);
}

TEST_CASE("Equal volumes: no air parcels, no phase stage", "[phase][effects]") {
    Scene sc = growthScene(3);
    sc.targets[0].shape = box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f));  // same as the source
    RunSummary r = runScene(sc, RunOptions());
    CHECK_FALSE(r.condensation);
    CHECK_FALSE(r.evaporation);
    CHECK(r.times.ms.count("phase") == 0);
    for (const auto& f : r.frames) CHECK(f.metrics.air == 0);
}

TEST_CASE("Shrink with the budget: evaporation stops at the target's count, never below it", "[phase]") {
    Scene sc = growthScene(30);
    std::swap(sc.sources[0], sc.targets[0].shape);  // the sphere shrinks into the box
    sc.params.set("particles.spacing", "0.05");
    sc.params.set("phase.budget", "target");
    RunSummary r = runScene(sc, RunOptions());
    REQUIRE(r.evaporation);
    checkConserved(r);
    const std::size_t fill = r.targetParticles.at(0);
    std::size_t least = r.frames.front().metrics.count;
    for (const auto& f : r.frames) least = std::min(least, f.metrics.count);
    INFO("source " << r.frames.front().metrics.count << ", target " << fill << ", least " << least);
    REQUIRE(r.frames.front().metrics.count > 2 * fill);
    CHECK(least >= fill);
    CHECK(least < r.frames.front().metrics.count / 2);  // it did shrink
}

TEST_CASE("Relocation: with both phase controls on, the budget's exchange moves cloud into the target", "[phase]") {
    // A sphere of 2.9x the target's count, its centre 0.45 m beside the box: evaporation alone
    // can only remove the surplus (the budget stops it at the target's count), so most of the
    // cloud stays outside; with condensation on too, cloud evaporated outside reappears where
    // the target is thin, as many as there are sites on both sides.
    auto run = [](const std::string& condense) {
        Scene sc = growthScene(30);
        sc.sources = {sphere(Vec3f(0.45f, 0.4f, 0), 0.5f)};
        sc.targets[0].shape = box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f));
        sc.params.set("particles.spacing", "0.05");
        sc.params.set("phase.condensation", condense);
        // The printed control barely moves the cloud in 30 frames (the arrival steering
        // would carry it in): what brings cloud into the target here is the exchange.
        sc.params.set("control.approach", "printed");
        sc.params.set("control.surface_offset", "0");
        return runScene(sc, RunOptions());
    };
    RunSummary evap = run("auto"), both = run("on");
    REQUIRE(evap.evaporation);
    REQUIRE(!evap.condensation);
    REQUIRE(both.condensation);
    checkConserved(both);
    const std::size_t fill = both.targetParticles.at(0);
    const Metrics &e = evap.frames.back().metrics, &b = both.frames.back().metrics;
    INFO("target " << fill << "; evaporation only: count " << e.count << ", IoU " << e.iou << ", leakage " << e.leakage
                   << "; both: count " << b.count << ", IoU " << b.iou << ", leakage " << b.leakage);
    CHECK(e.count == fill);
    CHECK(b.iou > e.iou + 0.3);
    CHECK(b.leakage < e.leakage / 3);
    CHECK(b.count >= fill * 95 / 100);
    CHECK(b.count <= fill * 125 / 100);
}

TEST_CASE("Growth with control.surface_offset 0.5: the filled cloud within 5% of rest density and IoU >= 0.95",
          "[phase][offset]") {
    // The criteria (count, mean rho/rho0, IoU) on the small growth scene. With the
    // surface as printed (offset 0) the cloud spreads past the surface and thins: mean ~0.87.
    Scene sc = growthScene(150);
    sc.params.set("control.surface_offset", "0.5");
    sc.params.set("control.approach", "printed");  // the Table 1 reading, with Eqs 15-17
    RunSummary r = runScene(sc, RunOptions());
    checkConserved(r);
    const double target = double(r.targetParticles.at(0));
    const Metrics& m = r.frames.back().metrics;
    INFO("count " << m.count << " of " << target << ", mean " << m.meanDensity << ", IoU " << m.iou);
    CHECK(std::abs(double(m.count) - target) <= 0.02 * target);
    CHECK(m.meanDensity >= 0.94);
    CHECK(m.iou >= 0.95);
    sc.params.set("control.surface_offset", "0");
    const Metrics m0 = runScene(sc, RunOptions()).frames.back().metrics;
    INFO("offset 0: mean " << m0.meanDensity << ", IoU " << m0.iou);
    CHECK(m0.meanDensity < m.meanDensity - 0.05);
}

TEST_CASE("Shrink with control.surface_offset 0.5: evaporation still reaches the target's count", "[phase][offset]") {
    // The control drives the centres d/2 inside the surface; evaporation counts that layer as
    // surplus (PhaseSettings::surplusOffset). Counted as inside, the cloud packs a skin onto the
    // box's walls that no site sees and the count stalls ~37% above the target's.
    Scene sc = growthScene(80);
    std::swap(sc.sources[0], sc.targets[0].shape);  // the sphere shrinks into the box
    sc.params.set("control.surface_offset", "0.5");
    RunSummary r = runScene(sc, RunOptions());
    REQUIRE(r.evaporation);
    checkConserved(r);
    const double fill = double(r.targetParticles.at(0));
    const Metrics& m = r.frames.back().metrics;
    INFO("source " << r.frames.front().metrics.count << ", target " << fill << ", final " << m.count << ", IoU "
                   << m.iou << ", mean " << m.meanDensity);
    CHECK(std::abs(double(m.count) - fill) <= 0.02 * fill);
    CHECK(m.leakage < 0.05);  // still settling at frame 80 (2%)
}

TEST_CASE("After an evaporation round the patched neighbour lists equal a build at their references",
          "[phase][neighbors]") {
    // The over-dense lattice: the round removes particles and moves the merged ones, which
    // NeighborGrid::patchNeighbors places anew; the rest keep their references and rows.
    ParamSet p;
    p.set("particles.spacing", "0.05");
    const SimSettings s = SimSettings::fromParams(p);
    ParticleStore P = readyLattice(s);
    const std::size_t n0 = P.size();
    const float skin = s.skin * s.h, r = s.h + skin;
    const std::vector<Vec3f> ref0 = P.p;
    NeighborGrid g;
    g.build(ref0.data(), n0, r);
    g.buildNeighbors(ref0.data(), n0, r);
    g.filterNeighbors(ref0.data(), n0, s.h);
    std::vector<float> rho(n0);
    densityPass(TbbExec{}, n0, P.p.data(), P.mass.data(), g.neighbors(), s.h, rho.data());
    PhaseSettings ph = evaporationOnly(s);
    ph.budget = true;
    ph.fillCount = n0 - 300;  // 300 merges: the cell table keeps its size
    PhaseWorkspace ws;
    AirParcels air;
    uint32_t nextId = uint32_t(n0);
    const std::vector<uint32_t> id0 = P.id;
    const PhaseStats st =
        applyPhaseTransitions(ws, ph, P, air, rho.data(), g.neighbors(), SdfFieldView(), s.dt(), 0, nextId);
    const std::size_t n = P.size();
    REQUIRE(st.evaporated == 300);
    REQUIRE(CellKey::tableSize(n) == CellKey::tableSize(n0));
    // Step 4's layout: a kept particle below the new count keeps its slot; those beyond it
    // fill the removed slots in order; every slot holds one particle.
    const uint32_t* newOf = ws.newOf();
    std::vector<int> held(n, 0);
    uint32_t lastMoved = 0;
    std::size_t moved = 0;
    for (std::size_t i = 0; i < n0; ++i) {
        if (newOf[i] == kNoSlot) continue;
        REQUIRE(newOf[i] < n);
        ++held[newOf[i]];
        CHECK(P.id[newOf[i]] == id0[i]);
        if (i < n) {
            CHECK(newOf[i] == i);
        } else {
            CHECK((moved == 0 || newOf[i] > lastMoved));
            lastMoved = newOf[i], ++moved;
        }
    }
    CHECK(std::count(held.begin(), held.end(), 1) == std::ptrdiff_t(n));
    CHECK(moved > 0);
    std::vector<Vec3f> ref(n);
    REQUIRE(g.patchNeighbors(ref0.data(), n0, newOf, P.p.data(), n, r, 0.25f * skin * skin, s.h, ref.data()));
    NeighborGrid fresh;
    fresh.build(ref.data(), n, r);
    fresh.buildNeighbors(ref.data(), n, r);
    fresh.filterNeighbors(P.p.data(), n, s.h);
    for (std::size_t i = 0; i < n; ++i) {
        const NeighborView a = g.candidates(), b = fresh.candidates();
        const NeighborView ea = g.neighbors(), eb = fresh.neighbors();
        INFO("particle " << i);
        REQUIRE(std::equal(a.index + a.begin(i), a.index + a.end(i), b.index + b.begin(i), b.index + b.end(i)));
        REQUIRE(std::equal(ea.index + ea.begin(i), ea.index + ea.end(i), eb.index + eb.begin(i), eb.index + eb.end(i)));
    }
    // The exact lists hold the pairs closer than h at the new positions.
    const NeighborView e = g.neighbors();
    for (std::size_t i = 0; i < n; i += 37) {
        std::vector<uint32_t> got(e.index + e.begin(i), e.index + e.end(i)), want;
        for (std::size_t j = 0; j < n; ++j)
            if (j != i && length2(P.p[i] - P.p[j]) < s.h * s.h) want.push_back(uint32_t(j));
        std::sort(got.begin(), got.end());
        REQUIRE(got == want);
    }
}
