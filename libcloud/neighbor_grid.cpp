#include "libcloud/neighbor_grid.h"

#include <algorithm>

namespace cloud {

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
        if (most <= mStride) return;
        while (mStride < most) mStride *= 2;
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
        ocount[i] = NeighborBodies::filter(x, i, cand + i * stride, ccount[i], h2, out + i * stride);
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
