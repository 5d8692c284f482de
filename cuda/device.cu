// cuda/device.cu - device discovery. Device code only; no OpenVDB.
#include <cuda_runtime.h>

#include "libcloud/core/device.h"

namespace cloud {

static_assert(kCudaErrorInsufficientDriver == int(cudaErrorInsufficientDriver) &&
                  kCudaErrorNoDevice == int(cudaErrorNoDevice),
              "device.h's cudaError_t values");

CudaDeviceInfo queryCudaDevices() {
    CudaDeviceInfo info;
    info.compiled = true;
    int n = 0;
    cudaError_t err = cudaGetDeviceCount(&n);
    if (err != cudaSuccess || n == 0) {
        int runtime = 0;
        cudaRuntimeGetVersion(&runtime);
        const cudaError_t why = err != cudaSuccess ? err : cudaErrorNoDevice;
        info.whyNone = cudaUnavailableReason(int(why), cudaGetErrorString(why), runtime);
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
