#include "libcloud/sph/neighbor_grid.h"

#include <algorithm>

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

/// NeighborBodies::filter, eight candidates at a time on an AVX2 host: the same lists in the
/// same order (a keep mask per block, kept entries packed to the front through a table).
uint32_t filterRow(const Vec3f* x, std::size_t i, const uint32_t* cand, uint32_t ncand, float h2, uint32_t* out) {
#if defined(CLOUD_HAVE_AVX2_LANES)
    using L = Avx2Lanes;
    const LaneVec<F8> xi(x[i]);
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    uint32_t k = 0;
    for (uint32_t e = 0; e < ncand; e += 8) {
        const L::Block b = L::block(cand, e, ncand, i);
        const F8 d2 = length2(xi - L::gather(x, b));
        const __m256 near =
            _mm256_and_ps(_mm256_cmp_ps(d2.v, _mm256_set1_ps(h2), _CMP_LT_OQ), _mm256_castsi256_ps(b.live));
        const int m = _mm256_movemask_ps(near);
        const int kept = __builtin_popcount(unsigned(m));
        const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(kCompress.perm[m]));
        // A masked store of the kept entries only: nothing past them is touched.
        _mm256_maskstore_epi32(reinterpret_cast<int*>(out + k), _mm256_cmpgt_epi32(_mm256_set1_epi32(kept), lane),
                               _mm256_permutevar8x32_epi32(b.j, perm));
        k += uint32_t(kept);
    }
    return k;
#else
    return NeighborBodies::filter(x, i, cand, ncand, h2, out);
#endif
}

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
        TbbExec{}.parallelFor("neighbors", n, [=](std::size_t i) {
            count[i] = NeighborBodies::gather(g, x, i, h, stride, index + i * stride);
        });
        uint32_t most = 0;
        for (std::size_t i = 0; i < n; ++i) most = std::max(most, count[i]);
        if (NeighborBodies::fits(most, mStride)) return;
        mStride = NeighborBodies::grow(mStride, most);
    }
}

void NeighborGrid::filterNeighbors(const Vec3f* x, std::size_t n, float h) {
    mExactCount.resize(n);
    if (mExactIndex.size() < mIndex.size()) mExactIndex.resize(mIndex.size());
    const uint32_t* cand = mIndex.data();
    const uint32_t* ccount = mCount.data();
    uint32_t* out = mExactIndex.data();
    uint32_t* ocount = mExactCount.data();
    const uint32_t stride = mStride;
    const float h2 = h * h;
    TbbExec{}.parallelFor("neighbors-filter", n, [=](std::size_t i) {
        ocount[i] = filterRow(x, i, cand + i * stride, ccount[i], h2, out + i * stride);
    });
}

std::size_t NeighborGrid::neighborCount() const {
    std::size_t s = 0;
    for (uint32_t c : mExactCount) s += c;
    return s;
}

std::size_t NeighborGrid::bytes() const {
    return sizeof(uint32_t) *
           (mKey.capacity() + mCellStart.capacity() + mOrder.capacity() + mIndex.capacity() + mCount.capacity() +
            mScatter.capacity() + mExactIndex.capacity() + mExactCount.capacity());
}

}  // namespace cloud
