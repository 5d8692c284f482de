// libcloud/pbf/simulation.h - a cloud of particles driven toward a target shape: PBF with the
// paper's control force (Algorithm 1). The target can be replaced between any two steps
// (the paper's Fig 10, and the interactive use it stresses): nothing else is reset.
#pragma once

#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/control/controllers.h"
#include "libcloud/scene/metrics.h"
#include "libcloud/phase/microphysics.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/core/defaults.h"
#include "libcloud/core/parallel.h"
#include "libcloud/sph/particles.h"
#include "libcloud/pbf/passes.h"
#include "libcloud/phase/phase.h"
#include "libcloud/splat/splat.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

class ParamSet;

/// Everything a step needs, derived from the parameter table (see SimSettings::fromParams).
/// Default-constructed it holds the table's defaults (tests/test_params.cpp checks each field).
struct SimSettings {
    float spacing = defaults::kSpacing;  ///< lattice spacing d, m
    float h = defaults::kH;              ///< kernel radius, m
    float mass = defaults::kMass;        ///< particle mass after calibration, kg
    float nominalMass = 5.12e-5f;        ///< rho0 d^3 (or the given mass), kg
    /// Poly6 sum over a full lattice with the nominal mass, kg/m^3
    float latticeRho = defaults::kLatticeRho;
    float fps = 30.f;
    int substeps = 2;
    int iterations = 4;
    float maxSpeed = 50.f;  ///< m/s, 0 = none
    float skin = 0.2f;      ///< Verlet skin as a fraction of h (0: rebuild for every use)
    float xsph = 0.f;       ///< XSPH c, 0 = off
    float vorticity = 0.f;  ///< confinement epsilon, 0 = off
    bool scorr = false;
    bool cudaGraphs = false;           ///< CUDA backend: the PBF iterations as one graph (cuda.graphs)
    float water = 0.8f, vapor = 0.2f;  ///< initial w, v (kg/m^3)
    FluidParams fluid;
    ControlParams control;
    ShapeControlParams shape;  ///< control-particles and sdf-medial (libcloud/control/controllers.h)
    KesslerParams kessler;     ///< natural microphysics (libcloud/phase/microphysics.h), off by default

    float dt() const { return 1.f / (fps * float(substeps)); }

    /// @throw ValueError when a combination is unusable (the message names the keys).
    static SimSettings fromParams(const ParamSet& p);
};

/// The phase.* settings of the table in the units of `s` (h, spacing, the control's density
/// unit, sigmoid and surface offset). Which of condensation and evaporation run is left off:
/// runScene decides it from the volumes (phase.condensation, phase.evaporation).
/// Default-constructed, PhaseSettings holds what this gives for the table's defaults.
PhaseSettings phaseSettingsFromParams(const ParamSet& p, const SimSettings& s);

/// Fill what the store leaves empty (v = 0, p = x, mass/water/vapor from `s`, ids 0..n-1,
/// theta = theta_a(y) + offset when microphysics is on); returns the next free id. Shared by the CPU and the CUDA
/// simulation.
uint32_t prepareParticles(const SimSettings& s, ParticleStore& P);

/// The per-frame numbers of a state held in host memory: `rho` are the densities at P.x,
/// `frame` this frame's transitions. Fixed blocks summed in block order: the same bits
/// whatever the thread count. Shared by the CPU and the CUDA simulation.
Metrics metricsOf(const ParticleStore& P, const float* rho, const AirParcels& air, const PhaseStats& frame,
                  const SdfField* target, float h, float restDensity, float eta);
struct MetricsSums;
/// Metrics from the sums of libcloud/scene/metrics_step.h (cloud and air added), n cloud particles.
Metrics metricsFromSums(const MetricsSums& sums, std::size_t n, std::size_t air, bool hasTheta,
                        const PhaseStats& frame);

/// The scratch arrays of a step, n entries each, declared once for both backends.
template <template <typename> class Array>
struct StepScratch {
    Array<Vec3f> refPos;  ///< positions at the last neighbour build
    Array<Vec3f> normal, dp, tmpV;
    Array<float> rho, lambda, tmpF;
    Array<uint32_t> tmpU;
    Array<Vec3f> omega;        ///< only with fluid.vorticity
    Array<Vec3f> vtmp;         ///< only with fluid.xsph
    Array<float> rest;         ///< only with fluid.cohesion toward the filled profile (made at first use)
    Array<float> surfaceRest;  ///< only with fluid.surface_rest < 1 and a target (made at first use)

    /// The spare array of `a`'s element type (tmpV, tmpF or tmpU): a gather of `a` writes
    /// into it, then swaps it in (the Morton re-sort of both backends).
    Array<Vec3f>& spareFor(const Array<Vec3f>&) { return tmpV; }
    Array<float>& spareFor(const Array<float>&) { return tmpF; }
    Array<uint32_t>& spareFor(const Array<uint32_t>&) { return tmpU; }

    /// f(name, array) over the arrays every step needs and those of the effects `s` turns on
    /// (rest is made where it is first used); with s null over all of them.
    template <typename F>
    void forEach(const SimSettings* s, F&& f) {
        visit(*this, s, f);
    }
    template <typename F>
    void forEach(const SimSettings* s, F&& f) const {
        visit(*this, s, f);
    }

private:
    template <typename A, typename F>
    static void visit(A& a, const SimSettings* s, F&& f) {
        f("refPos", a.refPos), f("dp", a.dp), f("tmpV", a.tmpV);
        if (!s || controlReadsNormal(s->control)) f("normal", a.normal);
        f("rho", a.rho), f("lambda", a.lambda), f("tmpF", a.tmpF), f("tmpU", a.tmpU);
        if (!s || s->vorticity > 0) f("omega", a.omega);
        if (!s || s->xsph > 0) f("vtmp", a.vtmp);
        if (!s) f("rest", a.rest), f("surfaceRest", a.surfaceRest);
    }
};

/// What both backends keep besides their buffers: Algorithm 1 (libcloud/pbf/step.h) reads and
/// advances it.
struct StepState {
    SimSettings S;
    std::shared_ptr<const SdfField> target;  ///< null: no control force
    std::shared_ptr<const SdfField> guide;   ///< control.approach = arrive: the fill guide (null: none)
    ArrivalSteer steer;                      ///< control.approach = arrive: what the guide was set with
    bool phaseOn = false;
    PhaseSettings phase;
    PhaseStats framePhase;  ///< this frame's transitions
    uint32_t nextId = 0;
    long frame = 0, steps = 0, rebuilds = 0;
    int substep = 0;
    /// The exact lists and rho() are at the current x: the frame's metrics computed them there
    /// (metricsDensities in libcloud/pbf/step.h), and the next step starts from them.
    bool rhoAtX = false;
};

class Simulation {
public:
    /// Takes the initial particles (positions; velocities zero unless set). Masses, w and v
    /// are set from `s` where the store leaves them empty.
    Simulation(const SimSettings& s, ParticleStore particles);

    /// Turn the phase-transition control on (call before the first step). `air` are the
    /// parcels condensation may draw on (empty when only evaporation is on).
    void enablePhaseTransitions(const PhaseSettings& s, AirParcels air);
    bool phaseTransitionsOn() const { return mC.phaseOn; }
    const AirParcels& air() const { return mAir; }

    /// Replace the target (nullptr = none: no control force). Takes effect at the next step.
    /// `fillCount` is the number of particles that fill it at spacing d (0 = unknown), the
    /// phase-transition budget (PhaseSettings::budget).
    void setTarget(std::shared_ptr<const SdfField> target, std::size_t fillCount = 0);
    /// control.approach = arrive: the fill guide (libcloud/control/arrival.h; null: none) and the travel
    /// speed (m/s) the control force reads from the next step on.
    void setArrival(std::shared_ptr<const SdfField> guide, const ArrivalSteer& steer);
    /// What the last setArrival gave (a resumed run: its checkpoint's).
    const ArrivalSteer& steer() const { return mC.steer; }
    const SdfField* target() const { return mC.target.get(); }

    /// One time step of dt (Algorithm 1).
    void step();
    /// `substeps` steps.
    void advanceFrame();

    const ParticleStore& particles() const { return mP; }
    /// The particles, to change: the next step computes their densities again.
    ParticleStore& particles() {
        mC.rhoAtX = false;
        return mP;
    }
    const SimSettings& settings() const { return mC.S; }
    StageTimes& stageTimes() { return mTimes; }
    const NeighborGrid& grid() const { return mGrid; }

    /// Metrics of the current state (computes densities at the current positions).
    Metrics metrics(float eta);
    /// The particles splatted with Poly6 onto voxels of `voxelSize` (m): density / rho0, or
    /// the liquid (w) or vapor (v) field (libcloud/splat/splat.h).
    SparseVoxels splat(SplatField field, float voxelSize) const;
    /// Those splats of 1 to kMaxSplatFields fields in one pass (splatFields): out[f] for
    /// fields[f], each the voxels and bits of its splat alone.
    std::vector<SparseVoxels> splat(const std::vector<SplatField>& fields, float voxelSize) const;
    /// Densities (kg/m^3) from the last metrics() call, in particle order.
    const std::vector<float>& densities() const { return mW.rho; }
    /// The full dynamic state (particles in their current order, air parcels, the positions
    /// the neighbour lists were built at, ids, frame): a resumed simulation computes the very
    /// same bits as one that never stopped. Binary, versioned. @throw IoError on a bad stream.
    void saveState(std::ostream& os) const;
    void loadState(std::istream& is);
    long frame() const { return mC.frame; }

    /// Bytes held by the solver's buffers (particles, scratch, grid), for the effects table.
    std::size_t bytes() const;
    /// Bytes a particle needs at `stride` neighbour slots before any optional effect: the
    /// state (ParticleArrays, theta not counted), a step's scratch (StepScratch), the Morton
    /// re-sort's key and order (12 B) and the grid and lists (NeighborGrid::bytesPerParticle).
    static std::size_t bytesPerParticle(unsigned stride = 64) {
        const SimSettings none;
        return bytesPerEntry<ParticleArrays<ElementOf>>(WithTheta::No) + bytesPerEntry<StepScratch<ElementOf>>(&none) +
               12 + NeighborGrid::bytesPerParticle(stride);
    }
    /// Whether the optional buffers exist (they are allocated only when their effect is on).
    bool hasVorticityBuffers() const { return !mW.omega.empty(); }
    bool hasXsphBuffers() const { return !mW.vtmp.empty(); }
    bool hasNormalBuffer() const { return !mW.normal.empty(); }
    bool hasThetaBuffer() const { return mP.hasTheta(); }
    long stepCount() const { return mC.steps; }
    /// How often the neighbour lists were rebuilt (a skin > 0 lets steps reuse them).
    long neighborRebuilds() const { return mC.rebuilds; }
    /// The comparison controllers' data: null unless that controller is selected and a
    /// target is set (control particles: built at the first step under a new target).
    const ControlParticleSet* controlParticles() const { return mCp.get(); }
    const MedialAxis* medialAxis() const { return mMedial.get(); }

private:
    friend struct HostStep;  // the host backend of libcloud/pbf/step.h (simulation.cpp)
    /// Algorithm 1 step 2 for control-particles / sdf-medial (controllers.h); false when the
    /// selected controller is the paper's or potential (controlPredictPass does those).
    bool comparisonControlPredict(float dt);
    /// The target changed: swap in its medial axis (sdf-medial), mark the control set stale.
    void setComparisonTarget();
    std::size_t comparisonBytes() const;
    void reorder(const std::vector<uint32_t>& order);
    template <typename T>
    void gather(std::vector<T>& a, const std::vector<uint32_t>& order);

    StepState mC;  // settings, targets, phase settings, counters (libcloud/pbf/step.h)
    ParticleStore mP;
    NeighborGrid mGrid;
    StepScratch<HostArray> mW;
    std::vector<uint32_t> mSortOrder;  // the Morton re-sort
    std::vector<uint64_t> mMorton;
    // Only with control-particles / sdf-medial; medial axes cached per target field.
    std::unique_ptr<ControlParticleSet> mCp;
    bool mCpStale = false;     // the target changed: rebuild the control set at the next step
    bool mCpRestored = false;  // loadState restored the set: kept through setTarget until a step
    std::shared_ptr<const MedialAxis> mMedial;
    std::vector<std::pair<std::shared_ptr<const SdfField>, std::shared_ptr<const MedialAxis>>> mMedialCache;
    std::unique_ptr<PhaseWorkspace> mPhaseWs;  // made at the first phase round
    std::size_t mRoundFrom = 0;                // the particle count before the last phase round
    AirParcels mAir;                           // only with condensation
    StageTimes mTimes;
};

/// Poly6 summed over a full cubic lattice of spacing d around one point (the point itself
/// included), times `mass`: the density a particle deep inside a rest lattice sees.
float latticeDensity(float spacing, float h, float mass);
/// sum_k |grad_k C_i|^2 on the same lattice (the PBF denominator at rest), 1/m^2.
float latticeGradSum(float spacing, float h, float mass, float restDensity);

}  // namespace cloud
