#include "vdb/coverage.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "libcloud/core/error.h"

namespace cloud {

void interiorBounds(const SdfFieldView& t, Vec3f& lo, Vec3f& hi) {
    lo = Vec3f(1e30f, 1e30f, 1e30f), hi = Vec3f(-1e30f, -1e30f, -1e30f);
    for (int k = 0; k < t.n[2]; ++k)
        for (int j = 0; j < t.n[1]; ++j)
            for (int i = 0; i < t.n[0]; ++i)
                if (t.phi[t.index(i, j, k)] < 0.f) {
                    const Vec3f p = t.origin + Vec3f(float(i), float(j), float(k)) * t.voxel;
                    lo = vmin(lo, p), hi = vmax(hi, p);
                }
    if (lo.x > hi.x) CLOUD_THROW(ValueError, "coverage: the target has no interior voxel");
}

std::vector<RegionCoverage> regionCoverage(const openvdb::FloatGrid& density, const SdfFieldView& target,
                                           const std::vector<CoverageRegion>& regions, float threshold) {
    Vec3f blo, bhi;
    interiorBounds(target, blo, bhi);
    // Voxels are read through the grid's transform: a frame of a scene away from the origin
    // carries the scene's origin as a translation.
    const openvdb::math::Transform& xf = density.transform();
    auto acc = density.getConstAccessor();
    std::vector<RegionCoverage> out;
    for (const auto& r : regions) {
        RegionCoverage c;
        c.name = r.name;
        for (int a = 0; a < 3; ++a) {
            c.lo[a] = blo[a] + r.lo[a] * (bhi[a] - blo[a]);
            c.hi[a] = blo[a] + r.hi[a] * (bhi[a] - blo[a]);
        }
        const openvdb::Vec3d ilo = xf.worldToIndex(openvdb::Vec3d(c.lo.x, c.lo.y, c.lo.z));
        const openvdb::Vec3d ihi = xf.worldToIndex(openvdb::Vec3d(c.hi.x, c.hi.y, c.hi.z));
        int i0[3], i1[3];
        for (int a = 0; a < 3; ++a)
            i0[a] = int(std::ceil(std::min(ilo[a], ihi[a]))), i1[a] = int(std::floor(std::max(ilo[a], ihi[a])));
        for (int k = i0[2]; k <= i1[2]; ++k)
            for (int j = i0[1]; j <= i1[1]; ++j)
                for (int i = i0[0]; i <= i1[0]; ++i) {
                    const openvdb::Vec3d w = xf.indexToWorld(openvdb::Coord(i, j, k));
                    const Vec3f p(float(w.x()), float(w.y()), float(w.z()));
                    if (!(target.sample(p).phi < 0.f)) continue;
                    ++c.targetVoxels;
                    if (acc.getValue(openvdb::Coord(i, j, k)) > threshold) ++c.filled;
                }
        out.push_back(c);
    }
    return out;
}

CoverageRegion parseCoverageRegion(const std::string& text) {
    CoverageRegion r;
    const auto eq = text.find('=');
    auto fail = [&]() {
        CLOUD_THROW(ValueError, "region '" << text
                                           << "': expected NAME=x0,y0,z0,x1,y1,z1 with 0 <= x0 < x1 <= 1 (fractions "
                                              "of the target's interior box)");
    };
    if (eq == std::string::npos || eq == 0) fail();
    r.name = text.substr(0, eq);
    std::stringstream ss(text.substr(eq + 1));
    float v[6];
    int n = 0;
    for (std::string c; std::getline(ss, c, ',');) {
        if (n == 6) fail();
        char* end = nullptr;
        v[n] = std::strtof(c.c_str(), &end);
        if (c.empty() || end != c.c_str() + c.size() || !std::isfinite(v[n])) fail();
        ++n;
    }
    if (n != 6) fail();
    for (int a = 0; a < 3; ++a) {
        if (!(v[a] >= 0.f && v[a] < v[a + 3] && v[a + 3] <= 1.f)) fail();
        r.lo[a] = v[a], r.hi[a] = v[a + 3];
    }
    return r;
}

}  // namespace cloud
