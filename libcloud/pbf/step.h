// libcloud/pbf/step.h - Algorithm 1 written once: the time step, the neighbour refresh and the
// frame loop, over a backend that owns the buffers. Simulation (libcloud/pbf/simulation.cpp,
// host memory, TBB) and CudaSimulation (cuda/cuda_simulation.cu, device memory) are two
// backends of these templates; the pass bodies they launch are libcloud/pbf/passes.h.
//
// A backend B provides (see HostStep in simulation.cpp for the smallest one):
//   B::Exec ex() const                          the executor the passes launch on
//   StepState& state()                          what both backends keep (below)
//   std::size_t count() const                   the cloud's particle count n
//   void prepareStep()                          scratch sized for n, host copies invalidated
//   ParticlesView view()                        the particle arrays (x, v, p, mass, ...)
//   float* rho(); float* lambda(); Vec3f* dp()  per-step scratch, n entries
//   Vec3f* normal()                             the colour-field normal, n entries
//   float* rest(); float* surfaceRest(); Vec3f* omega(); Vec3f* vtmp() optional scratch, made on first use
//   void swapVelocity()                         v <-> vtmp (after XSPH)
//   NeighborView lists() const                  the exact neighbour lists
//   auto stage(const char* name)                a scope timed into the stage times
//   bool listsValid() const                     the lists match the particles (built, same n)
//   float worstDisplacement2(const Vec3f* pos)  largest |pos - position at the last build|^2
//   void filterLists(const Vec3f* pos)          candidates within skin -> exact lists within h
//   void rebuildLists(bool predicted, float r)  Morton re-sort, cell grid, candidates within r,
//                                               exact lists, reference positions
//   bool comparisonControl(float dt)            a comparison controller's predict (true) or
//                                               false for the paper's force and potential
//   SdfFieldView targetView(), guideView()      the fields as this backend's passes read them
//   PhaseStats phaseRound(float dt)             one phase round (densities at p in rho())
//   bool patchLists(float r, float keep2)       after a round that changed the particles: the
//                                               lists patched for what it changed (see
//                                               NeighborGrid::patchNeighbors), or false where
//                                               the backend does not (then they are rebuilt)
//   void pbf(const FluidParams& f)              the PBF iterations (pbfIterations or a replay)
//   void frameDone()                            end of a frame (stage times resolved)
#pragma once

#include <cstdint>
#include <memory>

#include "libcloud/pbf/passes.h"
#include "libcloud/phase/phase.h"
#include "libcloud/geometry/sdf_field.h"
#include "libcloud/pbf/simulation.h"
#include "libcloud/scene/checkpoint.h"

namespace cloud {

/// The target as the control force and the cohesion profile read it: control.surface_offset
/// added to phi (the phase round and the metrics read the target itself).
inline SdfFieldView controlField(const SdfFieldView& target, const SimSettings& s) {
    return target.offsetBy(s.control.surfaceOffset);
}

/// fluid.surface_rest: over-density measured against the surface profile (it then needs
/// surfaceRest()).
inline bool surfaceProfile(const StepState& st) {
    return st.S.fluid.unilateral && st.S.fluid.surfaceFloor < 1.f && st.target;
}

/// fluid.cohesion measured against the filled-target profile (it then needs rest()).
inline bool cohesionProfile(const StepState& st) {
    return st.S.fluid.unilateral && st.S.fluid.cohesion > 0.f && st.target && st.S.control.filledProfile;
}

/// The PBF density-constraint iterations (Algorithm 1 steps 5-10) over n particles at p.
template <typename Exec>
void pbfIterations(const Exec& ex, const SimSettings& s, std::size_t n, Vec3f* p, const float* mass, NeighborView nb,
                   const FluidParams& fluid, float* rho, float* lambda, Vec3f* dp) {
    for (int it = 0; it < s.iterations; ++it) {
        lambdaPass(ex, n, p, mass, nb, fluid, rho, lambda);
        if (s.scorr)
            deltaPass<true>(ex, n, p, mass, lambda, nb, s.fluid, dp);
        else
            deltaPass<false>(ex, n, p, mass, lambda, nb, s.fluid, dp);
        applyDeltaPass(ex, n, dp, p);
    }
}

/// Make the neighbour lists valid for x (predicted = false) or p (true): rebuilt, with the
/// particles re-sorted by cell, only when some particle moved more than skin*h/2 since the
/// last build, so every pair closer than h is always in the lists. True on a rebuild.
template <typename B>
bool refreshNeighbors(B& b, bool predicted) {
    StepState& st = b.state();
    const float skin = st.S.skin * st.S.h;
    const ParticlesView P = b.view();
    const Vec3f* pos = predicted ? P.p : P.x;
    bool rebuild = !b.listsValid() || skin <= 0.f;
    if (!rebuild) rebuild = !(b.worstDisplacement2(pos) <= 0.25f * skin * skin);  // NaN rebuilds too
    if (!rebuild) {
        auto t = b.stage("neighbors-filter");
        b.filterLists(pos);
        return false;
    }
    auto t = b.stage("neighbors");
    b.rebuildLists(predicted, st.S.h + skin);
    ++st.rebuilds;
    return true;
}

/// Algorithm 1 step 1: the lists exact at x (particles sorted by cell for memory locality
/// where they are rebuilt) and rho_i at x into rho(), unless they already are there
/// (st.rhoAtX). True on a rebuild.
template <typename B>
bool densitiesAtX(B& b) {
    StepState& st = b.state();
    if (st.rhoAtX) return false;
    const bool rebuilt = refreshNeighbors(b, false);
    const ParticlesView P = b.view();
    auto t = b.stage("density");
    densityPass(b.ex(), b.count(), P.x, P.mass, b.lists(), st.S.h, b.rho());
    return rebuilt;
}

/// The frame's metrics read the densities at x: the ones the next step starts from
/// (densitiesAtX), computed once for both. rho() must hold count() entries. True on a rebuild.
template <typename B>
bool metricsDensities(B& b) {
    const bool rebuilt = densitiesAtX(b);
    b.state().rhoAtX = true;
    return rebuilt;
}

/// One time step of dt (Algorithm 1).
template <typename B>
void algorithm1Step(B& b) {
    StepState& st = b.state();
    const SimSettings& S = st.S;
    const auto ex = b.ex();
    const float h = S.h, dt = S.dt();
    ++st.steps;
    b.prepareStep();
    if (b.count() == 0) return;
    // 1. neighbours and rho_i at x
    densitiesAtX(b);
    st.rhoAtX = false;  // the step moves x
    std::size_t n = b.count();
    const bool control = st.target != nullptr;
    const bool needNormal = control && controlReadsNormal(S.control);
    ParticlesView P = b.view();
    if (needNormal) {
        auto t = b.stage("color-normal");
        colorNormalPass(ex, n, P.x, P.mass, b.rho(), b.lists(), h, b.normal());
    }
    // Natural microphysics (optional): Eqs 4-6 at x, latent heat, v += dt B (the buoyancy).
    if (S.kessler.on) {
        auto t = b.stage("microphysics");
        microphysicsPass(ex, P, S.kessler, dt);
    }
    // 2. F_con = F_drv + F_dam; v += dt F; predict (or a comparison controller's force)
    if (!(control && b.comparisonControl(dt))) {
        auto t = b.stage(control ? "control" : "predict");
        // The normal exists (and is read) only where the control reads it.
        controlPredictPass(ex, P, b.rho(), needNormal ? b.normal() : nullptr,
                           control ? controlField(b.targetView(), S) : SdfFieldView(), S.control, dt, control,
                           control ? b.guideView() : SdfFieldView());
    }
    // 3. neighbours again at the predicted positions
    refreshNeighbors(b, true);
    // 4. phase transitions, once per frame (Kc, Kv are per frame), at the predicted positions
    if (st.phaseOn && st.substep == 0) {
        PhaseStats ps;
        {
            auto t = b.stage("phase");
            P = b.view();
            densityPass(ex, n, P.p, P.mass, b.lists(), h, b.rho());
            ps = b.phaseRound(dt);
        }
        st.framePhase.condensed += ps.condensed;
        st.framePhase.evaporated += ps.evaporated;
        // The round removed, added or moved particles: the lists are patched for those (the
        // rest keep their rows), or rebuilt where the backend can't.
        if (ps.condensed || ps.evaporated) {
            auto t = b.stage("phase-neighbors");
            const float skin = S.skin * h;
            if (!b.patchLists(h + skin, 0.25f * skin * skin)) {
                b.rebuildLists(true, h + skin);
                ++st.rebuilds;
            }
        }
    }
    n = b.count();
    P = b.view();
    // 5. PBF density constraint iterations
    FluidParams fluid = S.fluid;
    if (cohesionProfile(st)) {
        auto t = b.stage("filled-rest");
        filledRestPass(ex, n, P.p, controlField(b.targetView(), S), h, S.fluid.restDensity, b.rest());
        fluid.cohesionRest = b.rest();
    }
    if (surfaceProfile(st)) {
        auto t = b.stage("surface-rest");
        // The target itself, not the control's offset surface: a lattice fill's density at
        // depth -phi is rho0 F(-phi/h) (its cells end on the surface), so a fill at rest
        // stays at rest. The ramp outside: half a spacing, the depth of a fill's outer layer.
        surfaceRestPass(ex, n, P.p, b.targetView(), h, S.fluid.restDensity, S.fluid.surfaceFloor, 0.5f * S.spacing,
                        b.surfaceRest());
        fluid.surfaceRest = b.surfaceRest();
    }
    {
        auto t = b.stage("pbf");
        b.pbf(fluid);
    }
    {
        auto t = b.stage("velocity");
        velocityPass(ex, P, 1.f / dt, S.maxSpeed);
    }
    // Densities at the corrected positions for the optional velocity filters.
    if (S.xsph > 0 || S.vorticity > 0) densityPass(ex, n, P.p, P.mass, b.lists(), h, b.rho());
    if (S.xsph > 0) {
        auto t = b.stage("xsph");
        xsphPass(ex, n, P.p, P.v, P.mass, b.rho(), b.lists(), h, S.xsph, b.vtmp());
        b.swapVelocity();
        P = b.view();
    }
    if (S.vorticity > 0) {
        auto t = b.stage("vorticity");
        vorticityPass(ex, n, P.p, P.v, P.mass, b.rho(), b.lists(), h, b.omega());
        confinementPass(ex, n, P.p, b.omega(), P.mass, b.rho(), b.lists(), h, S.vorticity, dt, P.v);
    }
    {
        auto t = b.stage("commit");
        commitPositionsPass(ex, P);
    }
}

/// `substeps` steps: one frame.
template <typename B>
void advanceFrame(B& b) {
    StepState& st = b.state();
    st.framePhase = PhaseStats();
    for (int s = 0; s < st.S.substeps; ++s) {
        st.substep = s;
        algorithm1Step(b);
    }
    st.substep = 0;
    ++st.frame;
    b.frameDone();
}

/// What enablePhaseTransitions does on either backend before the air reaches its storage:
/// the settings (the target's fill count kept) and ids for the parcels.
inline void enablePhase(StepState& st, const PhaseSettings& s, AirParcels& air) {
    st.phaseOn = s.condense || s.evaporate;
    const std::size_t fillCount = st.phase.fillCount;  // set by setTarget, kept
    st.phase = s;
    st.phase.fillCount = fillCount;
    for (auto& id : air.id) id = st.nextId++;
}

/// control.approach = arrive: the travel and fill speeds and the fill-guide scale the control
/// force reads.
inline void setSteer(StepState& st, const ArrivalSteer& steer) {
    st.steer = steer;
    st.S.control.approachSpeed = steer.approachSpeed;
    st.S.control.fillSpeed = steer.fillSpeed;
    st.S.control.fillScale = steer.fillScale;
}

/// The parts of a checkpoint that StepState holds (the guide is the backend's to upload).
inline SimState stateRecord(const StepState& st) {
    SimState r;
    r.frame = st.frame;
    r.nextId = st.nextId;
    r.steer = st.steer;
    r.guide = st.guide;
    return r;
}
inline void restoreRecord(StepState& st, const SimState& r) {
    st.frame = r.frame;
    st.nextId = r.nextId;
    st.substep = 0;
    st.rhoAtX = false;
    setSteer(st, r.steer);
}

}  // namespace cloud
