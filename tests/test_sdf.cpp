// SDF accuracy against analytic shapes, robust sign on an open mesh, and the far field.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "libcloud/geometry/mesh_query.h"
#include "libcloud/geometry/shapes.h"
#include "meshes.h"
#include "testutil.h"
#include "vdb/dense_field.h"
#include "vdb/mesh_to_sdf.h"
#include "vdb/nano_field.h"

using namespace cloud;

namespace {

float boxSdf(const openvdb::Vec3d& p, const openvdb::Vec3d& lo, const openvdb::Vec3d& hi) {
    openvdb::Vec3d c = (lo + hi) * 0.5, e = (hi - lo) * 0.5;
    openvdb::Vec3d q(std::abs(p[0] - c[0]) - e[0], std::abs(p[1] - c[1]) - e[1], std::abs(p[2] - c[2]) - e[2]);
    openvdb::Vec3d qp(std::max(q[0], 0.0), std::max(q[1], 0.0), std::max(q[2], 0.0));
    return float(qp.length() + std::min(std::max({q[0], q[1], q[2]}), 0.0));
}

// Generalized winding number (Jacobson et al. 2013) of a point: the reference inside test
// for open meshes, independent of the ray-parity vote under test.
double windingNumber(const TriMesh& m, const Vec3f& p) {
    double w = 0;
    for (const auto& t : m.triangles) {
        double a[3], b[3], c[3];
        for (int k = 0; k < 3; ++k) {
            a[k] = m.vertices[t[0]][k] - p[k];
            b[k] = m.vertices[t[1]][k] - p[k];
            c[k] = m.vertices[t[2]][k] - p[k];
        }
        auto len = [](const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
        auto dotd = [](const double* u, const double* v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; };
        double la = len(a), lb = len(b), lc = len(c);
        double det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                     a[2] * (b[0] * c[1] - b[1] * c[0]);
        double den = la * lb * lc + dotd(a, b) * lc + dotd(b, c) * la + dotd(c, a) * lb;
        w += 2.0 * std::atan2(det, den);
    }
    return w / (4.0 * M_PI);
}

// The SDF's sign at 3000 random voxels of the mesh's bounding box against the winding-number
// reference: at least 99% agree (ray-parity voting ignores the holes of an open mesh).
void checkSignAgainstWindingNumber(const TriMesh& mesh) {
    SdfSettings s;
    s.resolution = 64;
    SdfResult r = meshToSdf(mesh, s);
    // Sample voxels of the mesh's bounding box.
    Vec3f lo = mesh.boundsMin(), hi = mesh.boundsMax();
    std::mt19937 rng(7);
    const int samples = 3000;
    std::vector<openvdb::Coord> coords(samples);
    for (auto& c : coords) {
        openvdb::Vec3d p(std::uniform_real_distribution<float>(lo.x, hi.x)(rng),
                         std::uniform_real_distribution<float>(lo.y, hi.y)(rng),
                         std::uniform_real_distribution<float>(lo.z, hi.z)(rng));
        c = r.sdf->transform().worldToIndexNodeCentered(p);
    }
    auto acc = r.sdf->getConstAccessor();
    std::vector<float> phi(samples);
    for (int i = 0; i < samples; ++i) phi[i] = acc.getValue(coords[i]);
    const int agree = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, samples), 0,
        [&](const tbb::blocked_range<int>& rr, int acc0) {
            for (int i = rr.begin(); i < rr.end(); ++i) {
                openvdb::Vec3d p = r.sdf->indexToWorld(coords[i]);
                const bool ref = std::abs(windingNumber(mesh, Vec3f(float(p[0]), float(p[1]), float(p[2])))) > 0.5;
                acc0 += ref == (phi[i] < 0);
            }
            return acc0;
        },
        std::plus<int>());
    INFO(agree << " of " << samples << " voxels agree; " << r.fallbackVoxels << " needed the fallback");
    CHECK(agree >= int(0.99 * samples));
}

}  // namespace

TEST_CASE("SDF of an analytic sphere: distance within half a voxel, unit gradient along the normal", "[sdf]") {
    const float R = 1.f;
    TriMesh mesh = makeIcosphere(R, 4);
    const float facet = icosphereFacetError(mesh, R);
    SdfSettings s;
    s.resolution = 64;
    SdfResult r = meshToSdf(mesh, s);
    const double vs = r.sdf->voxelSize()[0];
    const double band = s.halfWidth * vs;
    REQUIRE(vs == Approx(2.0 / 64));
    INFO("faceting error " << facet << " m, voxel " << vs << " m");
    int inBand = 0, badDist = 0, badUnit = 0, badDir = 0;
    double worstDir = 0;
    auto gacc = r.gradient->getConstAccessor();
    for (auto it = r.sdf->cbeginValueOn(); it; ++it) {
        openvdb::Vec3d p = r.sdf->indexToWorld(it.getCoord());
        const double exact = p.length() - R;
        if (std::abs(exact) >= band) continue;
        ++inBand;
        if (std::abs(*it - exact) > 0.5 * vs + facet) ++badDist;
        openvdb::Vec3f g = gacc.getValue(it.getCoord());
        if (std::abs(g.length() - 1.f) > 1e-3f) ++badUnit;
        const double cosA = g.dot(openvdb::Vec3f(p / p.length()));
        const double deg = std::acos(std::min(1.0, cosA)) * 180.0 / M_PI;
        worstDir = std::max(worstDir, deg);
        if (deg > 5.0) ++badDir;
    }
    INFO("band voxels " << inBand << ", worst direction error " << worstDir << " deg");
    REQUIRE(inBand > 10000);
    CHECK(badDist == 0);
    CHECK(badUnit == 0);
    CHECK(badDir == 0);
}

TEST_CASE("SDF of an analytic box: exact in the band, signed and filled everywhere in the box", "[sdf]") {
    const openvdb::Vec3d lo(-0.7, -0.5, -0.6), hi(0.8, 0.6, 0.5);
    TriMesh mesh = makeBox(Vec3f(-0.7f, -0.5f, -0.6f), Vec3f(0.8f, 0.6f, 0.5f));
    SdfSettings s;
    s.voxelSize = 0.05;
    SdfResult r = meshToSdf(mesh, s);
    const double vs = 0.05, band = s.halfWidth * vs;
    int inBand = 0, badBand = 0, wrongSign = 0, total = 0;
    double worstFar = 0;
    for (auto it = r.sdf->cbeginValueOn(); it; ++it) {
        openvdb::Vec3d p = r.sdf->indexToWorld(it.getCoord());
        const double exact = boxSdf(p, lo, hi);
        ++total;
        if (std::abs(exact) > 0.5 * vs && (exact < 0) != (*it < 0)) ++wrongSign;
        if (std::abs(exact) < band) {
            ++inBand;
            if (std::abs(*it - exact) > 0.5 * vs) ++badBand;
        } else {
            worstFar = std::max(worstFar, std::abs(*it - exact));
        }
    }
    INFO("worst error beyond the band (fast sweeping) " << worstFar / vs << " voxels");
    REQUIRE(inBand > 1000);
    CHECK(badBand == 0);
    CHECK(wrongSign == 0);
    // The box is dense: every voxel of the active bounding box is active.
    CHECK(double(total) == double(r.sdf->evalActiveVoxelBoundingBox().volume()));
    // First-order fast sweeping beyond the band: within 1.5 voxels of exact.
    CHECK(worstFar < 1.5 * vs);
}

TEST_CASE("SDF of a torus (genus 1): the hole outside and distances within half a voxel of exact", "[sdf]") {
    const float R = 0.6f, r = 0.2f;
    const TriMesh mesh = makeTorus(R, r, 192, 64);
    const auto topo = testutil::topology(mesh);
    CHECK(topo.boundaryEdges == 0);
    CHECK(topo.nonManifoldEdges == 0);
    CHECK(topo.euler() == 0);  // V - E + F = 2 - 2g: genus 1
    CHECK(mesh.signedVolume() == Approx(2 * M_PI * M_PI * R * r * r).epsilon(0.01));
    // Faceting: the polygon rings lie inside the circles they approximate by at most this.
    const double facet = r * (1 - std::cos(M_PI / 64)) + (R + r) * (1 - std::cos(M_PI / 192));
    SdfSettings s;
    s.resolution = 64;
    SdfResult res = meshToSdf(mesh, s);
    const double vs = res.sdf->voxelSize()[0], band = s.halfWidth * vs;
    int inBand = 0, badDist = 0, wrongSign = 0;
    for (auto it = res.sdf->cbeginValueOn(); it; ++it) {
        const openvdb::Vec3d p = res.sdf->indexToWorld(it.getCoord());
        const double exact = std::hypot(std::hypot(p[0], p[2]) - R, p[1]) - r;
        if (std::abs(exact) > 0.5 * vs && (exact < 0) != (*it < 0)) ++wrongSign;
        if (std::abs(exact) >= band) continue;
        ++inBand;
        if (std::abs(*it - exact) > 0.5 * vs + facet) ++badDist;
    }
    REQUIRE(inBand > 10000);
    CHECK(badDist == 0);
    CHECK(wrongSign == 0);
    auto acc = res.sdf->getConstAccessor();
    CHECK(acc.getValue(res.sdf->transform().worldToIndexNodeCentered(openvdb::Vec3d(0, 0, 0))) > 0);  // the hole
    CHECK(acc.getValue(res.sdf->transform().worldToIndexNodeCentered(openvdb::Vec3d(R, 0, 0))) < 0);  // the tube
}

TEST_CASE("The open Stanford bunny gets the interior of the winding-number reference", "[sdf][meshes]") {
    const std::string path = testutil::optionalMesh("stanford-bunny.obj");
    if (path.empty()) return;
    const TriMesh mesh = loadMesh(path);
    CHECK(testutil::topology(mesh).boundaryLoops == 5);
    checkSignAgainstWindingNumber(mesh);
}

TEST_CASE("The optional meshes are found at run time: $CLOUD_MESH_DIR first then ../shared beside the source tree",
          "[sdf][lookup]") {
    const char* saved = std::getenv("CLOUD_MESH_DIR");
    const std::string before = saved ? saved : "";
    testutil::TempDir dir("meshdir");
    ::setenv("CLOUD_MESH_DIR", dir.path.c_str(), 1);
    CHECK(testutil::meshDir() == dir.path.string());
    CHECK(testutil::findMesh("m.obj").empty());
    testutil::writeText(dir / "m.obj", "v 0 0 0\n");
    CHECK(testutil::findMesh("m.obj") == dir / "m.obj");
    ::unsetenv("CLOUD_MESH_DIR");
    const std::filesystem::path beside = std::filesystem::path(CLOUD_SOURCE_DIR) / "../shared/data/meshes";
    CHECK(testutil::meshDir() == (std::filesystem::is_directory(beside) ? beside.lexically_normal().string() : ""));
    if (saved) ::setenv("CLOUD_MESH_DIR", before.c_str(), 1);
}

TEST_CASE("An open procedural mesh (five holes in its base) gets the interior of the winding-number reference",
          "[sdf]") {
    // A stand-in for the scanned bunny (five holes in its base): an icosphere with five holes cut.
    const TriMesh closed = makeIcosphere(0.08f, 5, Vec3f(0, 0.11f, 0));
    std::vector<Vec3f> holes;
    for (int k = 0; k < 5; ++k) {
        const float a = float(k) * 2.f * float(M_PI) / 5.f;
        holes.push_back(Vec3f(0.04f * std::cos(a), 0.11f - 0.068f, 0.04f * std::sin(a)));
    }
    const TriMesh mesh = cutHoles(closed, holes, 0.012f);
    const auto topo = testutil::topology(mesh);
    INFO(topo.boundaryEdges << " boundary edges in " << topo.boundaryLoops << " loops");
    REQUIRE(topo.boundaryEdges > 0);
    CHECK(topo.boundaryLoops == 5);
    CHECK(topo.nonManifoldEdges == 0);
    CHECK(mesh.triangles.size() < closed.triangles.size());
    checkSignAgainstWindingNumber(mesh);
}

TEST_CASE("The inside test agrees with parity on a closed mesh and ignores lattice alignment", "[sdf]") {
    // A box whose faces lie exactly on lattice planes: the worst case for ray parity.
    TriMesh mesh = makeBox(Vec3f(0, 0, 0), Vec3f(1, 1, 1));
    MeshQuery t(mesh);
    const int n[3] = {11, 11, 11};
    auto in = t.classifyLattice(Vec3f(-0.25f, -0.25f, -0.25f), 0.15f, n);
    int wrong = 0;
    for (int k = 0; k < 11; ++k)
        for (int j = 0; j < 11; ++j)
            for (int i = 0; i < 11; ++i) {
                Vec3f p = Vec3f(-0.25f, -0.25f, -0.25f) + Vec3f(float(i), float(j), float(k)) * 0.15f;
                bool exact = p.x > 0 && p.x < 1 && p.y > 0 && p.y < 1 && p.z > 0 && p.z < 1;
                wrong += in[i + 11 * (j + 11 * k)] != exact;
            }
    CHECK(wrong == 0);
    CHECK(t.inside(Vec3f(0.5f, 0.5f, 0.5f)));
    CHECK_FALSE(t.inside(Vec3f(1.5f, 0.5f, 0.5f)));
}

TEST_CASE("Far field: finite distance and a direction toward the shape at 10x its size", "[sdf]") {
    TriMesh mesh = makeIcosphere(0.5f, 3, Vec3f(1, 2, 3));
    SdfSettings s;
    s.resolution = 32;
    SdfResult r = meshToSdf(mesh, s);
    SdfField f = toDenseField(*r.sdf, r.gradient.get());
    SdfFieldView v = f.view();
    const Vec3f c(1, 2, 3);
    const Vec3f dirs[] = {{1, 0, 0}, {0, -1, 0}, {0.6f, 0.8f, 0}, {-0.48f, 0.6f, 0.64f}, {0.577f, -0.577f, 0.577f}};
    for (Vec3f d : dirs) {
        d = d / length(d);
        const float dist = 10.f * 1.0f;  // 10x the shape's size (diameter 1 m)
        Vec3f p = c + d * dist;
        SdfSample smp = v.sample(p);
        INFO("direction " << d.x << "," << d.y << "," << d.z << " phi " << smp.phi);
        REQUIRE(std::isfinite(smp.phi));
        REQUIRE(isFinite(smp.grad));
        // -grad points toward the shape.
        CHECK(dot(-smp.grad, (c - p) / length(c - p)) > 0.9f);
        CHECK(smp.phi == Approx(dist - 0.5f).epsilon(0.1));
    }
    // Inside, the gradient points outward and phi is negative.
    SdfSample in = v.sample(c + Vec3f(0.2f, 0, 0));
    CHECK(in.phi < 0);
    CHECK(in.grad.x > 0.9f);
}

TEST_CASE("The target read through NanoVDB trees gives the dense field's bits, inside, outside and far away",
          "[sdf][nanovdb]") {
    // libcloud/geometry/sdf_nano.h: the same sampler over the same voxels, found through a NanoVDB
    // ReadAccessor instead of an array index (what bench_gpu --sdf times on the device).
    TriMesh mesh = makeIcosphere(0.5f, 3, Vec3f(1, 2, 3));
    SdfSettings s;
    s.resolution = 40;  // a box that is not a multiple of NanoVDB's 8^3 leaves
    SdfResult r = meshToSdf(mesh, s);
    const SdfField f = toDenseField(*r.sdf, r.gradient.get());
    REQUIRE(f.n[0] % 8 != 0);
    const NanoSdfBytes nano = toNanoSdf(f);
    REQUIRE(!nano.grad.empty());
    const NanoSdfView nv = nanoSdfView(f, nano.phi.data(), nano.grad.data());
    REQUIRE(nv.phi->isLevelSet());
    CHECK(nv.phi->activeVoxelCount() == uint64_t(f.n[0]) * f.n[1] * f.n[2]);
    const SdfFieldView dv = f.view();
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    const Vec3f lo = dv.boxMin(), hi = dv.boxMax(), mid = (lo + hi) * 0.5f, half = (hi - lo) * 0.5f;
    int differ = 0, inside = 0;
    for (int t = 0; t < 20000; ++t) {
        // 3x the box: voxel corners, the box's faces (clamped indices) and the far field.
        const float scale = t % 4 == 0 ? 3.f : 1.f;
        const Vec3f p = mid + Vec3f(u(rng) * half.x, u(rng) * half.y, u(rng) * half.z) * scale;
        const SdfSample a = dv.sample(p), b = nv.sample(p);
        inside += a.phi < 0.f;
        differ += !(a.phi == b.phi && a.grad.x == b.grad.x && a.grad.y == b.grad.y && a.grad.z == b.grad.z);
    }
    CHECK(inside > 1000);
    CHECK(differ == 0);
    // The last voxel of the box and beyond: the index clamp reads only voxels of the box.
    const SdfSample a = dv.sample(hi), b = nv.sample(hi);
    CHECK(a.phi == b.phi);
    // A field without a gradient: distances alike, the gradient from neither grid.
    SdfField g = f;
    g.grad.clear();
    const NanoSdfBytes ng = toNanoSdf(g);
    CHECK(ng.grad.empty());
    const NanoSdfView gv = nanoSdfView(g, ng.phi.data(), nullptr);
    CHECK(gv.sample(mid).phi == g.view().sample(mid).phi);
}
