// cuda/parallel.cuh - the CUDA side of the parallel-for (see libcloud/core/parallel.h).
// Device code only: never include OpenVDB here; grids reach the device as dense arrays or
// NanoVDB.
#pragma once

#include <cuda_runtime.h>

#include "libcloud/core/error.h"
#include "libcloud/core/parallel.h"

/// Wrap every CUDA runtime call: reports the error string, file and line, throws CudaError.
#define CLOUD_CUDA_CHECK(call)                                                                                         \
    do {                                                                                                               \
        cudaError_t cloud_err_ = (call);                                                                               \
        if (cloud_err_ != cudaSuccess)                                                                                 \
            CLOUD_THROW(CudaError, "CUDA: " << cudaGetErrorString(cloud_err_) << " (" #call ") at " << __FILE__ << ":" \
                                            << __LINE__);                                                              \
    } while (0)

namespace cloud {

template <typename F>
__global__ void cloudParallelForKernel(std::size_t n, F f) {
    const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
    if (i < n) f(i);
}

struct CudaExec {
    static constexpr Backend backend = Backend::Cuda;
    cudaStream_t stream = nullptr;
    bool debugSync = false;  ///< synchronise and check after every launch

    template <typename F>
    void parallelFor(const char* name, std::size_t n, const F& f, std::size_t /*grain: host only*/ = 0) const {
        if (n == 0) return;
        // Block size from the occupancy API, cached once per functor type.
        static int blockSize = 0;
        if (blockSize == 0) {
            int minGrid = 0;
            CLOUD_CUDA_CHECK(cudaOccupancyMaxPotentialBlockSize(&minGrid, &blockSize, cloudParallelForKernel<F>, 0, 0));
            if (blockSize <= 0) blockSize = 256;
        }
        const std::size_t blocks = (n + blockSize - 1) / blockSize;
        cloudParallelForKernel<F><<<unsigned(blocks), blockSize, 0, stream>>>(n, f);
        cudaError_t err = cudaGetLastError();
        if (err != cudaSuccess)
            CLOUD_THROW(CudaError, "CUDA: launch of '" << name << "' failed: " << cudaGetErrorString(err));
        if (debugSync) CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
    }
    void synchronize() const { CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream)); }
};

}  // namespace cloud
