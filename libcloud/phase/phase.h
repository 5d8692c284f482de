// libcloud/phase/phase.h - phase-transition control (paper Sections 3.2, 4.3-5, Eqs 18-21):
// condensation turns air parcels into cloud particles where the cloud is too thin inside
// the target; evaporation merges pairs of cloud particles where it is too dense, the merged
// pair giving one cloud particle and one air parcel. Cloud + air count, total mass and total
// water are conserved exactly (to float rounding).
//
// Conventions (METHOD.md leaves them open):
//  * Applied once per frame (at the frame's first step, after the prediction), so Kc and Kv
//    are fractions per frame, independent of the substeps.
//  * Per site (Eq 21) the transition continues until Kc (resp. Kv S(rho - rho0)) of the
//    density error |rho_i - rho0| is corrected, estimated with the Poly6 contribution of each
//    added or removed particle at the site.
//  * A condensed particle keeps >= 0.6 d from every cloud particle (no overlap, Figure 5),
//    and appears only where the density it would sit in (its own mass included) stays
//    below (1 - eta) rho0, so growth stops when the target is full.
//  * Sites whose neighbourhoods could overlap are never processed together: cells of 3h
//    are coloured by parity (8 colours); cells of one colour run in parallel, the sites of a
//    cell in index order. Candidates within h of sites 3h apart never meet.
//  * Random choices (which neighbours an evaporation site draws) hash the scene seed, the
//    frame and the particles' stable ids: results do not depend on threads or timing.
//  * A site makes at most 16 transitions a frame, a condensation site considers its 64
//    nearest air parcels and an evaporation site its first 128 live neighbours (bounds the
//    device needs for fixed-size slots; the growth, shrink and relocation scenes give the
//    same bits as the host code that had none).
//  * The round is libcloud/phase/phase_step.h, the same code on the CPU (TBB) and the device (cub).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/core/defaults.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/sph/particles.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

struct AirParcels : AirArrays<HostArray> {
    std::size_t size() const { return x.size(); }
    /// Bytes held (capacity) by the arrays.
    std::size_t bytes() const {
        std::size_t b = 0;
        forEach([&](const char*, const auto& a) { b += a.capacity() * sizeof(a[0]); });
        return b;
    }
};

/// The water a condensed particle carries (phase.condensed_water).
enum class CondensedWater : int { Site = 0, Eq18 = 1 };

/// Default-constructed: the parameter table's defaults (phaseSettingsFromParams), with
/// neither transition on (runScene turns them on where the volumes call for them).
struct PhaseSettings {
    bool condense = false, evaporate = false;
    float eta = 0.1f, kc = 0.6f, kv = 0.8f;
    float h = defaults::kH, spacing = defaults::kSpacing, restDensity = 1.f;
    float densityUnit = 1e-3f;        ///< unit of rho - rho0 inside S() of Eq 20 (as Eq 15)
    Sigmoid sigmoid = Sigmoid::Tanh;  ///< S() of Eq 20 (control.sigmoid)
    CondensedWater condensedWater = CondensedWater::Site;
    /// m; condensed particles keep this from every cloud particle
    float minDistance = 0.6f * defaults::kSpacing;
    /// phase.air_spots = cell: a site that finds room at none of its parcels' lattice points
    /// tries, for its nearest parcels, the points half a spacing from the lattice point along
    /// the axes (inside the target).
    bool cellSpots = true;
    uint64_t seed = 1;
    /// Sites compare rho with the density a filled target shows at their depth (see
    /// filledDensity in control.h) instead of rho0: the surface layer of a filled target is
    /// not mistaken for a hole, and cloud outside the target counts as surplus.
    bool filledProfile = true;
    /// m (control.surface_offset): with filledProfile, evaporation counts cloud within this
    /// of the target's surface as surplus, compared with the profile at phi + surplusOffset, as
    /// the control force reads the surface; condensation reads the target itself.
    float surplusOffset = 0.5f * defaults::kSpacing;
    /// The number of cloud particles that fills the current target at spacing d (0 = not
    /// known). With `budget`, a frame condenses at most fillCount - count particles and
    /// evaporates at most count - fillCount.
    std::size_t fillCount = 0;
    bool budget = true;
};

struct PhaseStats {
    std::size_t condensed = 0, evaporated = 0, condensationSites = 0, evaporationSites = 0;
};

/// Apply one round of condensation and evaporation to the cloud at its predicted positions
/// P.p. `rho` are the densities at P.p, `nb` the exact neighbour lists at P.p. Removed cloud
/// particles are compacted away and new ones appended (x = p - v dt so that the velocity
/// update keeps their site's velocity).
/// `ws` holds the round's scratch and the next state's storage between rounds, so that a run
/// allocates only when the cloud outgrows what it had (none is made where no round runs).
class PhaseWorkspace {
public:
    PhaseWorkspace();
    ~PhaseWorkspace();
    PhaseWorkspace(const PhaseWorkspace&) = delete;
    PhaseWorkspace& operator=(const PhaseWorkspace&) = delete;
    /// How many times a round had to grow the scratch or the next state's storage.
    std::size_t growths() const;
    /// Bytes it holds (scratch and the spare stores).
    std::size_t bytes() const;
    /// Where the last round that changed the particles put them: particle i before it is
    /// newOf()[i] after it, or kNoSlot (libcloud/sph/neighbor_grid.h) where it was removed (n
    /// entries, n the count before; valid until the next round). The condensed particles take
    /// the slots no one kept. Every kept particle below the next count keeps its index
    /// (phase_step.h, step 4).
    const uint32_t* newOf() const;
    /// Whether a condensation round computes every air spot's cloud density before its cells
    /// run (the device's order: there a cell is one thread) or when a site first tries the spot
    /// (the host's default). The same function of the same inputs: the same bits either way.
    void setEagerAirMemo(bool on);
    struct Impl;

private:
    std::unique_ptr<Impl> mImpl;
    friend PhaseStats applyPhaseTransitions(PhaseWorkspace&, const PhaseSettings&, ParticleStore&, AirParcels&,
                                            const float*, NeighborView, const SdfFieldView&, float, long, uint32_t&);
};

PhaseStats applyPhaseTransitions(PhaseWorkspace& ws, const PhaseSettings& s, ParticleStore& P, AirParcels& air,
                                 const float* rho, NeighborView nb, const SdfFieldView& target, float dt, long frame,
                                 uint32_t& nextId);

}  // namespace cloud
