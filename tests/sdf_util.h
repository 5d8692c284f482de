// tests/sdf_util.h - dense target fields from analytic signed distance functions, for tests
// that need a target without building a level set.
#pragma once

#include <cmath>

#include "libcloud/core/vec.h"
#include "libcloud/geometry/sdf_field.h"

namespace testutil {

// A dense SDF filled from an analytic signed distance function (exact, no mesher).
template <typename F>
inline cloud::SdfField analyticField(cloud::Vec3f lo, cloud::Vec3f hi, float voxel, const F& phi) {
    cloud::SdfField f;
    f.voxel = voxel;
    f.origin = lo;
    for (int a = 0; a < 3; ++a) f.n[a] = int(std::ceil((hi[a] - lo[a]) / voxel)) + 1;
    const cloud::SdfFieldView v = f.view();
    f.phi.resize(std::size_t(f.n[0]) * f.n[1] * f.n[2]);
    f.grad.resize(f.phi.size());
    for (int k = 0; k < f.n[2]; ++k)
        for (int j = 0; j < f.n[1]; ++j)
            for (int i = 0; i < f.n[0]; ++i) {
                const cloud::Vec3f p = lo + cloud::Vec3f(float(i), float(j), float(k)) * voxel;
                const std::size_t id = v.index(i, j, k);
                f.phi[id] = phi(p);
                const float e = 1e-3f;
                cloud::Vec3f g((phi(p + cloud::Vec3f(e, 0, 0)) - phi(p - cloud::Vec3f(e, 0, 0))),
                               (phi(p + cloud::Vec3f(0, e, 0)) - phi(p - cloud::Vec3f(0, e, 0))),
                               (phi(p + cloud::Vec3f(0, 0, e)) - phi(p - cloud::Vec3f(0, 0, e))));
                const float l = length(g);
                f.grad[id] = l > 0 ? g / l : cloud::Vec3f(0, 0, 0);
            }
    return f;
}

}  // namespace testutil
