// libcloud/core/platform.h - the one portability header.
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

/// SplitMix64: x advanced by the golden gamma and finalised. A portable, seedable hash and
/// stream step (std's distributions are implementation-defined): the same bits on every
/// compiler and on the device. A stream is s -> splitmix64(s), s += kSplitMixGamma.
constexpr uint64_t kSplitMixGamma = 0x9E3779B97F4A7C15ull;
CLOUD_HD_INLINE uint64_t splitmix64(uint64_t x) {
    x += kSplitMixGamma;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

}  // namespace cloud
