// libcloud/pbf/simulation_controllers.cpp - the Simulation's side of the comparison controllers
// (control-particles, sdf-medial; libcloud/control/controllers.h): their data exists only when
// selected, is built once per target and swapped with it.
#include <algorithm>

#include "libcloud/pbf/simulation.h"

namespace cloud {

void Simulation::setComparisonTarget() {
    const Controller c = mC.S.control.controller;
    if (c == Controller::ControlParticles) {
        // Sampled from the cloud as it is at the next step; but a resumed run replays its
        // targets before its first step, and keeps the set its checkpoint holds.
        if (mCpRestored && mC.target) return;
        mCpStale = mC.target != nullptr;
        if (!mC.target) mCp.reset();
    }
    if (c != Controller::SdfMedial) return;
    mMedial.reset();
    if (!mC.target) return;
    for (const auto& kv : mMedialCache)
        if (kv.first == mC.target) {
            mMedial = kv.second;
            return;
        }
    const ShapeControlParams& p = mC.S.shape;
    mMedial = std::make_shared<const MedialAxis>(
        extractMedialAxis(*mC.target, p.medialThreshold, p.medialMinDepth, p.medialCell));
    mMedialCache.emplace_back(mC.target, mMedial);
}

bool Simulation::comparisonControlPredict(float dt) {
    const TbbExec ex;
    const Controller c = mC.S.control.controller;
    if (c == Controller::ControlParticles) {
        ScopedStage t(&mTimes, "control-particles");
        const ShapeControlParams& p = mC.S.shape;
        mCpRestored = false;
        if (mCpStale || !mCp) {
            // Target particles: the target's interior SDF voxel centres (the field's own lattice).
            const SdfField& f = *mC.target;
            std::vector<Vec3f> inside;
            for (int k = 0; k < f.n[2]; ++k)
                for (int j = 0; j < f.n[1]; ++j)
                    for (int i = 0; i < f.n[0]; ++i)
                        if (f.phi[f.view().index(i, j, k)] < 0.f)
                            inside.push_back(f.origin + Vec3f(float(i), float(j), float(k)) * f.voxel);
            mCp = std::make_unique<ControlParticleSet>(buildControlParticles(mP.x, inside, p));
            mCpStale = false;
        }
        const float radius = p.cpRadius * mCp->spacing;
        mCp->update(mCp->elapsed + dt, radius);  // where the control particles are at the end of the step
        controlParticlesPredictPass(ex, mP.view(), mCp->view(), mCp->vel.data(), radius, p.cpStiffness, p.cpDrag, dt);
        return true;
    }
    if (c == Controller::SdfMedial) {
        ScopedStage t(&mTimes, "sdf-medial");
        const ShapeControlParams& p = mC.S.shape;
        sdfMedialPredictPass(ex, mP.view(), mC.target->view(), mMedial->view(), mC.S.control, p.medialShapeGain,
                             p.medialBoundaryGain, mC.S.h, dt);
        return true;
    }
    return false;
}

std::size_t Simulation::comparisonBytes() const {
    std::size_t b = mCp ? mCp->bytes() : 0;
    for (const auto& kv : mMedialCache) b += kv.second->bytes();
    return b;
}

}  // namespace cloud
