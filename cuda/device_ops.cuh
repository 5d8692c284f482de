// cuda/device_ops.cuh - the device side of the whole-array operations that the two-backend
// passes (libcloud/phase/phase_step.h, libcloud/splat/splat_step.h) take from an `Ops` type; the host
// side is libcloud/core/host_ops.h. cub for selection, sort and scan; the grid is
// NeighborGrid::build's (the same stable order). Device code only: no OpenVDB here.
#pragma once

#include <cuda_runtime.h>

#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>
#include <cub/device/device_select.cuh>

#include <algorithm>
#include <climits>
#include <memory>
#include <vector>

#include "cuda/parallel.cuh"
#include "libcloud/core/error.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/core/scratch.h"

namespace cloud {
namespace detail {

/// Device memory that grows (1.5x: no reallocation every frame when a count creeps up) and
/// frees itself.
template <typename T>
struct DeviceBuffer {
    T* ptr = nullptr;
    std::size_t cap = 0;
    DeviceBuffer() = default;
    DeviceBuffer(const DeviceBuffer&) = delete;
    DeviceBuffer& operator=(const DeviceBuffer&) = delete;
    ~DeviceBuffer() {
        if (ptr) cudaFree(ptr);
    }
    void swap(DeviceBuffer& o) { std::swap(ptr, o.ptr), std::swap(cap, o.cap); }
    std::size_t bytes() const { return cap * sizeof(T); }
};

template <typename T>
T* dataOf(DeviceBuffer<T>& a) {
    return a.ptr;
}

/// The item count of one cub call (an int): past 2^31 - 1 it would wrap, so it is refused.
inline int cubItems(std::size_t n) {
    if (n > std::size_t(INT_MAX))
        CLOUD_THROW(ResourceError, "CUDA: " << n << " items in one sort, selection or scan, over cub's 2^31 - 1");
    return int(n);
}

/// Grow `b` to hold `count` on `stream` (to 1.5 times its old size at least, where that
/// fits); `keep` copies the old contents. Out of memory throws ResourceError with `what` and
/// the sizes; without `keep` the buffer is then empty (the old one was freed first).
template <typename T>
void growBuffer(DeviceBuffer<T>& b, std::size_t count, bool keep, cudaStream_t stream, const char* what) {
    if (count <= b.cap) return;
    std::size_t cap = std::max(count, b.cap + b.cap / 2);
    if (!keep && b.ptr) {  // nothing to copy: free first, so that the peak is the new buffer alone
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
        cudaFree(b.ptr);
        b.ptr = nullptr, b.cap = 0;
    }
    T* q = nullptr;
    cudaError_t err = cudaMalloc(&q, cap * sizeof(T));
    if (err == cudaErrorMemoryAllocation && cap > count) {  // no room for the headroom: the size asked
        cudaGetLastError();
        cap = count;
        err = cudaMalloc(&q, cap * sizeof(T));
    }
    if (err == cudaErrorMemoryAllocation) {
        cudaGetLastError();
        size_t freeB = 0, totalB = 0;
        cudaMemGetInfo(&freeB, &totalB);
        CLOUD_THROW(ResourceError, "CUDA: out of device memory for " << what << " (" << cap * sizeof(T) << " bytes; "
                                                                     << freeB << " of " << totalB << " free)");
    }
    CLOUD_CUDA_CHECK(err);
    if (keep && b.ptr) CLOUD_CUDA_CHECK(cudaMemcpyAsync(q, b.ptr, b.cap * sizeof(T), cudaMemcpyDeviceToDevice, stream));
    if (b.ptr) {
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
        cudaFree(b.ptr);
    }
    b.ptr = q;
    b.cap = cap;
}

/// NeighborGrid::build on the device: bucket keys, a stable radix sort (the order of the CPU's
/// stable counting sort), cellStart[b] = the first sorted slot with key >= b (no atomics). The
/// buffers already hold n entries (cellStart tableSize(n) + 1); cub's scratch grows here.
inline GridView buildCellGrid(const CudaExec& ex, const Vec3f* pos, std::size_t n, float cell,
                              DeviceBuffer<uint32_t>& key, DeviceBuffer<uint32_t>& keyAlt, DeviceBuffer<uint32_t>& val,
                              DeviceBuffer<uint32_t>& valAlt, DeviceBuffer<uint32_t>& cellStart,
                              DeviceBuffer<uint8_t>& cubTemp) {
    const std::size_t table = CellKey::tableSize(n);
    const float inv = 1.f / cell;
    const uint32_t mask = uint32_t(table - 1);
    uint32_t* kp = key.ptr;
    uint32_t* vp = val.ptr;
    ex.parallelFor("grid-keys", n, [=] __device__(std::size_t i) {
        kp[i] = CellKey::bucketOf(pos[i], inv, mask);
        vp[i] = uint32_t(i);
    });
    int bits = 0;
    while ((std::size_t(1) << bits) < table) ++bits;
    cub::DoubleBuffer<uint32_t> k(key.ptr, keyAlt.ptr), v(val.ptr, valAlt.ptr);
    if (n > 0) {
        std::size_t temp = 0;
        CLOUD_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp, k, v, cubItems(n), 0, bits, ex.stream));
        growBuffer(cubTemp, temp, false, ex.stream, "cub scratch");
        ex.timed("cub-grid-sort", [&] {
            CLOUD_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(cubTemp.ptr, temp, k, v, cubItems(n), 0, bits, ex.stream));
        });
    }
    const uint32_t* sk = k.Current();
    uint32_t* start = cellStart.ptr;
    const uint32_t tbl = uint32_t(table);
    ex.parallelFor("grid-cells", n + 1,
                   [=] __device__(std::size_t e) { NeighborBodies::cellStartAt(e, n, sk, tbl, start); });
    return GridView{inv, mask, cellStart.ptr, v.Current()};
}

/// The Ops of libcloud/core/host_ops.h on the device. Scratch persists between calls (it only grows).
struct DeviceOps {
    CudaExec ex;
    bool eagerAirMemo = true;  // phase_step.h's condense: every air spot's density first, one thread a spot
    DeviceBuffer<uint64_t> slots[int(Scratch::Count)];  // libcloud/core/scratch.h
    DeviceBuffer<uint8_t> cubTemp;
    struct Grid {
        DeviceBuffer<uint32_t> key, keyAlt, val, valAlt, cellStart;
    } grids[int(GridSlot::Count)];

    template <typename T>
    T* scratch(Scratch slot, std::size_t count) {
        DeviceBuffer<uint64_t>& b = slots[int(slot)];
        growBuffer(b, (std::max<std::size_t>(count, 1) * sizeof(T) + 7) / 8, false, ex.stream, "scratch");
        return reinterpret_cast<T*>(b.ptr);
    }
    std::size_t bytes() const {
        std::size_t b = cubTemp.bytes();
        for (const auto& k : slots) b += k.bytes();
        for (const Grid& g : grids)
            b += g.key.bytes() + g.keyAlt.bytes() + g.val.bytes() + g.valAlt.bytes() + g.cellStart.bytes();
        return b;
    }
    std::size_t select(const uint8_t* flags, std::size_t n, uint32_t* out) {
        if (n == 0) return 0;
        uint32_t* iota = scratch<uint32_t>(Scratch::SelectIota, n);
        uint32_t* count = scratch<uint32_t>(Scratch::SelectCount, 1);
        ex.parallelFor("ops-iota", n, [=] __device__(std::size_t i) { iota[i] = uint32_t(i); });
        std::size_t temp = 0;
        CLOUD_CUDA_CHECK(cub::DeviceSelect::Flagged(nullptr, temp, iota, flags, out, count, cubItems(n), ex.stream));
        growBuffer(cubTemp, temp, false, ex.stream, "cub scratch");
        ex.timed("cub-select", [&] {
            CLOUD_CUDA_CHECK(
                cub::DeviceSelect::Flagged(cubTemp.ptr, temp, iota, flags, out, count, cubItems(n), ex.stream));
        });
        uint32_t c = 0;
        read(&c, count, 1);
        return c;
    }
    /// Stable radix sort of 63-bit keys; `swapped` when the result is in the Alt arrays
    /// (cub moves keys and values together).
    void sortPairs(uint64_t* keys, uint64_t* keysAlt, uint32_t* vals, uint32_t* valsAlt, std::size_t n, bool& swapped) {
        swapped = false;
        if (n == 0) return;
        cub::DoubleBuffer<uint64_t> k(keys, keysAlt);
        cub::DoubleBuffer<uint32_t> v(vals, valsAlt);
        std::size_t temp = 0;
        CLOUD_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp, k, v, cubItems(n), 0, 63, ex.stream));
        growBuffer(cubTemp, temp, false, ex.stream, "cub scratch");
        ex.timed("cub-sort-pairs", [&] {
            CLOUD_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(cubTemp.ptr, temp, k, v, cubItems(n), 0, 63, ex.stream));
        });
        swapped = k.Current() != keys;
    }
    void scan(const uint32_t* in, uint32_t* out, std::size_t n) {
        if (n > 0) {
            std::size_t temp = 0;
            CLOUD_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, temp, in, out, cubItems(n), ex.stream));
            growBuffer(cubTemp, temp, false, ex.stream, "cub scratch");
            ex.timed("cub-scan", [&] {
                CLOUD_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(cubTemp.ptr, temp, in, out, cubItems(n), ex.stream));
            });
        }
        ex.parallelFor("ops-scan-total", 1,
                       [=] __device__(std::size_t) { out[n] = n > 0 ? out[n - 1] + in[n - 1] : 0u; });
    }
    /// NeighborGrid::build on the device over pos (slot 0..2), into this object's buffers.
    GridView grid(GridSlot slot, const Vec3f* pos, std::size_t n, float cell) {
        Grid& g = grids[int(slot)];
        for (auto* b : {&g.key, &g.keyAlt, &g.val, &g.valAlt})
            growBuffer(*b, std::max<std::size_t>(n, 1), false, ex.stream, "a grid");
        growBuffer(g.cellStart, CellKey::tableSize(n) + 1, false, ex.stream, "a grid");
        return buildCellGrid(ex, pos, n, cell, g.key, g.keyAlt, g.val, g.valAlt, g.cellStart, cubTemp);
    }
    template <typename T>
    void read(T* dst, const T* src, std::size_t count) {
        if (count == 0) return;
        ex.timed("read-back", [&] {
            CLOUD_CUDA_CHECK(cudaMemcpyAsync(dst, src, count * sizeof(T), cudaMemcpyDeviceToHost, ex.stream));
        });
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
    }
};

}  // namespace detail
}  // namespace cloud
