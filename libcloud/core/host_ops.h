// libcloud/core/host_ops.h - the host side of the whole-array operations that the two-backend
// passes (libcloud/phase/phase_step.h, libcloud/splat/splat_step.h) take from an `Ops` type: TBB for
// the passes, std algorithms for selection, stable sort and scan, NeighborGrid for grids.
// The device side is cuda/device_ops.cuh (cub). Both give the same results in the same order.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/core/parallel.h"
#include "libcloud/core/scratch.h"

namespace cloud {

struct HostOps {
    TbbExec ex;
    std::vector<uint64_t> slots[int(Scratch::Count)];  // 8-byte aligned scratch
    NeighborGrid grids[int(GridSlot::Count)];
    std::size_t growths = 0;    // how many times scratch() had to reallocate a slot
    bool eagerAirMemo = false;  // phase_step.h's condense: the air spots' densities when first tried

    /// Scratch memory for `count` T in slot `slot` (libcloud/core/scratch.h; contents not kept
    /// between calls).
    template <typename T>
    T* scratch(Scratch slot, std::size_t count) {
        std::vector<uint64_t>& b = slots[int(slot)];
        const std::size_t words = (std::max<std::size_t>(count, 1) * sizeof(T) + 7) / 8;
        if (b.size() < words) {
            if (b.capacity() < words) ++growths;  // a reallocation, not a resize within capacity
            b.resize(words);
        }
        return reinterpret_cast<T*>(b.data());
    }
    /// out = the indices i < n with flags[i] != 0, in order; returns their count.
    std::size_t select(const uint8_t* flags, std::size_t n, uint32_t* out) {
        std::size_t k = 0;
        for (std::size_t i = 0; i < n; ++i)
            if (flags[i]) out[k++] = uint32_t(i);
        return k;
    }
    /// Stable sort of (keys, vals) by key; the result lands in the Alt arrays (swapped = true).
    void sortPairs(uint64_t* keys, uint64_t* keysAlt, uint32_t* vals, uint32_t* valsAlt, std::size_t n, bool& swapped) {
        std::vector<std::pair<uint64_t, uint32_t>> kv(n);
        for (std::size_t k = 0; k < n; ++k) kv[k] = {keys[k], vals[k]};
        std::stable_sort(kv.begin(), kv.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        for (std::size_t k = 0; k < n; ++k) keysAlt[k] = kv[k].first, valsAlt[k] = kv[k].second;
        swapped = true;
    }
    /// out[k] = in[0] + ... + in[k - 1] for k <= n (out has n + 1 entries).
    void scan(const uint32_t* in, uint32_t* out, std::size_t n) {
        uint32_t sum = 0;
        for (std::size_t k = 0; k < n; ++k) out[k] = sum, sum += in[k];
        out[n] = sum;
    }
    /// The hashed cell grid of NeighborGrid::build over pos (slot 0..2).
    GridView grid(GridSlot slot, const Vec3f* pos, std::size_t n, float cell) {
        NeighborGrid& g = grids[int(slot)];
        g.build(pos, n, cell);
        return g.grid();
    }
    template <typename T>
    void read(T* dst, const T* src, std::size_t count) {
        std::copy(src, src + count, dst);
    }
};

}  // namespace cloud
