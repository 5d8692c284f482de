// Arrival (control.approach = arrive, libcloud/control/arrival.h): a displaced pair formed by its
// arrival frame without overshoot, the same pair far from the origin, a thin limb filled by
// growth, a settled cloud's surface held inside a thin target, the fill guide's holes and
// directions, the water a condensed particle carries, and the readings' determinism.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <queue>
#include <sstream>

#include "libcloud/control/arrival.h"
#include "libcloud/core/radix_queue.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/passes.h"
#include "libcloud/phase/phase.h"
#include "libcloud/scene/scene.h"
#include "libcloud/geometry/shapes.h"
#include "libcloud/pbf/simulation.h"
#include "tests/scene_util.h"
#include "vdb/mesh_to_sdf.h"
#include "tests/phase_util.h"
#include "vdb/run_scene.h"
#include "vdb/shapes_io.h"

using namespace cloud;

namespace {

constexpr float kSpacing = 0.06f;

/// A sphere of radius 0.3 m beside a box of about its volume (0.47 m apart at their nearest),
/// both moved by `offset`; the box is to be formed by frame `arrive`. The coordinates are
/// multiples of 1/64 m, exact in float32 at 1e4 m too, and the box's faces lie off the
/// particle lattice's planes.
Scene besidePair(const Vec3f& offset, int frames, int arrive) {
    TargetSpec t = TargetSpec::at(
        0, ShapeSpec::box(offset + Vec3f(0.765625f, -0.25f, -0.25f), offset + Vec3f(1.25f, 0.25f, 0.25f)));
    t.arrive = arrive;
    return testutil::quietScene({ShapeSpec::sphere(offset, 0.3f)}, {t}, frames, kSpacing);
}

/// IoU of the target filled on the lattice at the scene's spacing (the source is the target).
double ceilingOf(const Scene& sc) {
    Scene c = sc;
    c.sources = {sc.targets.front().shape};
    c.targets = {TargetSpec::at(0, sc.targets.front().shape)};
    c.params.set("frames", "0");
    return runScene(c, RunOptions()).frames.front().metrics.iou;
}

std::vector<double> iouOf(const RunSummary& r) {
    std::vector<double> v;
    for (const auto& f : r.frames) v.push_back(f.metrics.iou);
    return v;
}

/// The largest IoU drop after the first frame within 2% of the run's best.
double overshoot(const std::vector<double>& iou) {
    const double top = *std::max_element(iou.begin(), iou.end());
    std::size_t k = 0;
    while (iou[k] < 0.98 * top) ++k;
    double run = 0, drop = 0;
    for (; k < iou.size(); ++k) run = std::max(run, iou[k]), drop = std::max(drop, run - iou[k]);
    return drop;
}

}  // namespace

TEST_CASE("The fill guide's radix queue pops Dijkstra's keys in the binary heap's order", "[arrival]") {
    // Dijkstra's pattern: pop the smallest key, push it plus positive steps (ties included,
    // and keys across many exponents), the same on a radix queue and a std::priority_queue.
    // Every popped key must equal the heap's; ids may differ among equal keys.
    RadixQueue radix;
    using Item = std::pair<float, uint32_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
    const float steps[] = {1.f, 1.41421354f, 1.73205078f, 8.f, 1e-3f, 250.f};
    uint32_t r = 12345;
    for (uint32_t k = 0; k < 40; ++k) radix.push(0.f, k), heap.push({0.f, k});
    std::size_t pops = 0, mismatches = 0;
    float last = 0.f;
    bool ordered = true;
    while (!heap.empty()) {
        REQUIRE_FALSE(radix.empty());
        const auto [a, ida] = radix.pop();
        const auto [b, idb] = heap.top();
        heap.pop();
        mismatches += a != b;
        ordered = ordered && a >= last;
        last = a;
        ++pops;
        if (pops < 20000)
            for (int e = 0; e < 3; ++e) {
                r = r * 1664525u + 1013904223u;
                const float w = steps[(r >> 8) % 6] * (1.f + float(r >> 24) / 256.f);
                radix.push(a + w, r), heap.push({b + w, r});
            }
    }
    INFO(pops << " pops");
    CHECK(radix.empty());
    CHECK(pops > 20000);
    CHECK(mismatches == 0);
    CHECK(ordered);
}

TEST_CASE("Arrival: a displaced pair is formed by its arrival frame, without overshoot, and comes to rest",
          "[arrival]") {
    const Scene sc = besidePair(Vec3f(0, 0, 0), 150, 100);
    const double ceiling = ceilingOf(sc);
    const RunSummary r = runScene(sc, RunOptions());
    REQUIRE(r.arrivals.size() == 1);
    CHECK(r.arrivals[0].arriveFrame == 100);
    CHECK_FALSE(r.arrivals[0].late);
    const auto iou = iouOf(r);
    std::ostringstream trace;
    for (int k = 0; k <= 150; k += 10) trace << " " << k << ":" << iou[k];
    INFO("ceiling " << ceiling << ", IoU" << trace.str());
    CHECK(iou[100] >= 0.9 * ceiling);
    CHECK(overshoot(iou) <= 0.02);
    double peak = 0, tail = 0;
    for (const auto& f : r.frames) peak = std::max(peak, f.metrics.meanMomentum);
    for (int k = 121; k <= 150; ++k) tail += r.frames[k].metrics.meanMomentum / 30;
    CHECK(tail <= 0.02 * peak);

    // The printed Eqs 15-17 crawl: the same pair is far from formed by then.
    Scene printed = sc;
    printed.params.set("control.approach", "printed");
    const RunSummary p = runScene(printed, RunOptions());
    CHECK(p.frames[100].metrics.iou < 0.6 * ceiling);
}

TEST_CASE("Arrival: the same pair 1e4 m from the origin behaves as at the origin", "[arrival]") {
    const RunSummary a = runScene(besidePair(Vec3f(0, 0, 0), 150, 100), RunOptions());
    const RunSummary b = runScene(besidePair(Vec3f(1e4f, 0, -1e4f), 150, 100), RunOptions());
    CHECK(b.origin.x == 1e4);
    CHECK(b.origin.z == -1e4);
    // Relative to the scene's origin both runs are the same run (without the origin the far
    // one gains almost nothing: a step's displacement is below float32's spacing there).
    for (int k : {30, 60, 100, 150}) {
        INFO("frame " << k << ": " << a.frames[k].metrics.iou << " at the origin, " << b.frames[k].metrics.iou
                      << " far away");
        CHECK(std::abs(a.frames[k].metrics.iou - b.frames[k].metrics.iou) <= 0.01);
    }
    CHECK(a.frames.back().metrics.iou > 0.5);
}

TEST_CASE("Arrival: growth fills a thin limb to its far end", "[arrival][phase]") {
    // A limb 1.2 m long and 0.24 m thick, the source a cube at one end: the cloud must grow
    // and travel along it.
    TargetSpec t = TargetSpec::at(0, ShapeSpec::box(Vec3f(-0.12f, -0.12f, -0.12f), Vec3f(1.08f, 0.12f, 0.12f)));
    Scene sc = testutil::quietScene({ShapeSpec::box(Vec3f(-0.12f, -0.12f, -0.12f), Vec3f(0.18f, 0.12f, 0.12f))}, {t},
                                    150, kSpacing);
    sc.params.set("output.metrics", "false");
    RunOptions o;
    const RunSummary r = runScene(sc, o);
    REQUIRE(r.condensation);
    const Metrics& m = r.frames.back().metrics;
    const std::size_t fill = r.targetParticles.front();
    INFO("count " << m.count << " of " << fill << ", IoU " << m.iou << ", coverage " << m.coverage);
    CHECK(std::abs(double(m.count) - double(fill)) <= 0.05 * double(fill));
    CHECK(m.coverage >= 0.8);

    Scene printed = sc;
    printed.params.set("control.approach", "printed");
    printed.params.set("control.surface_offset", "0");
    const RunSummary p = runScene(printed, o);
    CHECK(p.frames.back().metrics.coverage < m.coverage - 0.1);
}

TEST_CASE("The fill guide finds the unfilled part of a target and points the cloud at it", "[arrival]") {
    // A box target whose lower half holds a lattice fill (off the guide's cell faces, as a
    // jittered cloud is); the upper half is empty.
    ParamSet sdf;
    sdf.set("sdf.resolution", "40");
    const auto box =
        buildTargetField(ShapeSpec::box(Vec3f(0, 0, 0), Vec3f(0.6f, 0.6f, 0.6f)), sdfSettingsFromParams(sdf));
    std::vector<Vec3f> x;
    const float d = 0.05f;
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 6; ++j)
            for (int i = 0; i < 12; ++i) x.push_back(Vec3f(float(i) + 0.6f, float(j) + 0.6f, float(k) + 0.6f) * d);
    FillGuideSettings s;
    s.spacing = d;
    const FillGuide g = buildFillGuide(box->view(), x.data(), x.size(), s);
    REQUIRE(g.field);
    CHECK(g.holeCells > 0);
    CHECK(g.holeCells < g.insideCells);
    // In the filled half the way to the holes is up (+y); in the holes the distance is 0.
    const SdfSample low = g.field->view().sample(Vec3f(0.3f, 0.1f, 0.3f));
    CHECK(low.phi > 0.f);
    CHECK(-low.grad.y > 0.9f);
    CHECK(g.field->view().sample(Vec3f(0.3f, 0.5f, 0.3f)).phi == Approx(0.f).margin(1e-6));
    // Filled whole: no guide (the cloud is steered to rest).
    for (int k = 0; k < 12; ++k)
        for (int j = 6; j < 12; ++j)
            for (int i = 0; i < 12; ++i) x.push_back(Vec3f(float(i) + 0.6f, float(j) + 0.6f, float(k) + 0.6f) * d);
    const FillGuide full = buildFillGuide(box->view(), x.data(), x.size(), s);
    CHECK_FALSE(full.field);
    CHECK(full.holeCells * 100 <= full.insideCells);
}

TEST_CASE("The fill guide finds a clump of unfilled cells too few to count against the target's cells", "[arrival]") {
    // A box 1.2 m wide filled on the lattice but for a cube of 4^3 points two spacings inside its
    // +x face (a part the cloud has not reached), the points it lacks moved into the middle:
    // fewer than 1% of the cells read unfilled, so the share alone counts the target as formed.
    ParamSet sdf;
    sdf.set("sdf.resolution", "64");
    const float d = 0.05f, o = 0.3f * d;  // the box's faces off the lattice's planes
    const Vec3f lo(-o, -o, -o);
    const auto box =
        buildTargetField(ShapeSpec::box(lo, lo + Vec3f(24.f * d, 24.f * d, 24.f * d)), sdfSettingsFromParams(sdf));
    std::vector<Vec3f> x;
    std::size_t moved = 0;
    for (int k = 0; k < 24; ++k)
        for (int j = 0; j < 24; ++j)
            for (int i = 0; i < 24; ++i) {
                const Vec3f p = Vec3f(float(i) + 0.5f, float(j) + 0.5f, float(k) + 0.5f) * d;
                const bool clump = i >= 18 && i < 22 && j >= 10 && j < 14 && k >= 10 && k < 14;
                if (!clump) {
                    x.push_back(p);
                    continue;
                }
                // Into the middle, a quarter spacing off its lattice points.
                x.push_back(Vec3f(0.6f, 0.6f, 0.6f) +
                            Vec3f(float(moved % 4), float(moved / 4 % 4), float(moved / 16)) * (0.25f * d));
                ++moved;
            }
    const std::size_t fill = x.size();
    FillGuideSettings s;
    s.spacing = d;
    s.fillLength = 0.2f;
    const FillGuide none = buildFillGuide(box->view(), x.data(), x.size(), s, fill);
    INFO("unfilled " << none.holeCells << " of " << none.insideCells);
    REQUIRE(none.holeCells > 0);
    CHECK(double(none.holeCells) <= 0.01 * double(none.insideCells));
    CHECK_FALSE(none.field);
    CHECK(clumpScaleFor(none, s) == 0.f);

    s.clumpVolume = 0.1f * 0.1f * 0.1f;  // h^3 at h = 2d: 8 cells
    const FillGuide g = buildFillGuide(box->view(), x.data(), x.size(), s, fill);
    INFO("largest clump " << g.largestClump << " cells");
    CHECK(g.holeCells == none.holeCells);
    CHECK(g.largestClump >= 8);
    CHECK(g.clump);
    CHECK(g.clumpFill);
    REQUIRE(g.field);
    CHECK(fillScaleFor(g, s) == 0.f);                    // the share reads formed ...
    CHECK(clumpScaleFor(g, s) == Approx(s.clumpScale));  // ... the clump still fills
    CHECK(clumpScaleFor(g, s, 0.f) == 0.f);              // but not in the settle
    // The middle holds more than its share and sends toward the clump (+x); a cell holding its
    // share stays put (speed share min(1, phi / fillLength) = 0).
    const SdfSample mid = g.field->view().sample(Vec3f(0.64f, 0.64f, 0.64f));
    INFO("middle: phi " << mid.phi << ", grad " << mid.grad.x);
    CHECK(mid.phi > 0.5f * s.fillLength);
    CHECK(-mid.grad.x > 0.7f);
    CHECK(g.field->view().sample(Vec3f(0.3f, 0.3f, 0.3f)).phi == Approx(0.f).margin(1e-6));

    // A clump smaller than clumpVolume leaves the target formed.
    s.clumpVolume = float(g.largestClump + 1) * d * d * d;
    const FillGuide small = buildFillGuide(box->view(), x.data(), x.size(), s, fill);
    CHECK(small.largestClump == g.largestClump);
    CHECK_FALSE(small.clump);
    CHECK_FALSE(small.field);
}

TEST_CASE("The fill guide tests the cells of a part too thin to hold a deep one, not a face layer", "[arrival]") {
    // A slab 4 cm thick (centred on a guide cell's centre, 2 cm inside: no cell is half a
    // 5 cm cell deep), as an ear or a spout is at the suite's spacing; the cloud fills the half
    // y < 0.3 m of its mid-plane.
    const float d = 0.05f, centre = 0.275f, half = 0.02f;
    SdfField slab;
    slab.origin = Vec3f(0, 0, 0);
    slab.voxel = 0.01f;
    slab.n[0] = slab.n[1] = slab.n[2] = 61;
    slab.phi.resize(std::size_t(61) * 61 * 61);
    for (int k = 0; k < 61; ++k)
        for (int j = 0; j < 61; ++j)
            for (int i = 0; i < 61; ++i)
                slab.phi[slab.view().index(i, j, k)] = std::fabs(float(i) * slab.voxel - centre) - half;
    std::vector<Vec3f> x;
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 6; ++j) x.push_back(Vec3f(centre, (float(j) + 0.6f) * d, (float(k) + 0.6f) * d));
    FillGuideSettings s;
    s.spacing = d;
    s.thinReach = 0;  // only the deep cells: the slab has none, and its empty half never draws the cloud
    const FillGuide deepOnly = buildFillGuide(slab.view(), x.data(), x.size(), s, 2 * x.size());
    CHECK(deepOnly.insideCells == 0);
    CHECK_FALSE(deepOnly.field);
    s.thinReach = FillGuideSettings().thinReach;
    REQUIRE(s.thinReach > 0);
    const FillGuide thin = buildFillGuide(slab.view(), x.data(), x.size(), s, 2 * x.size());
    CHECK(thin.insideCells > 0);
    REQUIRE(thin.field);
    CHECK(thin.holeCells > 0);
    // In the filled half the way to the holes is up the slab (+y).
    const SdfSample low = thin.field->view().sample(Vec3f(centre, 0.1f, 0.3f));
    CHECK(low.phi > 0.f);
    CHECK(-low.grad.y > 0.9f);
    // A box's surface layer lies next to its deep cells: the same cells are tested either way.
    ParamSet sdf;
    sdf.set("sdf.resolution", "40");
    const auto box =
        buildTargetField(ShapeSpec::box(Vec3f(0, 0, 0), Vec3f(0.6f, 0.6f, 0.6f)), sdfSettingsFromParams(sdf));
    s.thinReach = 0;
    const FillGuide boxDeep = buildFillGuide(box->view(), x.data(), x.size(), s);
    s.thinReach = FillGuideSettings().thinReach;
    const FillGuide boxThin = buildFillGuide(box->view(), x.data(), x.size(), s);
    CHECK(boxDeep.insideCells > 0);
    CHECK(boxThin.insideCells == boxDeep.insideCells);
    CHECK(boxThin.holeCells == boxDeep.holeCells);
}

TEST_CASE("The fill guide reads the target's lattice count and does not drain what is not full", "[arrival]") {
    // A box 12.9 spacings wide: its lattice holds 12^3 points, 81% of its volume over d^3. A
    // cloud of that count spread evenly over the box has no hole against the count, while
    // against the volume its thinner parts would count as holes.
    ParamSet sdf;
    sdf.set("sdf.resolution", "40");
    const float d = 0.05f, w = 12.9f * d, o = 0.6f * d;  // the box's faces off the lattice's planes
    const Vec3f lo(o, o, o);
    const auto box = buildTargetField(ShapeSpec::box(lo, lo + Vec3f(w, w, w)), sdfSettingsFromParams(sdf));
    const std::size_t fill = latticeInside(box->view(), d).size();
    REQUIRE(fill == 12 * 12 * 12);
    std::vector<Vec3f> x;
    const float step = w / 12.f;  // the count spread over the whole box, a little thinner than d
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i)
                x.push_back(lo + Vec3f(float(i) + 0.5f, float(j) + 0.5f, float(k) + 0.5f) * step);
    // Thin it at the box's edges and corners, as a rounded cloud is: 20% of it gone there.
    std::vector<Vec3f> cloud;
    for (const Vec3f& p : x) {
        int outer = 0;
        for (int a = 0; a < 3; ++a) outer += p[a] - o < 1.5f * step || p[a] - o > w - 1.5f * step;
        if (outer < 2 || (std::size_t(p.x * 1e3f + p.y * 7e3f) % 5) != 0) cloud.push_back(p);
    }
    FillGuideSettings s;
    s.spacing = d;
    const FillGuide byVolume = buildFillGuide(box->view(), cloud.data(), cloud.size(), s);
    const FillGuide byCount = buildFillGuide(box->view(), cloud.data(), cloud.size(), s, fill);
    INFO("holes by volume " << byVolume.holeCells << ", by count " << byCount.holeCells << " of "
                            << byCount.insideCells);
    CHECK(byVolume.holeCells > 4 * byCount.holeCells);

    // The lower half filled but for a band 20% full below its top, the upper half empty: the
    // band sends its cloud on slower than the full part under it (the fill speed's share is
    // min(1, phi / fillLength) of the guide's distance phi).
    x.clear();
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 6; ++j)
            for (int i = 0; i < 12; ++i)
                if (j < 3 || (i + k) % 5 < 1)
                    x.push_back(lo + Vec3f(float(i) + 0.6f, float(j) + 0.6f, float(k) + 0.6f) * d);
    s.fillLength = 0.04f;
    const FillGuide g = buildFillGuide(box->view(), x.data(), x.size(), s, fill);
    s.fillLength = 0.f;
    const FillGuide free = buildFillGuide(box->view(), x.data(), x.size(), s, fill);
    REQUIRE(g.field);
    REQUIRE(free.field);
    auto share = [&](const FillGuide& f, const Vec3f& p) {
        return std::min(1.f, f.field->view().sample(p).phi / 0.04f);
    };
    const Vec3f band = lo + Vec3f(6.f, 3.6f, 6.f) * d, full = lo + Vec3f(6.f, 1.1f, 6.f) * d;
    INFO("fill speed share in the band " << share(g, band) << " (uncapped " << share(free, band)
                                         << "), in the full part " << share(g, full));
    CHECK(share(free, band) == 1.f);
    CHECK(share(g, band) < 0.75f);
    CHECK(share(g, full) == Approx(1.f));
    CHECK(-g.field->view().sample(band).grad.y > 0.9f);  // the direction is kept
}

TEST_CASE("The arrival velocity falls to zero at a full target's surface and steers inside toward holes", "[arrival]") {
    ParamSet p;
    const SimSettings s = SimSettings::fromParams(p);
    ControlParams c = s.control;
    c.approachSpeed = 1.f;
    const Vec3f up(0, 1, 0);
    const SdfSample none{-1.f, Vec3f(0, 0, 0)};
    // Outside, no guide: min(speed, rate phi) along -grad phi; zero at the surface.
    CHECK(arrivalVelocity(c, 5.f, up, none).y == Approx(-1.f));
    CHECK(arrivalVelocity(c, 0.1f, up, none).y == Approx(-0.1f * c.approachRate));
    CHECK(length(arrivalVelocity(c, 0.f, up, none)) == 0.f);
    CHECK(length(arrivalVelocity(c, -0.2f, up, none)) == 0.f);
    // A target that lacks cloud: no slower than the fill speed at its surface, and inside
    // toward the holes (against the guide's gradient).
    const SdfSample beyond{kBeyondGuide, Vec3f(0, 0, 0)};
    CHECK(arrivalVelocity(c, 0.01f, up, beyond).y == Approx(-c.fillSpeed));
    const SdfSample toHole{1.f, Vec3f(1, 0, 0)};
    CHECK(arrivalVelocity(c, -0.2f, up, toHole).x == Approx(-c.fillSpeed));
    // By default the guide's path right up to the surface; with control.surface_steer =
    // inward, near the surface held in at the settling speed (not carried along the surface
    // at it) plus the inside's speed toward the hole, the guide's path alone from fillLength
    // out, and continuous across the surface.
    const float nearPhi = 0.01f;
    CHECK(arrivalVelocity(c, nearPhi, up, toHole).y == 0.f);
    ControlParams in = c;
    in.steerInward = true;
    const Vec3f atSurface = arrivalVelocity(in, nearPhi, up, toHole);
    const float t = nearPhi / in.fillLength;
    CHECK(atSurface.y == Approx(-(1.f - t) * nearPhi * in.approachRate));
    CHECK(atSurface.x == Approx(-in.fillSpeed));
    const Vec3f far = arrivalVelocity(in, 2.f * in.fillLength, up, toHole);
    CHECK(far.y == 0.f);
    CHECK(far.x == Approx(-in.approachSpeed));
    CHECK(length(arrivalVelocity(in, -1e-6f, up, toHole) - arrivalVelocity(in, 1e-6f, up, toHole)) < 1e-4f);
    // The steering never overshoots with the defaults (response >= 4 x approach rate).
    CHECK(c.responseRate >= 4.f * c.approachRate);
}

TEST_CASE("In an unfilled cell the cloud coasts while the fill drive runs and is damped as it fades", "[arrival]") {
    ParamSet p;
    const SimSettings s = SimSettings::fromParams(p);
    ControlParams c = s.control;
    REQUIRE(c.approach == Approach::Arrive);
    REQUIRE(c.insideDrive == 0.f);
    const Vec3f grad(0, 1, 0), n(0, 0, 0), u(0.2f, 0, 0);
    // Inside the target, within the coast length of a hole.
    const SdfSample inHole{0.25f * c.coastLength, Vec3f(1, 0, 0)};
    c.fillScale = 1.f;  // filling: no steering, the cloud coasts on
    CHECK(length(controlForce(c, -0.2f, grad, c.restDensity, n, u, inHole)) == 0.f);
    c.fillScale = 0.f;  // the drive faded out (formed, or control.fill_patience): damped to rest
    const Vec3f f0 = controlForce(c, -0.2f, grad, c.restDensity, n, u, inHole);
    CHECK(f0.x == Approx(-u.x * c.responseRate));
    CHECK(f0.y == 0.f);
    c.fillScale = 0.25f;  // fading: a share of the damping, toward the faded fill speed
    const Vec3f f1 = controlForce(c, -0.2f, grad, c.restDensity, n, u, inHole);
    const float target = -c.fillSpeed * c.fillScale * (inHole.phi / c.fillLength);
    CHECK(f1.x == Approx((target - u.x) * c.responseRate * 0.75f));
    // Away from a hole the damping is whole at any fill scale.
    const SdfSample far{10.f * c.fillLength, Vec3f(1, 0, 0)};
    c.fillScale = 1.f;
    CHECK(controlForce(c, -0.2f, grad, c.restDensity, n, u, far).x == Approx((-c.fillSpeed - u.x) * c.responseRate));
}

TEST_CASE("Inside a formed target the cloud is brought to rest at control.rest_share of the rate", "[arrival]") {
    ParamSet p;
    ControlParams c = SimSettings::fromParams(p).control;
    REQUIRE(c.restShare == 1.f);
    const Vec3f grad(0, 1, 0), n(0, 0, 0), u(0.2f, -0.1f, 0.05f);
    const SdfSample formed{-1.f, Vec3f(0, 0, 0)};  // the target has no unfilled part
    const Vec3f f1 = controlForce(c, -0.2f, grad, c.restDensity, n, u, formed);
    CHECK(length(f1 + u * c.responseRate) < 1e-6f);
    p.set("control.rest_share", "0.25");
    c = SimSettings::fromParams(p).control;
    const Vec3f fq = controlForce(c, -0.2f, grad, c.restDensity, n, u, formed);
    CHECK(length(fq + u * (0.25f * c.responseRate)) < 1e-6f);
    // Outside the target, and inside one that still lacks cloud, the rate is the whole one.
    const Vec3f out = controlForce(c, 0.3f, grad, c.restDensity, n, u, formed);
    CHECK(length(out - (arrivalVelocity(c, 0.3f, grad, formed) - u) * c.responseRate) < 1e-6f);
    const SdfSample lacking{10.f * c.fillLength, Vec3f(1, 0, 0)};
    const Vec3f in = controlForce(c, -0.2f, grad, c.restDensity, n, u, lacking);
    CHECK(length(in - (arrivalVelocity(c, -0.2f, grad, lacking) - u) * c.responseRate) < 1e-6f);
}

TEST_CASE("control.rest_share below 1: a box whose faces lie on the fill's outer layer settles sooner", "[arrival]") {
    // A sphere grown into a box 0.4 m beside it whose faces lie 3 mm outside the fill's outer
    // layer (5 cm spacing): the fill's IoU is ~0.97, and the cloud's packed outer layer spills
    // past the faces until pressure has moved it in, which the steering to rest slows down.
    const float m = 0.028f;
    const TargetSpec t =
        TargetSpec::at(0, ShapeSpec::box(Vec3f(0.55f - m, -0.3f - m, -0.3f - m), Vec3f(1.15f + m, 0.3f + m, 0.3f + m)));
    Scene sc = testutil::quietScene({ShapeSpec::sphere(Vec3f(0, 0, 0), 0.4f)}, {t}, 240, 0.05f);
    sc.params.set("sdf.resolution", "64");
    const RunSummary d = runScene(sc, RunOptions());
    sc.params.set("control.rest_share", "0.625");
    const RunSummary r = runScene(sc, RunOptions());
    const double ceiling = ceilingOf(sc);
    const double a = d.frames.back().metrics.iou, b = r.frames.back().metrics.iou;
    INFO("ceiling " << ceiling << ", IoU at frame 240: rest_share 1 " << a << ", 0.625 " << b);
    CHECK(b > a + 0.03);
    CHECK(b >= 0.87 * ceiling);  // the default's cloud reaches 0.82 of it by frame 240
    CHECK(overshoot(iouOf(r)) <= 0.02);
    CHECK(r.frames.back().metrics.count == d.frames.back().metrics.count);
}

TEST_CASE("The travel speed covers the distance in control.travel_share of the time left", "[arrival]") {
    ParamSet p;
    const float share = float(p.getFloat("control.travel_share"));
    bool late = true;
    // 1.2 m in 4 s: at the default share (0.5) 0.6 m/s, at 0.3 twice as fast as at 0.6.
    CHECK(approachSpeedFor(1.2f, 4.f, share, 0.1f, 3.f, &late) == Approx(1.2f / (share * 4.f)));
    CHECK_FALSE(late);
    CHECK(approachSpeedFor(1.2f, 4.f, 0.3f, 0.1f, 3.f) == Approx(2.f * approachSpeedFor(1.2f, 4.f, 0.6f, 0.1f, 3.f)));
    // Clamped: at least the minimum however long the shot; at most the maximum, and late then.
    CHECK(approachSpeedFor(0.1f, 100.f, share, 0.3f, 3.f) == Approx(0.3f));
    CHECK(approachSpeedFor(12.f, 2.f, share, 0.3f, 3.f, &late) == Approx(3.f));
    CHECK(late);
}

TEST_CASE("The fill speed covers the target's radius in the time travel leaves", "[arrival]") {
    ParamSet p;
    const float share = float(p.getFloat("control.travel_share"));
    const float floor = float(p.getFloat("control.fill_speed"));
    // 8000 lattice points at 5 cm: 1 m^3, a sphere of radius 0.620 m.
    const float radius = std::cbrt(3.f / (4.f * 3.14159265f));
    // In 2 s, (1 - share) of them to form it: 0.62 m/s at the default share.
    CHECK(fillSpeedFor(8000, 0.05f, 2.f, share, floor, 3.f) == Approx(radius / ((1.f - share) * 2.f)));
    // A target of a14's size (6373 points at 5 cm, 0.8 m^3) in 240 frames fills at control.fill_speed.
    CHECK(fillSpeedFor(6373, 0.05f, 8.f, share, floor, 3.f) == Approx(floor));
    // At most the cap, unless control.fill_speed is above it; no time left to form: the cap.
    CHECK(fillSpeedFor(8000, 0.05f, 0.1f, share, floor, 3.f) == Approx(3.f));
    CHECK(fillSpeedFor(8000, 0.05f, 0.1f, share, 4.f, 3.f) == Approx(4.f));
    CHECK(fillSpeedFor(8000, 0.05f, 2.f, 1.f, floor, 3.f) == Approx(3.f));
    CHECK(fillSpeedFor(0, 0.05f, 2.f, share, floor, 3.f) == Approx(floor));
    CHECK(fillSpeedFor(8000, 0.05f, 2.f, share, 0.f, 3.f) == 0.f);  // no fill drive stays none
}

TEST_CASE("Arrival: a large target in a short shot is formed by its arrival frame", "[arrival]") {
    // Two boxes beside the project's cumulus (1.6 m^3, 2.2 m wide, 1.2 m tall) in a 2 s shot:
    // the cloud arrives at the cumulus' flanks at 1.3 m/s and must spread through it and up
    // into its towers in the second half (with a fill at 0.3 m/s it reaches 0.67 of the
    // ceiling by then).
    ShapeSpec cloud;
    cloud.kind = ShapeSpec::Kind::Mesh;
    cloud.path = std::string(CLOUD_DATA_DIR) + "/cumulus.obj";
    cloud.where = "cumulus";
    Scene sc = testutil::quietScene({ShapeSpec::box(Vec3f(-2.f, 0.f, -0.45f), Vec3f(-1.1f, 0.9f, 0.45f)),
                                     ShapeSpec::box(Vec3f(1.05f, 0.f, -0.45f), Vec3f(1.95f, 0.9f, 0.45f))},
                                    {TargetSpec::at(0, cloud)}, 60, kSpacing);
    const double ceiling = ceilingOf(sc);
    const RunSummary r = runScene(sc, RunOptions());
    REQUIRE(r.arrivals.size() == 1);
    CHECK_FALSE(r.arrivals[0].late);
    // The fill is raised above control.fill_speed for a target this large in 60 frames.
    CHECK(r.arrivals[0].fillSpeed > 1.2f * float(sc.params.getFloat("control.fill_speed")));
    const auto iou = iouOf(r);
    std::ostringstream trace;
    for (int k = 0; k <= 60; k += 10) trace << " " << k << ":" << iou[k];
    INFO("ceiling " << ceiling << ", fill at " << r.arrivals[0].fillSpeed << " m/s, IoU" << trace.str());
    CHECK(iou[60] >= 0.9 * ceiling);
    CHECK(overshoot(iou) <= 0.02);
}

TEST_CASE("The fill drive fades out where filling stalls and returns when it progresses", "[arrival]") {
    FillGuideSettings s;
    s.patienceFrames = 30.f;
    FillGuide g;
    g.insideCells = 1000;
    auto at = [&](std::size_t holes, int frame, ArrivalSteer& p) {
        g.holeCells = holes;
        return fillPatienceFor(p, g, frame, s);
    };
    ArrivalSteer p;
    p.improvedFrame = 0;
    CHECK(at(300, 0, p) == 1.f);
    CHECK(p.bestUnfilled == Approx(0.3f));
    CHECK(at(200, 10, p) == 1.f);
    CHECK(p.improvedFrame == 10);
    // Less than kFillProgress (0.5% of the cells) is no progress.
    CHECK(at(196, 20, p) == 1.f);
    CHECK(p.improvedFrame == 10);
    CHECK(at(196, 40, p) == 1.f);           // patience not yet spent
    CHECK(at(196, 55, p) == Approx(0.5f));  // fading over as many frames again
    CHECK(at(220, 70, p) == 0.f);           // more holes: still no progress, at rest
    CHECK(at(100, 80, p) == 1.f);           // filling resumed
    CHECK(p.improvedFrame == 80);
    // control.fill_patience = 0: never fades.
    s.patienceFrames = 0.f;
    CHECK(at(100, 500, p) == 1.f);
}

TEST_CASE("The fill drive fades out before a target's last settle frames, when the shot has time for it", "[arrival]") {
    // control.settle_time: 1 until 1.5 settles before the end, 0 from one settle before it,
    // read at the last frame the guide drives (rebuilt every 4 frames here).
    CHECK(settleShareFor(100, 240, 60.f, 4) == 1.f);
    CHECK(settleShareFor(146, 240, 60.f, 4) == 1.f);
    CHECK(settleShareFor(161, 240, 60.f, 4) == Approx(0.5f));
    CHECK(settleShareFor(176, 240, 60.f, 4) == 0.f);
    CHECK(settleShareFor(239, 240, 60.f, 4) == 0.f);
    CHECK(settleShareFor(239, 240, 0.f, 4) == 1.f);  // 0: the fill runs to the end
    for (int f = 140; f < 180; f += 4) CHECK(settleShareFor(f + 4, 240, 60.f, 4) <= settleShareFor(f, 240, 60.f, 4));

    // In the settle a nearly formed target (under slowFraction unfilled) comes to rest, one
    // that lacks more fills on at full speed.
    FillGuideSettings s;
    FillGuide g;
    g.field = std::make_shared<SdfField>();
    g.insideCells = 1000;
    g.holeCells = 50;
    const float open = fillScaleFor(g, s, 1.f);
    CHECK(open == Approx((0.05f - s.formedFraction) / (s.slowFraction - s.formedFraction)));
    CHECK(fillScaleFor(g, s, 0.5f) < open);
    CHECK(fillScaleFor(g, s, 0.f) == 0.f);
    g.holeCells = 150;
    CHECK(fillScaleFor(g, s, 0.f) == 1.f);

    // The settle takes the time the fill does not need: a 2.2 m^3 target filled at 0.5 m/s
    // (radius 0.81 m, 1.6 s) in 8 s of which half are travel leaves 2.4 s, so it settles for
    // control.settle_time's 2 s; in 4 s it has 0.4 s; a fill raised to cross the target in
    // the time left (fillSpeedFor) leaves none.
    const std::size_t count = 17600;  // 2.2 m^3 at 5 cm
    const float radius = std::cbrt(3.f * 2.2f / (4.f * kPi));
    CHECK(settleSecondsFor(count, 0.05f, 8.f, 0.5f, 0.5f, 2.f) == Approx(2.f));
    CHECK(settleSecondsFor(count, 0.05f, 4.f, 0.5f, 0.5f, 2.f) == Approx(2.f - radius / 0.5f).margin(1e-3));
    const float raised = fillSpeedFor(count, 0.05f, 2.f, 0.5f, 0.5f, 3.f);
    CHECK(raised > 0.5f);
    CHECK(settleSecondsFor(count, 0.05f, 2.f, 0.5f, raised, 2.f) == Approx(0.f).margin(1e-4));
    // Frames past the target's arrival frame add to it; 0 turns it off.
    CHECK(settleSecondsFor(count, 0.05f, 2.f, 0.5f, raised, 2.f, 1.5f) == Approx(1.5f).margin(1e-4));
    CHECK(settleSecondsFor(count, 0.05f, 8.f, 0.5f, 0.5f, 0.f) == 0.f);
}

TEST_CASE("Arrival: a target whose fill never ends is at rest as its shot ends", "[arrival]") {
    // A plank thinner than two spacings: its guide keeps cells the cloud never fills, so
    // without the settle the fill stirs the cloud to the last frame.
    Scene sc = testutil::quietScene(
        {ShapeSpec::sphere(Vec3f(0, 0, 0), 0.3f)},
        {TargetSpec::at(0, ShapeSpec::box(Vec3f(0.5f, -0.6f, -0.05f), Vec3f(1.7f, 0.6f, 0.05f)))}, 150, kSpacing);
    sc.params.set("output.metrics", "true");
    auto tail = [](const RunSummary& r) {
        double peak = 0, t = 0;
        for (const auto& f : r.frames) peak = std::max(peak, f.metrics.meanMomentum);
        for (int k = 121; k <= 150; ++k) t += r.frames[k].metrics.meanMomentum / 30;
        return t / peak;
    };
    const RunSummary settled = runScene(sc, RunOptions());
    REQUIRE(settled.arrivals.size() == 1);
    // 150 frames leave the fill time to spare: most of control.settle_time's 2 s.
    CHECK(settled.arrivals[0].settle > 1.5f);
    CHECK(settled.arrivals[0].settle <= float(sc.params.getFloat("control.settle_time")));
    Scene stirring = sc;
    stirring.params.set("control.settle_time", "0");
    const RunSummary s = runScene(stirring, RunOptions());
    INFO("momentum of the last 30 frames over the peak: " << tail(settled) << " with the settle, " << tail(s)
                                                          << " without");
    CHECK(tail(settled) < 0.5 * tail(s));
    CHECK(tail(s) > 0.05);
}

TEST_CASE("A condensed particle carries its site's water fraction of the parcel's vapor", "[arrival][phase]") {
    ParamSet p;
    p.set("particles.spacing", "0.05");
    const SimSettings s = SimSettings::fromParams(p);
    // A sparse cloud (every other lattice point) inside a sphere target, air on the others.
    const auto target = std::make_shared<SdfField>(sphereSdfField(Vec3f(0, 0, 0), 0.4f, 0.15f, 40));
    ParticleStore P;
    AirParcels air;
    const float d = s.spacing;
    for (int k = -5; k <= 5; ++k)
        for (int j = -5; j <= 5; ++j)
            for (int i = -5; i <= 5; ++i) {
                const Vec3f q = Vec3f(float(i), float(j), float(k)) * d;
                if (length(q) > 0.3f) continue;
                if ((i + j + k) % 2 == 0) {
                    P.x.push_back(q);
                } else {
                    air.x.push_back(q), air.mass.push_back(s.mass), air.vapor.push_back(0.5f);
                    air.id.push_back(uint32_t(100000 + air.x.size()));
                }
            }
    const std::size_t n = P.x.size();
    P.p = P.x;
    P.v.assign(n, Vec3f(0, 0, 0));
    P.mass.assign(n, s.mass), P.water.assign(n, 0.8f), P.vapor.assign(n, 0.2f);
    P.id.resize(n);
    std::iota(P.id.begin(), P.id.end(), 0u);
    NeighborGrid g;
    const std::vector<float> rho = testutil::exactDensities(g, P, s.h);
    for (CondensedWater mode : {CondensedWater::Site, CondensedWater::Eq18}) {
        PhaseSettings ph;
        ph.condense = true;
        ph.h = s.h, ph.spacing = s.spacing, ph.restDensity = s.fluid.restDensity;
        ph.condensedWater = mode;
        // Sites against rho0 and no distance kept: the parcels beside the sparse cloud
        // condense wherever it is thin; this case reads only what they carry.
        ph.filledProfile = false;
        ph.minDistance = 0.f;
        PhaseWorkspace ws;
        ParticleStore Q = P;
        AirParcels A = air;
        uint32_t nextId = 200000;
        const PhaseStats st =
            applyPhaseTransitions(ws, ph, Q, A, rho.data(), g.neighbors(), target->view(), s.dt(), 0, nextId);
        REQUIRE(st.condensed > 0);
        std::size_t checked = 0;
        for (std::size_t i = 0; i < Q.size(); ++i) {
            if (Q.id[i] < 100000) continue;  // a particle of the sparse cloud
            ++checked;
            CHECK(Q.water[i] + Q.vapor[i] == Approx(0.5f));  // the parcel's vapor, whole
            CHECK(Q.water[i] / (Q.water[i] + Q.vapor[i]) == Approx(mode == CondensedWater::Site ? 0.8f : 0.6f * 0.8f));
        }
        CHECK(checked == st.condensed);
    }
}

TEST_CASE("Arrival runs are deterministic", "[arrival][determinism]") {
    const Scene sc = besidePair(Vec3f(0, 0, 0), 40, 30);
    const RunSummary a = runScene(sc, RunOptions()), b = runScene(sc, RunOptions());
    for (std::size_t k = 0; k < a.frames.size(); ++k) {
        INFO("frame " << k);
        CHECK(a.frames[k].metrics.iou == b.frames[k].metrics.iou);
        CHECK(a.frames[k].metrics.meanMomentum == b.frames[k].metrics.meanMomentum);
        CHECK(a.frames[k].metrics.count == b.frames[k].metrics.count);
    }
}

TEST_CASE("A target's arrival frame is checked where the scene gives it", "[arrival][bad-input]") {
    const std::string src = R"("sources": [{"sphere": {"center": [0, 0, 0], "radius": 0.3}}], "frames": 100)";
    auto scene = [&](const std::string& targets) { return "{" + src + ", \"targets\": [" + targets + "]}"; };
    CHECK_THROWS_WITH(
        parseScene(scene(R"({"frame": 0, "arrive": 0, "sphere": {"center": [1, 0, 0], "radius": 0.3}})"), "s.json"),
        "s.json: targets[0].arrive: expected an integer frame after the target's frame (0), got 0");
    CHECK_THROWS_WITH(
        parseScene(scene(R"({"frame": 0, "arrive": 120, "sphere": {"center": [1, 0, 0], "radius": 0.3}})"), "s.json")
            .validate(),
        "s.json: targets[0].arrive: arrival frame 120 is beyond 'frames' = 100");
    CHECK_THROWS_WITH(parseScene(scene(R"({"frame": 0, "arrive": 60, "sphere": {"center": [1, 0, 0], "radius": 0.3}},
                       {"frame": 50, "sphere": {"center": [2, 0, 0], "radius": 0.3}})"),
                                 "s.json")
                          .validate(),
                      "s.json: targets[0].arrive: arrival frame 60 is after the next target's frame 50");
    const Scene ok =
        parseScene(scene(R"({"frame": 0, "arrive": 60, "sphere": {"center": [1, 0, 0], "radius": 0.3}})"), "s.json");
    CHECK(ok.targets.front().arrive == 60);
    CHECK(sceneFromJson(sceneToJson(ok), "record").targets.front().arrive == 60);  // checkpoints keep it
}

TEST_CASE("The steering holds a settled cloud's surface layer inside a thin target", "[arrival]") {
    // A slab five spacings thick (its outer layers are 40% of it), filled 10% above rest
    // density (at 0.97 d, as an arriving cloud is pressed together) and left 90 frames on
    // itself as the target: the pressure pushes the surface layer outward. No fill guide is
    // built here (the target counts as formed), so the steering alone holds the cloud: it aims
    // at control.surface_offset inside the surface at control.approach_rate per metre of
    // distance. Measured: defaults 0 outside; offset 0, 29%; offset 0 with approach rate 1,
    // 47% (approach rate 1 with the offset: 0).
    auto outsideShare = [](ParamSet p) {
        p.set("particles.spacing", "0.05");
        p.set("sdf.resolution", "48");
        const SimSettings s = SimSettings::fromParams(p);
        const ShapeSpec slab = ShapeSpec::box(Vec3f(-0.6f, -0.125f, -0.3f), Vec3f(0.6f, 0.125f, 0.3f));
        TargetCache cache(sdfSettingsFromParams(p));
        const auto target = cache.get(slab);
        Simulation sim(s, sampleSources({slab}, 0.97f * s.spacing, 0.2f, 1));
        sim.setTarget(target);
        for (int f = 0; f < 90; ++f) sim.advanceFrame();
        const SdfFieldView view = target->view();
        std::size_t out = 0;
        for (const Vec3f& x : sim.particles().x) out += view.sample(x).phi > 0.f;
        return double(out) / double(sim.particles().size());
    };
    const double held = outsideShare(ParamSet());
    ParamSet loose;
    loose.set("control.surface_offset", "0");
    loose.set("control.approach_rate", "1");
    loose.set("control.response_rate", "8");
    const double looseShare = outsideShare(loose);
    INFO("share of particles outside the slab: defaults " << held << ", offset 0 and approach rate 1 " << looseShare);
    CHECK(held <= 0.01);
    CHECK(looseShare > held + 0.05);
}

TEST_CASE("fluid.surface_rest below 1: the outer layer holds a fill's share, so the same cloud covers more",
          "[arrival]") {
    // With rho0 everywhere the outer layer packs until its half-empty kernel support reaches
    // rho0; measured against the filled profile (no less than 0.8 rho0) it spreads, and the
    // cloud of the fill's count reaches further into the target.
    Scene sc = besidePair(Vec3f(0, 0, 0), 150, 100);
    const RunSummary d = runScene(sc, RunOptions());  // the default, 0.95
    sc.params.set("fluid.surface_rest", "1");
    const RunSummary a = runScene(sc, RunOptions());
    sc.params.set("fluid.surface_rest", "0.8");
    const RunSummary b = runScene(sc, RunOptions());
    const Metrics &ma = a.frames.back().metrics, &mb = b.frames.back().metrics, &md = d.frames.back().metrics;
    INFO("rho0 everywhere: IoU " << ma.iou << ", coverage " << ma.coverage << ", mean " << ma.meanDensity
                                 << "; floor 0.95: IoU " << md.iou << ", coverage " << md.coverage << ", mean "
                                 << md.meanDensity << "; floor 0.8: IoU " << mb.iou << ", coverage " << mb.coverage
                                 << ", mean " << mb.meanDensity);
    CHECK(ma.count == mb.count);
    CHECK(ma.count == md.count);
    CHECK(mb.meanDensity < ma.meanDensity - 0.03);
    CHECK(md.meanDensity < ma.meanDensity);
    CHECK(mb.coverage > ma.coverage + 0.01);
    CHECK(md.coverage > ma.coverage);
    CHECK(mb.iou > ma.iou);
    CHECK(md.iou > ma.iou);
    // The profile's pass runs only where it is asked for.
    CHECK(a.times.ms.count("surface-rest") == 0);
    CHECK(b.times.ms.count("surface-rest") == 1);
    CHECK(d.times.ms.count("surface-rest") == 1);
}

TEST_CASE("The surface rest profile: the filled profile inside, no lower than its floor, rho0 once outside",
          "[arrival]") {
    const float h = 0.1f, rho0 = 1.f, ramp = 0.025f;
    for (float floorShare : {0.f, 0.8f, 1.f}) {
        CAPTURE(floorShare);
        CHECK(surfaceRestDensity(-h, h, rho0, floorShare, ramp) == Approx(1.f));
        CHECK(surfaceRestDensity(ramp, h, rho0, floorShare, ramp) == Approx(1.f));
        CHECK(surfaceRestDensity(1.f, h, rho0, floorShare, ramp) == Approx(1.f));
        const float at0 = surfaceRestDensity(0.f, h, rho0, floorShare, ramp);
        CHECK(at0 == Approx(std::max(floorShare, filledDensity(0.f, h, rho0))));
        CHECK(surfaceRestDensity(1e-6f, h, rho0, floorShare, ramp) == Approx(at0).margin(1e-4));
        float last = at0;
        for (float phi = -0.005f; phi >= -h; phi -= 0.005f) {
            const float r = surfaceRestDensity(phi, h, rho0, floorShare, ramp);
            CHECK(r >= floorShare * rho0 - 1e-6f);
            CHECK(r >= last - 1e-6f);  // deeper: no lower
            last = r;
        }
    }
    CHECK(surfaceRestDensity(0.f, h, rho0, 0.f, ramp) < 0.7f);  // the half-space's share at the surface
}

TEST_CASE("fluid.surface_rest: a lattice fill of the target stays at rest", "[arrival]") {
    // A fill's density at depth -phi is the filled profile of the target's own surface: the
    // profile pushes nothing apart in it (read at the control's offset surface instead, the
    // fill is denser than the profile at every depth and creeps: ~0.8 mm/s after 150 frames).
    const ShapeSpec box = ShapeSpec::box(Vec3f(-0.3f, -0.3f, -0.3f), Vec3f(0.3f, 0.3f, 0.3f));
    Scene sc = testutil::quietScene({box}, {TargetSpec::at(0, box)}, 150, 0.05f);
    sc.params.set("fluid.surface_rest", "0.8");
    const RunSummary r = runScene(sc, RunOptions());
    double late = 0;
    for (int k = 121; k <= 150; ++k) late += r.frames[k].metrics.meanMomentum / 30;
    const double speed = late / r.settings.mass;  // m/s
    INFO("mean speed over frames 121-150: " << speed * 1e3 << " mm/s");
    CHECK(speed < 0.5e-3);
}
