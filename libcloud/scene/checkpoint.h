// libcloud/scene/checkpoint.h - a run's checkpoint, DIR/checkpoint.cmck, written and read here
// alone. The file: a magic line, the version that wrote it, the scene (JSON) and its identity
// (FNV-1a of the scene without its frame count), the source count, the frame, the report
// records so far (JSON), then the simulation's dynamic state (SimState with the particles and
// the air; binary, versioned), the same for both backends.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/geometry/sdf_field.h"
#include "libcloud/phase/phase.h"
#include "libcloud/scene/metrics.h"
#include "libcloud/sph/particles.h"

namespace cloud {

struct Scene;

/// The dynamic state a simulation saves (Simulation::saveState, CudaSimulation::saveState)
/// besides its particles and air: a resumed simulation computes the very same bits as one
/// that never stopped.
struct SimState {
    long frame = 0;
    uint32_t nextId = 0;
    std::vector<Vec3f> refPos;  ///< positions at the last neighbour build (empty: none)
    /// control.controller=control-particles: the matched set (empty: none yet); its positions
    /// are a function of these and `cpElapsed`, rebuilt on load.
    std::vector<Vec3f> cpFrom, cpTo;
    float cpSpacing = 0.f, cpTravelTime = 1.f, cpElapsed = 0.f;
    /// control.approach = arrive: the travel speed for the current target (m/s) and the fill
    /// guide last built (null: none), so that a resumed run steers as the straight one did.
    ArrivalSteer steer;
    std::shared_ptr<const SdfField> guide;
};
void writeSimState(std::ostream& os, const SimState& s, const ParticleStore& P, const AirParcels& air);
/// @throw IoError on a truncated, foreign or inconsistent stream.
/// `theta`: whether the reading simulation runs microphysics (the state must then hold theta,
/// and must not otherwise).
void readSimState(std::istream& is, SimState& s, ParticleStore& P, AirParcels& air, bool theta);

/// The checkpoint of a run: outDir/checkpoint.cmck.
std::string checkpointPath(const std::string& outDir);

/// What a checkpoint records before the simulation's state.
struct CheckpointInfo {
    std::string version, sceneJson;
    uint64_t hash = 0, nSource = 0;  ///< the scene's identity; the particles the run started with
    int32_t frame = 0;               ///< the last frame simulated
    std::vector<FrameReport> reports;
};

/// Writes checkpointPath(outDir) (to a temporary name, then renamed): `scene` at `frame`,
/// `nSource` and `reports`, then what `saveState` writes (the simulation's saveState).
/// @throw IoError naming the file when it cannot be written.
void writeCheckpoint(const std::string& outDir, const Scene& scene, int frame, std::size_t nSource,
                     const std::vector<FrameReport>& reports, const std::function<void(std::ostream&)>& saveState);

/// Resuming: opens the checkpoint in `outDir`, which must come from `scene` and this version,
/// at a frame within `frames`; sets `info` and leaves the stream at the simulation's state.
/// @throw IoError when it is missing, corrupt or from another version; ValueError when it is
///        from another scene or beyond `frames`.
std::unique_ptr<std::istream> openCheckpoint(const Scene& scene, const std::string& outDir, int frames,
                                             CheckpointInfo& info);

/// Whether `scene` is the one recorded as `recorded` (sceneToJson, as a checkpoint holds it):
/// the same shapes and parameters, `frames` aside. A parameter that the record lacks (added to
/// cloudmorph after the checkpoint was written) is the same where `scene` holds its default.
bool sameScene(const Scene& scene, const std::string& recorded);

/// The scene recorded in a checkpoint (for `simulate --resume DIR`).
/// @throw IoError naming the file when it is missing, corrupt or from another version.
Scene sceneFromCheckpoint(const std::string& outDir);

}  // namespace cloud
