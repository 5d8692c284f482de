// libcloud/platform.h - the one portability header.
//
// CLOUD_HD marks functions that are compiled for both the host and the device. Under
// nvcc it expands to __host__ __device__; under a plain C++ compiler it is empty, so the
// same kernel bodies build into the TBB backend and the CUDA backend.
#pragma once

#if defined(__CUDACC__)
#define CLOUD_HD __host__ __device__
#define CLOUD_HD_INLINE __host__ __device__ __forceinline__
#else
#define CLOUD_HD
#define CLOUD_HD_INLINE inline
#endif

#if defined(__CUDA_ARCH__)
#define CLOUD_GPU_CODE 1
#endif

#include <cstddef>
#include <cstdint>

namespace cloud {

/// A non-owning view of a contiguous array that is valid on the side that owns the
/// memory (host memory on the host, device memory on the device). Like pbrt's pstd::span.
template <typename T>
struct Span {
    T* ptr = nullptr;
    std::size_t count = 0;

    CLOUD_HD_INLINE Span() = default;
    CLOUD_HD_INLINE Span(T* p, std::size_t n) : ptr(p), count(n) {}
    CLOUD_HD_INLINE T& operator[](std::size_t i) const { return ptr[i]; }
    CLOUD_HD_INLINE std::size_t size() const { return count; }
    CLOUD_HD_INLINE T* data() const { return ptr; }
    CLOUD_HD_INLINE bool empty() const { return count == 0; }
};

}  // namespace cloud
