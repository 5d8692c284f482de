#include "vdb/shapes_io.h"

#include <algorithm>
#include <cmath>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"
#include "libcloud/geometry/mesh_query.h"
#include "libcloud/core/platform.h"
#include "libcloud/geometry/shapes.h"
#include "vdb/dense_field.h"

namespace cloud {

namespace {

struct Key {
    int32_t i, j, k;
    bool operator<(const Key& o) const { return k != o.k ? k < o.k : (j != o.j ? j < o.j : i < o.i); }
    bool operator==(const Key& o) const { return i == o.i && j == o.j && k == o.k; }
};

float unitFloat(uint64_t r) { return float(r >> 40) / float(1ull << 24); }  // [0, 1)

// Lattice index range [a0, a1] of points (i + 1/2) d inside [lo, hi].
void latticeRange(float lo, float hi, float d, int& a0, int& a1) {
    a0 = int(std::ceil(lo / d - 0.5f));
    a1 = int(std::floor(hi / d - 0.5f));
}

}  // namespace

ParticleStore sampleSources(const std::vector<ShapeSpec>& shapes, float d, float jitter, uint64_t seed,
                            std::size_t maxParticles) {
    std::vector<Key> keys;
    for (const ShapeSpec& s : shapes) {
        Vec3f lo, hi;
        TriMesh mesh;
        std::shared_ptr<SdfField> field;
        if (s.kind == ShapeSpec::Kind::Mesh) {
            mesh = loadMesh(s.path, s.placement);
            lo = mesh.boundsMin(), hi = mesh.boundsMax();
        } else if (s.kind == ShapeSpec::Kind::Box) {
            lo = s.lo, hi = s.hi;
        } else if (s.kind == ShapeSpec::Kind::Sphere) {
            lo = s.centre - Vec3f(s.radius, s.radius, s.radius), hi = s.centre + Vec3f(s.radius, s.radius, s.radius);
        } else {
            field = std::make_shared<SdfField>(loadSdfField(s.path));
            field->origin += s.placement.translate;
            lo = field->view().boxMin(), hi = field->view().boxMax();
        }
        int a0[3], a1[3], n[3];
        double total = 1;
        for (int a = 0; a < 3; ++a) {
            latticeRange(lo[a], hi[a], d, a0[a], a1[a]);
            n[a] = std::max(0, a1[a] - a0[a] + 1);
            total *= n[a];
        }
        if (total > double(maxParticles) * 4)
            CLOUD_THROW(ResourceError, s.where << ": spacing " << d << " m would need up to " << total
                                               << " lattice points (limit " << maxParticles << " particles)");
        if (total == 0) continue;
        const Vec3f origin = Vec3f(float(a0[0]) + 0.5f, float(a0[1]) + 0.5f, float(a0[2]) + 0.5f) * d;
        std::vector<uint8_t> inside;
        if (s.kind == ShapeSpec::Kind::Mesh) {
            MeshQuery q(mesh);
            inside = q.classifyLattice(origin, d, n);
        } else {
            inside.resize(std::size_t(n[0]) * n[1] * n[2]);
            SdfFieldView fv = field ? field->view() : SdfFieldView();
            for (int k = 0; k < n[2]; ++k)
                for (int j = 0; j < n[1]; ++j)
                    for (int i = 0; i < n[0]; ++i) {
                        const Vec3f p = origin + Vec3f(float(i), float(j), float(k)) * d;
                        // Strictly inside by eps: lattice points on a face (a box aligned with
                        // the lattice) count as outside, here and in latticeInside alike.
                        const float eps = 1e-3f * d;
                        bool in;
                        if (s.kind == ShapeSpec::Kind::Box)
                            in = p.x > s.lo.x + eps && p.x < s.hi.x - eps && p.y > s.lo.y + eps && p.y < s.hi.y - eps &&
                                 p.z > s.lo.z + eps && p.z < s.hi.z - eps;
                        else if (s.kind == ShapeSpec::Kind::Sphere)
                            in = length(p - s.centre) < s.radius - eps;
                        else
                            in = fv.sample(p).phi < -eps;
                        inside[std::size_t(i) + std::size_t(n[0]) * (j + std::size_t(n[1]) * k)] = in;
                    }
        }
        for (int k = 0; k < n[2]; ++k)
            for (int j = 0; j < n[1]; ++j)
                for (int i = 0; i < n[0]; ++i)
                    if (inside[std::size_t(i) + std::size_t(n[0]) * (j + std::size_t(n[1]) * k)])
                        keys.push_back({a0[0] + i, a0[1] + j, a0[2] + k});
        if (keys.size() > maxParticles)
            CLOUD_THROW(ResourceError, s.where << ": sources give more than " << maxParticles
                                               << " particles at spacing " << d << " m");
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    ParticleStore P;
    P.x.resize(keys.size());
    for (std::size_t n = 0; n < keys.size(); ++n) {
        const Key& k = keys[n];
        Vec3f p = Vec3f(float(k.i) + 0.5f, float(k.j) + 0.5f, float(k.k) + 0.5f) * d;
        if (jitter > 0) {
            uint64_t r = splitmix64(seed ^ splitmix64((uint64_t(uint32_t(k.i)) << 42) ^
                                                      (uint64_t(uint32_t(k.j)) << 21) ^ uint64_t(uint32_t(k.k))));
            for (int a = 0; a < 3; ++a) {
                r = splitmix64(r);
                p[a] += (2.f * unitFloat(r) - 1.f) * jitter * d;
            }
        }
        P.x[n] = p;
    }
    return P;
}

std::vector<Vec3f> latticeInside(const SdfFieldView& f, float d) {
    std::vector<Vec3f> out;
    if (!f.valid()) return out;
    const Vec3f lo = f.boxMin(), hi = f.boxMax();
    int a0[3], a1[3];
    for (int a = 0; a < 3; ++a) latticeRange(lo[a], hi[a], d, a0[a], a1[a]);
    for (int k = a0[2]; k <= a1[2]; ++k)
        for (int j = a0[1]; j <= a1[1]; ++j)
            for (int i = a0[0]; i <= a1[0]; ++i) {
                const Vec3f p = Vec3f(float(i) + 0.5f, float(j) + 0.5f, float(k) + 0.5f) * d;
                if (f.sample(p).phi < -1e-3f * d) out.push_back(p);
            }
    return out;
}

std::shared_ptr<SdfField> buildTargetField(const ShapeSpec& s, const SdfSettings& settings) {
    const double maxBytes = settings.maxMemoryGiB * double(1ull << 30);
    if (s.kind == ShapeSpec::Kind::Vdb) {
        auto f = std::make_shared<SdfField>(loadSdfField(s.path, maxBytes));
        f->origin += s.placement.translate;
        return f;
    }
    TriMesh mesh;
    if (s.kind == ShapeSpec::Kind::Mesh)
        mesh = loadMesh(s.path, s.placement);
    else if (s.kind == ShapeSpec::Kind::Box)
        mesh = makeBox(s.lo, s.hi);
    else
        mesh = makeIcosphere(s.radius, 5, s.centre);
    if (mesh.source.empty()) mesh.source = s.where;
    SdfResult r = meshToSdf(mesh, settings);
    return std::make_shared<SdfField>(toDenseField(*r.sdf, r.gradient.get(), maxBytes));
}

std::shared_ptr<const SdfField> TargetCache::get(const ShapeSpec& shape) {
    const std::string k = shape.key();
    auto it = mCache.find(k);
    if (it != mCache.end()) return it->second;
    auto f = buildTargetField(shape, mSettings);
    mCache[k] = f;
    return f;
}

}  // namespace cloud
