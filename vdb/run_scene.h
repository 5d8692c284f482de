// vdb/run_scene.h - a scene, simulated frame by frame, written as a VDB sequence with
// per-frame metrics. The library form of `cloudmorph simulate`.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <openvdb/openvdb.h>

#include "libcloud/core/error.h"
#include "libcloud/core/parallel.h"
#include "libcloud/scene/checkpoint.h"
#include "libcloud/scene/scene.h"
#include "libcloud/pbf/simulation.h"
#include "libcloud/splat/splat.h"

namespace cloud {

/// Thrown when a run stopped on request (RunOptions::wasInterrupted) after writing a checkpoint.
class Interrupted : public Error {
public:
    using Error::Error;
};

/// control.approach = arrive: how a target's travel was planned when it started.
struct ArrivalPlan {
    int target = 0;        ///< index into the scene's targets
    int frame = 0;         ///< the frame it started at
    int arriveFrame = 0;   ///< the frame the cloud is to have formed it by
    float distance = 0;    ///< m, the farthest particle's distance to it then
    float speed = 0;       ///< m/s, the travel speed chosen
    int travelFrames = 0;  ///< frames the farthest particle takes at that speed
    float fillSpeed = 0;   ///< m/s, the speed toward its unfilled parts (libcloud/control/arrival.h fillSpeedFor)
    float settle = 0;      ///< s, the cloud comes to rest in this much of its last frames (settleSecondsFor)
    bool late = false;     ///< control.max_approach_speed is too slow for the arrival frame
};

struct RunOptions {
    std::string outDir;       ///< overrides output.dir (relative to the working directory)
    bool resume = false;      ///< continue from outDir/checkpoint.cmck (the scene must match)
    int stopAfterFrame = -1;  ///< tests: behave as if a stop was requested after this frame
    /// Asked after each frame, on runScene's thread, as OpenVDB's tools ask their interrupter:
    /// true stops the run there with a checkpoint, then Interrupted. Empty: never asked.
    /// (`cloudmorph simulate` answers from a flag its SIGINT/SIGTERM handler sets.)
    std::function<bool()> wasInterrupted;
    Backend backend = Backend::Cpu;
    std::function<void(const FrameReport&, int totalFrames)> onFrame;  ///< progress
    std::function<void(const ArrivalPlan&)> onArrival;  ///< a target's travel planned (control.approach = arrive)
};

struct RunSummary {
    std::vector<FrameReport> frames;
    StageTimes times;  ///< totals over the run
    std::size_t particles = 0;
    SimSettings settings;
    std::string outDir;
    std::size_t solverBytes = 0;
    std::vector<std::size_t> targetParticles;        ///< lattice points inside each target at the spacing
    bool condensation = false, evaporation = false;  ///< which phase controllers ran
    std::vector<ArrivalPlan> arrivals;               ///< control.approach = arrive, per target started
    DVec3 origin;                                    ///< m, sceneOrigin: positions are relative to it
};

/// Simulate and write DIR/NAME.0000.vdb ... DIR/NAME.<frames>.vdb (grid "density", fog
/// volume, density/rho0), DIR/metrics.csv and DIR/metrics.jsonl. Everything that can fail
/// on input (meshes, SDFs, sources) is checked before the output directory is created.
RunSummary runScene(const Scene& scene, const RunOptions& options);

/// The density grid of a splat: FloatGrid "density", class fog volume, voxel size in metres.
/// `origin` (m) is added to the voxels' positions (the scene's origin, sceneOrigin).
openvdb::FloatGrid::Ptr densityGrid(const SparseVoxels& v, const std::string& name = "density",
                                    const DVec3& origin = DVec3(0, 0, 0));

/// The point the simulation of `scene` runs about: its first source's centre in whole metres
/// (y = 0 with microphysics.kessler, whose ambient state reads the altitude). Positions are
/// float32, whose spacing at 1e4 m (~1 mm) is a step's displacement at cloud speeds: relative
/// to this origin a scene behaves the same wherever it is placed.
DVec3 sceneOrigin(const Scene& scene);
/// `s` moved by -origin.
ShapeSpec shifted(ShapeSpec s, const DVec3& origin);

/// Path of frame `frame`: DIR/NAME.0001.vdb (4 digits, the Houdini/Blender convention).
std::string framePath(const std::string& dir, const std::string& name, int frame);

}  // namespace cloud
