// libcloud/splat/splat_step.h - the Poly6 splat of libcloud/splat/splat.h written once for both backends
// (the Ops of libcloud/core/host_ops.h or cuda/device_ops.cuh). A gather, not a scatter: every
// voxel sums the particles within h in the fixed order of the neighbour grid, so its value
// is the same bits run after run, whatever the thread count, on either side (no float
// atomics anywhere: the deterministic mode is the only mode).
//
// The sparse structure is a set of bricks: the cells of size h that hold a particle,
// dilated by one cell (a voxel within h of a particle lies in one of them), each holding
// the voxels whose centres fall inside it (ceil(h / voxel) + 1 a side at most). The
// device's schedule, splatRound:
//  1. a key per particle (its cell), sorted, heads selected: the occupied cells;
//  2. 27 keys per occupied cell, sorted, heads selected: the bricks, in key order;
//  3. one thread per brick voxel: the gather;
//  4. the voxels with a value > 0 selected, in brick order (k, then j, then i inside).
// Only the compacted voxels (ijk + value, 16 bytes each) leave the device. The host's
// schedule (splat.cpp) finds the same bricks without sorting pairs and runs gatherRun,
// a task per run of bricks: the same voxels in the same order, each the same sum in the same order.
// Either schedule sums up to kMaxSplatFields fields (density, liquid, vapour) in one pass: a
// candidate's distance and kernel are computed once for all of them, and each field's sums
// are the adds of its splat alone, in its order.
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

/// |p - x|^2 from its components and sum + w W: the gather's `length2(p - x)` and
/// `sum += w * W` with the fused multiply-adds that GCC's contraction gives them (x86-64-v3),
/// written out because a lane loop's statement order contracts them otherwise; plain
/// expressions where the target has no FMA (and nothing is contracted).
CLOUD_HD_INLINE float splatR2(float dx, float dy, float dz) {
#if defined(__FMA__) && !defined(__CUDA_ARCH__)
    return fmaf(dz, dz, fmaf(dx, dx, dy * dy));
#else
    return dx * dx + dy * dy + dz * dz;
#endif
}
CLOUD_HD_INLINE float splatAdd(float sum, float w, float W) {
#if defined(__FMA__) && !defined(__CUDA_ARCH__)
    return fmaf(w, W, sum);
#else
    return sum + w * W;
#endif
}

/// The index of the lowest set bit of m != 0.
CLOUD_HD_INLINE int ctz32(uint32_t m) {
#if defined(__CUDA_ARCH__)
    return __ffs(int(m)) - 1;
#else
    return __builtin_ctz(m);
#endif
}
CLOUD_HD_INLINE int ctz64(uint64_t m) {
#if defined(__CUDA_ARCH__)
    return __ffsll((long long)m) - 1;
#else
    return __builtin_ctzll(m);
#endif
}

/// Voxels a candidate particle is tested against at once, a group (candidateLanes).
constexpr int kLanes = 8;

/// The candidates of one grid bucket, in its order (GridView's cellStart and order), with
/// their weights m q_f for C fields (q[f] null: m).
template <int C>
struct BucketSource {
    const GridView& g;
    const Vec3f* x;
    const float* mass;
    const float* const* q;
    uint32_t b;
    CLOUD_HD_INLINE uint32_t begin() const { return g.cellStart[b]; }
    CLOUD_HD_INLINE uint32_t end() const { return g.cellStart[b + 1]; }
    CLOUD_HD_INLINE void at(uint32_t k, Vec3f& xj, float* w) const {
        const uint32_t jp = g.order[k];
        xj = x[jp];
        for (int f = 0; f < C; ++f) w[f] = mass[jp] * (q[f] ? q[f][jp] : 1.f);
    }
};

/// The same candidates copied out per occupied cell (SplatCells): positions and the C
/// fields' m q in contiguous arrays, so that neighbouring bricks read neighbouring memory.
template <int C>
struct SpanSource {
    const float *px, *py, *pz;
    const float* const* w;
    uint32_t b, e;
    CLOUD_HD_INLINE uint32_t begin() const { return b; }
    CLOUD_HD_INLINE uint32_t end() const { return e; }
    CLOUD_HD_INLINE void at(uint32_t k, Vec3f& xj, float* wj) const {
        xj = Vec3f(px[k], py[k], pz[k]);
        for (int f = 0; f < C; ++f) wj[f] = w[f][k];
    }
};

/// The occupied cells of size h (sorted packCell keys) and, for each, the particles of its
/// grid bucket in the bucket's order (cell i: entries start[i] .. start[i + 1]): what a
/// gather that visits the cell reads, without the table's scattered reads.
struct SplatCells {
    const uint64_t* key = nullptr;
    std::size_t n = 0;
    const uint32_t* start = nullptr;
    const float *px = nullptr, *py = nullptr, *pz = nullptr;
    const float* w[kMaxSplatFields] = {};  ///< per field: m q (m for the density)
    /// A bit per grid bucket (GridView::mask + 1 of them): whether an occupied cell hashes
    /// there, i.e. whether the bucket holds a particle (a small table read before the grid's).
    const uint64_t* filled = nullptr;
    CLOUD_HD_INLINE bool bucketFilled(uint32_t b) const { return filled[b >> 6] >> (b & 63u) & 1u; }
    /// The first cell with a key >= k (n if none).
    CLOUD_HD_INLINE std::size_t lowerBound(uint64_t k) const { return bisect(0, n, k); }
    /// lowerBound(k), searched from `hint` (a nearby answer: the last one of a brick before).
    CLOUD_HD_INLINE std::size_t lowerBoundFrom(std::size_t hint, uint64_t k) const {
        if (hint > n) hint = n;
        if (hint > 0 && key[hint - 1] >= k) return lowerBound(k);
        // Every key before lo is < k: gallop forward, then bisect [lo, hi).
        std::size_t lo = hint, step = 1;
        while (lo + step <= n && key[lo + step - 1] < k) lo += step, step *= 2;
        const std::size_t hi = lo + step - 1 < n ? lo + step - 1 : n;
        return bisect(lo, hi, k);
    }
    /// The first of [lo, hi) with a key >= k (hi if none).
    CLOUD_HD_INLINE std::size_t bisect(std::size_t lo, std::size_t hi, uint64_t k) const {
        std::size_t len = hi - lo;
        while (len > 0) {
            const std::size_t half = len / 2;
            if (key[lo + half] < k)
                lo += half + 1, len -= half + 1;
            else
                len = half;
        }
        return lo;
    }
};

/// GridView::cellsNear(p_l, radius) for kLanes points (px, py, pz), transposed: bit l of
/// near[o] says whether point l's cell at offset o is near.
CLOUD_HD_INLINE void nearLanes(const GridView& g, const float* px, const float* py, const float* pz, float radius,
                               uint32_t near[27]) {
#if defined(CLOUD_HAVE_AVX2_LANES)
    // cellsNear in AVX2, with its fused multiply-add (p - c cell) and its sums' order.
    const __m256 inv = _mm256_set1_ps(g.invCell), cell = _mm256_set1_ps(1.f / g.invCell);
    const __m256 r2 = _mm256_set1_ps(radius * radius), zero = _mm256_setzero_ps();
    __m256 side[3][3];  // per axis: the squared distance to the lower face, 0, to the upper face
    const float* p[3] = {px, py, pz};
    for (int a = 0; a < 3; ++a) {
        const __m256 v = _mm256_loadu_ps(p[a]);
        const __m256 lo = _mm256_fnmadd_ps(_mm256_floor_ps(_mm256_mul_ps(v, inv)), cell, v);
        const __m256 hi = _mm256_sub_ps(cell, lo);
        side[a][0] = _mm256_mul_ps(lo, lo), side[a][1] = zero, side[a][2] = _mm256_mul_ps(hi, hi);
    }
    for (int o = 0; o < 27; ++o) {
        const __m256 d2 = _mm256_add_ps(_mm256_add_ps(side[0][o % 3], side[1][o / 3 % 3]), side[2][o / 9]);
        near[o] = uint32_t(_mm256_movemask_ps(_mm256_cmp_ps(d2, r2, _CMP_NGE_UQ)));
    }
#else
    for (int o = 0; o < 27; ++o) near[o] = 0;
    for (int l = 0; l < kLanes; ++l) {
        int c[3];
        const uint32_t m = g.cellsNear(Vec3f(px[l], py[l], pz[l]), radius, c);
        for (int o = 0; o < 27; ++o) near[o] |= (m >> o & 1u) << l;
    }
#endif
}

/// Voxel groups of kLanes that gatherRun gathers together, at most.
constexpr int kGroups = 4;
/// The voxels gathered together: gatherRun's accumulators are C rows of kBatch.
constexpr int kBatch = kGroups * kLanes;
/// The groups candidateLanes takes at once for C fields (its sums and positions stay in
/// registers: 3 G positions and C G sums among AVX2's 16).
template <int C>
constexpr int groupsAtOnce() {
    return C == 1 ? kGroups : 2;
}

/// acc[f kBatch + l] = splatAdd(acc[f kBatch + l], m_j q_fj, W(|p_l - x_j|)) for the
/// candidates j of `src`, in its order, for its C fields f, in the lanes l of `on` (a bit a
/// lane) that are closer than h: kLanes voxels at (px, py, pz) against each candidate. G
/// such groups at once: group e's voxels start at lane at[e] of px, py, pz and acc, its lanes
/// are on[e] (G C independent chains of adds, each candidate read once). `coef` is
/// SphKernel(h).poly6.
template <int G, int C, class Src>
CLOUD_HD_INLINE void candidateLanes(const Src& src, const uint32_t* on, const int* at, const float* px, const float* py,
                                    const float* pz, float h, float coef, float* acc) {
    const float h2 = h * h;
    const uint32_t end = src.end();
#if defined(CLOUD_HAVE_AVX2_LANES)
    // The scalar branch below in AVX2, with its fused multiply-adds and roundings. A lane
    // that is off sits far away (1e18 m: its r2 is finite and never below h2), so the range
    // test is its mask too.
    __m256 vx[G], vy[G], vz[G], sum[C][G];
    const __m256 vh2 = _mm256_set1_ps(h2), vcoef = _mm256_set1_ps(coef), zero = _mm256_setzero_ps();
    const __m256 far = _mm256_set1_ps(1e18f);
    const __m256i bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    for (int e = 0; e < G; ++e) {
        const __m256 live =
            _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(int(on[e])), bits), bits));
        vx[e] = _mm256_blendv_ps(far, _mm256_loadu_ps(px + at[e]), live);
        vy[e] = _mm256_blendv_ps(far, _mm256_loadu_ps(py + at[e]), live);
        vz[e] = _mm256_blendv_ps(far, _mm256_loadu_ps(pz + at[e]), live);
        for (int f = 0; f < C; ++f) sum[f][e] = _mm256_loadu_ps(acc + f * kBatch + at[e]);
    }
    for (uint32_t k = src.begin(); k < end; ++k) {
        Vec3f xj;
        float wj[C];
        src.at(k, xj, wj);
        __m256 w[C];
        for (int f = 0; f < C; ++f) w[f] = _mm256_set1_ps(wj[f]);
        const __m256 bx = _mm256_set1_ps(xj.x), by = _mm256_set1_ps(xj.y), bz = _mm256_set1_ps(xj.z);
        for (int e = 0; e < G; ++e) {
            const __m256 dx = _mm256_sub_ps(vx[e], bx), dy = _mm256_sub_ps(vy[e], by), dz = _mm256_sub_ps(vz[e], bz);
            const __m256 r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dx, dx, _mm256_mul_ps(dy, dy)));
            const __m256 d = _mm256_max_ps(_mm256_sub_ps(vh2, r2), zero);
            // Out of range or off, a lane adds 0 * 0: its sum keeps its bits (sums start at +0
            // and an exact zero rounds to +0, so a sum is never -0, and s + 0 = s for every
            // other s); the masks stay off the chain of adds, one fused multiply-add a
            // candidate and field.
            const __m256 in = _mm256_cmp_ps(r2, vh2, _CMP_LT_OQ);
            const __m256 W = _mm256_and_ps(in, _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(vcoef, d), d), d));
            for (int f = 0; f < C; ++f) sum[f][e] = _mm256_fmadd_ps(_mm256_and_ps(in, w[f]), W, sum[f][e]);
        }
    }
    for (int e = 0; e < G; ++e)
        for (int f = 0; f < C; ++f) _mm256_storeu_ps(acc + f * kBatch + at[e], sum[f][e]);
#else
    for (int e = 0; e < G; ++e)
        for (uint32_t k = src.begin(); k < end; ++k) {
            Vec3f xj;
            float w[C];
            src.at(k, xj, w);
            for (int l = at[e]; l < at[e] + kLanes; ++l) {
                const float r2 = splatR2(px[l] - xj.x, py[l] - xj.y, pz[l] - xj.z);
                const float d = laneMax(h2 - r2, 0.f);
                if (!((on[e] >> (l - at[e]) & 1u) && r2 < h2)) continue;
                for (int f = 0; f < C; ++f) acc[f * kBatch + l] = splatAdd(acc[f * kBatch + l], w[f], coef * d * d * d);
            }
        }
#endif
}

/// candidateLanes for a count n of groups known only at run time (1 .. kGroups), in chunks
/// of groupsAtOnce<C>().
template <int C, class Src>
CLOUD_HD_INLINE void candidateGroups(int n, const Src& src, const uint32_t* on, const int* at, const float* px,
                                     const float* py, const float* pz, float h, float coef, float* acc) {
    constexpr int kAtOnce = groupsAtOnce<C>();
    for (int e = 0; e < n; e += kAtOnce) {
        switch (n - e < kAtOnce ? n - e : kAtOnce) {
            case 1:
                candidateLanes<1, C>(src, on + e, at + e, px, py, pz, h, coef, acc);
                break;
            case 2:
                candidateLanes<2 < kAtOnce ? 2 : kAtOnce, C>(src, on + e, at + e, px, py, pz, h, coef, acc);
                break;
            case 3:
                candidateLanes<3 < kAtOnce ? 3 : kAtOnce, C>(src, on + e, at + e, px, py, pz, h, coef, acc);
                break;
            default:
                candidateLanes<kAtOnce, C>(src, on + e, at + e, px, py, pz, h, coef, acc);
        }
    }
}

/// Bricks that gatherRun takes at once, at most.
constexpr int kRunBricks = 4;

/// Where gatherRun writes field f's voxels of brick b (an index into the bricks of the whole
/// splat): val[f][start[b] + e] and ijk[f][3 (start[b] + e) ..] for e < kept[f][b].
struct RunOut {
    float* val[kMaxSplatFields] = {};
    int32_t* ijk[kMaxSplatFields] = {};
    uint32_t* kept[kMaxSplatFields] = {};
    const uint32_t* start = nullptr;
};

/// The voxels of `nb` bricks (1 .. kRunBricks) of one column, the splat's bricks first ..
/// first + nb - 1: keys[b] = keys[0] + b (cell z + b, same x and y; `per` as in brickRange),
/// at most kGroups kLanes voxels in all when nb > 1. For each of the C fields f (q[f] null:
/// density / rho0, else that quantity) brick b's voxels whose value is > 0, in brick order,
/// go to `out` (RunOut).
/// `hint` (25 entries, 0 at first) carries the cell columns' positions in `cells` from one
/// run to the next (runs in key order find theirs a step or two on).
///
/// Each voxel sums what splatRound's gather sums, in its order: the buckets that
/// GridView::forCellsWithin visits from the voxel's centre, each in its particle order. That
/// order is ascending in the cells' (z, y, x), whatever cell holds the voxel's centre (its
/// brick's, or a neighbour where rounding puts the centre across a face), so the run walks
/// the cells around its bricks once in that order, each bucket's candidates against every
/// voxel that visits it, up to kGroups groups of kLanes voxels at a time (a cell between two
/// bricks serves both).
template <int C>
CLOUD_HD_INLINE void gatherRun(const GridView& g, const SplatCells& cells, const Vec3f* x, const float* mass,
                               const float* const* q, const uint64_t* keys, int nb, float h, float vs, int per,
                               float rho0, const RunOut& out, std::size_t first, std::size_t hint[25]) {
    constexpr int kSide = 5;                         // the cells around a brick: its own +- 2
    constexpr int kDepth = kSide + kRunBricks - 1;   // ... and along the run
    constexpr int kWindow = kSide * kSide * kDepth;  // window cell: x + 5 y + 25 z, from c - 2
    int c[3], lo[kRunBricks][3], len[kRunBricks][3], total[kRunBricks];
    unpackCell(keys[0], c);  // brick b is the cell (c0, c1, c2 + b)
    int all = 0;
    for (int b = 0; b < nb; ++b) {
        total[b] = 1;
        for (int a = 0; a < 3; ++a) {
            brickRange(c[a] + (a == 2 ? b : 0), h, vs, per, lo[b][a], len[b][a]);
            len[b][a] = len[b][a] - lo[b][a] + 1;
            total[b] = len[b][a] > 0 ? total[b] * len[b][a] : 0;
        }
        for (int f = 0; f < C; ++f) out.kept[f][first + b] = 0;
        all += total[b];
    }
    const float h2 = h * h, coef = SphKernel(h).poly6;
    int cb = 0, ci = 0, cj = 0, ck = 0;  // the next voxel: brick cb, offsets (ci, cj, ck) in it
    while (cb < nb && total[cb] == 0) ++cb;
    for (int t0 = 0; t0 < all; t0 += kBatch) {
        const int nv = all - t0 < kBatch ? all - t0 : kBatch;
        const int padded = (nv + kLanes - 1) / kLanes * kLanes;
        float px[kBatch], py[kBatch], pz[kBatch], acc[C * kBatch];
        int cv[kBatch][3], vox[kBatch][3], brick[kBatch];
        uint32_t alone = 0;  // voxels gathered on their own
        for (int v = 0; v < nv; ++v) {
            vox[v][0] = lo[cb][0] + ci, vox[v][1] = lo[cb][1] + cj, vox[v][2] = lo[cb][2] + ck;
            brick[v] = cb;
            if (++ci == len[cb][0] && ((ci = 0), ++cj == len[cb][1]) && ((cj = 0), ++ck == len[cb][2])) {
                ck = 0;
                do ++cb;
                while (cb < nb && total[cb] == 0);
            }
            const Vec3f p = Vec3f(float(vox[v][0]), float(vox[v][1]), float(vox[v][2])) * vs;
            px[v] = p.x, py[v] = p.y, pz[v] = p.z;
            for (int f = 0; f < C; ++f) acc[f * kBatch + v] = 0.f;
            CellKey::cellOf(p, g.invCell, cv[v]);
            bool far = false;
            for (int a = 0; a < 3; ++a) {
                const int d = cv[v][a] - c[a] - (a == 2 ? brick[v] : 0);
                far |= d < -1 || d > 1;
            }
            if (!far) continue;
            // A centre farther than a cell from its brick (rounding at huge coordinates).
            alone |= 1u << v;
            g.forCandidatesWithin(p, h, [&](uint32_t jp) {
                const Vec3f dj = p - x[jp];
                const float r2 = splatR2(dj.x, dj.y, dj.z);
                if (!(r2 < h2)) return;
                for (int f = 0; f < C; ++f)
                    acc[f * kBatch + v] =
                        splatAdd(acc[f * kBatch + v], mass[jp] * (q[f] ? q[f][jp] : 1.f), poly6(r2, h));
            });
        }
        for (int v = nv; v < padded; ++v) {  // lanes past the last voxel: read, never on
            px[v] = px[0], py[v] = py[0], pz[v] = pz[0];
            for (int f = 0; f < C; ++f) acc[f * kBatch + v] = 0.f;
            cv[v][0] = cv[0][0], cv[v][1] = cv[0][1], cv[v][2] = cv[0][2];
        }
        uint32_t lanes[kWindow];  // per window cell: the voxels that visit it (where used)
        uint32_t bucket[kWindow];
        uint64_t used[(kWindow + 63) / 64] = {};
        // GridView::forCellsWithin's visits for the voxels of one cell: its near cells, less
        // those whose bucket an earlier visited cell had (same[o]: the earlier offsets of o's
        // bucket; none but where the table's hash puts two of the 27 cells together).
        int tableCell[3] = {c[0] + 2, 0, 0};  // the cell that ob and same are for (none yet)
        uint32_t same[27], anySame = 0, ob[27];
        for (int l0 = 0; l0 < nv; l0 += kLanes) {
            uint32_t near[27];  // bit l: voxel l0 + l
            nearLanes(g, px + l0, py + l0, pz + l0, h, near);
            uint32_t todo = (nv - l0 >= kLanes ? (1u << kLanes) - 1 : (1u << (nv - l0)) - 1) & ~(alone >> l0);
            while (todo) {
                const int* cell0 = cv[l0 + ctz32(todo)];
                uint32_t group = 0;  // the voxels left whose centres lie in cell0
                for (int l = 0; l < kLanes; ++l)
                    if (cv[l0 + l][0] == cell0[0] && cv[l0 + l][1] == cell0[1] && cv[l0 + l][2] == cell0[2])
                        group |= 1u << l;
                group &= todo;
                todo &= ~group;
                if (cell0[0] != tableCell[0] || cell0[1] != tableCell[1] || cell0[2] != tableCell[2]) {
                    tableCell[0] = cell0[0], tableCell[1] = cell0[1], tableCell[2] = cell0[2];
                    anySame = 0;
                    // CellKey::hash's terms per axis, xor-ed: bucketAt(cell0, o) for each o.
                    uint32_t hx[3], hy[3], hz[3];
                    for (int a = 0; a < 3; ++a)
                        hx[a] = CellKey::hash(cell0[0] + a - 1, 0, 0, ~0u),
                        hy[a] = CellKey::hash(0, cell0[1] + a - 1, 0, ~0u),
                        hz[a] = CellKey::hash(0, 0, cell0[2] + a - 1, ~0u);
                    uint64_t low = 0;  // the buckets' low 6 bits seen: a repeat is checked exactly
                    for (int o = 0; o < 27; ++o) {
                        ob[o] = (hx[o % 3] ^ hy[o / 3 % 3] ^ hz[o / 9]) & g.mask;
                        same[o] = 0;
                        const uint64_t bit = uint64_t(1) << (ob[o] & 63u);
                        if (low & bit)
                            for (int e = 0; e < o; ++e) same[o] |= ob[e] == ob[o] ? 1u << e : 0u;
                        low |= bit;
                        anySame |= same[o];
                    }
                }
                const int d0 = cell0[0] - c[0] + 1, d1 = cell0[1] - c[1] + 1, d2 = cell0[2] - c[2] + 1;
                uint32_t vis[27];
                for (int o = 0; o < 27; ++o) {
                    vis[o] = near[o] & group;
                    if (anySame)
                        for (uint32_t m = same[o]; m; m &= m - 1) vis[o] &= ~vis[ctz32(m)];
                }
                for (int dz = 0, o = 0; dz < 3; ++dz)
                    for (int dy = 0; dy < 3; ++dy) {
                        const int row = d0 + kSide * (d1 + dy) + kSide * kSide * (d2 + dz);
                        for (int dx = 0; dx < 3; ++dx, ++o) {
                            if (!vis[o]) continue;
                            const int cell = row + dx;
                            const uint64_t bit = uint64_t(1) << (cell & 63);
                            lanes[cell] = (used[cell >> 6] & bit ? lanes[cell] : 0u) | vis[o] << l0;
                            used[cell >> 6] |= bit;
                            bucket[cell] = ob[o];
                        }
                    }
            }
        }
        // The cells around in (z, y, x) order: an occupied one's particles from `cells` (a
        // column of 5 found once), another's bucket from the grid where it is not empty (it
        // holds particles of cells elsewhere that the hash put there).
        std::size_t column[kSide * kSide];
        for (int k = 0; k < kSide * kSide; ++k) column[k] = ~std::size_t(0);
        for (int word = 0; word < (kWindow + 63) / 64; ++word)
            for (uint64_t m = used[word]; m; m &= m - 1) {
                const int cell = 64 * word + ctz64(m);
                const int ax = cell % kSide - 2, ay = cell / kSide % kSide - 2, az = cell / (kSide * kSide) - 2;
                const uint64_t k = packCell(c[0] + ax, c[1] + ay, c[2] + az);
                std::size_t& col = column[cell % (kSide * kSide)];
                if (col == ~std::size_t(0))
                    col = hint[cell % (kSide * kSide)] =
                        cells.lowerBoundFrom(hint[cell % (kSide * kSide)], packCell(c[0] + ax, c[1] + ay, c[2] - 2));
                while (col < cells.n && cells.key[col] < k) ++col;
                const bool occupied = col < cells.n && cells.key[col] == k;
                if (!occupied && !cells.bucketFilled(bucket[cell])) continue;
                const BucketSource<C> grid{g, x, mass, q, bucket[cell]};
                uint32_t on[kGroups];
                int at[kGroups], groups = 0;
                for (int l0 = 0; l0 < kBatch; l0 += kLanes)
                    if (const uint32_t o = lanes[cell] >> l0 & ((1u << kLanes) - 1)) on[groups] = o, at[groups++] = l0;
                if (occupied) {
                    const SpanSource<C> span{cells.px, cells.py,         cells.pz,
                                             cells.w,  cells.start[col], cells.start[col + 1]};
                    candidateGroups<C>(groups, span, on, at, px, py, pz, h, coef, acc);
                } else {
                    candidateGroups<C>(groups, grid, on, at, px, py, pz, h, coef, acc);
                }
            }
        for (int f = 0; f < C; ++f)
            for (int v = 0; v < nv; ++v) {
                const float value = acc[f * kBatch + v] / rho0;
                if (!(value > 0.f)) continue;
                const std::size_t b = first + std::size_t(brick[v]);
                const std::size_t e = std::size_t(out.start[b]) + out.kept[f][b]++;
                out.val[f][e] = value;
                int32_t* o = out.ijk[f] + 3 * e;
                o[0] = vox[v][0], o[1] = vox[v][1], o[2] = vox[v][2];
            }
    }
}

/// Sort `n` keys and keep one of each (scratch slots slot .. slot + 5); returns the count,
/// the unique keys in *out (ascending).
template <class Ops>
std::size_t uniqueKeys(Ops& ops, uint64_t* keys, std::size_t n, Scratch slot, const uint64_t** out) {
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
    const GridView g = ops.grid(GridSlot::Splat, x, n, h);
    const float invH = 1.f / h;
    uint64_t* keys = ops.template scratch<uint64_t>(Scratch::SplatCellKeys, n);
    ex.parallelFor("splat-cells", n, [=] CLOUD_HD(std::size_t i) {
        int c[3];
        CellKey::cellOf(x[i], invH, c);
        keys[i] = packCell(c[0], c[1], c[2]);
    });
    const uint64_t* occupied = nullptr;
    const std::size_t nOcc = uniqueKeys(ops, keys, n, Scratch::SplatOccupied, &occupied);
    uint64_t* dil = ops.template scratch<uint64_t>(Scratch::SplatDilated, nOcc * 27);
    ex.parallelFor("splat-dilate", nOcc * 27, [=] CLOUD_HD(std::size_t e) {
        int c[3];
        unpackCell(occupied[e / 27], c);
        const int d = int(e % 27);
        dil[e] = packCell(c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1);
    });
    const uint64_t* bricks = nullptr;
    const std::size_t nBricks = uniqueKeys(ops, dil, nOcc * 27, Scratch::SplatBricks, &bricks);
    const int per = int(std::ceil(h / vs)) + 1;
    const std::size_t slots = std::size_t(per) * per * per, total = nBricks * slots;
    // Field f's values and keep flags at f * total + s.
    float* val = ops.template scratch<float>(Scratch::SplatValues, total * fields);
    int32_t* ijk = ops.template scratch<int32_t>(Scratch::SplatCoords, total * 3);
    uint8_t* keep = ops.template scratch<uint8_t>(Scratch::SplatKeep, total * fields);
    const float h2 = h * h;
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
        const Vec3f p = Vec3f(float(i), float(j), float(k)) * vs;
        const float* qf[kMaxSplatFields] = {q0, q1, q2};
        float sum[kMaxSplatFields] = {0.f, 0.f, 0.f};
        g.forCandidatesWithin(p, h, [&](uint32_t jp) {
            const float r2 = length2(p - x[jp]);
            if (!(r2 < h2)) return;
            const float W = poly6(r2, h);
            for (int f = 0; f < fields; ++f) sum[f] += mass[jp] * (qf[f] ? qf[f][jp] : 1.f) * W;
        });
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
