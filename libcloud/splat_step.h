// libcloud/splat_step.h - the Poly6 splat of libcloud/splat.h written once for both backends
// (the Ops of libcloud/host_ops.h or cuda/device_ops.cuh). A gather, not a scatter: every
// voxel sums the particles within h in the fixed order of the neighbour grid, so its value
// is the same bits run after run, whatever the thread count, on either side (no float
// atomics anywhere: the deterministic mode is the only mode).
//
// The sparse structure is a set of bricks: the cells of size h that hold a particle,
// dilated by one cell (a voxel within h of a particle lies in one of them), each holding
// the voxels whose centres fall inside it (ceil(h / voxel) + 1 a side at most). Steps:
//  1. a key per particle (its cell), sorted, heads selected: the occupied cells;
//  2. 27 keys per occupied cell, sorted, heads selected: the bricks, in key order;
//  3. one thread per brick voxel: the gather;
//  4. the voxels with a value > 0 selected, in brick order (k, then j, then i inside).
// Only the compacted voxels (ijk + value, 16 bytes each) leave the device.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "libcloud/kernels.h"
#include "libcloud/neighbor_grid.h"
#include "libcloud/splat.h"

namespace cloud {

namespace splat_detail {

CLOUD_HD_INLINE uint64_t packCell(int a, int b, int c) {
    const uint64_t off = 1u << 20;
    return (uint64_t(a + off) << 42) | (uint64_t(b + off) << 21) | uint64_t(c + off);
}
CLOUD_HD_INLINE void unpackCell(uint64_t k, int c[3]) {
    const int64_t off = 1 << 20;
    c[0] = int(int64_t((k >> 42) & 0x1FFFFF) - off);
    c[1] = int(int64_t((k >> 21) & 0x1FFFFF) - off);
    c[2] = int(int64_t(k & 0x1FFFFF) - off);
}
/// The voxel index range [lo, hi] whose centres i * vs lie in [c h, (c + 1) h), capped at `per`.
CLOUD_HD_INLINE void brickRange(int c, float h, float vs, int per, int& lo, int& hi) {
    lo = int(ceilf(float(c) * h / vs));
    hi = int(ceilf(float(c + 1) * h / vs)) - 1;
    // guard rounding at the cell boundary
    while (float(lo) * vs < float(c) * h) ++lo;
    while (float(hi + 1) * vs < float(c + 1) * h) ++hi;
    hi = hi < lo + per - 1 ? hi : lo + per - 1;
}

/// Sort `n` keys and keep one of each (scratch slots slot .. slot + 5); returns the count,
/// the unique keys in *out (ascending).
template <class Ops>
std::size_t uniqueKeys(Ops& ops, uint64_t* keys, std::size_t n, int slot, const uint64_t** out) {
    const auto& ex = ops.ex;
    uint64_t* alt = ops.template scratch<uint64_t>(slot, n);
    uint32_t* v = ops.template scratch<uint32_t>(slot + 1, n);
    uint32_t* vAlt = ops.template scratch<uint32_t>(slot + 2, n);
    ex.parallelFor("splat-iota", n, [=] CLOUD_HD(std::size_t i) { v[i] = uint32_t(i); });
    bool swapped = false;
    ops.sortPairs(keys, alt, v, vAlt, n, swapped);
    const uint64_t* sk = swapped ? alt : keys;
    uint8_t* head = ops.template scratch<uint8_t>(slot + 3, n);
    ex.parallelFor("splat-heads", n, [=] CLOUD_HD(std::size_t e) { head[e] = e == 0 || sk[e] != sk[e - 1] ? 1 : 0; });
    uint32_t* at = ops.template scratch<uint32_t>(slot + 4, n);
    const std::size_t u = ops.select(head, n, at);
    uint64_t* uk = ops.template scratch<uint64_t>(slot + 5, u);
    ex.parallelFor("splat-unique", u, [=] CLOUD_HD(std::size_t g) { uk[g] = sk[at[g]]; });
    *out = uk;
    return u;
}

}  // namespace splat_detail

/// The splat into `out` (host memory): the voxels with a value > 0, in brick order.
/// q = nullptr: density / rho0; else sum_j m_j / rho0 q_j W (a per-particle quantity, w or v).
template <class Ops>
void splatRound(Ops& ops, const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs,
                float rho0, SparseVoxels& out) {
    static_assert(sizeof(out.ijk[0]) == 3 * sizeof(int32_t), "voxel coordinates are packed");
    using namespace splat_detail;
    const auto& ex = ops.ex;
    out.voxelSize = vs;
    out.ijk.clear(), out.value.clear();
    if (n == 0) return;
    const GridView g = ops.grid(2, x, n, h);
    const float invH = 1.f / h;
    uint64_t* keys = ops.template scratch<uint64_t>(50, n);
    ex.parallelFor("splat-cells", n, [=] CLOUD_HD(std::size_t i) {
        int c[3];
        CellKey::cellOf(x[i], invH, c);
        keys[i] = packCell(c[0], c[1], c[2]);
    });
    const uint64_t* occupied = nullptr;
    const std::size_t nOcc = uniqueKeys(ops, keys, n, 51, &occupied);
    uint64_t* dil = ops.template scratch<uint64_t>(57, nOcc * 27);
    ex.parallelFor("splat-dilate", nOcc * 27, [=] CLOUD_HD(std::size_t e) {
        int c[3];
        unpackCell(occupied[e / 27], c);
        const int d = int(e % 27);
        dil[e] = packCell(c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1);
    });
    const uint64_t* bricks = nullptr;
    const std::size_t nBricks = uniqueKeys(ops, dil, nOcc * 27, 58, &bricks);
    const int per = int(std::ceil(h / vs)) + 1;
    const std::size_t slots = std::size_t(per) * per * per;
    float* val = ops.template scratch<float>(64, nBricks * slots);
    int32_t* ijk = ops.template scratch<int32_t>(65, nBricks * slots * 3);
    uint8_t* keep = ops.template scratch<uint8_t>(66, nBricks * slots);
    const float h2 = h * h;
    ex.parallelFor("splat", nBricks * slots, [=] CLOUD_HD(std::size_t s) {
        int c[3];
        unpackCell(bricks[s / slots], c);
        int lo[3], hi[3], len[3];
        for (int a = 0; a < 3; ++a) brickRange(c[a], h, vs, per, lo[a], hi[a]), len[a] = hi[a] - lo[a] + 1;
        const int t = int(s % slots);
        keep[s] = 0;
        if (t >= len[0] * len[1] * len[2]) return;
        const int i = lo[0] + t % len[0], j = lo[1] + (t / len[0]) % len[1], k = lo[2] + t / (len[0] * len[1]);
        const Vec3f p = Vec3f(float(i), float(j), float(k)) * vs;
        float sum = 0.f;
        g.forCandidatesWithin(p, h, [&](uint32_t jp) {
            const float r2 = length2(p - x[jp]);
            if (r2 < h2) sum += mass[jp] * (q ? q[jp] : 1.f) * poly6(r2, h);
        });
        val[s] = sum / rho0;
        ijk[3 * s] = i, ijk[3 * s + 1] = j, ijk[3 * s + 2] = k;
        keep[s] = val[s] > 0.f ? 1 : 0;
    });
    uint32_t* at = ops.template scratch<uint32_t>(67, nBricks * slots);
    const std::size_t m = ops.select(keep, nBricks * slots, at);
    float* cv = ops.template scratch<float>(68, m);
    int32_t* cijk = ops.template scratch<int32_t>(69, m * 3);
    ex.parallelFor("splat-compact", m, [=] CLOUD_HD(std::size_t e) {
        const uint32_t s = at[e];
        cv[e] = val[s];
        cijk[3 * e] = ijk[3 * s], cijk[3 * e + 1] = ijk[3 * s + 1], cijk[3 * e + 2] = ijk[3 * s + 2];
    });
    out.ijk.resize(m);
    out.value.resize(m);
    ops.read(reinterpret_cast<int32_t*>(out.ijk.data()), cijk, m * 3);
    ops.read(out.value.data(), cv, m);
}

}  // namespace cloud
