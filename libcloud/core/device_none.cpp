// libcloud/core/device_none.cpp - the CUDA entry points of a build without nvcc: they report why
// there is no device (CudaError), so `--device cuda` fails clearly and `auto` picks the CPU.
#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/error.h"

namespace cloud {

namespace {
const char kNoCuda[] = "this build has no CUDA backend (nvcc was not found at configure time)";
[[noreturn]] void noCuda() { throw CudaError(kNoCuda); }
}  // namespace

CudaDeviceInfo queryCudaDevices() {
    CudaDeviceInfo info;
    info.whyNone = kNoCuda;
    return info;
}

namespace detail {
class CudaSimImpl {};
}  // namespace detail

// Only the constructor can be reached (it throws); the rest exists for the linker.
CudaSimulation::CudaSimulation(const SimSettings&, ParticleStore) { noCuda(); }
CudaSimulation::~CudaSimulation() = default;
void CudaSimulation::enablePhaseTransitions(const PhaseSettings&, AirParcels) { noCuda(); }
bool CudaSimulation::phaseTransitionsOn() const { noCuda(); }
const AirParcels& CudaSimulation::air() const { noCuda(); }
void CudaSimulation::setTarget(std::shared_ptr<const SdfField>, std::size_t) { noCuda(); }
const SdfField* CudaSimulation::target() const { noCuda(); }
void CudaSimulation::setArrival(std::shared_ptr<const SdfField>, const ArrivalSteer&) { noCuda(); }
const ArrivalSteer& CudaSimulation::steer() const { noCuda(); }
void CudaSimulation::step() { noCuda(); }
void CudaSimulation::advanceFrame() { noCuda(); }
const ParticleStore& CudaSimulation::particles() { noCuda(); }
const SimSettings& CudaSimulation::settings() const { noCuda(); }
StageTimes& CudaSimulation::stageTimes() { noCuda(); }
void CudaSimulation::setStageTiming(bool) { noCuda(); }
Metrics CudaSimulation::metrics(float) { noCuda(); }
SparseVoxels CudaSimulation::splat(SplatField, float) { noCuda(); }
std::vector<SparseVoxels> CudaSimulation::splat(const std::vector<SplatField>&, float) { noCuda(); }
void CudaSimulation::saveState(std::ostream&) { noCuda(); }
void CudaSimulation::loadState(std::istream&) { noCuda(); }
long CudaSimulation::frame() const { noCuda(); }
long CudaSimulation::stepCount() const { noCuda(); }
long CudaSimulation::neighborRebuilds() const { noCuda(); }
long CudaSimulation::graphCaptures() const { noCuda(); }
std::size_t CudaSimulation::neighborCount() { noCuda(); }
std::size_t CudaSimulation::bytes() const { noCuda(); }
void CudaSimulation::synchronize() { noCuda(); }
std::vector<KernelProfile> CudaSimulation::profileKernels(int) { noCuda(); }
double measureCopyBandwidth(std::size_t) { noCuda(); }

}  // namespace cloud
