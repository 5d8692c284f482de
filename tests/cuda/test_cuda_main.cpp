// GPU tests: skip (exit 77, ctest SKIP_RETURN_CODE) with a message when no device is present.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <cstdio>

#include "libcloud/core/device.h"

int main(int argc, char** argv) {
    cloud::CudaDeviceInfo info = cloud::queryCudaDevices();
    if (info.count == 0) {
        std::printf("skipped: no CUDA device (%s)\n", info.whyNone.c_str());
        return 77;
    }
    std::printf("CUDA device: %s, %.1f GiB\n", info.name.c_str(), info.totalMemory / double(1ull << 30));
    return Catch::Session().run(argc, argv);
}
