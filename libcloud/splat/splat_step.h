// libcloud/splat/splat_step.h - the Poly6 splat of libcloud/splat/splat.h: the device's schedule
// (the Ops of libcloud/core/host_ops.h or cuda/device_ops.cuh) and what the host's shares with it.
// Every voxel's value is one sum in one order, the same bits run after run, whatever the
// thread count, on either side (no float atomics anywhere: the deterministic mode is the
// only mode):
//
//   the voxel (i, j, k) at p = (i, j, k) vs of the brick c sums m_j q_j W(|p - x_j|) over the
//   particles j of the 27 cells c + {-1, 0, 1}^3 with |p - x_j|^2 < h^2, in ascending
//   (cell key, particle index) order: the cells in packCell order (x, then y, then z).
//
// The sparse structure is a set of bricks: the cells of size h that hold a particle,
// dilated by one cell (a voxel within h of a particle lies in one of them), each holding
// the voxels whose centres fall inside it (ceil(h / voxel) + 1 a side at most). The
// device's schedule, splatRound, is a gather:
//  1. a key per particle (its cell), sorted with the particle indices, heads selected: the
//     occupied cells and the particles in (cell, index) order;
//  2. 27 keys per occupied cell, sorted, heads selected: the bricks, in key order;
//  3. per brick, its 9 columns of 3 cells (consecutive in that order) as ranges of particles;
//  4. one thread per brick voxel: the gather over the 9 ranges in order;
//  5. the voxels with a value > 0 selected, in brick order (k, then j, then i inside).
// Only the compacted voxels (ijk + value, 16 bytes each) leave the device. The host's
// schedule (splat.cpp) is a scatter in tiles of cells: each particle, in the same order,
// adds to the voxels of the tile within h, and the same voxels leave in the same order.
// Both sum up to kMaxSplatFields fields (density, liquid, vapour) in one pass: a candidate's
// distance and kernel are computed once for all of them, and each field's sums are the adds
// of its splat alone, in its order.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "libcloud/core/scratch.h"
#include "libcloud/sph/kernels.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/splat/splat.h"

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

/// The splat's arithmetic, one rounding an operation on either side: a voxel centre's
/// coordinate i vs, |p - x|^2 from its components, the Poly6 value coef d^3 from
/// d = h^2 - r^2, a particle's weight m q, and sum + w W. The device's intrinsics are never
/// contracted; the host's fused multiply-adds are written out where the target has them,
/// plain expressions where it has none (and nothing is contracted). A host value that
/// feeds a subtraction is stored or computed in another block (GCC contracts within one).
CLOUD_HD_INLINE float splatCoord(int i, float vs) {
#if defined(__CUDA_ARCH__)
    return __fmul_rn(float(i), vs);
#else
    return float(i) * vs;
#endif
}
CLOUD_HD_INLINE float splatR2(float dx, float dy, float dz) {
#if defined(__CUDA_ARCH__)
    return __fmaf_rn(dz, dz, __fmaf_rn(dx, dx, __fmul_rn(dy, dy)));
#elif defined(__FMA__)
    return fmaf(dz, dz, fmaf(dx, dx, dy * dy));
#else
    return dx * dx + dy * dy + dz * dz;
#endif
}
CLOUD_HD_INLINE float splatKernel(float coef, float d) {
#if defined(__CUDA_ARCH__)
    return __fmul_rn(__fmul_rn(__fmul_rn(coef, d), d), d);
#else
    return coef * d * d * d;
#endif
}
CLOUD_HD_INLINE float splatWeight(float m, float q) {
#if defined(__CUDA_ARCH__)
    return __fmul_rn(m, q);
#else
    return m * q;
#endif
}
CLOUD_HD_INLINE float splatAdd(float sum, float w, float W) {
#if defined(__CUDA_ARCH__)
    return __fmaf_rn(w, W, sum);
#elif defined(__FMA__)
    return fmaf(w, W, sum);
#else
    return sum + w * W;
#endif
}

/// The first of key[from .. n) that is >= k (n if none), for sorted keys with key[from - 1] < k:
/// a gallop from `from`, then a bisection (a search whose answers ascend starts each at the last).
CLOUD_HD_INLINE std::size_t lowerBoundFrom(const uint64_t* key, std::size_t n, std::size_t from, uint64_t k) {
    std::size_t lo = from, step = 1;
    while (lo + step <= n && key[lo + step - 1] < k) lo += step, step *= 2;
    std::size_t len = (lo + step - 1 < n ? lo + step - 1 : n) - lo;
    while (len > 0) {
        const std::size_t half = len / 2;
        if (key[lo + half] < k)
            lo += half + 1, len -= half + 1;
        else
            len = half;
    }
    return lo;
}

/// The sorted distinct keys of keys[0 .. n) (sorted in place; scratch slots slot .. slot + 5):
/// returns their count u, the keys in *out (ascending). With `sorted` and `starts`: the
/// indices 0 .. n - 1 sorted by key (a stable sort: by index within a key) in *sorted, and
/// where each distinct key's run begins in them in *starts (u + 1 entries, the last n).
template <class Ops>
std::size_t uniqueKeys(Ops& ops, uint64_t* keys, std::size_t n, Scratch slot, const uint64_t** out,
                       const uint32_t** sorted = nullptr, const uint32_t** starts = nullptr) {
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
    uint32_t* at = ops.template scratch<uint32_t>(slot + 4, n + 1);
    const std::size_t u = ops.select(head, n, at);
    uint64_t* uk = ops.template scratch<uint64_t>(slot + 5, u);
    ex.parallelFor("splat-unique", u + 1, [=] CLOUD_HD(std::size_t g) {
        if (g < u)
            uk[g] = sk[at[g]];
        else
            at[u] = uint32_t(n);
    });
    *out = uk;
    if (sorted) *sorted = swapped ? vAlt : v;
    if (starts) *starts = at;
    return u;
}

}  // namespace splat_detail

/// The splats of `fields` fields (1 .. kMaxSplatFields) into out[0 .. fields) (host memory):
/// each the voxels with a value > 0, in brick order. q[f] = nullptr: density / rho0; else
/// sum_j m_j / rho0 q_fj W (a per-particle quantity, w or v). One gather a voxel sums every
/// field, each in the order a splat of that field alone sums it.
template <class Ops>
void splatRound(Ops& ops, const Vec3f* x, const float* mass, const float* const* q, int fields, std::size_t n, float h,
                float vs, float rho0, SparseVoxels* out) {
    static_assert(sizeof(out[0].ijk[0]) == 3 * sizeof(int32_t), "voxel coordinates are packed");
    using namespace splat_detail;
    const auto& ex = ops.ex;
    for (int f = 0; f < fields; ++f) {
        out[f].voxelSize = vs;
        out[f].ijk.clear(), out[f].value.clear();
    }
    if (n == 0) return;
    const float invH = 1.f / h;
    uint64_t* keys = ops.template scratch<uint64_t>(Scratch::SplatCellKeys, n);
    ex.parallelFor("splat-cells", n, [=] CLOUD_HD(std::size_t i) {
        int c[3];
        CellKey::cellOf(x[i], invH, c);
        keys[i] = packCell(c[0], c[1], c[2]);
    });
    const uint64_t* occupied = nullptr;
    const uint32_t *sorted = nullptr, *cellStart = nullptr;  // the particles by (cell, index)
    const std::size_t nOcc = uniqueKeys(ops, keys, n, Scratch::SplatOccupied, &occupied, &sorted, &cellStart);
    uint64_t* dil = ops.template scratch<uint64_t>(Scratch::SplatDilated, nOcc * 27);
    ex.parallelFor("splat-dilate", nOcc * 27, [=] CLOUD_HD(std::size_t e) {
        int c[3];
        unpackCell(occupied[e / 27], c);
        const int d = int(e % 27);
        dil[e] = packCell(c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1);
    });
    const uint64_t* bricks = nullptr;
    const std::size_t nBricks = uniqueKeys(ops, dil, nOcc * 27, Scratch::SplatBricks, &bricks);
    // Brick b's candidates: for each of the 9 cell columns (x + dx, y + dy), dx then dy
    // ascending, the particles of its cells z - 1 .. z + 1, which are consecutive in the
    // (cell, index) order: sorted[col[2 (9 b + o)] .. col[2 (9 b + o) + 1]).
    uint32_t* col = ops.template scratch<uint32_t>(Scratch::SplatColumns, nBricks * 18);
    ex.parallelFor("splat-columns", nBricks * 9, [=] CLOUD_HD(std::size_t e) {
        int c[3];
        unpackCell(bricks[e / 9], c);
        const int o = int(e % 9), cx = c[0] + o / 3 - 1, cy = c[1] + o % 3 - 1;
        const std::size_t lo = lowerBoundFrom(occupied, nOcc, 0, packCell(cx, cy, c[2] - 1));
        const std::size_t hi = lowerBoundFrom(occupied, nOcc, lo, packCell(cx, cy, c[2] + 2));
        col[2 * e] = cellStart[lo], col[2 * e + 1] = cellStart[hi];
    });
    const int per = int(std::ceil(h / vs)) + 1;
    const std::size_t slots = std::size_t(per) * per * per, total = nBricks * slots;
    // Field f's values and keep flags at f * total + s.
    float* val = ops.template scratch<float>(Scratch::SplatValues, total * fields);
    int32_t* ijk = ops.template scratch<int32_t>(Scratch::SplatCoords, total * 3);
    uint8_t* keep = ops.template scratch<uint8_t>(Scratch::SplatKeep, total * fields);
    const float h2 = h * h, coef = SphKernel(h).poly6;
    const float* q0 = fields > 0 ? q[0] : nullptr;
    const float* q1 = fields > 1 ? q[1] : nullptr;
    const float* q2 = fields > 2 ? q[2] : nullptr;
    static_assert(kMaxSplatFields == 3, "the fields' pointers are captured one by one");
    ex.parallelFor("splat", total, [=] CLOUD_HD(std::size_t s) {
        int c[3];
        unpackCell(bricks[s / slots], c);
        int lo[3], hi[3], len[3];
        for (int a = 0; a < 3; ++a) brickRange(c[a], h, vs, per, lo[a], hi[a]), len[a] = hi[a] - lo[a] + 1;
        const int t = int(s % slots);
        for (int f = 0; f < fields; ++f) keep[f * total + s] = 0;
        if (t >= len[0] * len[1] * len[2]) return;
        const int i = lo[0] + t % len[0], j = lo[1] + (t / len[0]) % len[1], k = lo[2] + t / (len[0] * len[1]);
        const float px = splatCoord(i, vs), py = splatCoord(j, vs), pz = splatCoord(k, vs);
        const float* qf[kMaxSplatFields] = {q0, q1, q2};
        float sum[kMaxSplatFields] = {0.f, 0.f, 0.f};
        const uint32_t* bc = col + 18 * (s / slots);
        for (int o = 0; o < 9; ++o)
            for (uint32_t e = bc[2 * o]; e < bc[2 * o + 1]; ++e) {
                const uint32_t jp = sorted[e];
                const Vec3f xj = x[jp];
                const float r2 = splatR2(px - xj.x, py - xj.y, pz - xj.z);
                if (!(r2 < h2)) continue;
                const float W = splatKernel(coef, h2 - r2);
                for (int f = 0; f < fields; ++f)
                    sum[f] = splatAdd(sum[f], splatWeight(mass[jp], qf[f] ? qf[f][jp] : 1.f), W);
            }
        for (int f = 0; f < fields; ++f) {
            val[f * total + s] = sum[f] / rho0;
            keep[f * total + s] = val[f * total + s] > 0.f ? 1 : 0;
        }
        ijk[3 * s] = i, ijk[3 * s + 1] = j, ijk[3 * s + 2] = k;
    });
    for (int f = 0; f < fields; ++f) {
        uint32_t* at = ops.template scratch<uint32_t>(Scratch::SplatKeptAt, total);
        const std::size_t m = ops.select(keep + f * total, total, at);
        float* cv = ops.template scratch<float>(Scratch::SplatKeptValues, m);
        int32_t* cijk = ops.template scratch<int32_t>(Scratch::SplatKeptCoords, m * 3);
        const float* fv = val + f * total;
        ex.parallelFor("splat-compact", m, [=] CLOUD_HD(std::size_t e) {
            const uint32_t s = at[e];
            cv[e] = fv[s];
            cijk[3 * e] = ijk[3 * s], cijk[3 * e + 1] = ijk[3 * s + 1], cijk[3 * e + 2] = ijk[3 * s + 2];
        });
        out[f].ijk.resize(m);
        out[f].value.resize(m);
        ops.read(reinterpret_cast<int32_t*>(out[f].ijk.data()), cijk, m * 3);
        ops.read(out[f].value.data(), cv, m);
    }
}

/// splatRound of one field (q = nullptr: the density).
template <class Ops>
void splatRound(Ops& ops, const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs,
                float rho0, SparseVoxels& out) {
    splatRound(ops, x, mass, &q, 1, n, h, vs, rho0, &out);
}

}  // namespace cloud
