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

/// cudaError_t values that queryCudaDevices words itself (cuda_runtime_api.h).
constexpr int kCudaErrorInsufficientDriver = 35, kCudaErrorNoDevice = 100;

/// CudaDeviceInfo::whyNone for a failed cudaGetDeviceCount: `error` (a cudaError_t), the
/// runtime's text for it and the runtime's version (1000 major + 10 minor). The runtime says
/// "CUDA driver version is insufficient" on a machine with no NVIDIA driver at all, which reads
/// as an old driver: the reason names both.
inline std::string cudaUnavailableReason(int error, const char* runtimeText, int runtimeVersion) {
    const std::string version =
        std::to_string(runtimeVersion / 1000) + "." + std::to_string(runtimeVersion % 1000 / 10);
    if (error == kCudaErrorInsufficientDriver)
        return "no NVIDIA driver for CUDA " + version + " is loaded: none is installed, or it is older";
    if (error == kCudaErrorNoDevice) return "the NVIDIA driver sees no GPU";
    return std::string("CUDA runtime: ") + (runtimeText ? runtimeText : "unknown error");
}

}  // namespace cloud
