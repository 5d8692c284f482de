#include "libcloud/splat.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_reduce.h>

#include "libcloud/host_ops.h"
#include "libcloud/splat_step.h"

namespace cloud {

namespace {

SparseVoxels splat(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs, float rho0) {
    SparseVoxels out;
    HostOps ops;
    splatRound(ops, x, mass, q, n, h, vs, rho0, out);
    return out;
}

}  // namespace

SparseVoxels splatDensity(const Vec3f* x, const float* mass, std::size_t n, float h, float vs, float rho0) {
    return splat(x, mass, nullptr, n, h, vs, rho0);
}

SparseVoxels splatQuantity(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs,
                           float rho0) {
    return splat(x, mass, q, n, h, vs, rho0);
}

std::size_t countInterior(const SdfFieldView& t, float vs) {
    if (!t.valid()) return 0;
    const Vec3f lo = t.boxMin(), hi = t.boxMax();
    int a0[3], a1[3];
    for (int a = 0; a < 3; ++a) a0[a] = int(std::ceil(lo[a] / vs)), a1[a] = int(std::floor(hi[a] / vs));
    return tbb::parallel_reduce(
        tbb::blocked_range<int>(a0[2], a1[2] + 1), std::size_t(0),
        [&](const tbb::blocked_range<int>& r, std::size_t acc) {
            for (int k = r.begin(); k < r.end(); ++k)
                for (int j = a0[1]; j <= a1[1]; ++j)
                    for (int i = a0[0]; i <= a1[0]; ++i)
                        acc += t.sample(Vec3f(float(i), float(j), float(k)) * vs).phi < 0.f;
            return acc;
        },
        std::plus<std::size_t>());
}

OverlapStats overlap(const SparseVoxels& v, float threshold, const SdfFieldView& t, std::size_t targetVoxels) {
    OverlapStats s;
    s.targetVoxels = targetVoxels != ~std::size_t(0) ? targetVoxels : countInterior(t, v.voxelSize);
    for (std::size_t i = 0; i < v.value.size(); ++i) {
        if (!(v.value[i] > threshold)) continue;
        ++s.cloudVoxels;
        const auto& c = v.ijk[i];
        if (t.valid() && t.sample(Vec3f(float(c[0]), float(c[1]), float(c[2])) * v.voxelSize).phi < 0.f) ++s.both;
    }
    const double uni = double(s.cloudVoxels) + double(s.targetVoxels) - double(s.both);
    s.iou = uni > 0 ? s.both / uni : 0;
    s.coverage = s.targetVoxels ? double(s.both) / s.targetVoxels : 0;
    return s;
}

}  // namespace cloud
