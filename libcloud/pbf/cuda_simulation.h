// libcloud/pbf/cuda_simulation.h - the simulation step on a CUDA device (host-side interface).
//
// The same Algorithm 1 as Simulation (libcloud/pbf/simulation.h), with the same pass bodies
// (libcloud/pbf/passes.h) launched through CudaExec. The particle arrays (SoA), the scratch, the
// neighbour grid and lists and the target SDF (a dense array, the SdfFieldView the CPU reads)
// live in device memory for the whole run; the neighbour grid is built on the device (Morton
// re-sort with a cub radix sort, the hashed cell table from a second radix sort, the lists in
// the same fixed-stride NeighborView). Particles, densities and lists keep exactly the CPU
// order; the device sums a list one neighbour at a time, an AVX2 host eight at a time
// (libcloud/sph/lanes.h), so the sums differ in rounding (and by FMA contraction and expf).
//
// What goes to the host inside a frame (see docs in cuda/cuda_simulation.cu):
//  * per neighbour refresh (twice a step) one 4-byte pinned read: the largest displacement
//    since the last build, which decides between the cheap filter and a rebuild (the same
//    decision as the CPU's Verlet skin); after a rebuild one more 4-byte read (slot overflow);
//  * with phase transitions on, once per frame the round of libcloud/phase/phase_step.h runs on
//    the device (the same bodies as the CPU's, cub for selection, sort and scan); it reads
//    back a few counters (site and cell counts, what was condensed and kept: 4-8 bytes
//    each, to size its launches) and the new particle count. The air parcels live on the
//    device; air() copies them to the host when they changed.
//  * metrics() once a frame: the block sums of libcloud/scene/metrics_step.h on the device, then
//    the last <= 256 of them (~36 KiB) to the host; no particle is copied.
//
// Header without CUDA types: the tools and run_scene (compiled by the C++ compiler) use it.
// In a build without nvcc the constructor throws CudaError (libcloud/core/device_none.cpp).
#pragma once

#include <iosfwd>
#include <memory>
#include <string>

#include "libcloud/pbf/simulation.h"

namespace cloud {

namespace detail {
class CudaSimImpl;
}

/// Per-launch cost of the heaviest kernels, for the benchmark (CUDA events, after warm-up).
struct KernelProfile {
    std::string name;
    double ms = 0;            ///< per launch
    double compulsoryGB = 0;  ///< bytes each launch must move at least (arrays read + written once), GB
    double gbPerS() const { return ms > 0 ? compulsoryGB / (ms * 1e-3) : 0; }
};

/// The device's per-particle arrays of a neighbour build: Morton keys and the sort's values
/// (with their alternates), the cell keys, the candidate and exact list counts.
template <template <typename> class Array>
struct DeviceGridArrays {
    Array<uint64_t> morton, mortonAlt;
    Array<uint32_t> sortVal, sortValAlt, bucket, bucketAlt, candCount, exactCount;

    template <typename F>
    void forEach(F&& f) {
        visit(*this, f);
    }
    template <typename F>
    void forEach(F&& f) const {
        visit(*this, f);
    }

private:
    template <typename A, typename F>
    static void visit(A& a, F&& f) {
        f("morton", a.morton), f("mortonAlt", a.mortonAlt), f("sortVal", a.sortVal), f("sortValAlt", a.sortValAlt);
        f("bucket", a.bucket), f("bucketAlt", a.bucketAlt), f("candCount", a.candCount), f("exactCount", a.exactCount);
    }
};

class CudaSimulation {
public:
    /// Uploads the particles (as Simulation's constructor completes them) to device 0.
    /// @throw CudaError when this build has no CUDA backend or there is no device;
    /// @throw ResourceError when the particles would not fit (the message says how many fit).
    CudaSimulation(const SimSettings& s, ParticleStore particles);
    ~CudaSimulation();
    CudaSimulation(const CudaSimulation&) = delete;
    CudaSimulation& operator=(const CudaSimulation&) = delete;

    void enablePhaseTransitions(const PhaseSettings& s, AirParcels air);
    bool phaseTransitionsOn() const;
    const AirParcels& air() const;

    /// Replace the target (nullptr = none). A field is uploaded once and kept on the device
    /// while this simulation lives, so switching back to it costs nothing.
    void setTarget(std::shared_ptr<const SdfField> target, std::size_t fillCount = 0);
    /// control.approach = arrive: as Simulation::setArrival (the guide is uploaded when new).
    void setArrival(std::shared_ptr<const SdfField> guide, const ArrivalSteer& steer);
    const ArrivalSteer& steer() const;
    const SdfField* target() const;

    void step();
    void advanceFrame();

    /// The particles in host memory: copied from the device when they changed since the
    /// last call (blocks until the device is done).
    const ParticleStore& particles();
    const SimSettings& settings() const;
    /// Device time per stage (CUDA events), ms; resolved at the end of each frame and by
    /// metrics(). Off with setStageTiming(false) (then only "frame" is not recorded either).
    StageTimes& stageTimes();
    void setStageTiming(bool on);

    /// The same numbers as Simulation::metrics, summed on the device in the CPU's order
    /// (libcloud/scene/metrics_step.h); only the last block sums come back.
    Metrics metrics(float eta);
    /// Simulation::splat on the device (libcloud/splat/splat_step.h, the same voxels and bits up to
    /// FMA rounding); only the compacted voxels are copied to the host.
    SparseVoxels splat(SplatField field, float voxelSize);
    /// Simulation::splat of several fields, in one pass on the device.
    std::vector<SparseVoxels> splat(const std::vector<SplatField>& fields, float voxelSize);
    void saveState(std::ostream& os);
    void loadState(std::istream& is);
    long frame() const;
    long stepCount() const;
    long neighborRebuilds() const;
    /// How often the PBF graph was captured (cuda.graphs; 0 when off).
    long graphCaptures() const;
    /// Neighbour-list entries (exact lists) summed over the particles.
    std::size_t neighborCount();
    /// Device bytes held by the solver's buffers.
    std::size_t bytes() const;
    /// Wait for the device.
    void synchronize();

    /// Time `reps` launches each of the heaviest passes on the current state (after a step).
    std::vector<KernelProfile> profileKernels(int reps);

    /// Device bytes per particle at a neighbour slot stride (what the fit check uses): the
    /// state (ParticleArrays; microphysics.kessler's theta, 4 B, not counted: 0.6% of the
    /// total), a step's scratch without the optional arrays (StepScratch), the grid's arrays
    /// (DeviceGridArrays), the cell table (<= 4 entries a particle, 16 B) and the candidate
    /// and exact lists (`stride` slots of 4 B each). `phase`: phaseBytesPerParticle() added.
    static std::size_t bytesPerParticle(unsigned stride = 64, bool phase = false) {
        const SimSettings none;  // no optional effect
        return bytesPerEntry<ParticleArrays<ElementOf>>(WithTheta::No) + bytesPerEntry<StepScratch<ElementOf>>(&none) +
               bytesPerEntry<DeviceGridArrays<ElementOf>>() + 16 + 2 * 4 * std::size_t(stride) +
               (phase ? phaseBytesPerParticle() : 0);
    }
    /// What phase transitions add a particle: the next cloud written by a round's compaction
    /// (ParticleArrays with theta), the round's flags, keys, site lists and scans (27 B) and
    /// the colouring of both kinds of site (<= 74 B when every particle is a site). A
    /// condensation site's records (16 x 40 B) and the air (bytesPerAirParcel) come on top.
    static std::size_t phaseBytesPerParticle() {
        return bytesPerEntry<ParticleArrays<ElementOf>>(WithTheta::Yes) + 27 + 74;
    }
    /// The parcels and the next ones a round writes.
    static std::size_t bytesPerAirParcel() { return 2 * bytesPerEntry<AirArrays<ElementOf>>(); }
    /// Bytes held besides the per-particle buffers (cub scratch, events, slack).
    static constexpr std::size_t kFixedBytes = std::size_t(64) << 20;
    /// How many particles fit in `freeBytes` of device memory.
    static std::size_t particlesThatFit(std::size_t freeBytes, unsigned stride = 64, bool phase = false) {
        return freeBytes > kFixedBytes ? (freeBytes - kFixedBytes) / bytesPerParticle(stride, phase) : 0;
    }

private:
    std::unique_ptr<detail::CudaSimImpl> m;
};

/// Device-to-device copy bandwidth of device 0 (cudaMemcpy of `bytes`, best of several),
/// counting read + write, GB/s. @throw CudaError without a device.
double measureCopyBandwidth(std::size_t bytes);

}  // namespace cloud
