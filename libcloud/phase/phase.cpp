#include "libcloud/phase/phase.h"

#include <algorithm>
#include <cmath>

#include "libcloud/core/host_ops.h"
#include "libcloud/phase/phase_step.h"

namespace cloud {

namespace {

/// The host side of phaseRound (libcloud/phase/phase_step.h): HostOps, and the next state in
/// spare stores swapped in at commit. It lives in a PhaseWorkspace from round to round, so
/// the spare stores keep the capacity of the state they held before the swap.
struct HostPhaseOps : HostOps {
    ParticleStore* P = nullptr;
    AirParcels* air = nullptr;
    ParticleStore next;
    AirParcels nextAir;
    std::size_t storeGrowths = 0;

    ParticlesView cloudOut(std::size_t m, uint32_t*& id) {
        if (next.x.capacity() < m) ++storeGrowths;
        if (!P->hasTheta()) next.theta.clear();
        next.forEach(P->withTheta(), [&](const char*, auto& a) { a.resize(m); });
        id = next.id.data();
        return next.view();
    }
    void airOut(std::size_t m, Vec3f*& x, float*& mass, float*& vapor, uint32_t*& id) {
        if (nextAir.x.capacity() < m) ++storeGrowths;
        nextAir.forEach([&](const char*, auto& a) { a.resize(m); });
        x = nextAir.x.data(), mass = nextAir.mass.data(), vapor = nextAir.vapor.data(), id = nextAir.id.data();
    }
    void commit(std::size_t, std::size_t) {
        std::swap(*P, next);
        std::swap(*air, nextAir);
    }
};

}  // namespace

struct PhaseWorkspace::Impl : HostPhaseOps {};

PhaseWorkspace::PhaseWorkspace() : mImpl(new Impl) {}
PhaseWorkspace::~PhaseWorkspace() = default;
std::size_t PhaseWorkspace::growths() const { return mImpl->growths + mImpl->storeGrowths; }
const uint32_t* PhaseWorkspace::newOf() const {
    return reinterpret_cast<const uint32_t*>(mImpl->slots[int(Scratch::NewOf)].data());
}
void PhaseWorkspace::setEagerAirMemo(bool on) { mImpl->eagerAirMemo = on; }
std::size_t PhaseWorkspace::bytes() const {
    const HostPhaseOps& o = *mImpl;
    std::size_t b = 0;
    for (const auto& v : o.slots) b += v.capacity() * sizeof(uint64_t);
    for (const auto& g : o.grids) b += g.bytes();
    return b + o.next.bytes() + o.nextAir.bytes();
}

PhaseStats applyPhaseTransitions(PhaseWorkspace& ws, const PhaseSettings& s, ParticleStore& P, AirParcels& air,
                                 const float* rho, NeighborView nb, const SdfFieldView& target, float dt, long frame,
                                 uint32_t& nextId) {
    HostPhaseOps& ops = *ws.mImpl;
    ops.P = &P, ops.air = &air;
    PhaseState st;
    st.P = P.view();
    st.id = P.id.data();
    st.airCount = air.size();
    st.airX = air.x.data(), st.airMass = air.mass.data(), st.airVapor = air.vapor.data(), st.airId = air.id.data();
    return phaseRound(ops, s, st, rho, nb, target, dt, frame, nextId);
}

}  // namespace cloud
