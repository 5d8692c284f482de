// libcloud/core/parallel.h - one parallel-for with a TBB side and a CUDA side.
//
// A kernel is written once as a CLOUD_HD functor over SoA spans and launched with
//     exec.parallelFor("name", n, [=] CLOUD_HD (int i) { ... });
// `TbbExec` (here) runs it on the host thread pool; `CudaExec` (cuda/parallel.cuh) runs the
// same body as a bounds-checked __global__ kernel. Code that launches kernels is a template
// over the executor, compiled once by the C++ compiler and once by nvcc. The name labels
// the stage timers (and NVTX ranges on the CUDA side).
#pragma once

#include <chrono>
#include <ctime>
#include <map>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/platform.h"

namespace cloud {

enum class Backend { Cpu, Cuda };

/// Accumulated time per named stage, in milliseconds: wall clock (`ms`) and the process's
/// CPU time, all threads (`cpuMs`; with one thread, the stage's work even on a loaded machine).
struct StageTimes {
    std::map<std::string, double> ms, cpuMs;
    std::map<std::string, long> calls;
    void add(const std::string& name, double t, double cpu = 0) { ms[name] += t, cpuMs[name] += cpu, calls[name] += 1; }
    void clear() { ms.clear(), cpuMs.clear(), calls.clear(); }
    /// The process's CPU time so far, ms.
    static double processCpuMs() {
        timespec t;
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
        return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
    }
};

/// Times a scope into a StageTimes (host wall clock and process CPU time).
class ScopedStage {
public:
    ScopedStage(StageTimes* times, const char* name)
        : mTimes(times), mName(name), mT0(std::chrono::steady_clock::now()), mCpu0(StageTimes::processCpuMs()) {}
    ~ScopedStage() {
        if (mTimes)
            mTimes->add(mName,
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - mT0).count(),
                        StageTimes::processCpuMs() - mCpu0);
    }

private:
    StageTimes* mTimes;
    const char* mName;
    std::chrono::steady_clock::time_point mT0;
    double mCpu0;
};

/// The host side: TBB over [0, n). Deterministic as long as each index writes only its own
/// outputs (every kernel here does).
struct TbbExec {
    static constexpr Backend backend = Backend::Cpu;
    /// `grain`: indices a task takes at least (256 suits the per-particle passes; a pass
    /// whose items are heavy, like a cell of phase sites, asks for 1).
    template <typename F>
    void parallelFor(const char* /*name*/, std::size_t n, const F& f, std::size_t grain = 256) const {
        if (n == 0) return;
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) f(i);
        });
    }
    void synchronize() const {}
};

}  // namespace cloud
