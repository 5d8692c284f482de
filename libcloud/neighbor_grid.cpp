#include "libcloud/neighbor_grid.h"

#include <algorithm>

namespace cloud {

void NeighborGrid::build(const Vec3f* x, std::size_t n, float cell) {
    mInvCell = 1.f / cell;
    std::size_t table = 1024;
    while (table < 2 * n) table <<= 1;
    mMask = uint32_t(table - 1);
    mKey.resize(n);
    mOrder.resize(n);
    mCellStart.assign(table + 1, 0);
    const float inv = mInvCell;
    const uint32_t mask = mMask;
    uint32_t* key = mKey.data();
    TbbExec{}.parallelFor("grid-keys", n, [=](std::size_t i) {
        int c[3];
        CellKey::cellOf(x[i], inv, c);
        key[i] = CellKey::hash(c[0], c[1], c[2], mask);
    });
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
    const float h2 = h * h;
    for (;;) {
        if (mIndex.size() < n * mStride) mIndex.resize(n * mStride);
        uint32_t* count = mCount.data();
        uint32_t* index = mIndex.data();
        const uint32_t stride = mStride;
        TbbExec{}.parallelFor("neighbors", n, [=](std::size_t i) {
            uint32_t c = 0;
            uint32_t* out = index + i * stride;
            const Vec3f xi = x[i];
            const uint32_t last = stride - 1;
            g.forCandidatesWithin(xi, h, [&](uint32_t j) {
                // Branch-free as in filterNeighbors; past the row's end the last slot is
                // overwritten, and the pass repeats with a wider stride.
                out[c < last ? c : last] = j;
                c += (j != i && length2(xi - x[j]) < h2) ? 1u : 0u;
            });
            count[i] = c;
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
        const Vec3f xi = x[i];
        const uint32_t* c = cand + i * stride;
        uint32_t* o = out + i * stride;
        uint32_t k = 0;
        // Branch-free: write every candidate, advance only past the kept ones (a kept/dropped
        // pattern is random in a moving cloud, and mispredicted branches cost more than the
        // stores). The slot row has room: k <= e < count <= stride.
        for (uint32_t e = 0, ce = ccount[i]; e < ce; ++e) {
            const uint32_t j = c[e];
            o[k] = j;
            k += length2(xi - x[j]) < h2 ? 1u : 0u;
        }
        ocount[i] = k;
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
