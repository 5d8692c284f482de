#include "vdb/procedural.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/error.h"

namespace cloud {

TriMesh makeCumulus(const CumulusSettings& s) {
    if (!(s.width > 0) || s.blobs < 1 || s.blobs > 1000 || s.resolution < 8 || s.resolution > 1024 || !(s.tower > 0))
        CLOUD_THROW(ValueError,
                    "cumulus: width > 0 m, blobs in [1, 1000], tower > 0, resolution in [8, 1024] expected");
    openvdb::initialize();
    std::mt19937 rng(s.seed);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    struct Ball {
        Vec3f c;
        float r;
    };
    std::vector<Ball> balls;
    const float W = s.width;
    for (int b = 0; b < s.blobs; ++b) {
        // Height fraction: the first third sit on the base, the rest heap up toward the centre.
        const float t = b < (s.blobs + 2) / 3 ? 0.f : u(rng);
        const float r = W * (0.22f - 0.10f * t) * (0.85f + 0.3f * u(rng));
        const float spread = W * (0.5f - 0.3f * t) - r * 0.5f;
        const float ang = 6.2831853f * u(rng);
        const float rad = spread * std::sqrt(u(rng));
        const float y = r * 0.55f + t * W * 0.45f * s.tower;
        balls.push_back({Vec3f(rad * std::cos(ang), y, 0.75f * rad * std::sin(ang)), r});
    }
    const float k = 0.08f * W;  // smooth-min blend radius
    auto sdf = [&](const Vec3f& p) {
        float d = 1e30f;
        for (const Ball& b : balls) {
            const float db = length(p - b.c) - b.r;
            const float hh = std::clamp(0.5f + 0.5f * (db - d) / k, 0.f, 1.f);
            d = db * (1 - hh) + d * hh - k * hh * (1 - hh);  // polynomial smooth min
        }
        return std::max(d, -p.y);  // flat base at y = 0
    };
    Vec3f lo(1e30f, 0, 1e30f), hi(-1e30f, -1e30f, -1e30f);
    for (const Ball& b : balls) {
        lo = vmin(lo, b.c - Vec3f(b.r, b.r, b.r) - Vec3f(k, k, k));
        hi = vmax(hi, b.c + Vec3f(b.r, b.r, b.r) + Vec3f(k, k, k));
    }
    lo.y = -0.05f * W;
    const float vs = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z}) / s.resolution;
    openvdb::CoordBBox bb(
        openvdb::Coord(int(std::floor(lo.x / vs)) - 2, int(std::floor(lo.y / vs)) - 2, int(std::floor(lo.z / vs)) - 2),
        openvdb::Coord(int(std::ceil(hi.x / vs)) + 2, int(std::ceil(hi.y / vs)) + 2, int(std::ceil(hi.z / vs)) + 2));
    auto grid = openvdb::FloatGrid::create(3.f * vs);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    {
        auto acc = grid->getAccessor();
        for (int z = bb.min().z(); z <= bb.max().z(); ++z)
            for (int y = bb.min().y(); y <= bb.max().y(); ++y)
                for (int x = bb.min().x(); x <= bb.max().x(); ++x) {
                    const float d = sdf(Vec3f(float(x), float(y), float(z)) * vs);
                    if (std::abs(d) < 3.f * vs)
                        acc.setValue(openvdb::Coord(x, y, z), d);
                    else if (d < 0)
                        acc.setValueOff(openvdb::Coord(x, y, z), -3.f * vs);
                }
    }
    std::vector<openvdb::Vec3s> pts;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*grid, pts, tris, quads, 0.0, 0.0);
    TriMesh m;
    m.source = "cumulus(seed=" + std::to_string(s.seed) + ")";
    for (auto& p : pts) m.vertices.emplace_back(p[0], p[1], p[2]);
    for (auto& t : tris) m.triangles.push_back({t[0], t[1], t[2]});
    for (auto& q : quads) {
        m.triangles.push_back({q[0], q[1], q[2]});
        m.triangles.push_back({q[0], q[2], q[3]});
    }
    validateMesh(m);
    if (m.signedVolume() < 0) m.flip();  // outward normals
    return m;
}

}  // namespace cloud
