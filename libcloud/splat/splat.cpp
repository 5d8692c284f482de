#include "libcloud/splat/splat.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <utility>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_reduce.h>

#include "libcloud/core/error.h"
#include "libcloud/core/host_ops.h"
#include "libcloud/sph/lanes.h"
#include "libcloud/splat/splat_step.h"

namespace cloud {

namespace {

using splat_detail::brickRange;
using splat_detail::lowerBoundFrom;
using splat_detail::packCell;
using splat_detail::splatAdd;
using splat_detail::splatCoord;
using splat_detail::splatKernel;
using splat_detail::splatR2;
using splat_detail::splatWeight;
using splat_detail::unpackCell;

/// The sorted distinct cells of size 1/invH that hold the particles. A task per chunk of
/// the particles drops the repeats that a small table of recent keys catches (the simulation
/// keeps the particles in Morton order, so most are), sorts and dedups what is left; the
/// chunks' sorted runs are then merged pairwise, the pairs of a round in parallel.
void occupiedCells(const Vec3f* x, std::size_t n, float invH, std::vector<uint64_t>& keys, std::vector<uint64_t>& out) {
    constexpr std::size_t kChunk = 4096;
    constexpr uint32_t kRecent = 64;  // keys remembered, by their low bits
    const std::size_t chunks = (n + kChunk - 1) / kChunk;
    keys.resize(n);
    out.resize(n);
    std::vector<std::size_t> runEnd(chunks);
    uint64_t* k = keys.data();
    std::size_t* re = runEnd.data();
    TbbExec{}.parallelFor(
        "splat-cells", chunks,
        [=](std::size_t ch) {
            const std::size_t b = ch * kChunk, e = std::min(n, b + kChunk);
            uint64_t recent[kRecent];
            for (uint64_t& r : recent) r = ~uint64_t(0);  // no cell packs to all ones
            std::size_t m = 0;
            for (std::size_t i = b; i < e; ++i) {
                int c[3];
                CellKey::cellOf(x[i], invH, c);
                const uint64_t key = packCell(c[0], c[1], c[2]);
                uint64_t& r = recent[(key ^ key >> 21 ^ key >> 42) % kRecent];
                k[b + m] = key;  // kept where it is new (no branch: hits and misses mix)
                m += r != key;
                r = key;
            }
            std::sort(k + b, k + b + m);
            re[ch] = b + std::size_t(std::unique(k + b, k + b + m) - (k + b));
        },
        1);
    // A run of w chunks from chunk a: from[a kChunk, re[a]); two runs merged into `to` there.
    uint64_t *from = keys.data(), *to = out.data();
    for (std::size_t w = 1; w < chunks; w *= 2) {
        TbbExec{}.parallelFor(
            "splat-cells-merge", (chunks + 2 * w - 1) / (2 * w),
            [=](std::size_t p) {
                const std::size_t a = 2 * p * w, b = a + w;
                if (b >= chunks) {
                    std::copy(from + a * kChunk, from + re[a], to + a * kChunk);
                    return;
                }
                re[a] = std::size_t(
                    std::set_union(from + a * kChunk, from + re[a], from + b * kChunk, from + re[b], to + a * kChunk) -
                    to);
            },
            1);
        std::swap(from, to);
    }
    const std::size_t count = chunks ? re[0] : 0;
    if (from != out.data()) std::copy(from, from + count, out.data());
    out.resize(count);
}

/// out = the sorted distinct keys of in - s, in and in + s (in sorted, distinct): the cells
/// dilated by one along the axis whose packCell field has unit s. A shift keeps the order,
/// so this is a merge of three sorted runs.
void dilate(const std::vector<uint64_t>& in, uint64_t s, std::vector<uint64_t>& out) {
    out.clear();
    const std::size_t n = in.size();
    std::size_t a = 0, b = 0, c = 0;  // heads of the runs in - s, in, in + s
    while (c < n) {                   // in + s holds the largest key: it ends last
        uint64_t v = in[c] + s;
        if (b < n && in[b] < v) v = in[b];
        if (a < n && in[a] - s < v) v = in[a] - s;
        out.push_back(v);
        if (a < n && in[a] - s == v) ++a;
        if (b < n && in[b] == v) ++b;
        if (in[c] + s == v) ++c;
    }
}

/// The particles in (cell, index) order: cell c of `occ` (sorted, distinct) holds entries
/// start[c] .. start[c + 1] of px, py, pz and w[f] = m q[f] (m for the density), by index.
struct CellOrder {
    struct Slot {
        uint64_t key;
        uint32_t rank;
    };
    std::vector<Slot> table;
    std::vector<uint32_t> cell, start, at;
    std::vector<float> px, py, pz, w[kMaxSplatFields];
    void build(const std::vector<uint64_t>& occ, const Vec3f* x, const float* mass, const float* const* q, int fields,
               std::size_t n, float invH) {
        const std::size_t cells = occ.size();
        cell.resize(n);
        uint32_t* ci = cell.data();
        // Each cell's rank in `occ` from an open-addressed table of the cells (a quarter full
        // at most), a task per chunk of the particles, the last particle's cell kept.
        int bits = 2;
        while ((std::size_t(1) << bits) < 4 * cells) ++bits;
        const uint64_t mask = (uint64_t(1) << bits) - 1;
        table.assign(mask + 1, Slot{~uint64_t(0), 0});  // no cell packs to all ones
        auto home = [bits](uint64_t k) { return (k * 0x9E3779B97F4A7C15ull) >> (64 - bits); };
        for (std::size_t r = 0; r < cells; ++r) {
            uint64_t s = home(occ[r]);
            while (table[s].key != ~uint64_t(0)) s = (s + 1) & mask;
            table[s] = Slot{occ[r], uint32_t(r)};
        }
        const Slot* t = table.data();
        constexpr std::size_t kChunk = 4096;
        TbbExec{}.parallelFor(
            "splat-cell-index", (n + kChunk - 1) / kChunk,
            [=](std::size_t ch) {
                uint64_t last = ~uint64_t(0);
                uint32_t at = 0;
                for (std::size_t i = ch * kChunk, e = std::min(n, i + kChunk); i < e; ++i) {
                    int c[3];
                    CellKey::cellOf(x[i], invH, c);
                    const uint64_t k = packCell(c[0], c[1], c[2]);
                    if (k != last) {
                        uint64_t s = home(k);
                        while (t[s].key != k) s = (s + 1) & mask;  // every particle's cell is in the table
                        at = t[s].rank, last = k;
                    }
                    ci[i] = at;
                }
            },
            1);
        // A counting sort, stable: O(n) serial, about a third of a millisecond per 100K.
        start.assign(cells + 1, 0);
        for (std::size_t i = 0; i < n; ++i) ++start[ci[i] + 1];
        for (std::size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
        at.assign(start.begin(), start.end() - 1);
        px.resize(n), py.resize(n), pz.resize(n);
        for (int f = 0; f < fields; ++f) w[f].resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            const uint32_t o = at[ci[i]]++;
            px[o] = x[i].x, py[o] = x[i].y, pz[o] = x[i].z;
            for (int f = 0; f < fields; ++f) w[f][o] = splatWeight(mass[i], q[f] ? q[f][i] : 1.f);
        }
    }
};

/// Where a tile writes field f's voxels of brick b (an index into the bricks of the whole
/// splat): val[f][start[b] + e] and ijk[f][3 (start[b] + e) ..] for e < kept[f][b].
struct BrickOut {
    float* val[kMaxSplatFields] = {};
    int32_t* ijk[kMaxSplatFields] = {};
    uint32_t* kept[kMaxSplatFields] = {};
    const uint32_t* start = nullptr;
};

/// The voxels of a row that one AVX2 add takes.
constexpr int kLanes = 8;

/// Tiles of kTileCells^3 cells: the host's unit of work, a dense block of the voxels of its
/// cells that the particles of its cells and of the cells around it add to.
constexpr int kTileShift = 4;
constexpr int kTileCells = 1 << kTileShift;

/// A packCell field (21 bits) and the offset it adds to a cell coordinate.
constexpr uint64_t kField = (uint64_t(1) << 21) - 1;
constexpr int kFieldOffset = 1 << 20;

/// The tile of each brick (its packCell fields shifted by kTileShift), sorted, distinct.
std::vector<uint64_t> tilesOf(const std::vector<uint64_t>& bricks) {
    std::vector<uint64_t> t;
    uint64_t last = ~uint64_t(0);
    for (const uint64_t k : bricks) {
        const uint64_t tk = ((k >> 42 & kField) >> kTileShift) << 42 | ((k >> 21 & kField) >> kTileShift) << 21 |
                            (k & kField) >> kTileShift;
        if (tk != last) t.push_back(tk), last = tk;
    }
    std::sort(t.begin(), t.end());
    t.erase(std::unique(t.begin(), t.end()), t.end());
    return t;
}

/// The splat of one tile for C fields: every particle of the tile's cells and of the cells
/// around them, in (cell, index) order, adds m q W to the tile's voxels within h of it that
/// lie in a brick next to its cell (splat_step.h's sum for each voxel, in its order); then
/// each of the tile's bricks takes its voxels with a value > 0, in brick order.
template <int C>
struct TileSplat {
    const uint64_t* occ = nullptr;
    std::size_t nOcc = 0;
    const CellOrder* cells = nullptr;
    const uint64_t* bricks = nullptr;
    std::size_t nBricks = 0;
    BrickOut out;
    float h = 0, vs = 0, rho0 = 0;
    float coef = 0;  ///< SphKernel(h).poly6
    int per = 0;

    void operator()(uint64_t tile, std::vector<float>& buf) const {
        const int X[3] = {int((tile >> 42 & kField) << kTileShift) - kFieldOffset,
                          int((tile >> 21 & kField) << kTileShift) - kFieldOffset,
                          int((tile & kField) << kTileShift) - kFieldOffset};
        // The tile's voxels [vlo, vhi] per axis, and for a particle of cell X - 1 + m the
        // voxels of the bricks next to its cell: [alo[m], ahi[m]] within them.
        int vlo[3], vhi[3], dim[3], alo[3][kTileCells + 2], ahi[3][kTileCells + 2];
        for (int a = 0; a < 3; ++a) {
            int lo, hi;
            brickRange(X[a], h, vs, per, vlo[a], hi);
            brickRange(X[a] + kTileCells - 1, h, vs, per, lo, vhi[a]);
            dim[a] = vhi[a] - vlo[a] + 1;
            if (dim[a] <= 0) return;  // no voxel centre in the tile (a voxel wider than h)
            for (int m = 0; m < kTileCells + 2; ++m) {
                brickRange(X[a] + m - 2, h, vs, per, alo[a][m], hi);
                brickRange(X[a] + m, h, vs, per, lo, ahi[a][m]);
                alo[a][m] = std::max(alo[a][m], vlo[a]), ahi[a][m] = std::min(ahi[a][m], vhi[a]);
            }
        }
        // Rows of whole lane blocks (scatterRows adds aligned blocks), and a block's room past
        // the last row (scatterLanes adds a block from a row's first voxel it reaches).
        dim[0] = (dim[0] + kLanes - 1) / kLanes * kLanes;
        const std::size_t stride = std::size_t(dim[0]) * dim[1] * dim[2] + kLanes;
        buf.assign(stride * C + dim[0] + dim[1] + dim[2] + 3 * kLanes, 0.f);
        float* acc[C];
        for (int f = 0; f < C; ++f) acc[f] = buf.data() + f * stride;
        // The voxel centres' coordinates i vs per axis, from vlo (and a block's room past the
        // last): stored, so that no subtraction from them is contracted with their product.
        float* at[3] = {buf.data() + stride * C, nullptr, nullptr};
        at[1] = at[0] + dim[0] + kLanes, at[2] = at[1] + dim[1] + kLanes;
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < dim[a]; ++i) at[a][i] = splatCoord(vlo[a] + i, vs);
        const CellOrder& co = *cells;
        std::size_t hint = 0;
        for (int m0 = 0; m0 < kTileCells + 2; ++m0) {
            if (alo[0][m0] > ahi[0][m0]) continue;
            for (int m1 = 0; m1 < kTileCells + 2; ++m1) {
                if (alo[1][m1] > ahi[1][m1]) continue;
                const int cx = X[0] - 1 + m0, cy = X[1] - 1 + m1;
                const std::size_t lo = lowerBoundFrom(occ, nOcc, hint, packCell(cx, cy, X[2] - 1));
                const std::size_t hi = lowerBoundFrom(occ, nOcc, lo, packCell(cx, cy, X[2] + kTileCells + 1));
                hint = lo;
                for (std::size_t c = lo; c < hi; ++c) {
                    const int m2 = int(int64_t(occ[c] & kField) - kFieldOffset) - (X[2] - 1);
                    if (alo[2][m2] > ahi[2][m2]) continue;
                    const int range[3][2] = {
                        {alo[0][m0], ahi[0][m0]}, {alo[1][m1], ahi[1][m1]}, {alo[2][m2], ahi[2][m2]}};
                    bool narrow = false;
#if defined(CLOUD_HAVE_AVX2_LANES)
                    narrow = range[0][1] - range[0][0] < kLanes && range[1][1] - range[1][0] < kLanes &&
                             range[2][1] - range[2][0] < kLanes;
#endif
                    for (uint32_t p = co.start[c]; p < co.start[c + 1]; ++p) {
                        float w[C];
                        for (int f = 0; f < C; ++f) w[f] = co.w[f][p];
                        const Vec3f xp(co.px[p], co.py[p], co.pz[p]);
                        if (narrow)
                            scatterLanes(xp, w, range, vlo, dim, at, acc);
                        else
                            scatterRows(xp, w, range, vlo, dim, at, acc);
                    }
                }
            }
        }
        std::size_t bh = 0;
        for (int cx = X[0]; cx < X[0] + kTileCells; ++cx)
            for (int cy = X[1]; cy < X[1] + kTileCells; ++cy) {
                const std::size_t lo = lowerBoundFrom(bricks, nBricks, bh, packCell(cx, cy, X[2]));
                const std::size_t hi = lowerBoundFrom(bricks, nBricks, lo, packCell(cx, cy, X[2] + kTileCells));
                bh = lo;
                for (std::size_t b = lo; b < hi; ++b) emitBrick(b, vlo, dim, acc);
            }
    }

#if defined(CLOUD_HAVE_AVX2_LANES)
    /// acc[f][at + l] = splatAdd(acc[f][at + l], w_f, W) for the lanes l of `live` within h:
    /// kLanes voxels of a row at dx from the particle (dz, dy^2 the row's). A lane out of the
    /// range or of h adds 0 * 0: its sum keeps its bits.
    void addRow(__m256 dx, __m256 vdz, __m256 vdyy, __m256 live, const __m256* vw, float* const* acc,
                std::size_t at) const {
        const __m256 vh2 = _mm256_set1_ps(h * h);
        const __m256 r2 = _mm256_fmadd_ps(vdz, vdz, _mm256_fmadd_ps(dx, dx, vdyy));
        const __m256 d = _mm256_max_ps(_mm256_sub_ps(vh2, r2), _mm256_setzero_ps());
        const __m256 in = _mm256_and_ps(_mm256_cmp_ps(r2, vh2, _CMP_LT_OQ), live);
        const __m256 W = _mm256_and_ps(in, _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(coef), d), d), d));
        for (int f = 0; f < C; ++f) {
            float* a = acc[f] + at;
            _mm256_storeu_ps(a, _mm256_fmadd_ps(_mm256_and_ps(in, vw[f]), W, _mm256_loadu_ps(a)));
        }
    }

    /// scatterRows for ranges of at most kLanes voxels a side (voxels of h / 2 or larger):
    /// the rows that may hold a voxel within h from one test a plane (a lane a row), then
    /// one add a row from its first voxel in the range, with the same roundings.
    void scatterLanes(const Vec3f& xj, const float* w, const int (&range)[3][2], const int* vlo, const int* dim,
                      const float* const* at, float* const* acc) const {
        const __m256 vh2 = _mm256_set1_ps(h * h);
        const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        const int ia = range[0][0] - vlo[0], ja = range[1][0] - vlo[1], ka = range[2][0] - vlo[2];
        const int nk = range[2][1] - range[2][0] + 1;
        const uint32_t rowLanes = (1u << (range[1][1] - range[1][0] + 1)) - 1;
        const __m256 live =
            _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(range[0][1] - range[0][0] + 1), iota));
        const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(at[1] + ja), _mm256_set1_ps(xj.y));
        alignas(32) float dyy[kLanes];
        _mm256_store_ps(dyy, _mm256_mul_ps(dy, dy));
        const __m256 vdyy = _mm256_load_ps(dyy);
        float dzs[kLanes];
        uint64_t rows = 0;  // bit 8 k + j: the row (j, k) of the range
        for (int k = 0; k < nk; ++k) {
            // |p - x|^2 >= splatR2(0, dy, dz) in every rounding: a row beyond h holds no
            // voxel within it.
            const float dz = at[2][ka + k] - xj.z;
            dzs[k] = dz;
            const __m256 vdz = _mm256_set1_ps(dz);
            const __m256 t = _mm256_fmadd_ps(vdz, vdz, vdyy);
            rows |= uint64_t(uint32_t(_mm256_movemask_ps(_mm256_cmp_ps(t, vh2, _CMP_LT_OQ))) & rowLanes) << (8 * k);
        }
        const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(at[0] + ia), _mm256_set1_ps(xj.x));
        __m256 vw[C];
        for (int f = 0; f < C; ++f) vw[f] = _mm256_set1_ps(w[f]);
        for (; rows; rows &= rows - 1) {
            const int b = __builtin_ctzll(rows), k = b >> 3, j = b & 7;
            const std::size_t row = (std::size_t(ka + k) * dim[1] + std::size_t(ja + j)) * dim[0] + std::size_t(ia);
            addRow(dx, _mm256_set1_ps(dzs[k]), _mm256_set1_ps(dyy[j]), live, vw, acc, row);
        }
    }
#endif

    /// One particle's adds: voxels range[a][0] .. range[a][1] per axis (absolute indices,
    /// inside the tile), those closer than h.
    void scatterRows(const Vec3f& xj, const float* w, const int (&range)[3][2], const int* vlo, const int* dim,
                     const float* const* at, float* const* acc) const {
        const float h2 = h * h;
        const int ia = range[0][0], ib = range[0][1];
#if defined(CLOUD_HAVE_AVX2_LANES)
        const __m256 vx = _mm256_set1_ps(xj.x);
        const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        __m256 vw[C];
        for (int f = 0; f < C; ++f) vw[f] = _mm256_set1_ps(w[f]);
#endif
        for (int k = range[2][0]; k <= range[2][1]; ++k) {
            const float dz = at[2][k - vlo[2]] - xj.z;
            // |p - x|^2 >= dz^2 and >= splatR2(0, dy, dz) in every rounding: a plane or a row
            // beyond h holds no voxel within it.
            if (!(dz * dz < h2)) continue;
            for (int j = range[1][0]; j <= range[1][1]; ++j) {
                const float dy = at[1][j - vlo[1]] - xj.y;
                if (!(splatR2(0.f, dy, dz) < h2)) continue;
                const std::size_t row = (std::size_t(k - vlo[2]) * dim[1] + std::size_t(j - vlo[1])) * dim[0];
#if defined(CLOUD_HAVE_AVX2_LANES)
                // The scalar branch below in AVX2, with its fused multiply-adds and roundings.
                const __m256 vdz = _mm256_set1_ps(dz), vdyy = _mm256_set1_ps(dy * dy);
                for (int b = (ia - vlo[0]) & ~(kLanes - 1); b <= ib - vlo[0]; b += kLanes) {
                    const __m256i lane = _mm256_add_epi32(_mm256_set1_epi32(b), iota);
                    const __m256i live = _mm256_and_si256(_mm256_cmpgt_epi32(lane, _mm256_set1_epi32(ia - vlo[0] - 1)),
                                                          _mm256_cmpgt_epi32(_mm256_set1_epi32(ib - vlo[0] + 1), lane));
                    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(at[0] + b), vx);
                    addRow(dx, vdz, vdyy, _mm256_castsi256_ps(live), vw, acc, row + std::size_t(b));
                }
#else
                for (int i = ia; i <= ib; ++i) {
                    const float r2 = splatR2(at[0][i - vlo[0]] - xj.x, dy, dz);
                    if (!(r2 < h2)) continue;
                    const float W = splatKernel(coef, h2 - r2);
                    for (int f = 0; f < C; ++f) {
                        float& a = acc[f][row + std::size_t(i - vlo[0])];
                        a = splatAdd(a, w[f], W);
                    }
                }
#endif
            }
        }
    }

    /// Brick b's voxels with a value > 0, in brick order (k, then j, then i), per field.
    void emitBrick(std::size_t b, const int* vlo, const int* dim, float* const* acc) const {
        int c[3], lo[3], hi[3];
        unpackCell(bricks[b], c);
        for (int a = 0; a < 3; ++a) brickRange(c[a], h, vs, per, lo[a], hi[a]);
        for (int f = 0; f < C; ++f) {
            uint32_t kept = 0;
            const std::size_t at = out.start[b];
            for (int k = lo[2]; k <= hi[2]; ++k)
                for (int j = lo[1]; j <= hi[1]; ++j)
                    for (int i = lo[0]; i <= hi[0]; ++i) {
                        const std::size_t v =
                            (std::size_t(k - vlo[2]) * dim[1] + std::size_t(j - vlo[1])) * dim[0] + (i - vlo[0]);
                        const float value = acc[f][v] / rho0;
                        if (!(value > 0.f)) continue;
                        out.val[f][at + kept] = value;
                        int32_t* o = out.ijk[f] + 3 * (at + kept);
                        o[0] = i, o[1] = j, o[2] = k;
                        ++kept;
                    }
            out.kept[f][b] = kept;
        }
    }
};

/// splatRound's voxels and bits by a task per tile, for C fields at once: the bricks from
/// the occupied cells by three axis dilations (no sort of 27 keys a cell), the particles
/// copied out in (cell, index) order, each tile's scatter into room for every voxel of its
/// bricks, then each field's kept voxels packed in brick order.
template <int C>
std::vector<SparseVoxels> splat(const Vec3f* x, const float* mass, const float* const* q, std::size_t n, float h,
                                float vs, float rho0) {
    static_assert(sizeof(SparseVoxels().ijk[0]) == 3 * sizeof(int32_t), "voxel coordinates are packed");
    HostOps hostOps;
    std::vector<SparseVoxels> out(C);
    for (SparseVoxels& o : out) o.voxelSize = vs;
    if (n == 0) return out;
    std::vector<uint64_t> keys, occ, a, b;
    occupiedCells(x, n, 1.f / h, keys, occ);
    dilate(occ, 1, a);
    dilate(a, uint64_t(1) << 21, b);
    dilate(b, uint64_t(1) << 42, a);
    const std::vector<uint64_t>& bricks = a;
    const std::size_t nBricks = bricks.size();
    CellOrder order;
    order.build(occ, x, mass, q, C, n, 1.f / h);
    const int per = int(std::ceil(h / vs)) + 1;
    // Room for every voxel of every brick, then each field's kept ones packed.
    std::vector<uint32_t> room(nBricks + 1), start(nBricks + 1), at(nBricks + 1);
    std::array<std::vector<uint32_t>, C> kept;
    const uint64_t* bk = bricks.data();
    {
        uint32_t* r = room.data();
        TbbExec{}.parallelFor("splat-room", nBricks, [=](std::size_t i) {
            int c[3], lo, hi;
            unpackCell(bk[i], c);
            uint32_t total = 1;
            for (int d = 0; d < 3; ++d) {
                brickRange(c[d], h, vs, per, lo, hi);
                total *= hi >= lo ? uint32_t(hi - lo + 1) : 0u;
            }
            r[i] = total;
        });
    }
    hostOps.scan(room.data(), start.data(), nBricks);
    const std::size_t voxels = std::max<std::size_t>(start[nBricks], 1);
    std::array<std::unique_ptr<float[]>, C> val;
    std::array<std::unique_ptr<int32_t[]>, C> ijk;
    TileSplat<C> job;
    job.occ = occ.data(), job.nOcc = occ.size(), job.cells = &order;
    job.bricks = bk, job.nBricks = nBricks;
    job.h = h, job.vs = vs, job.rho0 = rho0, job.coef = SphKernel(h).poly6, job.per = per;
    job.out.start = start.data();
    for (int f = 0; f < C; ++f) {
        val[f].reset(new float[voxels]);
        ijk[f].reset(new int32_t[voxels * 3]);
        kept[f].assign(nBricks + 1, 0);
        job.out.val[f] = val[f].get(), job.out.ijk[f] = ijk[f].get(), job.out.kept[f] = kept[f].data();
    }
    const std::vector<uint64_t> tiles = tilesOf(bricks);
    tbb::enumerable_thread_specific<std::vector<float>> buffers;
    const uint64_t* tk = tiles.data();
    TbbExec{}.parallelFor(
        "splat", tiles.size(), [&, tk](std::size_t t) { job(tk[t], buffers.local()); }, 1);
    const uint32_t* st = start.data();
    for (int f = 0; f < C; ++f) {
        hostOps.scan(kept[f].data(), at.data(), nBricks);
        const std::size_t m = at[nBricks];
        out[f].ijk.resize(m);
        out[f].value.resize(m);
        const uint32_t *o = at.data(), *k = kept[f].data();
        const float* v = val[f].get();
        const int32_t* c = ijk[f].get();
        float* ov = out[f].value.data();
        int32_t* oc = reinterpret_cast<int32_t*>(out[f].ijk.data());
        TbbExec{}.parallelFor(
            "splat-compact", nBricks,
            [=](std::size_t i) {
                std::copy(v + st[i], v + st[i] + k[i], ov + o[i]);
                std::copy(c + 3 * std::size_t(st[i]), c + 3 * (std::size_t(st[i]) + k[i]), oc + 3 * std::size_t(o[i]));
            },
            64);
    }
    return out;
}

}  // namespace

SparseVoxels splatDensity(const Vec3f* x, const float* mass, std::size_t n, float h, float vs, float rho0) {
    const float* q = nullptr;
    return std::move(splat<1>(x, mass, &q, n, h, vs, rho0)[0]);
}

SparseVoxels splatQuantity(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs,
                           float rho0) {
    return std::move(splat<1>(x, mass, &q, n, h, vs, rho0)[0]);
}

std::vector<SparseVoxels> splatFields(const Vec3f* x, const float* mass, const float* const* q, int fields,
                                      std::size_t n, float h, float vs, float rho0) {
    static_assert(kMaxSplatFields == 3, "a splat instance per field count");
    switch (fields) {
        case 1:
            return splat<1>(x, mass, q, n, h, vs, rho0);
        case 2:
            return splat<2>(x, mass, q, n, h, vs, rho0);
        case 3:
            return splat<3>(x, mass, q, n, h, vs, rho0);
        default:
            CLOUD_THROW(ValueError, "splatFields: " << fields << " fields, expected 1 to " << kMaxSplatFields);
    }
}

std::vector<const float*> splatFieldArrays(const std::vector<SplatField>& fields, const float* water,
                                           const float* vapor) {
    if (fields.empty() || fields.size() > std::size_t(kMaxSplatFields))
        CLOUD_THROW(ValueError, "splat: " << fields.size() << " fields, expected 1 to " << kMaxSplatFields);
    std::vector<const float*> q;
    for (const SplatField f : fields)
        q.push_back(f == SplatField::Density ? nullptr : f == SplatField::Liquid ? water : vapor);
    return q;
}

namespace {
/// Whether lattice voxel (i, j, k) of `vs` has its centre inside the target.
bool voxelInside(const SdfFieldView& t, float vs, int i, int j, int k) {
    return t.phiAt(Vec3f(float(i), float(j), float(k)) * vs) < 0.f;
}
}  // namespace

bool TargetInterior::inside(const std::array<int32_t, 3>& c) const {
    if (!target.valid()) return false;
    int o[3];
    for (int a = 0; a < 3; ++a) {
        o[a] = c[a] - lo[a];
        if (o[a] < 0 || o[a] >= dim[a]) return voxelInside(target, voxelSize, c[0], c[1], c[2]);
    }
    const std::size_t row = std::size_t(o[1]) + std::size_t(dim[1]) * std::size_t(o[2]);
    return bits[row * rowWords + std::size_t(o[0] >> 6)] >> (o[0] & 63) & 1u;
}

TargetInterior targetInterior(const SdfFieldView& t, float vs) {
    TargetInterior in;
    in.target = t;
    in.voxelSize = vs;
    if (!t.valid()) return in;
    const Vec3f lo = t.boxMin(), hi = t.boxMax();
    for (int a = 0; a < 3; ++a) {
        in.lo[a] = int(std::ceil(lo[a] / vs));
        in.dim[a] = std::max(0, int(std::floor(hi[a] / vs)) - in.lo[a] + 1);
    }
    in.rowWords = (std::size_t(in.dim[0]) + 63) / 64;
    const std::size_t rows = std::size_t(in.dim[1]) * std::size_t(in.dim[2]);
    in.bits.assign(rows * in.rowWords, 0);
    uint64_t* bits = in.bits.data();
    in.count = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, rows), std::size_t(0),
        [&](const tbb::blocked_range<std::size_t>& r, std::size_t acc) {
            for (std::size_t row = r.begin(); row < r.end(); ++row) {
                const int j = in.lo[1] + int(row % std::size_t(in.dim[1]));
                const int k = in.lo[2] + int(row / std::size_t(in.dim[1]));
                uint64_t* w = bits + row * in.rowWords;
                for (int i = 0; i < in.dim[0]; ++i)
                    if (voxelInside(t, vs, in.lo[0] + i, j, k)) w[i >> 6] |= uint64_t(1) << (i & 63), ++acc;
            }
            return acc;
        },
        std::plus<std::size_t>());
    return in;
}

OverlapStats overlap(const SparseVoxels& v, float threshold, const TargetInterior& interior) {
    if (v.voxelSize != interior.voxelSize)
        CLOUD_THROW(ValueError, "overlap: the voxels are of " << v.voxelSize << " m, the target's interior of "
                                                              << interior.voxelSize << " m");
    OverlapStats s;
    s.targetVoxels = interior.count;
    // Counts, so a parallel sum is exact: the same numbers whatever the thread count.
    using Counts = std::pair<std::size_t, std::size_t>;  // cloud voxels, and those inside
    const Counts sum = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, v.value.size(), 4096), Counts(0, 0),
        [&](const tbb::blocked_range<std::size_t>& r, Counts acc) {
            for (std::size_t i = r.begin(); i < r.end(); ++i) {
                if (!(v.value[i] > threshold)) continue;
                ++acc.first;
                if (interior.inside(v.ijk[i])) ++acc.second;
            }
            return acc;
        },
        [](Counts a, const Counts& b) { return Counts(a.first + b.first, a.second + b.second); });
    s.cloudVoxels = sum.first;
    s.both = sum.second;
    const double uni = double(s.cloudVoxels) + double(s.targetVoxels) - double(s.both);
    s.iou = uni > 0 ? s.both / uni : 0;
    s.coverage = s.targetVoxels ? double(s.both) / s.targetVoxels : 0;
    return s;
}

}  // namespace cloud
