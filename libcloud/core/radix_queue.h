// libcloud/core/radix_queue.h - a monotone priority queue for Dijkstra over float distances.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

namespace cloud {

/// A monotone priority queue (radix heap) of non-negative float keys, as Dijkstra uses one:
/// it pops keys in non-decreasing order as long as no key pushed is below the last one
/// popped. A non-negative float's bits order as the float, so the keys are their bits; an
/// item sits in the bucket of the highest bit where its key differs from the last key popped.
class RadixQueue {
public:
    bool empty() const { return mSize == 0; }
    void push(float key, uint32_t id) {
        const uint32_t k = bitsOf(key);
        mBuckets[bucketOf(k)].push_back({k, id});
        ++mSize;
    }
    /// The item with the smallest key (any of them where several tie).
    std::pair<float, uint32_t> pop() {
        if (mBuckets[0].empty()) {
            int b = 1;
            while (mBuckets[b].empty()) ++b;
            // The bucket's smallest key becomes the last one popped: every other key of the
            // bucket then differs from it below bit b - 1, so they all move to lower buckets.
            uint32_t lo = UINT32_MAX;
            for (const Item& it : mBuckets[b]) lo = std::min(lo, it.key);
            mLast = lo;
            for (const Item& it : mBuckets[b]) mBuckets[bucketOf(it.key)].push_back(it);
            mBuckets[b].clear();
        }
        const Item it = mBuckets[0].back();
        mBuckets[0].pop_back();
        --mSize;
        float key;
        std::memcpy(&key, &it.key, sizeof key);
        return {key, it.id};
    }

private:
    struct Item {
        uint32_t key, id;
    };
    static uint32_t bitsOf(float f) {
        uint32_t k;
        std::memcpy(&k, &f, sizeof k);
        return k;
    }
    int bucketOf(uint32_t k) const { return k == mLast ? 0 : 32 - __builtin_clz(k ^ mLast); }
    std::vector<Item> mBuckets[33];
    uint32_t mLast = 0;
    std::size_t mSize = 0;
};

}  // namespace cloud
