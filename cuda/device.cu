// cuda/device.cu - device discovery. Device code only; no OpenVDB.
#include <cuda_runtime.h>

#include "libcloud/core/device.h"

namespace cloud {

CudaDeviceInfo queryCudaDevices() {
    CudaDeviceInfo info;
    info.compiled = true;
    int n = 0;
    cudaError_t err = cudaGetDeviceCount(&n);
    if (err != cudaSuccess || n == 0) {
        int runtime = 0;
        cudaRuntimeGetVersion(&runtime);
        info.whyNone = err != cudaSuccess ? cudaUnavailableReason(int(err), cudaGetErrorString(err), runtime)
                                          : "the NVIDIA driver sees no GPU";
        cudaGetLastError();
        return info;
    }
    info.count = n;
    cudaDeviceProp prop;
    if (cudaGetDeviceProperties(&prop, 0) == cudaSuccess) info.name = prop.name;
    size_t freeB = 0, totalB = 0;
    if (cudaMemGetInfo(&freeB, &totalB) == cudaSuccess) info.freeMemory = freeB, info.totalMemory = totalB;
    return info;
}

}  // namespace cloud
