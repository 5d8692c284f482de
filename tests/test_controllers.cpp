// The comparison controllers of the paper's Figs 13-16 (libcloud/control/controllers.h): control
// particles (Madill & Mould) and the SDF boundary + medial-axis control (Yang et al.), each
// tested on its own mechanics, then driving a cloud.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <set>

#include "libcloud/control/controllers.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/simulation.h"
#include "testutil.h"
#include "vdb/coverage.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"
#include "tests/sdf_util.h"

using namespace cloud;
using testutil::analyticField;

namespace {

// Exact signed distance of the box [-a, a] (half extents a).
float boxPhi(const Vec3f& p, const Vec3f& a) {
    const Vec3f q(std::abs(p.x) - a.x, std::abs(p.y) - a.y, std::abs(p.z) - a.z);
    const Vec3f qo = vmax(q, Vec3f(0, 0, 0));
    return length(qo) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.f);
}

// Exact signed distance of the capped cylinder along x: radius r, half length l.
float cylinderPhi(const Vec3f& p, float r, float l) {
    const float dr = std::sqrt(p.y * p.y + p.z * p.z) - r, dx = std::abs(p.x) - l;
    const float ox = std::max(dx, 0.f), orr = std::max(dr, 0.f);
    return std::sqrt(ox * ox + orr * orr) + std::min(std::max(dr, dx), 0.f);
}

std::vector<Vec3f> lattice(Vec3f lo, Vec3f hi, float d) {
    std::vector<Vec3f> out;
    for (float z = lo.z; z <= hi.z; z += d)
        for (float y = lo.y; y <= hi.y; y += d)
            for (float x = lo.x; x <= hi.x; x += d) out.push_back(Vec3f(x, y, z));
    return out;
}

bool isPermutation(const std::vector<uint32_t>& perm) {
    std::vector<uint32_t> s = perm;
    std::sort(s.begin(), s.end());
    for (std::size_t k = 0; k < s.size(); ++k)
        if (s[k] != k) return false;
    return true;
}

}  // namespace

TEST_CASE("Control particles: exactly N on each side, matched one to one, deterministic from the seed",
          "[controllers][control-particles]") {
    const std::vector<Vec3f> cloud = lattice(Vec3f(-1, 0, -0.5f), Vec3f(0, 0.6f, 0.5f), 0.05f);  // a slab
    std::vector<Vec3f> target;
    for (const Vec3f& p : lattice(Vec3f(0, 0, -0.6f), Vec3f(1.2f, 1.2f, 0.6f), 0.04f))
        if (length(p - Vec3f(0.6f, 0.6f, 0)) < 0.55f) target.push_back(p);  // a ball
    ShapeControlParams p;
    p.cpFraction = 0.1f;
    const ControlParticleSet a = buildControlParticles(cloud, target, p);
    const std::size_t n = std::size_t(std::lround(0.1 * double(cloud.size())));
    CHECK(a.from.size() == n);
    CHECK(a.to.size() == n);
    // One to one: no source or target sample used twice.
    std::set<std::tuple<float, float, float>> froms, tos;
    for (std::size_t k = 0; k < n; ++k) {
        froms.insert({a.from[k].x, a.from[k].y, a.from[k].z});
        tos.insert({a.to[k].x, a.to[k].y, a.to[k].z});
        CHECK(length(a.to[k] - Vec3f(0.6f, 0.6f, 0)) < 0.55f);  // every target sample lies in the target
    }
    CHECK(froms.size() == n);
    CHECK(tos.size() == n);
    // The samples spread over the shapes (a coarse lattice, not a clump): the sample boxes
    // span most of each shape's box.
    Vec3f lo = a.to[0], hi = a.to[0];
    for (const auto& q : a.to) lo = vmin(lo, q), hi = vmax(hi, q);
    CHECK(hi.x - lo.x > 0.8f);
    // Same seed, same set; another seed, another subset.
    const ControlParticleSet b = buildControlParticles(cloud, target, p);
    CHECK(std::equal(a.to.begin(), a.to.end(), b.to.begin(),
                     [](const Vec3f& u, const Vec3f& v) { return u.x == v.x && u.y == v.y && u.z == v.z; }));
    p.seed = 7;
    const ControlParticleSet c = buildControlParticles(cloud, target, p);
    bool differ = false;
    for (std::size_t k = 0; k < n; ++k) differ = differ || length(c.from[k] - a.from[k]) > 0;
    CHECK(differ);
}

TEST_CASE("Principal-axis matching: a permutation that maps a translated copy onto itself",
          "[controllers][control-particles]") {
    std::vector<Vec3f> a;
    uint64_t s = 12345;
    for (int i = 0; i < 777; ++i) {  // an anisotropic random cloud
        auto u = [&]() { return float((s = s * 6364136223846793005ull + 1442695040888963407ull) >> 40) / 16777216.f; };
        a.push_back(Vec3f(3.f * u(), 1.f * u(), 0.5f * u()));
    }
    const Vec3f t(5.f, -2.f, 1.f);
    std::vector<Vec3f> b;
    for (auto it = a.rbegin(); it != a.rend(); ++it) b.push_back(*it + t);  // reversed order
    const std::vector<uint32_t> perm = matchPrincipalAxes(a, b);
    REQUIRE(perm.size() == a.size());
    CHECK(isPermutation(perm));
    std::size_t exact = 0;
    for (std::size_t k = 0; k < a.size(); ++k) exact += length(b[perm[k]] - (a[k] + t)) < 1e-4f;
    INFO(exact << " of " << a.size() << " matched to their own translated copy");
    CHECK(exact == a.size());
    CHECK_THROWS_AS(matchPrincipalAxes(a, std::vector<Vec3f>(b.begin(), b.end() - 1)), ValueError);
}

TEST_CASE("Control particles travel their paths and reach their target positions at T",
          "[controllers][control-particles]") {
    const std::vector<Vec3f> cloud = lattice(Vec3f(0, 0, 0), Vec3f(0.5f, 0.5f, 0.5f), 0.05f);
    const std::vector<Vec3f> target = lattice(Vec3f(2, 0, 0), Vec3f(2.5f, 1.f, 0.25f), 0.05f);
    ShapeControlParams p;
    p.cpTravelTime = 1.5f;
    ControlParticleSet set = buildControlParticles(cloud, target, p);
    const float R = p.cpRadius * set.spacing;
    set.update(0.f, R);
    for (std::size_t k = 0; k < set.size(); ++k) CHECK(length(set.pos[k] - set.from[k]) == 0.f);
    set.update(0.75f, R);  // half way in time is half way in space (smoothstep is symmetric)
    for (std::size_t k = 0; k < set.size(); ++k) CHECK(length(set.pos[k] - (set.from[k] + set.to[k]) * 0.5f) < 1e-5f);
    set.update(1.5f, R);
    double worst = 0;
    for (std::size_t k = 0; k < set.size(); ++k) {
        worst = std::max(worst, double(length(set.pos[k] - set.to[k])));
        CHECK(length(set.vel[k]) == 0.f);  // at rest on arrival
    }
    CHECK(worst == 0.0);
    set.update(10.f, R);  // and they stay there
    for (std::size_t k = 0; k < set.size(); ++k) CHECK(length(set.pos[k] - set.to[k]) == 0.f);
    // A fluid particle beyond R of every control particle feels nothing.
    set.update(0.5f, R);
    CHECK(length(controlParticleForce(set.view(), set.vel.data(), Vec3f(1e3f, 1e3f, 1e3f), Vec3f(1, 0, 0), R, 16.f,
                                      8.f)) == 0.f);
}

TEST_CASE("A fluid particle is pulled onto the control particles' path", "[controllers][control-particles]") {
    // One control particle; the fluid particle starts beside it and is integrated with the
    // force alone: it must end near the control particle's target.
    ControlParticleSet set;
    set.from = {Vec3f(0, 0, 0)};
    set.to = {Vec3f(1, 0, 0)};
    set.travelTime = 1.f;
    set.spacing = 0.1f;
    const float R = 0.3f, dt = 1.f / 240;
    Vec3f x(0.05f, 0.05f, 0), v(0, 0, 0);
    for (int s = 0; s < 480; ++s) {
        set.update(float(s + 1) * dt, R);
        v += controlParticleForce(set.view(), set.vel.data(), x, v, R, 16.f, 8.f) * dt;
        x += v * dt;
    }
    INFO("x = (" << x.x << ", " << x.y << ", " << x.z << ")");
    CHECK(length(x - Vec3f(1, 0, 0)) < 0.02f);
    CHECK(length(v) < 0.05f);
}

TEST_CASE("Bucket grid: the nearest point is exact, inside and far outside the grid", "[controllers]") {
    std::vector<Vec3f> pts;
    uint64_t s = 99;
    auto u = [&]() { return float((s = s * 6364136223846793005ull + 1442695040888963407ull) >> 40) / 16777216.f; };
    for (int i = 0; i < 500; ++i) pts.push_back(Vec3f(u(), 2 * u(), 0.5f * u()));
    PointBuckets b;
    b.build(pts.data(), pts.size(), 0.13f);
    const PointBucketsView v = b.view();
    for (int q = 0; q < 300; ++q) {
        const Vec3f p(4 * u() - 1.5f, 6 * u() - 2, 3 * u() - 1);
        float best = 1e30f;
        for (const auto& x : pts) best = std::min(best, length2(x - p));
        float d2 = 0;
        const uint32_t i = v.nearest(p, &d2);
        REQUIRE(i < pts.size());
        CHECK(d2 == best);
    }
    std::size_t within = 0, brute = 0;
    v.forEachWithin(Vec3f(0.5f, 1, 0.25f), 0.3f, [&](uint32_t, float) { ++within; });
    for (const auto& x : pts) brute += length(x - Vec3f(0.5f, 1, 0.25f)) <= 0.3f;
    CHECK(within == brute);
}

TEST_CASE("Medial axis of a box: inside the target and within a voxel or two of the analytic medial axis",
          "[controllers][sdf-medial]") {
    const Vec3f a(0.6f, 0.3f, 0.2f);
    const float vox = 0.02f;
    const SdfField f = analyticField(Vec3f(-0.7f, -0.4f, -0.3f), Vec3f(0.7f, 0.4f, 0.3f), vox,
                                     [&](const Vec3f& p) { return boxPhi(p, a); });
    const MedialAxis m = extractMedialAxis(f, 0.8f, 1.5f, 2.f);
    REQUIRE(m.points.size() > 50);
    double worst = 0;
    for (const Vec3f& p : m.points) {
        CHECK(f.view().sample(p).phi < 0.f);
        // On the medial axis the two nearest faces are equally near: d2 - d1 = 0.
        float d[6] = {a.x - p.x, a.x + p.x, a.y - p.y, a.y + p.y, a.z - p.z, a.z + p.z};
        std::sort(d, d + 6);
        worst = std::max(worst, double(d[1] - d[0]));
    }
    INFO(m.points.size() << " medial points of " << m.candidates << " candidates; worst d2 - d1 = " << worst / vox
                         << " voxels");
    CHECK(worst <= 2.0 * vox);
    // It covers the central sheet (z = 0, the box is thinnest in z) from end to end.
    float xmin = 1, xmax = -1;
    for (const Vec3f& p : m.points)
        if (std::abs(p.z) < 1.5f * vox) xmin = std::min(xmin, p.x), xmax = std::max(xmax, p.x);
    CHECK(xmax - xmin > 2 * (a.x - a.z) - 4 * vox);
}

TEST_CASE("Medial axis of a cylinder: its centre line, within a voxel or two", "[controllers][sdf-medial]") {
    const float r = 0.2f, l = 0.6f, vox = 0.02f;
    const SdfField f = analyticField(Vec3f(-0.7f, -0.3f, -0.3f), Vec3f(0.7f, 0.3f, 0.3f), vox,
                                     [&](const Vec3f& p) { return cylinderPhi(p, r, l); });
    const MedialAxis m = extractMedialAxis(f, 0.8f, 1.5f, 2.f);
    REQUIRE(!m.points.empty());
    double worst = 0;
    std::size_t onAxis = 0;
    for (const Vec3f& p : m.points) {
        CHECK(f.view().sample(p).phi < 0.f);
        if (std::abs(p.x) < l - r - 2 * vox) {  // the straight part: the medial axis is the x axis
            worst = std::max(worst, double(std::sqrt(p.y * p.y + p.z * p.z)));
            ++onAxis;
        }
    }
    INFO(onAxis << " points on the straight part; worst distance to the axis " << worst / vox << " voxels");
    CHECK(onAxis >= std::size_t((l - r) / vox / 2));  // thinned to about one per 2 voxels along it
    CHECK(worst <= 1.5 * vox);
}

TEST_CASE("Medial axis: a target thinner than the depth threshold still yields its deepest point",
          "[controllers][sdf-medial]") {
    const SdfField f = analyticField(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f), 0.02f,
                                     [&](const Vec3f& p) { return length(p) - 0.05f; });
    const MedialAxis m = extractMedialAxis(f, 0.8f, 50.f, 2.f);
    REQUIRE(m.points.size() == 1);
    CHECK(length(m.points[0]) < 0.021f);
    const SdfField empty = analyticField(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f), 0.02f,
                                         [&](const Vec3f& p) { return length(p) + 1.f; });
    CHECK_THROWS_AS(extractMedialAxis(empty, 0.8f, 1.5f, 2.f), ValueError);
}

namespace {

struct DriveResult {
    double iou0 = 0, iou1 = 0, best = 0, leak0 = 0, leak1 = 0;
    bool finite = true;
    const void* cp = nullptr;
    const void* medial = nullptr;
};

DriveResult drive(const std::string& controller, int frames) {
    Scene sc;
    sc.sources = {ShapeSpec::sphere(Vec3f(-0.35f, 0, 0), 0.3f)};
    sc.targets = {TargetSpec::at(0, ShapeSpec::box(Vec3f(0.05f, -0.25f, -0.2f), Vec3f(0.55f, 0.25f, 0.2f)))};
    sc.params.set("frames", std::to_string(frames));
    sc.params.set("particles.spacing", "0.05");
    sc.params.set("sdf.resolution", "40");
    sc.params.set("output.vdb", "false");
    sc.params.set("output.metrics", "false");
    sc.params.set("control.controller", controller);
    // Eq 17 read in m/s: the default dm/s caps travel near 6.5 cm/s, too slow for 0.4 m in 2.5 s;
    // the mechanics, not the damping reading, are under test here.
    sc.params.set("control.velocity_unit", "1");
    testutil::TempDir dir("ctl");
    RunOptions ro;
    ro.outDir = dir.path.string();
    RunSummary r = runScene(sc, ro);
    DriveResult d;
    d.iou0 = r.frames.front().metrics.iou;
    d.iou1 = r.frames.back().metrics.iou;
    d.leak0 = r.frames.front().metrics.leakage;
    d.leak1 = r.frames.back().metrics.leakage;
    for (const auto& f : r.frames) d.finite = d.finite && f.metrics.finite, d.best = std::max(d.best, f.metrics.iou);
    return d;
}

}  // namespace

TEST_CASE("Each comparison controller drives a cloud toward its target (IoU rises)", "[controllers][sim]") {
    // The source sphere lies beside the target box (IoU 0). sdf-medial keeps pulling toward the
    // medial axis once inside (Yang et al.'s known concentration), so its IoU peaks and then
    // falls: the test asks for the peak and for the cloud to end inside the target.
    for (const std::string c : {"control-particles", "sdf-medial"}) {
        const DriveResult d = drive(c, 75);
        INFO(c << ": IoU " << d.iou0 << " -> " << d.iou1 << " (best " << d.best << "), leakage " << d.leak0 << " -> "
               << d.leak1);
        CHECK(d.iou0 < 0.2);
        CHECK(d.best > d.iou0 + 0.3);
        CHECK(d.leak0 > 0.9);
        CHECK(d.leak1 < 0.05);
        CHECK(d.finite);
    }
}

TEST_CASE("Only the selected controller allocates its data: the medial axis is swapped with the target",
          "[controllers][effects]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    auto fieldA =
        std::make_shared<SdfField>(analyticField(Vec3f(-0.5f, -0.5f, -0.5f), Vec3f(0.5f, 0.5f, 0.5f), 0.025f,
                                                 [](const Vec3f& q) { return boxPhi(q, Vec3f(.3f, .2f, .2f)); }));
    auto fieldB = std::make_shared<SdfField>(analyticField(Vec3f(-0.5f, -0.5f, -0.5f), Vec3f(0.5f, 0.5f, 0.5f), 0.025f,
                                                           [](const Vec3f& q) { return length(q) - 0.3f; }));
    auto make = [&](const std::string& controller) {
        p.set("control.controller", controller);
        SimSettings s = SimSettings::fromParams(p);
        return std::make_unique<Simulation>(
            s, sampleSources({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.2f)}, s.spacing, 0.f, 1));
    };
    for (const std::string c : {"paper", "potential"}) {
        auto sim = make(c);
        sim->setTarget(fieldA);
        sim->step();
        CHECK(sim->controlParticles() == nullptr);
        CHECK(sim->medialAxis() == nullptr);
        CHECK(sim->stageTimes().ms.count("sdf-medial") == 0);
        CHECK(sim->stageTimes().ms.count("control-particles") == 0);
    }
    {
        auto sim = make("control-particles");
        sim->setTarget(fieldA);
        CHECK(sim->controlParticles() == nullptr);  // built from the cloud at the first step
        sim->step();
        REQUIRE(sim->controlParticles() != nullptr);
        CHECK(sim->medialAxis() == nullptr);
        CHECK(sim->stageTimes().ms.count("control-particles") == 1);
        CHECK(sim->stageTimes().ms.count("control") == 0);
        CHECK(sim->controlParticles()->bytes() > 0);  // counted in the solver's bytes
        CHECK(sim->bytes() >= sim->controlParticles()->bytes());
        // A new target: a new control set toward it, from the cloud as it is now.
        sim->setTarget(fieldB);
        sim->step();
        for (const Vec3f& q : sim->controlParticles()->to) CHECK(length(q) < 0.3f);
    }
    {
        auto sim = make("sdf-medial");
        sim->setTarget(fieldA);
        const MedialAxis* ma = sim->medialAxis();
        REQUIRE(ma != nullptr);
        CHECK(sim->controlParticles() == nullptr);
        sim->step();
        CHECK(sim->stageTimes().ms.count("sdf-medial") == 1);
        sim->setTarget(fieldB);
        const MedialAxis* mb = sim->medialAxis();
        REQUIRE(mb != nullptr);
        CHECK(mb != ma);
        for (const Vec3f& q : mb->points) CHECK(length(q) < 0.3f);
        sim->setTarget(fieldA);
        CHECK(sim->medialAxis() == ma);  // built once per target
    }
}

TEST_CASE("Region coverage counts the target-interior voxels a frame fills", "[controllers][coverage]") {
    const SdfField f = analyticField(Vec3f(-0.5f, -0.5f, -0.5f), Vec3f(0.5f, 0.5f, 0.5f), 0.02f,
                                     [](const Vec3f& q) { return boxPhi(q, Vec3f(.4f, .4f, .4f)); });
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.f);
    const float vs = 0.05f;
    g->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    auto acc = g->getAccessor();
    for (int k = -10; k <= 10; ++k)
        for (int j = -10; j <= 10; ++j)
            for (int i = -10; i <= 10; ++i)
                if (float(j) * vs < 0.f) acc.setValue(openvdb::Coord(i, j, k), 1.f);  // the lower half filled
    const auto c = regionCoverage(
        *g, f.view(), {parseCoverageRegion("top=0,0.8,0,1,1,1"), parseCoverageRegion("bottom=0,0,0,1,0.2,1")}, 0.5f);
    REQUIRE(c.size() == 2);
    CHECK(c[0].targetVoxels > 0);
    CHECK(c[0].fraction() == 0.0);
    CHECK(c[1].fraction() == 1.0);
    // A frame written with a translation (a scene away from the origin): voxels are placed
    // by the grid's transform, not by index times voxel size.
    const Vec3f shift(0.3f, 0.f, 0.f);
    const SdfField moved = analyticField(shift - Vec3f(0.5f, 0.5f, 0.5f), shift + Vec3f(0.5f, 0.5f, 0.5f), 0.02f,
                                         [&](const Vec3f& q) { return boxPhi(q - shift, Vec3f(.4f, .4f, .4f)); });
    auto t = openvdb::math::Transform::createLinearTransform(vs);
    t->postTranslate(openvdb::Vec3d(shift.x, shift.y, shift.z));
    g->setTransform(t);
    const auto cm = regionCoverage(*g, moved.view(), {parseCoverageRegion("whole=0,0,0,1,1,1")}, 0.5f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    const auto c0 = regionCoverage(*g, f.view(), {parseCoverageRegion("whole=0,0,0,1,1,1")}, 0.5f);
    REQUIRE(cm.size() == 1);
    CHECK(cm[0].targetVoxels == c0[0].targetVoxels);
    CHECK(cm[0].filled == c0[0].filled);
    CHECK_THROWS_AS(parseCoverageRegion("ears=0,0,0,1,1"), ValueError);
    CHECK_THROWS_AS(parseCoverageRegion("ears=0.5,0,0,0.4,1,1"), ValueError);
}
