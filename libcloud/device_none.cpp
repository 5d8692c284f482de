#include "libcloud/device.h"

namespace cloud {

CudaDeviceInfo queryCudaDevices() {
    CudaDeviceInfo info;
    info.whyNone = "this build has no CUDA backend (nvcc was not found at configure time)";
    return info;
}

}  // namespace cloud
