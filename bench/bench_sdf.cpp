// bench/bench_sdf.cpp - what SDF accuracy costs in time: mesh2sdf time and error versus
// voxel size. The error is what the simulator sees: the field sampled trilinearly (the
// SdfFieldView both backends use) at 200,000 random points of the padded bounding box,
// against the exact signed distance (analytic for the sphere; Embree closest point and
// 7-ray parity sign for a mesh). "near" = within the exact band (3 voxels of the surface),
// "far" = the rest of the box (fast-swept).
//   bench_sdf [mesh.obj] [resolutions...]     prints a Markdown table
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <random>
#include <vector>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "bench/bench_main.h"
#include "libcloud/geometry/mesh_query.h"
#include "libcloud/geometry/shapes.h"
#include "vdb/dense_field.h"
#include "vdb/mesh_to_sdf.h"

using namespace cloud;

namespace {

// Reference points: uniform in the mesh's bounding box padded by 5%, with their exact
// signed distance (analytic, or Embree closest point + 7-ray parity sign).
struct RefPoints {
    std::vector<Vec3f> p;
    std::vector<float> d;
};

template <typename ExactFn>
RefPoints makeRef(const TriMesh& mesh, size_t n, ExactFn exact) {
    RefPoints r;
    Vec3f lo = mesh.boundsMin(), hi = mesh.boundsMax(), pad = (hi - lo) * 0.05f;
    lo -= pad, hi += pad;
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    r.p.resize(n);
    r.d.resize(n);
    for (auto& q : r.p)
        q = Vec3f(lo.x + u(rng) * (hi.x - lo.x), lo.y + u(rng) * (hi.y - lo.y), lo.z + u(rng) * (hi.z - lo.z));
    tbb::parallel_for(size_t(0), n, [&](size_t i) { r.d[i] = exact(r.p[i]); });
    return r;
}

void row(const char* name, const TriMesh& mesh, int res, const RefPoints& ref) {
    SdfSettings s;
    s.resolution = res;
    s.maxMemoryGiB = 16;
    const auto t0 = std::chrono::steady_clock::now();
    SdfResult r = meshToSdf(mesh, s);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double vs = r.sdf->voxelSize()[0];
    SdfField field = toDenseField(*r.sdf, r.gradient.get(), 16.0 * (1ull << 30));
    SdfFieldView v = field.view();
    double nearMax = 0, nearSum2 = 0, farMax = 0, signErr = 0;
    size_t nearN = 0;
    for (size_t i = 0; i < ref.p.size(); ++i) {
        const double e = std::abs(double(v.sample(ref.p[i]).phi) - ref.d[i]);
        if ((v.sample(ref.p[i]).phi < 0) != (ref.d[i] < 0) && std::abs(ref.d[i]) > vs) ++signErr;
        if (std::abs(ref.d[i]) < s.halfWidth * vs)
            ++nearN, nearMax = std::max(nearMax, e), nearSum2 += e * e;
        else
            farMax = std::max(farMax, e);
    }
    std::printf("| %s | %d | %.5f | %zu | %.0f | %.2e | %.3f | %.2e | %.2e | %.0f |\n", name, res, vs,
                size_t(r.sdf->activeVoxelCount()), ms, std::sqrt(nearSum2 / std::max<size_t>(nearN, 1)),
                std::sqrt(nearSum2 / std::max<size_t>(nearN, 1)) / vs, nearMax, farMax, signErr);
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    const char* usage =
        "[MESH [RESOLUTION ...]]   mesh2sdf's error against an analytic sphere (and MESH's own distances), "
        "default resolutions 32 64 128 256\n";
    return cloud::bench::benchMain("bench_sdf", usage, argc, argv, [&] {
        std::string meshPath = argc > 1 ? argv[1] : "";
        if (!meshPath.empty()) {  // before the sphere's rows, which take a while
            std::FILE* f = std::fopen(meshPath.c_str(), "rb");
            if (!f) throw cloud::bench::BadArgument("'" + meshPath + "': no such file");
            std::fclose(f);
        }
        std::vector<int> res;
        for (int i = 2; i < argc; ++i) res.push_back(cloud::bench::parseInt("resolution", argv[i], 4, 4096));
        if (res.empty()) res = {32, 64, 128, 256};
        const size_t n = 200000;
        std::printf(
            "| shape | resolution | voxel (m) | voxels | time (ms) | near RMS err (m) | near RMS err (voxels) | "
            "near max err (m) | far max err (m) | sign errors |\n|---|---|---|---|---|---|---|---|---|---|\n");
        {
            const float R = 1.f;
            TriMesh sphere = makeIcosphere(R, 6);  // 81,920 triangles; faceting error ~7e-5 m
            RefPoints ref = makeRef(sphere, n, [&](const Vec3f& p) { return length(p) - R; });
            for (int r : res) row("sphere R=1 m", sphere, r, ref);
        }
        if (!meshPath.empty()) {
            TriMesh mesh = loadMesh(meshPath);
            MeshQuery q(mesh);
            RefPoints ref = makeRef(mesh, n, [&](const Vec3f& p) {
                const float d = q.closestDistance(p, 1e30f);
                return q.inside(p) ? -d : d;
            });
            const std::string name = meshPath.substr(meshPath.find_last_of('/') + 1);
            for (int r : res) row(name.c_str(), mesh, r, ref);
        }
        return 0;
    });
}
