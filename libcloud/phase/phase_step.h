// libcloud/phase/phase_step.h - one round of phase transitions (libcloud/phase/phase.h), written once
// for both backends: every pass is a CLOUD_HD body launched through the executor's
// parallel-for, and the few whole-array operations (stable selection, stable key sort,
// exclusive scan, grid build, reading back a few counters) come from an `Ops` type:
// HostPhaseOps (libcloud/phase/phase.cpp, TBB and std algorithms) or the device's (cuda/, cub).
// Both see the same sites in the same order, the same cells and quotas, and make the same
// choices; they differ only in float rounding (FMA contraction on the device).
//
// Layout of a round (sites from the densities at the predicted positions):
//  1. flag pass: condensation and evaporation sites (Eqs 18, 20), and each site's key: the
//     parity colour of its 3h cell (top 3 bits) above the cell's coordinates;
//  2. per kind: stable selection of the sites (index order), stable sort by key (colour,
//     then cell, then index), cell heads selected: the cells of one colour are contiguous;
//  3. per colour, in order: one serial pass shares the remaining budget among the colour's
//     cells (largest remainders to the earliest cells), then one thread per cell processes
//     its sites in index order. Same-colour cells are 3h apart, so their candidates never
//     meet. A site makes at most kMaxPerSite transitions a frame; a condensation site looks
//     at its kMaxCandidates nearest air parcels, an evaporation site draws from its first
//     kMaxLive live neighbours (never binding at h = 2d: ~8 and ~30 are typical);
//  4. the next state: the cloud's removed slots below its next count are filled in ascending
//     order by the condensed particles (cell order), then by the kept particles beyond that
//     count (ascending); condensed ones left over follow from the old count. Every other
//     particle keeps its index, so the neighbour lists change only around what moved. Air
//     parcels kept (stable), then the evaporated ones. Ids continue from nextId, the
//     condensed ones first.
// Outputs live in per-site slots (kMaxPerSite each), so no pass allocates or races.
#pragma once

#include <cstdint>

#include "libcloud/core/scratch.h"
#include "libcloud/control/control.h"
#include "libcloud/sph/kernels.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/phase/phase.h"

namespace cloud {

namespace phase_detail {

constexpr int kMaxPerSite = 16;     ///< transitions one site makes in a frame (either kind)
constexpr int kMaxCandidates = 64;  ///< nearest air parcels a condensation site considers
constexpr int kMaxLive = 128;       ///< live neighbours an evaporation site draws from
constexpr long long kUnbounded = 1ll << 40;

/// Colour (parity of the 3h cell, 3 bits) above the cell's coordinates (20 bits each):
/// sorting by it orders the sites by colour, then by cell (x, then y, then z).
CLOUD_HD_INLINE uint64_t siteKey(const Vec3f& p, float invCell) {
    int c[3];
    CellKey::cellOf(p, invCell, c);
    const uint64_t colour = uint64_t((c[0] & 1) | ((c[1] & 1) << 1) | ((c[2] & 1) << 2));
    const int off = 1 << 19;
    auto f = [&](int a) { return uint64_t(uint32_t(c[a] + off) & 0xFFFFFu); };
    return (colour << 60) | (f(0) << 40) | (f(1) << 20) | f(2);
}
CLOUD_HD_INLINE int keyColour(uint64_t k) { return int(k >> 60); }

struct NewCloud {
    Vec3f p, v;
    float mass, water, vapor, theta;  // theta: the site's (microphysics on), else 0
};
struct NewAir {
    Vec3f x;
    float mass, vapor;
};

/// What a filled target shows at depth phi (or rho0), as phase.cpp always compared.
struct RestRule {
    bool profile;
    float h, rho0;
    float offset;  ///< PhaseSettings::surplusOffset, m
    CLOUD_HD_INLINE float rest(float phi) const { return profile ? filledDensity(phi, h, rho0) : rho0; }
    /// Where evaporation counts cloud as surplus: outside the target (moved inward by the
    /// control's surface offset).
    CLOUD_HD_INLINE bool outside(float phi) const { return profile && phi + offset > 0.f; }
    /// Evaporation compares with the profile only outside (cloud there is surplus); inside
    /// only compression beyond rho0 evaporates (the surface layer stays).
    CLOUD_HD_INLINE float surplusRest(float phi) const { return outside(phi) ? rest(phi + offset) : rho0; }
};

/// Shares `budget[0]` among the cells of `colour`: first takes from the budget what the
/// previous colour made (counts of its cells), then writes quota[g] for the cells of this
/// colour. The cells of colour c are
/// [colourStart[c], colourStart[c + 1]) (sorted by key), so the sites of this colour and of
/// later ones come from cellFirst. Serial (one thread) over this colour's and the previous
/// colour's cells.
CLOUD_HD_INLINE void shareBudget(int colour, const uint32_t* colourStart, const uint32_t* cellFirst,
                                 const uint32_t* made, long long* budget, long long* quota) {
    if (colour > 0)
        for (uint32_t g = colourStart[colour - 1]; g < colourStart[colour]; ++g) budget[0] -= made[g];
    if (colour > 7) return;
    const uint32_t g0 = colourStart[colour], g1 = colourStart[colour + 1];
    const long long sites = cellFirst[g1] - cellFirst[g0];
    const long long later = cellFirst[colourStart[8]] - cellFirst[g1];
    long long b = budget[0];
    for (uint32_t g = g0; g < g1; ++g) quota[g] = 0;
    if (sites == 0 || b <= 0) return;
    b = (long long)(double(b) * double(sites) / double(sites + later) + 0.5);
    if (b <= 0) b = 1;
    long long given = 0;
    for (uint32_t g = g0; g < g1; ++g) {
        quota[g] = (long long)(double(b) * double(cellFirst[g + 1] - cellFirst[g]) / double(sites));
        given += quota[g];
    }
    for (uint32_t g = g0; g < g1 && given < b; ++g) ++quota[g], ++given;
}

/// The sites of one kind grouped into cells: `site` sorted by key, cell g holds
/// site[first[g] .. first[g + 1]) and has key[g].
struct Cells {
    const uint32_t* site = nullptr;
    const uint32_t* first = nullptr;
    const uint64_t* key = nullptr;
    uint32_t count = 0;
};

/// Sort the `ns` sites by their keys and find the cells; scratch slots slot .. slot + 6.
template <class Ops>
Cells cellsOf(Ops& ops, const uint64_t* key, const uint32_t* sites, std::size_t ns, Scratch slot) {
    const auto& ex = ops.ex;
    Cells c;
    uint64_t* k = ops.template scratch<uint64_t>(slot, ns);
    uint64_t* kAlt = ops.template scratch<uint64_t>(slot + 1, ns);
    uint32_t* v = ops.template scratch<uint32_t>(slot + 2, ns);
    uint32_t* vAlt = ops.template scratch<uint32_t>(slot + 3, ns);
    ex.parallelFor("phase-keys", ns, [=] CLOUD_HD(std::size_t e) {
        k[e] = key[sites[e]];
        v[e] = sites[e];
    });
    bool swapped = false;
    ops.sortPairs(k, kAlt, v, vAlt, ns, swapped);
    const uint64_t* sk = swapped ? kAlt : k;
    const uint32_t* sv = swapped ? vAlt : v;
    uint8_t* head = ops.template scratch<uint8_t>(slot + 4, ns);
    ex.parallelFor("phase-heads", ns, [=] CLOUD_HD(std::size_t e) { head[e] = e == 0 || sk[e] != sk[e - 1] ? 1 : 0; });
    uint32_t* first = ops.template scratch<uint32_t>(slot + 5, ns + 1);
    c.count = uint32_t(ops.select(head, ns, first));
    uint64_t* ck = ops.template scratch<uint64_t>(slot + 6, c.count);
    const uint32_t cells = c.count;
    ex.parallelFor("phase-cells", std::size_t(cells) + 1, [=] CLOUD_HD(std::size_t g) {
        if (g == cells)
            first[g] = uint32_t(ns);
        else
            ck[g] = sk[first[g]];
    });
    c.site = sv, c.first = first, c.key = ck;
    return c;
}

/// One kind's cells and the storage they write: kMaxPerSite records a site, each cell's
/// record count and quota, and where each colour's cells start (9 entries: the 8 colours,
/// then the cell count). Scratch slots slot .. slot + 11 (cellsOf takes the first 7).
template <class Rec>
struct Kind {
    Cells cells;
    Rec* rec = nullptr;
    uint32_t* count = nullptr;
    long long* quota = nullptr;
    uint32_t* colourStart = nullptr;
};

/// Each colour in turn: share the budget among its cells (one serial pass), then run
/// count[g] = body(g, quota[g], records of g) on its cells, one thread a cell.
template <class Ops, class Rec, class Body>
void byColour(Ops& ops, const Kind<Rec>& kind, long long* budget, const char* name, const Body& body) {
    const auto& ex = ops.ex;
    const Cells c = kind.cells;
    Rec* rec = kind.rec;
    uint32_t* made = kind.count;
    long long* quota = kind.quota;
    const uint32_t* colourStart = kind.colourStart;
    for (int colour = 0; colour <= 8; ++colour) {
        ex.parallelFor("phase-quota", 1,
                       [=] CLOUD_HD(std::size_t) { shareBudget(colour, colourStart, c.first, made, budget, quota); });
        if (colour == 8) break;
        ex.parallelFor(
            name, c.count,
            [=] CLOUD_HD(std::size_t g) {
                if (keyColour(c.key[g]) == colour)
                    made[g] = body(g, quota[g], rec + std::size_t(c.first[g]) * kMaxPerSite);
            },
            1);
    }
}

}  // namespace phase_detail

/// The particle state a round reads and rewrites (host or device memory alike).
struct PhaseState {
    ParticlesView P;  ///< n = cloud count; theta null unless microphysics
    uint32_t* id = nullptr;
    std::size_t airCount = 0;
    const Vec3f* airX = nullptr;
    const float* airMass = nullptr;
    const float* airVapor = nullptr;
    const uint32_t* airId = nullptr;
};

namespace phase_detail {

/// Step 1: the sites of both kinds (flag pass, then stable selection in index order) and
/// every particle's key.
struct Sites {
    uint64_t* key = nullptr;
    uint32_t* condense = nullptr;
    uint32_t* evaporate = nullptr;
    std::size_t nC = 0, nE = 0;
};

template <class Ops>
Sites findSites(Ops& ops, const PhaseSettings& s, const ParticlesView& P, const float* rho, const SdfFieldView& target,
                const RestRule& rule, bool doCondense, bool doEvaporate) {
    const auto& ex = ops.ex;
    const std::size_t n = P.n;
    const float rho0 = s.restDensity, eta = s.eta;
    uint8_t* flagC = ops.template scratch<uint8_t>(Scratch::SiteFlagCondense, n);
    uint8_t* flagE = ops.template scratch<uint8_t>(Scratch::SiteFlagEvaporate, n);
    uint64_t* key = ops.template scratch<uint64_t>(Scratch::SiteKey, n);
    const float inv3h = 1.f / (3.f * s.h);
    ex.parallelFor("phase-sites", n, [=] CLOUD_HD(std::size_t i) {
        const float phi = target.valid() ? target.phiAt(P.p[i]) : 0.f;
        flagC[i] = doCondense && phi < 0.f && rho[i] < (1.f - eta) * rule.rest(phi) ? 1 : 0;
        flagE[i] = doEvaporate && rho[i] - rule.surplusRest(phi) > eta * rho0 ? 1 : 0;
        key[i] = siteKey(P.p[i], inv3h);
    });
    Sites sites;
    sites.key = key;
    sites.condense = ops.template scratch<uint32_t>(Scratch::CondenseSites, n);
    sites.evaporate = ops.template scratch<uint32_t>(Scratch::EvaporateSites, n);
    sites.nC = doCondense ? ops.select(flagC, n, sites.condense) : 0;
    sites.nE = doEvaporate ? ops.select(flagE, n, sites.evaporate) : 0;
    return sites;
}

/// What the cells of one kind made: cell g wrote offset[g + 1] - offset[g] records from
/// rec + first[g] * kMaxPerSite; `total` in all (rec null: the kind did not run).
template <class Rec>
struct Made {
    const Rec* rec = nullptr;
    const uint32_t* offset = nullptr;
    Cells cells;
    uint32_t total = 0;
};

/// Sets the budget to `limit` and groups the `ns` sites into cells.
template <class Rec, class Ops>
Kind<Rec> startKind(Ops& ops, const uint64_t* key, const uint32_t* sites, std::size_t ns, long long limit,
                    long long* budget, Scratch slot) {
    ops.ex.parallelFor("phase-budget", 1, [=] CLOUD_HD(std::size_t) { budget[0] = limit; });
    Kind<Rec> k;
    k.cells = cellsOf(ops, key, sites, ns, slot);
    k.rec = ops.template scratch<Rec>(slot + 7, ns * kMaxPerSite);
    k.count = ops.template scratch<uint32_t>(slot + 8, k.cells.count + 1);
    k.quota = ops.template scratch<long long>(slot + 9, k.cells.count);
    uint32_t* colourStart = k.colourStart = ops.template scratch<uint32_t>(slot + 11, 9);
    const Cells c = k.cells;
    // Cell g starts every colour after the previous cell's, up to its own (the count: 8).
    ops.ex.parallelFor("phase-colours", std::size_t(c.count) + 1, [=] CLOUD_HD(std::size_t g) {
        const int at = g < c.count ? keyColour(c.key[g]) : 8;
        const int before = g > 0 ? keyColour(c.key[g - 1]) : -1;
        for (int colour = before + 1; colour <= at; ++colour) colourStart[colour] = uint32_t(g);
    });
    return k;
}

/// What the kind's cells made: their counts scanned into offsets (slot + 10), the total
/// read back.
template <class Rec, class Ops>
Made<Rec> finishKind(Ops& ops, const Kind<Rec>& k, Scratch slot) {
    Made<Rec> made;
    uint32_t* off = ops.template scratch<uint32_t>(slot + 10, k.cells.count + 1);
    ops.scan(k.count, off, k.cells.count);
    ops.read(&made.total, off + k.cells.count, 1);
    made.rec = k.rec, made.offset = off, made.cells = k.cells;
    return made;
}

/// The round's cloud in its grid's order: p[k], mass[k] of particle grid.order[k], so that a
/// cell's particles lie side by side.
struct SortedPoints {
    GridView grid;
    const Vec3f* p = nullptr;
    const float* mass = nullptr;
};

/// The cloud's grid (cells of h) and its positions and masses in the grid's order.
template <class Ops>
SortedPoints sortedCloud(Ops& ops, const ParticlesView& P, float h) {
    SortedPoints s;
    s.grid = ops.grid(GridSlot::Cloud, P.p, P.n, h);
    Vec3f* p = ops.template scratch<Vec3f>(Scratch::CloudSortedP, P.n);
    float* m = ops.template scratch<float>(Scratch::CloudSortedMass, P.n);
    const uint32_t* order = s.grid.order;
    ops.ex.parallelFor("phase-cloud-order", P.n, [=] CLOUD_HD(std::size_t k) {
        p[k] = P.p[order[k]];
        m[k] = P.mass[order[k]];
    });
    s.p = p, s.mass = m;
    return s;
}

/// The nearest free air parcels within h of `pi`, by (distance, index), at most
/// kMaxCandidates: squared distances in cd, indices in ca; returns how many.
CLOUD_HD_INLINE int nearestFreeAir(const GridView& ag, const Vec3f* ax, const uint8_t* airUsed, const Vec3f& pi,
                                   float h, float* cd, uint32_t* ca) {
    int nc = 0;
    ag.forCandidatesWithin(pi, h, [&](uint32_t a) {
        const float d2 = length2(ax[a] - pi);
        if (airUsed[a] || !(d2 < h * h)) return;
        if (nc == kMaxCandidates && !(d2 < cd[nc - 1] || (d2 == cd[nc - 1] && a < ca[nc - 1]))) return;
        int t = nc < kMaxCandidates ? nc++ : nc - 1;
        while (t > 0 && (d2 < cd[t - 1] || (d2 == cd[t - 1] && a < ca[t - 1]))) {
            cd[t] = cd[t - 1], ca[t] = ca[t - 1];
            --t;
        }
        cd[t] = d2, ca[t] = a;
    });
    return nc;
}

/// Whether a cloud particle lies closer to qa than the minimum distance md (md2 = md^2, md
/// at most the grid's cell): only the cells within md are read, up to the first such
/// particle. Without one, `near` is the sum of their particles' mass-weighted Poly6 terms.
CLOUD_HD_INLINE bool overlapsCloud(const SortedPoints& c, const Vec3f& qa, float md2, float h, float& near) {
    bool hit = false;
    near = 0.f;
    c.grid.forCellsWithin(qa, sqrtf(md2), [&](int, uint32_t b) {
        for (uint32_t k = c.grid.cellStart[b]; !hit && k < c.grid.cellStart[b + 1]; ++k) {
            const float d2 = length2(c.p[k] - qa);
            hit = !(d2 >= md2);
            near += c.mass[k] * poly6(d2, h);
        }
    });
    return hit;
}

/// A sum of n >= 0 terms, in any order, lies within n 2^-24 of the exact sum (relative):
/// one of a subset that passes the bound by this factor leaves every order's full sum past
/// it (up to 8K terms in each).
constexpr float kSubsetSlack = 1.001f;

/// The density a new particle of mass `mass` at `qa` would sit in from itself and the cloud,
/// into rq; false, and rq partial, as soon as the particle overlaps a cloud particle (closer
/// than the minimum distance, Figure 5) or the sum passes `bound`. The terms are >= 0, so
/// the sum only grows: a sum that passed `bound` ends above it, and a true has summed every
/// term in the same order. Most trials overlap (a disordered cloud comes close to most
/// lattice points), so the few cells within the minimum distance are read first, and most
/// of the rest pass the bound on those cells' terms alone (kSubsetSlack): the answer and
/// the sum do not change, the sum's loop still checks every distance.
CLOUD_HD_INLINE bool cloudDensityWithin(const SortedPoints& c, const Vec3f& qa, float mass, float h, float md2,
                                        float bound, float& rq) {
    rq = 0.f;
    const GridView& cg = c.grid;
    const float self = mass * poly6(0.f, h);
    if (md2 * cg.invCell * cg.invCell <= 1.f) {
        float near = 0.f;
        if (overlapsCloud(c, qa, md2, h, near) || self + near > bound * kSubsetSlack) return false;
    }
    rq = self;
    bool within = !(rq > bound);
    cg.forCellsWithin(qa, h, [&](int, uint32_t b) {
        for (uint32_t k = cg.cellStart[b]; within && k < cg.cellStart[b + 1]; ++k) {
            const float d2 = length2(c.p[k] - qa);
            rq += c.mass[k] * poly6(d2, h);
            within = d2 >= md2 && !(rq > bound);
        }
    });
    return within;
}

/// The memo of cloudDensityWithin per air spot: not yet known, or the sum (<= the bound), or
/// kAirNotWithin (false, or a spot off the lattice point that lies outside the target).
constexpr float kAirUnknown = -1.f;
constexpr float kAirNotWithin = 3e38f;

/// Spot k of an air parcel's d^3 cell where it may condense: its lattice point q (k = 0),
/// then the six points half a spacing away along the axes (+x, -x, +y, -y, +z, -z). A
/// disordered cloud at rest comes within phase.min_distance of nearly every lattice point, so
/// a large growth that may use the lattice points alone stops short of its count.
constexpr int kAirSpots = 7;
/// A site tries the other spots of its nearest this-many parcels' cells at most.
constexpr int kSpotParcels = 8;
CLOUD_HD_INLINE Vec3f airSpot(const Vec3f& q, int k, float half) {
    const float o = (k & 1) ? half : -half;
    return k == 0 ? q : Vec3f(q.x + (k <= 2 ? o : 0.f), q.y + (k == 3 || k == 4 ? o : 0.f), q.z + (k >= 5 ? o : 0.f));
}

/// cloudDensityWithin at qa, then the cell's m new particles `out` (no overlap with them,
/// and their terms added while the sum stays within `bound`); a spot the memo already rules
/// out reads nothing else. The cloud's part depends on the spot alone during a round (the
/// cloud is the round's start, a cell's new particles are `out`), so it is computed once a
/// round into memo[a] (a: the spot's slot): the sites of one cell try the same parcels, and a
/// parcel is only tried by one cell of a colour at a time (same-colour cells are 3h apart),
/// so the memo needs no atomics.
CLOUD_HD_INLINE bool densityWithin(const SortedPoints& cloud, const NewCloud* out, uint32_t m, const Vec3f& qa,
                                   float mass, float h, float md2, float bound, float* memo, uint32_t a, float& rq) {
    float cloudPart = memo[a];
    if (cloudPart == kAirNotWithin) return false;
    for (uint32_t r = 0; r < m; ++r)
        if (!(length2(out[r].p - qa) >= md2)) return false;
    if (cloudPart == kAirUnknown) {
        float sum = 0.f;
        cloudPart = cloudDensityWithin(cloud, qa, mass, h, md2, bound, sum) ? sum : kAirNotWithin;
        memo[a] = cloudPart;
        if (cloudPart == kAirNotWithin) return false;
    }
    rq = cloudPart;
    bool within = true;
    for (uint32_t r = 0; within && r < m; ++r) {
        rq += out[r].mass * poly6(length2(out[r].p - qa), h);
        within = !(rq > bound);
    }
    return within;
}

/// Whether air parcel a (lattice point q, mass `mass`) has room at one of its spots [k0, k1):
/// no overlap with the cloud or the cell's new particles `out`, and the density the new
/// particle would sit in below (1 - eta) of the rest profile there; a spot other than the
/// lattice point must lie inside the target. memo[k]: the cloud part at spot k (the parcel's
/// row of the round's memo).
CLOUD_HD_INLINE bool airRoom(const SortedPoints& cloud, const NewCloud* out, uint32_t m, const SdfFieldView& target,
                             const RestRule& rule, const Vec3f& q, float mass, float h, float md2, float bound,
                             float eta, float half, int k0, int k1, float* memo, Vec3f& at) {
    for (int k = k0; k < k1; ++k) {
        if (memo[k] == kAirNotWithin) continue;
        const Vec3f qk = airSpot(q, k, half);
        if (k > 0 && memo[k] == kAirUnknown && !(target.phiAt(qk) < 0.f)) {
            memo[k] = kAirNotWithin;  // outside: ruled out for the round, sampled once
            continue;
        }
        float rq = 0.f;
        if (!densityWithin(cloud, out, m, qk, mass, h, md2, bound, memo, uint32_t(k), rq)) continue;
        const float phi = target.phiAt(qk);  // sampled only for a trial within the bound
        if (rq > (1.f - eta) * rule.rest(phi)) continue;
        at = qk;
        return true;
    }
    return false;
}

/// Condensation (Eqs 18-19), up to `grow` new particles: each cell's sites in index order
/// turn their nearest free air parcels into cloud (marked in airUsed), at the parcels'
/// lattice points or (PhaseSettings::cellSpots, a site with room at none) other spots of
/// their cells.
template <class Ops>
Made<NewCloud> condense(Ops& ops, const PhaseSettings& s, const PhaseState& st, const float* rho,
                        const SdfFieldView& target, const RestRule& rule, const Sites& sites, long long grow,
                        long long* budget, uint8_t* airUsed) {
    const ParticlesView P = st.P;
    const std::size_t n = P.n, A = st.airCount, nC = sites.nC;
    const float h = s.h, eta = s.eta;
    const Kind<NewCloud> kind =
        startKind<NewCloud>(ops, sites.key, sites.condense, nC, grow, budget, Scratch::CondenseKind);
    const GridView ag = ops.grid(GridSlot::Air, st.airX, A, h);
    const SortedPoints cloud = sortedCloud(ops, P, h);
    const Cells c = kind.cells;
    const Vec3f* ax = st.airX;
    const float* am = st.airMass;
    const float* aq = st.airVapor;
    const float kc = s.kc, md2 = s.minDistance * s.minDistance;
    const bool siteWater = s.condensedWater == CondensedWater::Site;
    const bool withTheta = P.theta != nullptr;
    const int passes = s.cellSpots ? 2 : 1;
    const float half = 0.5f * s.spacing;
    // Above every (1 - eta) rule.rest(phi): the profile's fraction is 1 at most, up to its
    // rounding (eta in [0, 1], rho0 > 0), so a trial density past it needs no SDF sample.
    const float bound = (1.f - eta) * (s.restDensity * 1.001f);
    // The cloud part at each spot a parcel may take, once a round (a row per parcel).
    const int per = s.cellSpots ? kAirSpots : 1;
    float* memo = ops.template scratch<float>(Scratch::AirCloudDensity, A * std::size_t(per));
    if (ops.eagerAirMemo) {
        // Every spot's cloud part before the cells run, one thread a spot (Ops::eagerAirMemo:
        // the device, where a cell is one thread). What a site would compute on first trying the
        // spot, so the same bits; a spot outside the target is ruled out, as airRoom does.
        ops.ex.parallelFor("phase-air-memo", A * std::size_t(per), [=] CLOUD_HD(std::size_t e) {
            const std::size_t a = e / std::size_t(per);
            const int k = int(e % std::size_t(per));
            const Vec3f qk = airSpot(ax[a], k, half);
            float sum = 0.f;
            if (k > 0 && !(target.phiAt(qk) < 0.f))
                memo[e] = kAirNotWithin;
            else
                memo[e] = cloudDensityWithin(cloud, qk, am[a], h, md2, bound, sum) ? sum : kAirNotWithin;
        });
    } else {
        ops.ex.parallelFor("phase-clear", A * std::size_t(per), [=] CLOUD_HD(std::size_t a) { memo[a] = kAirUnknown; });
    }
    byColour(ops, kind, budget, "phase-condense", [=] CLOUD_HD(std::size_t g, long long q, NewCloud* out) -> uint32_t {
        uint32_t m = 0;
        for (uint32_t k = c.first[g]; k < c.first[g + 1] && m < q; ++k) {
            const uint32_t i = c.site[k];
            const Vec3f pi = P.p[i];
            const float want = kc * (rule.rest(target.phiAt(pi)) - rho[i]);  // Eq 21 with Kc
            float cd[kMaxCandidates] = {};
            uint32_t ca[kMaxCandidates] = {};
            const int nc = nearestFreeAir(ag, ax, airUsed, pi, h, cd, ca);
            float added = 0.f;
            int here = 0;
            // The parcels' lattice points first; a site that found room at none of them
            // tries the other spots of its nearest kSpotParcels parcels' cells.
            const int spotParcels = nc < kSpotParcels ? nc : kSpotParcels;
            for (int pass = 0; pass < passes && here == 0; ++pass)
                for (int t = 0; t < (pass == 0 ? nc : spotParcels); ++t) {
                    if (added >= want || m >= q || here >= kMaxPerSite) break;
                    const uint32_t a = ca[t];
                    Vec3f qa;
                    if (!airRoom(cloud, out, m, target, rule, ax[a], am[a], h, md2, bound, eta, half, pass == 0 ? 0 : 1,
                                 pass == 0 ? 1 : kAirSpots, memo + std::size_t(a) * per, qa))
                        continue;
                    airUsed[a] = 1;
                    const float wv = P.water[i] + P.vapor[i];
                    const float wr = wv > 0.f ? P.water[i] / wv : 0.f;
                    const float qv = aq[a];
                    // The parcel's vapor becomes the particle's w + v, split as its site's
                    // (phase.condensed_water = site), or w = Eq 18's Kc w/(w+v) q_v (eq18).
                    const float w = siteWater ? wr * qv : fminf(qv, kc * wr * qv);
                    out[m++] = {qa, P.v[i], am[a], w, qv - w, withTheta ? P.theta[i] : 0.f};
                    ++here;
                    added += am[a] * poly6(cd[t], h);
                }
        }
        return m;
    });
    return finishKind(ops, kind, Scratch::CondenseKind);
}

/// Up to 6 random live neighbours of site i (drawn with `r`; when the site is outside the
/// target, only outside ones) and their closest pair, the lower index in `a`; false when
/// fewer than 2 are live.
CLOUD_HD_INLINE bool closestRandomPair(const NeighborView& nb, const ParticlesView& P, const uint8_t* removed,
                                       const SdfFieldView& target, const RestRule& rule, bool outsideSite, uint32_t i,
                                       uint64_t r, uint32_t& a, uint32_t& b) {
    uint32_t live[kMaxLive];
    int nl = 0;
    for (std::size_t e = nb.begin(i), ee = nb.end(i); e < ee && nl < kMaxLive; e += nb.step()) {
        const uint32_t j = nb.index[e];
        if (!removed[j] && (!outsideSite || rule.outside(target.phiAt(P.p[j])))) live[nl++] = j;
    }
    if (nl < 2) return false;
    for (int e = 0; e + 1 < nl && e < 6; ++e) {
        r = splitmix64(r);
        const int o = e + int(r % uint64_t(nl - e));
        const uint32_t tmp = live[e];
        live[e] = live[o], live[o] = tmp;
    }
    const int mm = nl < 6 ? nl : 6;
    float best = 1e30f;
    a = 0, b = 0;
    for (int u = 0; u < mm; ++u)
        for (int w = u + 1; w < mm; ++w) {
            const float d2 = length2(P.p[live[u]] - P.p[live[w]]);
            if (d2 < best) best = d2, a = live[u], b = live[w];
        }
    if (a > b) {  // keep the lower index as the merged particle
        const uint32_t t = a;
        a = b, b = t;
    }
    return true;
}

/// Merges b into a at their midpoint with their mean mass and momentum, part of the liquid
/// evaporated (Eq 20, as mass, with sg = the site's S()); b's place becomes the air parcel
/// `out`. Returns how much the density at site i fell.
CLOUD_HD_INLINE float mergePair(const ParticlesView& P, uint32_t i, uint32_t a, uint32_t b, float kv, float sg, float h,
                                float rho0, float dt, NewAir& out) {
    const float before =
        P.mass[a] * poly6(length2(P.p[a] - P.p[i]), h) + P.mass[b] * poly6(length2(P.p[b] - P.p[i]), h);
    const float Va = P.mass[a] / rho0, Vb = P.mass[b] / rho0, Vc = 0.5f * (Va + Vb);
    const float liquid = P.water[a] * Va + P.water[b] * Vb;
    const float vap = P.vapor[a] * Va + P.vapor[b] * Vb;
    const float e = fminf(liquid, kv * sg * P.water[i] * Vc);  // Eq 20, as mass
    const Vec3f mid = (P.p[a] + P.p[b]) * 0.5f;
    const Vec3f vel = (P.v[a] * P.mass[a] + P.v[b] * P.mass[b]) / (P.mass[a] + P.mass[b]);
    const float mc = 0.5f * (P.mass[a] + P.mass[b]);
    out = {P.p[b], mc, (0.5f * vap + e) / Vc};
    P.p[a] = mid;
    P.x[a] = mid - vel * dt;
    P.v[a] = vel;
    if (P.theta) P.theta[a] = (P.theta[a] * P.mass[a] + P.theta[b] * P.mass[b]) / (P.mass[a] + P.mass[b]);
    P.mass[a] = mc;
    P.water[a] = (liquid - e) / Vc;
    P.vapor[a] = 0.5f * vap / Vc;
    return before - mc * poly6(length2(mid - P.p[i]), h);
}

/// Evaporation (Eq 20), up to `shrink` merges: each cell's sites in index order merge
/// random pairs of their live neighbours (the merged-away ones marked in `removed`).
template <class Ops>
Made<NewAir> evaporate(Ops& ops, const PhaseSettings& s, const PhaseState& st, const float* rho, NeighborView nb,
                       const SdfFieldView& target, const RestRule& rule, const Sites& sites, long long shrink,
                       long long* budget, uint8_t* removed, float dt, long frame) {
    const ParticlesView P = st.P;
    const std::size_t nE = sites.nE;
    const float h = s.h, rho0 = s.restDensity;
    const Kind<NewAir> kind =
        startKind<NewAir>(ops, sites.key, sites.evaporate, nE, shrink, budget, Scratch::EvaporateKind);
    const Cells c = kind.cells;
    const float kv = s.kv, unit = s.densityUnit;
    const Sigmoid sgm = s.sigmoid;
    const uint64_t seed = s.seed;
    const uint32_t* sid = st.id;
    byColour(ops, kind, budget, "phase-evaporate", [=] CLOUD_HD(std::size_t g, long long q, NewAir* out) -> uint32_t {
        uint32_t m = 0;
        for (uint32_t k = c.first[g]; k < c.first[g + 1] && m < q; ++k) {
            const uint32_t i = c.site[k];
            if (removed[i]) continue;
            const float phiI = target.valid() ? target.phiAt(P.p[i]) : 0.f;
            const float excess = rho[i] - rule.surplusRest(phiI);
            const bool outsideSite = rule.outside(phiI);
            const float sg = fmaxf(0.f, sigmoid(excess / unit, sgm));  // Eq 20 with control.sigmoid
            const float want = kv * sg * excess;                       // Eq 21, scaled by Kv S()
            float taken = 0.f;
            for (int attempt = 0; attempt < kMaxPerSite && taken < want && m < q; ++attempt) {
                // Merge the closest pair of up to 6 random live neighbours. A site outside
                // the target merges only surplus (outside) cloud.
                const uint64_t r =
                    splitmix64(seed ^ splitmix64(uint64_t(frame) * 0x100000001b3ull ^ sid[i]) ^ uint64_t(attempt));
                uint32_t a = 0, b = 0;
                if (!closestRandomPair(nb, P, removed, target, rule, outsideSite, i, r, a, b)) break;
                taken += mergePair(P, i, a, b, kv, sg, h, rho0, dt, out[m++]);
                removed[b] = 1;
                if (b == i) break;  // the site itself was merged away
            }
        }
        return m;
    });
    return finishKind(ops, kind, Scratch::EvaporateKind);
}

/// put(k, record) for the k-th record of what the cells made, in cell order (one thread a
/// cell).
template <class Ops, class Rec, class Put>
void appendMade(Ops& ops, const Made<Rec>& made, const Put& put) {
    const Rec* rec = made.rec;
    const uint32_t* off = made.offset;
    const Cells c = made.cells;
    ops.ex.parallelFor("phase-append", c.count, [=] CLOUD_HD(std::size_t g) {
        const Rec* in = rec + std::size_t(c.first[g]) * kMaxPerSite;
        for (uint32_t r = 0; r < off[g + 1] - off[g]; ++r) put(off[g] + r, in[r]);
    });
}

/// The slot of the k-th condensed particle: the k-th removed one's (`removed` ascending, r of
/// them), then from n on. Where fewer are condensed than removed, the kept particles beyond
/// the next count take the removed slots after those (newOf).
CLOUD_HD_INLINE uint32_t grownSlot(uint32_t k, const uint32_t* removed, uint32_t r, uint32_t n) {
    return k < r ? removed[k] : n + (k - r);
}

/// Step 4, the cloud: kept particle i at newOf[i], the condensed ones at grownSlot (their ids
/// from id0 in cell order).
template <class Ops>
void writeCloud(Ops& ops, const PhaseState& st, const uint32_t* newOf, const uint32_t* removedList, uint32_t r,
                const Made<NewCloud>& grown, const ParticlesView& Q, uint32_t* nid, uint32_t id0, float dt) {
    const auto& ex = ops.ex;
    const ParticlesView P = st.P;
    const uint32_t* oid = st.id;
    const uint32_t n = uint32_t(P.n);
    ex.parallelFor("phase-compact", P.n, [=] CLOUD_HD(std::size_t i) {
        const uint32_t w = newOf[i];
        if (w == kNoSlot) return;
        Q.x[w] = P.x[i], Q.p[w] = P.p[i], Q.v[w] = P.v[i], Q.mass[w] = P.mass[i];
        Q.water[w] = P.water[i], Q.vapor[w] = P.vapor[i], nid[w] = oid[i];
        if (Q.theta) Q.theta[w] = P.theta[i];
    });
    if (!grown.rec) return;
    appendMade(ops, grown, [=] CLOUD_HD(uint32_t k, const NewCloud& in) {
        const uint32_t w = grownSlot(k, removedList, r, n);
        Q.x[w] = in.p - in.v * dt, Q.p[w] = in.p, Q.v[w] = in.v;
        Q.mass[w] = in.mass, Q.water[w] = in.water, Q.vapor[w] = in.vapor;
        if (Q.theta) Q.theta[w] = in.theta;
        nid[w] = id0 + k;
    });
}

/// Step 4, the air: the parcels kept (stable, at keepAt), then the evaporated ones in cell
/// order from aKept, their ids from id0.
template <class Ops>
void writeAir(Ops& ops, const PhaseState& st, const uint8_t* airUsed, const uint32_t* keepAt, uint32_t aKept,
              const Made<NewAir>& freed, Vec3f* qax, float* qam, float* qav, uint32_t* qaid, uint32_t id0) {
    const auto& ex = ops.ex;
    const Vec3f* ax = st.airX;
    const float *am = st.airMass, *aq = st.airVapor;
    const uint32_t* aid = st.airId;
    ex.parallelFor("phase-compact", st.airCount, [=] CLOUD_HD(std::size_t a) {
        if (airUsed[a]) return;
        const uint32_t w = keepAt[a];
        qax[w] = ax[a], qam[w] = am[a], qav[w] = aq[a], qaid[w] = aid[a];
    });
    if (!freed.rec) return;
    appendMade(ops, freed, [=] CLOUD_HD(uint32_t k, const NewAir& in) {
        const uint32_t w = aKept + k;
        qax[w] = in.x, qam[w] = in.mass, qav[w] = in.vapor;
        qaid[w] = id0 + k;
    });
}

/// Step 4: the next cloud (see the header), the air compacted (stable), and their ids from
/// nextId, the condensed ones first. Scratch::NewOf keeps each old particle's slot.
template <class Ops>
void compact(Ops& ops, const PhaseState& st, const uint8_t* removed, const uint8_t* airUsed,
             const Made<NewCloud>& grown, const Made<NewAir>& freed, float dt, uint32_t& nextId) {
    const auto& ex = ops.ex;
    const std::size_t n = st.P.n, A = st.airCount;
    uint32_t* removedList = ops.template scratch<uint32_t>(Scratch::RemovedList, n);
    const uint32_t r = uint32_t(ops.select(removed, n, removedList));
    const uint32_t g = grown.total;
    const std::size_t nNext = n - r + g;
    uint32_t* newOf = ops.template scratch<uint32_t>(Scratch::NewOf, n);
    ex.parallelFor("phase-slots", n, [=] CLOUD_HD(std::size_t i) { newOf[i] = removed[i] ? kNoSlot : uint32_t(i); });
    if (nNext < n) {
        // The kept particles from nNext on move to the removed slots after the condensed ones'.
        uint8_t* beyond = ops.template scratch<uint8_t>(Scratch::TailFlags, n - nNext);
        uint32_t* tail = ops.template scratch<uint32_t>(Scratch::TailList, n - nNext);
        ex.parallelFor("phase-tail", n - nNext,
                       [=] CLOUD_HD(std::size_t k) { beyond[k] = removed[nNext + k] ? 0 : 1; });
        const std::size_t moved = ops.select(beyond, n - nNext, tail);
        ex.parallelFor("phase-tail", moved,
                       [=] CLOUD_HD(std::size_t t) { newOf[nNext + tail[t]] = removedList[g + t]; });
    }
    uint32_t* airKeep = ops.template scratch<uint32_t>(Scratch::AirKeep, A > 0 ? A : 1);
    uint32_t* airKeepAt = ops.template scratch<uint32_t>(Scratch::AirKeepAt, A + 1);
    ex.parallelFor("phase-keep", A, [=] CLOUD_HD(std::size_t a) { airKeep[a] = airUsed[a] ? 0u : 1u; });
    ops.scan(airKeep, airKeepAt, A);
    uint32_t airKept = 0;
    ops.read(&airKept, airKeepAt + A, 1);
    const std::size_t aNext = airKept + freed.total;
    uint32_t* nid = nullptr;
    const ParticlesView Q = ops.cloudOut(nNext, nid);
    Vec3f* qax = nullptr;
    float *qam = nullptr, *qav = nullptr;
    uint32_t* qaid = nullptr;
    ops.airOut(aNext, qax, qam, qav, qaid);
    writeCloud(ops, st, newOf, removedList, r, grown, Q, nid, nextId, dt);
    writeAir(ops, st, airUsed, airKeepAt, airKept, freed, qax, qam, qav, qaid, nextId + grown.total);
    nextId += grown.total + freed.total;
    ops.commit(nNext, aNext);
}

}  // namespace phase_detail

/// One round (see the header comment). `rho`: densities at P.p; `nb`: exact lists at P.p.
/// Ops provides (see HostPhaseOps in phase.cpp for the reference):
///   ex                                  the executor (parallelFor)
///   T* scratch<T>(slot, count)          scratch memory, contents not kept between calls
///   size_t select(flags, n, out)        out = indices with flags[i] != 0, in order; count
///   void sortPairs(keys, keysAlt, vals, valsAlt, n, swapped)  stable by key; `swapped` set
///                                       when the result is in the Alt arrays
///   void scan(in, out, n)               out[k] = sum in[0..k), out[n] = total
///   GridView grid(slot, pos, n, cell)   the hashed cell grid of NeighborGrid::build
///   void read(dst, src, count)          copy counters to the host (waits)
///   ParticlesView cloudOut(m, uint32_t*& id)  storage for the next cloud (m particles)
///   void airOut(m, Vec3f*&, float*&, float*&, uint32_t*&)  storage for the next air
///   void commit(cloudCount, airCount)   the out storage becomes the state
///   bool eagerAirMemo                   condense computes every air spot's density first
template <class Ops>
PhaseStats phaseRound(Ops& ops, const PhaseSettings& s, const PhaseState& st, const float* rho, NeighborView nb,
                      const SdfFieldView& target, float dt, long frame, uint32_t& nextId) {
    using namespace phase_detail;
    PhaseStats stats;
    const auto& ex = ops.ex;
    const std::size_t n = st.P.n, A = st.airCount;
    const RestRule rule{s.filledProfile && target.valid(), s.h, s.restDensity, s.surplusOffset};
    const bool doCondense = s.condense && A > 0 && target.valid();
    const bool doEvaporate = s.evaporate;
    if (n == 0 || !(doCondense || doEvaporate)) return stats;

    const Sites sites = findSites(ops, s, st.P, rho, target, rule, doCondense, doEvaporate);
    stats.condensationSites = sites.nC;
    stats.evaporationSites = sites.nE;

    // The budget: condense at most what the target lacks plus the exchange allowance (the
    // smaller site count), then evaporate what the count then exceeds.
    const std::size_t nC = sites.nC, nE = sites.nE;
    const bool capped = s.budget && s.fillCount > 0;
    const long long exchange = capped && doCondense && doEvaporate ? (long long)(nC < nE ? nC : nE) : 0;
    const long long fill = (long long)s.fillCount;
    long long* budget = ops.template scratch<long long>(Scratch::Budget, 1);  // what the current kind may still do
    uint8_t* removed = ops.template scratch<uint8_t>(Scratch::Removed, n);
    uint8_t* airUsed = ops.template scratch<uint8_t>(Scratch::AirUsed, A > 0 ? A : 1);
    ex.parallelFor("phase-clear", n, [=] CLOUD_HD(std::size_t i) { removed[i] = 0; });
    ex.parallelFor("phase-clear", A, [=] CLOUD_HD(std::size_t a) { airUsed[a] = 0; });
    const long long grow = capped ? (fill - (long long)n > 0 ? fill - (long long)n : 0) + exchange : kUnbounded;

    Made<NewCloud> grown;
    if (nC > 0 && grow > 0) grown = condense(ops, s, st, rho, target, rule, sites, grow, budget, airUsed);
    Made<NewAir> freed;
    const long long shrink = capped ? (long long)n + (long long)grown.total - fill : kUnbounded;
    if (nE > 0 && shrink > 0)
        freed = evaporate(ops, s, st, rho, nb, target, rule, sites, shrink, budget, removed, dt, frame);
    stats.condensed = grown.total;
    stats.evaporated = freed.total;
    if (grown.total == 0 && freed.total == 0) return stats;
    compact(ops, st, removed, airUsed, grown, freed, dt, nextId);
    return stats;
}

}  // namespace cloud
