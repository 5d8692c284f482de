// cuda/parallel.cuh - the CUDA side of the parallel-for (see libcloud/core/parallel.h).
// Device code only: never include OpenVDB here; grids reach the device as dense arrays or
// NanoVDB.
#pragma once

#include <cuda_runtime.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <string>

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

/// CLOUD_CUDA_PROFILE=1: every launch and whole-array operation synchronised and timed on the
/// host by name (launch overhead included), the table printed to stderr when the simulation
/// ends. For finding the slow pass of a stage; the stage tables stay the figures to report.
struct LaunchProfile {
    struct Entry {
        double ms = 0;
        long calls = 0;
    };
    std::map<std::string, Entry> byName;
    void print(std::FILE* f) const {
        std::fprintf(f, "%-28s %12s %10s %12s\n", "launch (CLOUD_CUDA_PROFILE)", "total ms", "calls", "ms/call");
        for (const auto& [name, e] : byName)
            std::fprintf(f, "%-28s %12.3f %10ld %12.4f\n", name.c_str(), e.ms, e.calls, e.ms / double(e.calls));
    }
};

struct CudaExec {
    static constexpr Backend backend = Backend::Cuda;
    cudaStream_t stream = nullptr;
    bool debugSync = false;            ///< synchronise and check after every launch
    LaunchProfile* profile = nullptr;  ///< CLOUD_CUDA_PROFILE: time every launch by name

    /// Runs `f` (launches on `stream`); with a profile, synchronised before and after and timed as `name`.
    template <typename F>
    void timed(const char* name, const F& f) const {
        if (!profile) return f();
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
        const auto t0 = std::chrono::steady_clock::now();
        f();
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
        LaunchProfile::Entry& e = profile->byName[name];
        e.ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        ++e.calls;
    }

    /// `grain` 1 (items heavy and uneven, like a cell of phase sites): one thread a block, so
    /// that the items run on separate warps and SMs instead of diverging inside one warp.
    template <typename F>
    void parallelFor(const char* name, std::size_t n, const F& f, std::size_t grain = 0) const {
        if (n == 0) return;
        // Block size from the occupancy API, cached once per functor type.
        static int blockSize = 0;
        if (blockSize == 0) {
            int minGrid = 0;
            CLOUD_CUDA_CHECK(cudaOccupancyMaxPotentialBlockSize(&minGrid, &blockSize, cloudParallelForKernel<F>, 0, 0));
            if (blockSize <= 0) blockSize = 256;
        }
        const int threads = grain == 1 ? 1 : blockSize;
        const std::size_t blocks = (n + threads - 1) / threads;
        timed(name, [&] {
            cloudParallelForKernel<F><<<unsigned(blocks), threads, 0, stream>>>(n, f);
            cudaError_t err = cudaGetLastError();
            if (err != cudaSuccess)
                CLOUD_THROW(CudaError, "CUDA: launch of '" << name << "' failed: " << cudaGetErrorString(err));
        });
        if (debugSync) CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
    }
    void synchronize() const { CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream)); }
};

}  // namespace cloud
