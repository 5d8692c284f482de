// libcloud/parallel.h - one parallel-for with a TBB side and a CUDA side.
//
// A kernel is written once as a CLOUD_HD functor over SoA spans and launched with
//     exec.parallelFor("name", n, [=] CLOUD_HD (int i) { ... });
// `TbbExec` (here) runs it on the host thread pool; `CudaExec` (cuda/parallel.cuh) runs the
// same body as a bounds-checked __global__ kernel. Code that launches kernels is a template
// over the executor, compiled once by the C++ compiler and once by nvcc. The name labels
// the stage timers (and NVTX ranges on the CUDA side).
#pragma once

#include <chrono>
#include <map>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "libcloud/platform.h"

namespace cloud {

enum class Backend { Cpu, Cuda };

/// Accumulated wall time per named stage, in milliseconds.
struct StageTimes {
    std::map<std::string, double> ms;
    std::map<std::string, long> calls;
    void add(const std::string& name, double t) { ms[name] += t, calls[name] += 1; }
    void clear() { ms.clear(), calls.clear(); }
};

/// Times a scope into a StageTimes (host wall clock).
class ScopedStage {
public:
    ScopedStage(StageTimes* times, const char* name)
        : mTimes(times), mName(name), mT0(std::chrono::steady_clock::now()) {}
    ~ScopedStage() {
        if (mTimes)
            mTimes->add(mName,
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - mT0).count());
    }

private:
    StageTimes* mTimes;
    const char* mName;
    std::chrono::steady_clock::time_point mT0;
};

/// The host side: TBB over [0, n). Deterministic as long as each index writes only its own
/// outputs (every kernel here does).
struct TbbExec {
    static constexpr Backend backend = Backend::Cpu;
    template <typename F>
    void parallelFor(const char* /*name*/, std::size_t n, const F& f) const {
        if (n == 0) return;
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) f(i);
        });
    }
    void synchronize() const {}
};

}  // namespace cloud
