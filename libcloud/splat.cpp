#include "libcloud/splat.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_reduce.h>

#include "libcloud/kernels.h"
#include "libcloud/neighbor_grid.h"

namespace cloud {

namespace {

uint64_t packCell(int a, int b, int c) {
    const uint64_t off = 1u << 20;
    return (uint64_t(a + off) << 42) | (uint64_t(b + off) << 21) | uint64_t(c + off);
}
void unpackCell(uint64_t k, int c[3]) {
    const int64_t off = 1 << 20;
    c[0] = int(int64_t((k >> 42) & 0x1FFFFF) - off);
    c[1] = int(int64_t((k >> 21) & 0x1FFFFF) - off);
    c[2] = int(int64_t(k & 0x1FFFFF) - off);
}

SparseVoxels splat(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs, float rho0) {
    SparseVoxels out;
    out.voxelSize = vs;
    if (n == 0) return out;
    NeighborGrid grid;
    grid.build(x, n, h);
    const GridView g = grid.grid();
    // Occupied cells, dilated by one, unique and sorted (deterministic).
    std::vector<uint64_t> cells;
    cells.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        int c[3];
        CellKey::cellOf(x[i], 1.f / h, c);
        cells.push_back(packCell(c[0], c[1], c[2]));
    }
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
    std::vector<uint64_t> dil;
    dil.reserve(cells.size() * 27);
    for (uint64_t k : cells) {
        int c[3];
        unpackCell(k, c);
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) dil.push_back(packCell(c[0] + dx, c[1] + dy, c[2] + dz));
    }
    std::sort(dil.begin(), dil.end());
    dil.erase(std::unique(dil.begin(), dil.end()), dil.end());
    // Voxels per cell along an axis (at most): centres i*vs in [a*h, (a+1)*h).
    const int per = int(std::ceil(h / vs)) + 1;
    const std::size_t slots = std::size_t(per) * per * per;
    std::vector<float> val(dil.size() * slots, 0.f);
    std::vector<std::array<int32_t, 3>> ijk(dil.size() * slots);
    const float h2 = h * h;
    TbbExec{}.parallelFor("splat", dil.size(), [&](std::size_t ci) {
        int c[3];
        unpackCell(dil[ci], c);
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = int(std::ceil(c[a] * h / vs));
            hi[a] = int(std::ceil((c[a] + 1) * h / vs)) - 1;
            // guard rounding at the cell boundary
            while (lo[a] * vs < c[a] * h) ++lo[a];
            while ((hi[a] + 1) * vs < (c[a] + 1) * h) ++hi[a];
            hi[a] = std::min(hi[a], lo[a] + per - 1);
        }
        std::size_t s = ci * slots;
        for (int k = lo[2]; k <= hi[2]; ++k)
            for (int j = lo[1]; j <= hi[1]; ++j)
                for (int i = lo[0]; i <= hi[0]; ++i, ++s) {
                    const Vec3f p = Vec3f(float(i), float(j), float(k)) * vs;
                    float sum = 0.f;
                    g.forCandidatesWithin(p, h, [&](uint32_t jp) {
                        const float r2 = length2(p - x[jp]);
                        if (r2 < h2) sum += mass[jp] * (q ? q[jp] : 1.f) * poly6(r2, h);
                    });
                    val[s] = sum / rho0;
                    ijk[s] = {i, j, k};
                }
    });
    // Compact (serial, in cell order).
    for (std::size_t s = 0; s < val.size(); ++s)
        if (val[s] > 0.f) out.ijk.push_back(ijk[s]), out.value.push_back(val[s]);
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
