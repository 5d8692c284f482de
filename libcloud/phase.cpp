#include "libcloud/phase.h"

#include <algorithm>
#include <cmath>

#include "libcloud/phase_step.h"

namespace cloud {

namespace {

/// The host side of phaseRound (libcloud/phase_step.h): TBB passes, std algorithms, and the
/// next state in spare vectors swapped in at commit (no allocation once they have grown).
struct HostPhaseOps {
    TbbExec ex;
    ParticleStore& P;
    AirParcels& air;
    ParticleStore next;
    AirParcels nextAir;
    std::vector<std::vector<uint64_t>> slots;  // 8-byte aligned scratch
    NeighborGrid grids[2];

    HostPhaseOps(ParticleStore& p, AirParcels& a) : P(p), air(a) {}

    template <typename T>
    T* scratch(int slot, std::size_t count) {
        if (slots.size() <= std::size_t(slot)) slots.resize(slot + 1);
        std::vector<uint64_t>& b = slots[slot];
        const std::size_t words = (count * sizeof(T) + 7) / 8;
        if (b.size() < words) b.resize(words);
        return reinterpret_cast<T*>(b.data());
    }
    std::size_t select(const uint8_t* flags, std::size_t n, uint32_t* out) {
        std::size_t k = 0;
        for (std::size_t i = 0; i < n; ++i)
            if (flags[i]) out[k++] = uint32_t(i);
        return k;
    }
    void sortPairs(uint64_t* keys, uint64_t* keysAlt, uint32_t* vals, uint32_t* valsAlt, std::size_t n, bool& swapped) {
        std::vector<uint32_t> order(n);
        for (std::size_t k = 0; k < n; ++k) order[k] = uint32_t(k);
        std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
        for (std::size_t k = 0; k < n; ++k) keysAlt[k] = keys[order[k]], valsAlt[k] = vals[order[k]];
        swapped = true;
    }
    void scan(const uint32_t* in, uint32_t* out, std::size_t n) {
        uint32_t sum = 0;
        for (std::size_t k = 0; k < n; ++k) out[k] = sum, sum += in[k];
        out[n] = sum;
    }
    GridView grid(int slot, const Vec3f* pos, std::size_t n, float cell) {
        grids[slot].build(pos, n, cell);
        return grids[slot].grid();
    }
    template <typename T>
    void read(T* dst, const T* src, std::size_t count) {
        std::copy(src, src + count, dst);
    }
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

PhaseTotals phaseTotals(const ParticleStore& P, const AirParcels& air, float rho0) {
    PhaseTotals t;
    t.cloud = P.size();
    t.air = air.size();
    for (std::size_t i = 0; i < P.size(); ++i) {
        t.mass += P.mass[i];
        t.water += double(P.water[i] + P.vapor[i]) * P.mass[i] / rho0;
    }
    for (std::size_t a = 0; a < air.size(); ++a) {
        t.mass += air.mass[a];
        t.water += double(air.vapor[a]) * air.mass[a] / rho0;
    }
    return t;
}

}  // namespace cloud
