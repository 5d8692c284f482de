// cuda/sdf_layouts.h - the target SDF on the device as a dense array or as NanoVDB trees:
// which one the control pass reads faster (issue #5 item 3; bench_gpu --sdf). Host header,
// no CUDA types; implemented in cuda/sdf_layouts.cu.
#pragma once

#include <cstddef>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/geometry/sdf_nano.h"

namespace cloud {

struct SdfLayoutTiming {
    double denseSampleMs = 0, nanoSampleMs = 0;    ///< a kernel that only samples (phi + gradient), per launch
    double denseControlMs = 0, nanoControlMs = 0;  ///< controlPredictPass, per launch
    std::size_t denseBytes = 0, nanoBytes = 0;     ///< device bytes of each layout (phi + gradient)
    std::size_t mismatches = 0;                    ///< particles whose v or p differ in any bit
};

/// Upload `field` both ways and time `reps` launches of each kernel at the positions `x`
/// (device 0, CUDA events, after one warm-up launch each). @throw CudaError without a device.
SdfLayoutTiming timeSdfLayouts(const SdfField& field, const NanoSdfBytes& nano, const std::vector<Vec3f>& x,
                               const ControlParams& control, float rho0, float dt, int reps);

}  // namespace cloud
