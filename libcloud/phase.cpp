#include "libcloud/phase.h"

#include <algorithm>
#include <cmath>

#include "libcloud/host_ops.h"
#include "libcloud/phase_step.h"

namespace cloud {

namespace {

/// The host side of phaseRound (libcloud/phase_step.h): HostOps, and the next state in
/// spare vectors swapped in at commit.
struct HostPhaseOps : HostOps {
    ParticleStore& P;
    AirParcels& air;
    ParticleStore next;
    AirParcels nextAir;

    HostPhaseOps(ParticleStore& p, AirParcels& a) : P(p), air(a) {}

    ParticlesView cloudOut(std::size_t m, uint32_t*& id) {
        if (P.hasTheta()) next.theta.resize(m);
        next.resize(m);
        id = next.id.data();
        return next.view();
    }
    void airOut(std::size_t m, Vec3f*& x, float*& mass, float*& vapor, uint32_t*& id) {
        nextAir.x.resize(m), nextAir.mass.resize(m), nextAir.vapor.resize(m), nextAir.id.resize(m);
        x = nextAir.x.data(), mass = nextAir.mass.data(), vapor = nextAir.vapor.data(), id = nextAir.id.data();
    }
    void commit(std::size_t, std::size_t) {
        std::swap(P, next);
        std::swap(air, nextAir);
    }
};

}  // namespace

PhaseStats applyPhaseTransitions(const PhaseSettings& s, ParticleStore& P, AirParcels& air, const float* rho,
                                 NeighborView nb, const SdfFieldView& target, float dt, long frame, uint32_t& nextId) {
    HostPhaseOps ops(P, air);
    PhaseState st;
    st.P = P.view();
    st.id = P.id.data();
    st.airCount = air.size();
    st.airX = air.x.data(), st.airMass = air.mass.data(), st.airVapor = air.vapor.data(), st.airId = air.id.data();
    return phaseRound(ops, s, st, rho, nb, target, dt, frame, nextId);
}

}  // namespace cloud
