// libcloud/core/device.h - what CUDA devices this build and this machine offer.
// Implemented in cuda/device.cu when the CUDA backend is built, else in libcloud/core/device_none.cpp.
#pragma once

#include <string>

namespace cloud {

struct CudaDeviceInfo {
    bool compiled = false;                        ///< this build has the CUDA backend
    int count = 0;                                ///< devices present (0 if none or no driver)
    std::string name;                             ///< device 0
    std::size_t totalMemory = 0, freeMemory = 0;  ///< device 0, bytes
    std::string whyNone;                          ///< reason when count == 0
};

CudaDeviceInfo queryCudaDevices();

}  // namespace cloud
