// The host splat (libcloud/splat/splat.cpp, a scatter a task per tile) against splatRound over
// HostOps (libcloud/splat/splat_step.h, the device's schedule: sorted keys, a gather per voxel
// slot, a selection), which is kept as the reference: the same voxels in the same order and
// the same value bits, on clouds that exercise the bricks' and the tiles' edges.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include "libcloud/core/host_ops.h"
#include "libcloud/splat/splat.h"
#include "libcloud/splat/splat_step.h"
#include "tests/sdf_util.h"

using namespace cloud;

namespace {

struct Cloud {
    std::vector<Vec3f> x;
    std::vector<float> mass, q;
    /// A second quantity, zero on a third of the particles: its voxels are fewer than the
    /// density's, so the fields of one pass keep different voxels.
    std::vector<float> q2;
};

/// Every voxel and value bit of `got` equal to `ref`'s.
void requireSameVoxels(const SparseVoxels& got, const SparseVoxels& ref) {
    CHECK(got.voxelSize == ref.voxelSize);
    REQUIRE(got.ijk == ref.ijk);
    REQUIRE(got.value.size() == ref.value.size());
    CHECK(std::memcmp(got.value.data(), ref.value.data(), ref.value.size() * sizeof(float)) == 0);
}

/// Every voxel and value bit of splatDensity / splatQuantity equal to splatRound's.
void requireSameAsReference(const Cloud& c, float h, float vs) {
    const float rho0 = 1.2f;
    for (const bool quantity : {false, true}) {
        const float* q = quantity ? c.q.data() : nullptr;
        SparseVoxels ref;
        HostOps ops;
        splatRound(ops, c.x.data(), c.mass.data(), q, c.x.size(), h, vs, rho0, ref);
        const SparseVoxels got = quantity ? splatQuantity(c.x.data(), c.mass.data(), q, c.x.size(), h, vs, rho0)
                                          : splatDensity(c.x.data(), c.mass.data(), c.x.size(), h, vs, rho0);
        INFO(c.x.size() << " particles, h " << h << ", voxel " << vs << (quantity ? ", quantity" : ", density") << ": "
                        << ref.value.size() << " voxels in the reference, " << got.value.size() << " here");
        CHECK(got.voxelSize == vs);
        requireSameVoxels(got, ref);
    }
    // The fields of one pass (host and reference schedules) against each field's splat
    // alone, in several orders and every count.
    const float* all[3] = {nullptr, c.q.data(), c.q2.data()};
    SparseVoxels alone[3];
    for (int f = 0; f < 3; ++f) {
        HostOps ops;
        splatRound(ops, c.x.data(), c.mass.data(), all[f], c.x.size(), h, vs, rho0, alone[f]);
    }
    const int orders[][3] = {{0, 1, 2}, {2, 0, 1}, {1, 2, 0}};
    for (const auto& order : orders)
        for (int fields = 1; fields <= 3; ++fields) {
            const float* q[3] = {all[order[0]], all[order[1]], all[order[2]]};
            const std::vector<SparseVoxels> got =
                splatFields(c.x.data(), c.mass.data(), q, fields, c.x.size(), h, vs, rho0);
            SparseVoxels refs[3];
            HostOps ops;
            splatRound(ops, c.x.data(), c.mass.data(), q, fields, c.x.size(), h, vs, rho0, refs);
            REQUIRE(got.size() == std::size_t(fields));
            for (int f = 0; f < fields; ++f) {
                const SparseVoxels& want = alone[order[f]];
                INFO(c.x.size() << " particles, voxel " << vs << ": field " << order[f] << " as " << f + 1 << " of "
                                << fields << ", " << want.value.size() << " voxels alone, " << got[f].value.size()
                                << " in the pass, " << refs[f].value.size() << " in the reference's pass");
                requireSameVoxels(got[f], want);
                requireSameVoxels(refs[f], want);
            }
        }
    if (!c.x.empty()) CHECK(alone[2].value.size() < alone[0].value.size());
}

Cloud randomCloud(std::size_t n, Vec3f lo, Vec3f hi, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.f, 1.f), m(0.5f, 1.5f);
    Cloud c;
    for (std::size_t i = 0; i < n; ++i) {
        c.x.push_back(
            Vec3f(lo.x + (hi.x - lo.x) * u(rng), lo.y + (hi.y - lo.y) * u(rng), lo.z + (hi.z - lo.z) * u(rng)));
        c.mass.push_back(1e-3f * m(rng));
        c.q.push_back(m(rng) - 0.5f);
        c.q2.push_back(i % 3 == 0 ? 0.f : 2.f * m(rng));
    }
    return c;
}

void append(Cloud& a, const Cloud& b) {
    a.x.insert(a.x.end(), b.x.begin(), b.x.end());
    a.mass.insert(a.mass.end(), b.mass.begin(), b.mass.end());
    a.q.insert(a.q.end(), b.q.begin(), b.q.end());
    a.q2.insert(a.q2.end(), b.q2.begin(), b.q2.end());
}

}  // namespace

TEST_CASE("Splat: no particles, no voxels", "[splat]") {
    const Cloud c;
    const SparseVoxels v = splatDensity(c.x.data(), c.mass.data(), 0, 0.1f, 0.05f, 1.2f);
    CHECK(v.voxelSize == 0.05f);
    CHECK(v.ijk.empty());
    CHECK(v.value.empty());
    requireSameAsReference(c, 0.1f, 0.05f);
}

TEST_CASE("Splat: one particle, the reference's voxels and bits", "[splat]") {
    for (const Vec3f p : {Vec3f(0.f, 0.f, 0.f), Vec3f(0.013f, -0.27f, 1.1f), Vec3f(-0.05f, 0.05f, 0.1f)}) {
        Cloud c;
        c.x = {p}, c.mass = {1e-3f}, c.q = {0.7f}, c.q2 = {0.f};
        for (const float vs : {0.05f, 0.033f, 0.15f}) requireSameAsReference(c, 0.1f, vs);
        const SparseVoxels v = splatDensity(c.x.data(), c.mass.data(), 1, 0.1f, 0.05f, 1.2f);
        CHECK(!v.value.empty());
        CHECK(v.value.size() <= 5 * 5 * 5);
    }
}

TEST_CASE("Splat: a random cloud in random order, the reference's bits", "[splat]") {
    const Cloud c = randomCloud(4000, Vec3f(-0.3f, -0.2f, -0.25f), Vec3f(0.3f, 0.35f, 0.2f), 7);
    // h / 2 (the frames' voxel), a voxel that divides h unevenly, batches of voxels in one
    // brick (h / 4.7: 5 or 6 a side) and a voxel larger than h (cells with no voxel centre).
    for (const float vs : {0.05f, 0.037f, 0.1f / 4.7f, 0.13f}) requireSameAsReference(c, 0.1f, vs);
}

TEST_CASE("Splat: particles in many bricks far apart, on cell faces, either thread count", "[splat]") {
    Cloud c;
    // Small clumps around the origin and far from it (negative cells too), one lone particle
    // 10 m away, and a lattice of h / 2 whose particles and voxel centres sit on cell faces.
    for (int k = 0; k < 40; ++k) {
        const Vec3f o(float(k % 5) * 0.7f - 1.4f, float((k / 5) % 4) * -0.9f, float(k / 20) * 1.3f - 0.6f);
        append(c, randomCloud(60, o, o + Vec3f(0.12f, 0.2f, 0.09f), 100 + k));
    }
    append(c, randomCloud(1, Vec3f(10.f, -10.f, 10.f), Vec3f(10.01f, -9.99f, 10.01f), 3));
    Cloud lattice;
    for (int k = 0; k < 6; ++k)
        for (int j = 0; j < 6; ++j)
            for (int i = 0; i < 6; ++i) {
                lattice.x.push_back(Vec3f(float(i), float(j), float(k)) * 0.05f + Vec3f(2.f, 0.f, -1.f));
                lattice.mass.push_back(1e-3f), lattice.q.push_back(0.5f);
                lattice.q2.push_back((i + j + k) % 4 == 0 ? 0.f : 0.25f);
            }
    append(c, lattice);
    for (const int threads : {1, 2}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        for (const float vs : {0.05f, 0.04f}) requireSameAsReference(c, 0.1f, vs);
        requireSameAsReference(lattice, 0.1f, 0.05f);
    }
}

TEST_CASE("Splat: a pass of 0 or 4 fields is refused by name", "[splat]") {
    const Cloud c = randomCloud(10, Vec3f(0.f, 0.f, 0.f), Vec3f(0.1f, 0.1f, 0.1f), 5);
    const float* q[4] = {nullptr, c.q.data(), c.q2.data(), c.q.data()};
    for (const int fields : {0, 4})
        CHECK_THROWS_WITH(splatFields(c.x.data(), c.mass.data(), q, fields, c.x.size(), 0.1f, 0.05f, 1.2f),
                          "splatFields: " + std::to_string(fields) + " fields, expected 1 to 3");
}

TEST_CASE("Splat: the fields of a pass map to their arrays, and a list of 0 or 4 is refused", "[splat]") {
    const float water[1] = {0.5f}, vapor[1] = {0.25f};
    const std::vector<const float*> q =
        splatFieldArrays({SplatField::Vapor, SplatField::Density, SplatField::Liquid}, water, vapor);
    CHECK(q == std::vector<const float*>{vapor, nullptr, water});
    CHECK_THROWS_WITH(splatFieldArrays({}, water, vapor), "splat: 0 fields, expected 1 to 3");
    CHECK_THROWS_WITH(splatFieldArrays(std::vector<SplatField>(4, SplatField::Density), water, vapor),
                      "splat: 4 fields, expected 1 to 3");
}

TEST_CASE("Overlap: the interior's bits give every voxel's sampled answer, in the box and beyond", "[splat]") {
    // A ball of radius 0.3 whose field's box cuts it at x = 0.2 (phi < 0 on that face, so the
    // field continued beyond the box is negative there too), and a cloud that spills past
    // the box on every side: the voxels beyond it are sampled.
    const SdfField f = testutil::analyticField(Vec3f(-0.41f, -0.37f, -0.43f), Vec3f(0.2f, 0.39f, 0.36f), 0.02f,
                                               [](const Vec3f& p) { return length(p) - 0.3f; });
    const SdfFieldView t = f.view();
    const Cloud c = randomCloud(6000, Vec3f(-0.6f, -0.55f, -0.5f), Vec3f(0.5f, 0.6f, 0.55f), 11);
    for (const float vs : {0.05f, 0.031f}) {
        const SparseVoxels v = splatDensity(c.x.data(), c.mass.data(), c.x.size(), 0.1f, vs, 1.2f);
        const TargetInterior in = targetInterior(t, vs);
        // |B|: every lattice voxel of the box's index range [ceil(lo / vs), floor(hi / vs)] sampled.
        int a0[3], a1[3];
        for (int a = 0; a < 3; ++a)
            a0[a] = int(std::ceil(t.boxMin()[a] / vs)), a1[a] = int(std::floor(t.boxMax()[a] / vs));
        std::size_t inside = 0, beyondBox = 0, cloudVoxels = 0, both = 0;
        for (int k = a0[2]; k <= a1[2]; ++k)
            for (int j = a0[1]; j <= a1[1]; ++j)
                for (int i = a0[0]; i <= a1[0]; ++i) inside += t.phiAt(Vec3f(float(i), float(j), float(k)) * vs) < 0.f;
        const float threshold = 0.4f;
        for (std::size_t e = 0; e < v.value.size(); ++e) {
            if (!(v.value[e] > threshold)) continue;
            ++cloudVoxels;
            const auto& ijk = v.ijk[e];
            const Vec3f p = Vec3f(float(ijk[0]), float(ijk[1]), float(ijk[2])) * vs;
            const bool sampled = t.phiAt(p) < 0.f;
            CHECK(in.inside(ijk) == sampled);
            both += sampled;
            beyondBox += sampled && ijk[0] > a1[0];
        }
        INFO("voxel " << vs << ": " << inside << " inside, " << cloudVoxels << " cloud voxels, " << both
                      << " of them inside (" << beyondBox << " beyond the box)");
        CHECK(in.count == inside);
        CHECK(beyondBox > 0);
        const OverlapStats o = overlap(v, threshold, in);
        CHECK(o.targetVoxels == inside);
        CHECK(o.cloudVoxels == cloudVoxels);
        CHECK(o.both == both);
        CHECK(o.iou == Approx(double(both) / double(cloudVoxels + inside - both)));
        CHECK(o.coverage == Approx(double(both) / double(inside)));
    }
    const SparseVoxels v = splatDensity(c.x.data(), c.mass.data(), c.x.size(), 0.1f, 0.05f, 1.2f);
    CHECK_THROWS_WITH(overlap(v, 0.5f, targetInterior(t, 0.04f)),
                      "overlap: the voxels are of 0.05 m, the target's interior of 0.04 m");
    CHECK(targetInterior(SdfFieldView(), 0.05f).count == 0);
    CHECK(overlap(v, 0.5f, targetInterior(SdfFieldView(), 0.05f)).both == 0);
}
