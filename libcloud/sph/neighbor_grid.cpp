#include "libcloud/sph/neighbor_grid.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "libcloud/sph/lanes.h"

namespace cloud {

namespace {

#if defined(CLOUD_HAVE_AVX2_LANES)
/// For each 8-bit keep mask, the permutation that moves the kept lanes to the front, in order.
struct CompressTable {
    alignas(32) uint32_t perm[256][8];
    CompressTable() {
        for (int m = 0; m < 256; ++m) {
            int k = 0;
            for (int l = 0; l < 8; ++l)
                if (m >> l & 1) perm[m][k++] = uint32_t(l);
            for (; k < 8; ++k) perm[m][k] = 0;
        }
    }
};
const CompressTable kCompress;
#endif

#if defined(CLOUD_HAVE_AVX2_LANES)
/// A block of eight candidates j (lanes `live`) at squared distances d2 appended to a row of
/// `last` + 1 slots holding c: those closer than sqrt(h2), the particle itself excepted, in
/// lane order, as NeighborBodies::gather stores them. Packed to the front and stored whole
/// while the row has 8 slots before its last; past that one at a time. Returns the new count.
inline uint32_t appendKept(__m256i j, __m256i live, __m256i self, F8 d2, __m256 h2, uint32_t* out, uint32_t c,
                           uint32_t last) {
    const __m256 keep = _mm256_andnot_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(j, self)),
                                         _mm256_and_ps(_mm256_cmp_ps(d2.v, h2, _CMP_LT_OQ), _mm256_castsi256_ps(live)));
    const int m = _mm256_movemask_ps(keep);
    if (c + 8 <= last) {
        const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(kCompress.perm[m]));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + c), _mm256_permutevar8x32_epi32(j, perm));
        return c + uint32_t(__builtin_popcount(unsigned(m)));
    }
    alignas(32) uint32_t jj[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(jj), j);
    for (int l = 0; l < 8; ++l)
        if (m >> l & 1) out[c < last ? c : last] = jj[l], ++c;
    return c;
}
#endif

/// NeighborBodies::filter, eight candidates at a time on an AVX2 host: the same lists in the
/// same order (appendKept; a row never holds the particle itself, nor more than stride - 1).
uint32_t filterRow(const Vec3f* x, std::size_t n, std::size_t i, const uint32_t* cand, uint32_t ncand, float h2,
                   uint32_t stride, uint32_t* out) {
#if defined(CLOUD_HAVE_AVX2_LANES)
    using L = Avx2Lanes;
    const LaneVec<F8> xi(x[i]);
    const __m256 h2v = _mm256_set1_ps(h2);
    const __m256i self = _mm256_set1_epi32(int(i));
    uint32_t k = 0;
    for (uint32_t e = 0; e < ncand; e += 8) {
        const L::Block b = L::block(cand, e, ncand, i, n);
        k = appendKept(b.j, b.live, self, length2(xi - L::gather(x, b)), h2v, out, k, stride - 1);
    }
    return k;
#else
    (void)n, (void)stride;
    return NeighborBodies::filter(x, i, cand, ncand, h2, out);
#endif
}

/// NeighborBodies::gather, eight candidates of a cell at a time on an AVX2 host: the same
/// rows in the same order and the same counts (fits() reads them alike; appendKept).
uint32_t gatherRow(const GridView& g, const Vec3f* x, std::size_t n, std::size_t i, float h, uint32_t stride,
                   uint32_t* out) {
#if defined(CLOUD_HAVE_AVX2_LANES)
    using L = Avx2Lanes;
    const Vec3f xi = x[i];
    const LaneVec<F8> xi8(xi);
    const __m256 h2 = _mm256_set1_ps(h * h);
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i self = _mm256_set1_epi32(int(i)), lastIndex = _mm256_set1_epi32(int(n - 1));
    const uint32_t last = stride - 1;
    uint32_t c = 0;
    g.forCellsWithin(xi, h, [&](int, uint32_t bucket) {
        const uint32_t k1 = g.cellStart[bucket + 1];
        for (uint32_t k = g.cellStart[bucket]; k < k1; k += 8) {
            const uint32_t left = k1 - k;
            const __m256i live = _mm256_cmpgt_epi32(_mm256_set1_epi32(int(left < 8 ? left : 8)), lane);
            // order[] holds n entries: the eight from k are loaded whole where they lie inside.
            const __m256i raw = k + 8 <= n ? _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g.order + k))
                                           : _mm256_maskload_epi32(reinterpret_cast<const int*>(g.order + k), live);
            const __m256i j = _mm256_blendv_epi8(self, raw, live);
            const bool lastIn = _mm256_movemask_epi8(_mm256_cmpeq_epi32(j, lastIndex)) != 0;
            const F8 d2 = length2(xi8 - L::gather(x, L::Block{j, live, lastIn}));
            c = appendKept(j, live, self, d2, h2, out, c, last);
        }
    });
    return c;
#else
    (void)n;
    return NeighborBodies::gather(g, x, i, h, stride, out);
#endif
}

#if defined(CLOUD_HAVE_AVX2_LANES)
/// The candidates of every particle of one cell c: the particles of the 27 buckets around it
/// (offset o as in GridView::forCellsWithin), copied once as positions by axis and indices,
/// so that each particle of the cell tests them with plain loads. A particle's row then
/// takes the offsets that cellsNear keeps, skipping a bucket an earlier kept offset took:
/// gather()'s cells in gather()'s order, each bucket's particles in its order.
struct CellCandidates {
    std::vector<float> x, y, z;
    std::vector<uint32_t> j;
    uint32_t begin[28];
    uint32_t bucket[27];
    bool repeats = false;  ///< two offsets share a bucket

    void fill(const GridView& g, const Vec3f* pos, const int c[3]) {
        uint32_t total = 0;
        // A bucket seen twice: a set of 64 slots (open addressing on the low bits).
        uint32_t seen[64];
        std::fill(seen, seen + 64, ~0u);
        repeats = false;
        for (int o = 0; o < 27; ++o) {
            const uint32_t b = g.bucketAt(c, o);
            bucket[o] = b;
            total += g.cellStart[b + 1] - g.cellStart[b];
            uint32_t k = b & 63u;
            while (seen[k] != ~0u && seen[k] != b) k = (k + 1) & 63u;
            repeats |= seen[k] == b;
            seen[k] = b;
        }
        // Eight spare entries: a block's loads at the last segment's end stay inside.
        if (x.size() < total + 8) x.resize(total + 8), y.resize(total + 8), z.resize(total + 8), j.resize(total + 8);
        uint32_t at = 0;
        for (int o = 0; o < 27; ++o) {
            begin[o] = at;
            for (uint32_t k = g.cellStart[bucket[o]]; k < g.cellStart[bucket[o] + 1]; ++k, ++at) {
                const uint32_t q = g.order[k];
                x[at] = pos[q].x, y[at] = pos[q].y, z[at] = pos[q].z, j[at] = q;
            }
        }
        begin[27] = at;
    }

    /// The row of particle i (in this cell) within radius h: gatherRow's entries and count.
    uint32_t row(const GridView& g, const Vec3f* pos, std::size_t i, float h, uint32_t stride, uint32_t* out) const {
        const Vec3f xi = pos[i];
        int c[3];
        const uint32_t near = g.cellsNear(xi, h, c);
        const __m256 px = _mm256_set1_ps(xi.x), py = _mm256_set1_ps(xi.y), pz = _mm256_set1_ps(xi.z);
        const __m256 h2 = _mm256_set1_ps(h * h);
        const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), self = _mm256_set1_epi32(int(i));
        const uint32_t last = stride - 1;
        uint32_t c0 = 0;
        for (int o = 0; o < 27; ++o) {
            if (!(near >> o & 1u)) continue;
            if (repeats) {
                bool dup = false;
                for (int e = 0; e < o; ++e) dup |= (near >> e & 1u) && bucket[e] == bucket[o];
                if (dup) continue;
            }
            const uint32_t k1 = begin[o + 1];
            for (uint32_t k = begin[o]; k < k1; k += 8) {
                const uint32_t left = k1 - k;
                const __m256i live = _mm256_cmpgt_epi32(_mm256_set1_epi32(int(left < 8 ? left : 8)), lane);
                const F8 dx = _mm256_sub_ps(px, _mm256_loadu_ps(x.data() + k));
                const F8 dy = _mm256_sub_ps(py, _mm256_loadu_ps(y.data() + k));
                const F8 dz = _mm256_sub_ps(pz, _mm256_loadu_ps(z.data() + k));
                // length2 as gatherRow computes it (the same contraction).
                const F8 d2 = length2(LaneVec<F8>(dx, dy, dz));
                const __m256i jj = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(j.data() + k));
                c0 = appendKept(jj, live, self, d2, h2, out, c0, last);
            }
        }
        return c0;
    }
};
#endif

}  // namespace

void NeighborGrid::build(const Vec3f* x, std::size_t n, float cell) {
    mInvCell = 1.f / cell;
    const std::size_t table = CellKey::tableSize(n);
    mMask = uint32_t(table - 1);
    mKey.resize(n);
    mOrder.resize(n);
    mCellStart.assign(table + 1, 0);
    const float inv = mInvCell;
    const uint32_t mask = mMask;
    uint32_t* key = mKey.data();
    TbbExec{}.parallelFor("grid-keys", n, [=](std::size_t i) { key[i] = CellKey::bucketOf(x[i], inv, mask); });
    // Counting sort: histogram, exclusive scan, stable scatter. Serial: O(n + table), about
    // a millisecond per 100K particles, and deterministic.
    for (std::size_t i = 0; i < n; ++i) ++mCellStart[key[i] + 1];
    for (std::size_t b = 0; b < table; ++b) mCellStart[b + 1] += mCellStart[b];
    mScatter.assign(mCellStart.begin(), mCellStart.end() - 1);
    for (std::size_t i = 0; i < n; ++i) mOrder[mScatter[key[i]]++] = uint32_t(i);
}

void NeighborGrid::buildNeighbors(const Vec3f* x, std::size_t n, float h) {
    mCount.resize(n);
    const GridView g = grid();
    for (;;) {
        if (mIndex.size() < n * mStride) mIndex.resize(n * mStride);
        uint32_t* count = mCount.data();
        uint32_t* index = mIndex.data();
        const uint32_t stride = mStride;
#if defined(CLOUD_HAVE_AVX2_LANES)
        // Runs of particles in one cell (the simulation sorts them by cell before a build)
        // share its candidates; a particle alone in its run takes gatherRow.
        tbb::enumerable_thread_specific<CellCandidates> buffers;
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
            CellCandidates& cc = buffers.local();
            const float inv = g.invCell;
            for (std::size_t i = r.begin(); i < r.end();) {
                int c[3], d[3];
                CellKey::cellOf(x[i], inv, c);
                std::size_t e = i + 1;
                for (; e < r.end(); ++e) {
                    CellKey::cellOf(x[e], inv, d);
                    if (d[0] != c[0] || d[1] != c[1] || d[2] != c[2]) break;
                }
                if (e - i < 2) {
                    count[i] = gatherRow(g, x, n, i, h, stride, index + i * stride);
                } else {
                    cc.fill(g, x, c);
                    for (std::size_t k = i; k < e; ++k) count[k] = cc.row(g, x, k, h, stride, index + k * stride);
                }
                i = e;
            }
        });
#else
        TbbExec{}.parallelFor("neighbors", n,
                              [=](std::size_t i) { count[i] = gatherRow(g, x, n, i, h, stride, index + i * stride); });
#endif
        uint32_t most = 0;
        for (std::size_t i = 0; i < n; ++i) most = std::max(most, count[i]);
        if (NeighborBodies::fits(most, mStride)) return;
        mStride = NeighborBodies::grow(mStride, most);
    }
}

bool NeighborGrid::patchNeighbors(const Vec3f* oldRef, std::size_t nOld, const uint32_t* newOf, const Vec3f* pos,
                                  std::size_t n, float radius, float keep2, float h, Vec3f* ref) {
    // The old rows are ordered by the old table's buckets: a table of another size (or
    // another cell) orders them differently.
    if (CellKey::tableSize(n) != std::size_t(mMask) + 1 || 1.f / radius != mInvCell || mCount.size() != nOld)
        return false;
    const uint32_t stride = mStride;
    // Each slot's old particle (kNoSlot: a new one), whether it is placed (its row gathered
    // anew) and its reference. A kept particle in its own slot within sqrt(keep2) of its
    // reference keeps both; one moved to another slot keeps its reference but is placed.
    mOldOf.assign(n, kNoSlot);
    mPlaced.resize(n);
    uint32_t* oldOf = mOldOf.data();
    uint8_t* placed = mPlaced.data();
    TbbExec{}.parallelFor("patch-refs", nOld, [=](std::size_t i) {
        if (newOf[i] != kNoSlot) oldOf[newOf[i]] = uint32_t(i);
    });
    TbbExec{}.parallelFor("patch-refs", n, [=](std::size_t w) {
        const uint32_t i = oldOf[w];
        const bool keep = i != kNoSlot && length2(pos[w] - oldRef[i]) <= keep2;  // NaN is placed
        placed[w] = keep && i == w ? 0 : 1;
        ref[w] = keep ? oldRef[i] : pos[w];
    });
    mPlacedList.clear();
    for (std::size_t w = 0; w < n; ++w)
        if (placed[w]) mPlacedList.push_back(uint32_t(w));
    // The old particles whose entries leave the rows (removed, or placed): the rows that hold
    // one are the rows of its old candidates (the relation is symmetric). Those of them that
    // stay in place, unplaced, are merged again from their old rows (`redo`).
    mRedo.assign(n, 0);
    uint8_t* redo = mRedo.data();
    auto leaves = [&](uint32_t o) { return newOf[o] == kNoSlot || placed[newOf[o]]; };
    for (std::size_t o = 0; o < nOld; ++o) {
        if (!leaves(uint32_t(o))) continue;
        const uint32_t* row = mIndex.data() + o * stride;
        for (uint32_t e = 0; e < mCount[o]; ++e)
            if (!leaves(row[e])) redo[row[e]] = 1;
    }

    build(ref, n, radius);
    const GridView g = grid();
    mIndex.resize(std::max(mIndex.size(), n * stride));
    mExactIndex.resize(std::max(mExactIndex.size(), n * stride));
    mExactCount.resize(n);
    // The rows stay in their slots: a placed row is gathered over its old one, an unplaced
    // row keeps its old entries and count until it is merged below.
    mCount.resize(n);
    uint32_t* idx = mIndex.data();
    uint32_t* cnt = mCount.data();
    const uint32_t* list = mPlacedList.data();
    TbbExec{}.parallelFor("patch-gather", mPlacedList.size(), [=](std::size_t k) {
        const uint32_t t = list[k];
        cnt[t] = gatherRow(g, ref, n, t, radius, stride, idx + std::size_t(t) * stride);
    });
    uint32_t most = 0;
    for (uint32_t t : mPlacedList) most = std::max(most, cnt[t]);
    if (!NeighborBodies::fits(most, stride)) return false;

    // Every placed t joins the rows of its unplaced candidates: counted, scanned, scattered
    // with t ascending.
    mInsStart.assign(n + 1, 0);
    uint32_t* start = mInsStart.data();
    for (uint32_t t : mPlacedList)
        for (uint32_t e = 0; e < cnt[t]; ++e) {
            const uint32_t j = idx[std::size_t(t) * stride + e];
            if (!placed[j]) ++start[j + 1];
        }
    for (std::size_t w = 0; w < n; ++w) start[w + 1] += start[w];
    mIns.resize(start[n]);
    mScatter.assign(start, start + n);
    for (uint32_t t : mPlacedList)
        for (uint32_t e = 0; e < cnt[t]; ++e) {
            const uint32_t j = idx[std::size_t(t) * stride + e];
            if (!placed[j]) mIns[mScatter[j]++] = t;
        }

    // The unplaced rows that change: those that lose an entry are merged from their old row
    // (same slot, same indices) without it; those that only gain are merged in place.
    mScatter.clear();
    for (std::size_t w = 0; w < n; ++w)
        if (!placed[w] && (redo[w] || start[w + 1] > start[w])) mScatter.push_back(uint32_t(w));
    const uint32_t* key = mKey.data();
    uint32_t* ins = mIns.data();
    const uint32_t* rows = mScatter.data();
    tbb::enumerable_thread_specific<std::vector<uint32_t>> buffers{std::vector<uint32_t>(stride)};
    TbbExec{}.parallelFor("patch-rows", mScatter.size(), [&, ins, rows, start, idx, cnt, key, redo](std::size_t k) {
        const uint32_t w = rows[k];
        uint32_t* row = idx + std::size_t(w) * stride;
        const uint32_t nins = start[w + 1] - start[w];
        if (!redo[w]) {
            cnt[w] = NeighborBodies::insertRow(g, ref, w, radius, key, row, cnt[w], ins + start[w], nins, stride);
            return;
        }
        std::vector<uint32_t>& tmp = buffers.local();
        const uint32_t c = NeighborBodies::patchRow(g, ref, w, radius, key, row, cnt[w], newOf, placed, ins + start[w],
                                                    nins, stride, tmp.data());
        std::copy(tmp.begin(), tmp.begin() + std::min(c, stride), row);
        cnt[w] = c;
    });
    most = 0;
    for (uint32_t w : mScatter) most = std::max(most, cnt[w]);
    if (!NeighborBodies::fits(most, stride)) return false;
    // The rows that changed, filtered again at pos: the placed ones and those just merged.
    mScatter.insert(mScatter.end(), mPlacedList.begin(), mPlacedList.end());
    filterRows(pos, mScatter.data(), mScatter.size(), h);
    return true;
}

void NeighborGrid::filterNeighbors(const Vec3f* x, std::size_t n, float h) {
    mExactCount.resize(n);
    if (mExactIndex.size() < mIndex.size()) mExactIndex.resize(mIndex.size());
    filterRows(x, nullptr, n, h);
}

void NeighborGrid::filterRows(const Vec3f* x, const uint32_t* rows, std::size_t count, float h) {
    const uint32_t* cand = mIndex.data();
    const uint32_t* ccount = mCount.data();
    uint32_t* out = mExactIndex.data();
    uint32_t* ocount = mExactCount.data();
    const uint32_t stride = mStride;
    const float h2 = h * h;
    const std::size_t n = mCount.size();
    TbbExec{}.parallelFor("neighbors-filter", count, [=](std::size_t k) {
        const std::size_t i = rows ? rows[k] : k;
        ocount[i] = filterRow(x, n, i, cand + i * stride, ccount[i], h2, stride, out + i * stride);
    });
}

std::size_t NeighborGrid::neighborCount() const {
    std::size_t s = 0;
    for (uint32_t c : mExactCount) s += c;
    return s;
}

std::size_t NeighborGrid::bytes() const {
    return mPlaced.capacity() +
           sizeof(uint32_t) *
               (mKey.capacity() + mCellStart.capacity() + mOrder.capacity() + mIndex.capacity() + mCount.capacity() +
                mScatter.capacity() + mExactIndex.capacity() + mExactCount.capacity() + mPlacedList.capacity() +
                mOldOf.capacity() + mInsStart.capacity() + mIns.capacity()) +
           mRedo.capacity();
}

}  // namespace cloud
