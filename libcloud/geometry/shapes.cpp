#include "libcloud/geometry/shapes.h"

#include <cmath>
#include <cstdint>
#include <map>
#include <utility>

#include "libcloud/core/error.h"

namespace cloud {

TriMesh makeIcosphere(float radius, int subdivisions, const Vec3f& centre) {
    if (!(radius > 0)) CLOUD_THROW(ValueError, "sphere radius " << radius << " must be > 0 m");
    if (subdivisions < 0 || subdivisions > 8)
        CLOUD_THROW(ValueError, "sphere subdivisions " << subdivisions << " must be in [0, 8]");
    const float t = (1.f + std::sqrt(5.f)) / 2.f;
    std::vector<Vec3f> v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                            {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
    for (auto& p : v) p = p / length(p);
    std::vector<std::array<uint32_t, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                              {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                              {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                              {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (int s = 0; s < subdivisions; ++s) {
        std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
        auto midpoint = [&](uint32_t a, uint32_t b) {
            auto key = std::make_pair(std::min(a, b), std::max(a, b));
            auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            Vec3f m = (v[a] + v[b]) * 0.5f;
            v.push_back(m / length(m));
            return mid[key] = uint32_t(v.size() - 1);
        };
        std::vector<std::array<uint32_t, 3>> nf;
        nf.reserve(f.size() * 4);
        for (auto& tri : f) {
            uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
            nf.push_back({tri[0], a, c});
            nf.push_back({tri[1], b, a});
            nf.push_back({tri[2], c, b});
            nf.push_back({a, b, c});
        }
        f.swap(nf);
    }
    TriMesh m;
    m.vertices.reserve(v.size());
    for (auto& p : v) m.vertices.push_back(centre + p * radius);
    m.triangles = std::move(f);
    return m;
}

namespace {

// The sweeps below use double-precision points (curve derivatives by central differences).
DVec3 cross(const DVec3& a, const DVec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double length(const DVec3& a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

// A closed tube of `radius` around the closed curve `curve` (t in [0, 2 pi)): rings on the
// curve's Frenet frame (periodic, so the tube closes without a seam twist), faces turned
// outward. The curve must have nonzero curvature everywhere.
template <class Curve>
TriMesh sweepTube(Curve curve, float radius, int segments, int sides) {
    const double twoPi = 2.0 * M_PI, dt = 1e-4;
    TriMesh m;
    m.vertices.reserve(std::size_t(segments) * sides);
    for (int i = 0; i < segments; ++i) {
        const double t = twoPi * i / segments;
        const DVec3 c = curve(t), cp = curve(t + dt), cm = curve(t - dt);
        const DVec3 d1 = (cp - cm) / (2 * dt), d2 = (cp - c * 2.0 + cm) / (dt * dt);
        const DVec3 T = d1 / length(d1);
        DVec3 B = cross(d1, d2);
        B = B / length(B);
        const DVec3 N = cross(B, T);
        for (int j = 0; j < sides; ++j) {
            const double a = twoPi * j / sides;
            const DVec3 p = c + (N * std::cos(a) + B * std::sin(a)) * double(radius);
            m.vertices.emplace_back(float(p.x), float(p.y), float(p.z));
        }
    }
    auto id = [&](int i, int j) { return uint32_t((i % segments) * sides + (j % sides)); };
    m.triangles.reserve(std::size_t(2) * segments * sides);
    for (int i = 0; i < segments; ++i)
        for (int j = 0; j < sides; ++j) {
            m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    if (m.signedVolume() < 0) m.flip();
    return m;
}

void checkTubeCounts(const char* what, int segments, int sides) {
    if (segments < 3 || sides < 3)
        CLOUD_THROW(ValueError, what << ": segments " << segments << " and sides " << sides << " must be >= 3");
}

}  // namespace

TriMesh makeTorus(float majorRadius, float minorRadius, int segments, int sides, const Vec3f& centre) {
    if (!(minorRadius > 0 && minorRadius < majorRadius))
        CLOUD_THROW(ValueError,
                    "torus radii " << majorRadius << " and " << minorRadius << " m: need 0 < minor < major");
    checkTubeCounts("torus", segments, sides);
    const DVec3 c0{centre.x, centre.y, centre.z};
    return sweepTube(
        [&](double t) {
            return c0 + DVec3{std::cos(t), 0, std::sin(t)} * double(majorRadius);
        },
        minorRadius, segments, sides);
}

TriMesh makeTrefoilTube(float radius, int segments, int sides) {
    if (!(radius > 0 && radius < 0.6f))
        CLOUD_THROW(ValueError, "trefoil tube radius " << radius << " must be in (0, 0.6)");
    checkTubeCounts("trefoil tube", segments, sides);
    return sweepTube(
        [](double t) {
            return DVec3{std::sin(t) + 2 * std::sin(2 * t), std::cos(t) - 2 * std::cos(2 * t), -std::sin(3 * t)};
        },
        radius, segments, sides);
}

TriMesh cutHoles(const TriMesh& mesh, const std::vector<Vec3f>& centres, float holeRadius) {
    if (!(holeRadius > 0)) CLOUD_THROW(ValueError, "hole radius " << holeRadius << " must be > 0 m");
    TriMesh out;
    out.source = mesh.source;
    std::vector<uint32_t> remap(mesh.vertices.size(), UINT32_MAX);
    for (const auto& t : mesh.triangles) {
        const Vec3f g = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.f;
        bool inHole = false;
        for (const auto& c : centres) inHole = inHole || length(g - c) < holeRadius;
        if (inHole) continue;
        std::array<uint32_t, 3> nt;
        for (int k = 0; k < 3; ++k) {
            if (remap[t[k]] == UINT32_MAX) {
                remap[t[k]] = uint32_t(out.vertices.size());
                out.vertices.push_back(mesh.vertices[t[k]]);
            }
            nt[k] = remap[t[k]];
        }
        out.triangles.push_back(nt);
    }
    if (out.triangles.size() == mesh.triangles.size() || out.triangles.empty())
        CLOUD_THROW(ValueError, "cutHoles: " << (out.triangles.empty() ? "every" : "no") << " triangle lies within "
                                             << holeRadius << " m of a hole centre");
    return out;
}

TriMesh makeBox(const Vec3f& lo, const Vec3f& hi) {
    if (!(hi.x > lo.x && hi.y > lo.y && hi.z > lo.z)) CLOUD_THROW(ValueError, "box max must exceed min on every axis");
    TriMesh m;
    for (int k = 0; k < 8; ++k) m.vertices.emplace_back(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z);
    // Faces as quads (outward, counter-clockwise), split into two triangles each.
    const int q[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (auto& f : q) {
        m.triangles.push_back({uint32_t(f[0]), uint32_t(f[1]), uint32_t(f[2])});
        m.triangles.push_back({uint32_t(f[0]), uint32_t(f[2]), uint32_t(f[3])});
    }
    return m;
}

float icosphereFacetError(const TriMesh& mesh, float radius, const Vec3f& centre) {
    float worst = 0.f;
    for (const auto& t : mesh.triangles) {
        Vec3f a = mesh.vertices[t[0]] - centre, b = mesh.vertices[t[1]] - centre, c = mesh.vertices[t[2]] - centre;
        Vec3f n = cross(b - a, c - a);
        n = n / length(n);
        float planeDist = std::fabs(dot(n, a));  // the face's closest point to the centre is inside it
        worst = std::max(worst, radius - planeDist);
    }
    return worst;
}

SdfField sphereSdfField(const Vec3f& c, float r, float halfWidth, int res) {
    if (res < 2 || !(halfWidth > 0))
        CLOUD_THROW(ValueError, "sphere field: " << res << " voxels, half-width " << halfWidth);
    SdfField f;
    f.voxel = 2 * halfWidth / float(res - 1);
    f.origin = c - Vec3f(halfWidth, halfWidth, halfWidth);
    f.n[0] = f.n[1] = f.n[2] = res;
    f.phi.resize(std::size_t(res) * res * res);
    f.grad.resize(f.phi.size());
    const SdfFieldView v = f.view();
    for (int k = 0; k < res; ++k)
        for (int j = 0; j < res; ++j)
            for (int i = 0; i < res; ++i) {
                const Vec3f d = f.origin + Vec3f(float(i), float(j), float(k)) * f.voxel - c;
                const float l = length(d);
                f.phi[v.index(i, j, k)] = l - r;
                f.grad[v.index(i, j, k)] = l > 0 ? d / l : Vec3f(0, 0, 0);
            }
    return f;
}

}  // namespace cloud
