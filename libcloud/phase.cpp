#include "libcloud/phase.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <tbb/parallel_for.h>

#include "libcloud/control.h"
#include "libcloud/kernels.h"

namespace cloud {

namespace {

uint64_t mix(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

struct Cell3 {
    int c[3];
    int colour() const { return (c[0] & 1) | ((c[1] & 1) << 1) | ((c[2] & 1) << 2); }
};

uint64_t packCell(const int c[3]) {
    const uint64_t off = 1u << 20;
    return (uint64_t(c[0] + off) << 42) | (uint64_t(c[1] + off) << 21) | uint64_t(c[2] + off);
}

// Group sites into cells of size `cell`, by colour; each group's sites in index order.
std::vector<std::vector<std::vector<uint32_t>>> colourSites(const std::vector<uint32_t>& sites, const Vec3f* pos,
                                                            float cell) {
    std::map<uint64_t, std::vector<uint32_t>> cells;  // ordered: deterministic
    std::map<uint64_t, int> colourOf;
    for (uint32_t i : sites) {
        Cell3 c;
        CellKey::cellOf(pos[i], 1.f / cell, c.c);
        const uint64_t k = packCell(c.c);
        cells[k].push_back(i);
        colourOf[k] = c.colour();
    }
    std::vector<std::vector<std::vector<uint32_t>>> byColour(8);
    for (auto& kv : cells) byColour[colourOf[kv.first]].push_back(std::move(kv.second));
    return byColour;
}

// Per-cell caps that share `budget` transitions among the cells of one colour in proportion
// to their sites, deterministically (largest remainders to the earliest cells).
// `later` is the number of sites in the colours still to come, which keep their share.
std::vector<long> cellQuotas(const std::vector<std::vector<uint32_t>>& cells, long budget, std::size_t later) {
    std::vector<long> q(cells.size(), 0);
    std::size_t sites = 0;
    for (const auto& c : cells) sites += c.size();
    if (sites == 0 || budget <= 0) return q;
    budget = long(double(budget) * double(sites) / double(sites + later) + 0.5);
    if (budget <= 0) budget = 1;
    long given = 0;
    for (std::size_t g = 0; g < cells.size(); ++g) {
        q[g] = long(double(budget) * double(cells[g].size()) / double(sites));
        given += q[g];
    }
    for (std::size_t g = 0; g < cells.size() && given < budget; ++g) ++q[g], ++given;
    return q;
}

}  // namespace

PhaseStats applyPhaseTransitions(const PhaseSettings& s, ParticleStore& P, AirParcels& air, const float* rho,
                                 NeighborView nb, const SdfFieldView& target, float dt, long frame, uint32_t& nextId) {
    PhaseStats st;
    const std::size_t n = P.size();
    const float rho0 = s.restDensity, h = s.h;
    // The density a site is compared with: rho0, or what a filled target shows there.
    const bool profile = s.filledProfile && target.valid();
    auto phiAt = [&](const Vec3f& p) { return target.valid() ? target.sample(p).phi : 0.f; };
    auto restFor = [&](float phi) { return profile ? filledDensity(phi, h, rho0) : rho0; };
    // Evaporation compares with the profile only outside the target (cloud there is
    // surplus); inside, only compression beyond rho0 evaporates, so that the target's own
    // surface layer, thin by nature, is never eroded.
    auto surplusRestFor = [&](float phi) { return profile && phi > 0.f ? restFor(phi) : rho0; };
    const bool doCondense = s.condense && air.size() > 0 && target.valid();
    const bool withTheta = P.hasTheta();  // microphysics on: theta travels with the particles
    // Sites of both kinds, from the densities at the predicted positions (Eqs 18, 20).
    std::vector<uint32_t> condenseSites, evaporateSites;
    for (std::size_t i = 0; i < n && (doCondense || s.evaporate); ++i) {
        const float phi = phiAt(P.p[i]);
        if (doCondense && phi < 0.f && rho[i] < (1.f - s.eta) * restFor(phi)) condenseSites.push_back(uint32_t(i));
        if (s.evaporate && rho[i] - surplusRestFor(phi) > s.eta * rho0) evaporateSites.push_back(uint32_t(i));
    }
    // The budget: a frame condenses at most what the target lacks plus an exchange allowance
    // (the smaller of the two site counts: cloud may move from where it is surplus to where
    // the target is thin), then evaporates at most what the count then exceeds the target's.
    const bool capped = s.budget && s.fillCount > 0;
    const long exchange =
        capped && doCondense && s.evaporate ? long(std::min(condenseSites.size(), evaporateSites.size())) : 0;
    long growBudget = capped ? std::max(0L, long(s.fillCount) - long(n)) + exchange : long(1) << 40;
    std::vector<uint8_t> removed(n, 0);
    std::vector<uint8_t> airUsed(air.size(), 0);
    // New cloud particles and air parcels, per site cell (merged in a fixed order after).
    struct NewCloud {
        Vec3f p, v;
        float mass, water, vapor, theta;  // theta: the site's (microphysics on), else 0
    };
    struct NewAir {
        Vec3f x;
        float mass, vapor;
    };

    // ---- condensation (Eqs 18-19) -----------------------------------------------------
    if (doCondense) {
        const std::vector<uint32_t>& sites = condenseSites;
        st.condensationSites = sites.size();
        if (!sites.empty() && growBudget > 0) {
            NeighborGrid airGrid;
            airGrid.build(air.x.data(), air.size(), h);
            NeighborGrid cloudGrid;
            cloudGrid.build(P.p.data(), n, h);
            const GridView ag = airGrid.grid(), cg = cloudGrid.grid();
            auto groups = colourSites(sites, P.p.data(), 3.f * h);
            std::vector<std::vector<NewCloud>> created;
            std::size_t later = sites.size();
            for (auto& colour : groups) {
                const std::size_t base = created.size();
                created.resize(base + colour.size());
                for (const auto& c : colour) later -= c.size();
                const std::vector<long> quota = cellQuotas(colour, growBudget, later);
                tbb::parallel_for(std::size_t(0), colour.size(), [&](std::size_t g) {
                    std::vector<NewCloud>& out = created[base + g];
                    for (uint32_t i : colour[g]) {
                        if (long(out.size()) >= quota[g]) break;
                        const Vec3f pi = P.p[i];
                        const float want = s.kc * (restFor(phiAt(pi)) - rho[i]);  // Eq 21, scaled by Kc
                        // Candidate parcels within h, nearest first (ties by index).
                        std::vector<std::pair<float, uint32_t>> cand;
                        ag.forCandidates(pi, [&](uint32_t a) {
                            const float d2 = length2(air.x[a] - pi);
                            if (!airUsed[a] && d2 < h * h) cand.emplace_back(d2, a);
                        });
                        std::sort(cand.begin(), cand.end());
                        float added = 0.f;
                        for (const auto& c : cand) {
                            if (added >= want || long(out.size()) >= quota[g]) break;
                            const uint32_t a = c.second;
                            const Vec3f q = air.x[a];
                            // No overlap (Figure 5), and only where the cloud is thin: the
                            // density the new particle would sit in is below (1 - eta) rho0.
                            const float md2 = s.minDistance * s.minDistance;
                            bool free = true;
                            float rq = air.mass[a] * poly6(0.f, h);
                            cg.forCandidates(q, [&](uint32_t j) {
                                const float d2 = length2(P.p[j] - q);
                                free = free && d2 >= md2;
                                rq += P.mass[j] * poly6(d2, h);
                            });
                            for (const auto& nc : out) {
                                const float d2 = length2(nc.p - q);
                                free = free && d2 >= md2;
                                rq += nc.mass * poly6(d2, h);
                            }
                            if (!free || rq > (1.f - s.eta) * restFor(phiAt(q))) continue;
                            airUsed[a] = 1;
                            const float wr = P.water[i] + P.vapor[i] > 0 ? P.water[i] / (P.water[i] + P.vapor[i]) : 0.f;
                            const float qv = air.vapor[a];
                            const float w = std::min(qv, s.kc * wr * qv);  // Eq 18 (M() factors hold at a site)
                            out.push_back({q, P.v[i], air.mass[a], w, qv - w, withTheta ? P.theta[i] : 0.f});
                            added += air.mass[a] * poly6(c.first, h);
                        }
                    }
                });
                for (std::size_t g = base; g < created.size(); ++g) growBudget -= long(created[g].size());
            }
            // Append in site-cell order.
            for (auto& group : created)
                for (const NewCloud& c : group) {
                    P.x.push_back(c.p - c.v * dt);
                    P.p.push_back(c.p);
                    P.v.push_back(c.v);
                    P.mass.push_back(c.mass);
                    P.water.push_back(c.water);
                    P.vapor.push_back(c.vapor);
                    if (withTheta) P.theta.push_back(c.theta);
                    P.id.push_back(nextId++);
                    ++st.condensed;
                }
        }
    }

    // ---- evaporation (Eq 20) ----------------------------------------------------------
    std::vector<NewAir> newAir;
    long shrinkBudget = capped ? long(n + st.condensed) - long(s.fillCount) : long(1) << 40;
    if (s.evaporate) {
        const std::vector<uint32_t>& sites = evaporateSites;
        st.evaporationSites = sites.size();
        if (!sites.empty() && shrinkBudget > 0) {
            auto groups = colourSites(sites, P.p.data(), 3.f * h);
            std::vector<std::vector<NewAir>> made;
            std::size_t later = sites.size();
            for (auto& colour : groups) {
                const std::size_t base = made.size();
                made.resize(base + colour.size());
                for (const auto& c : colour) later -= c.size();
                const std::vector<long> quota = cellQuotas(colour, shrinkBudget, later);
                tbb::parallel_for(std::size_t(0), colour.size(), [&](std::size_t g) {
                    std::vector<NewAir>& out = made[base + g];
                    for (uint32_t i : colour[g]) {
                        if (long(out.size()) >= quota[g]) break;
                        if (removed[i]) continue;
                        const float phiI = phiAt(P.p[i]);
                        const float excess = rho[i] - surplusRestFor(phiI);
                        const bool outsideSite = profile && phiI > 0.f;
                        const float sig = std::max(0.f, sigmoid(excess / s.densityUnit, Sigmoid::Tanh));
                        const float want = s.kv * sig * excess;  // Eq 21, scaled by Kv S()
                        float taken = 0.f;
                        for (int attempt = 0; attempt < 16 && taken < want && long(out.size()) < quota[g]; ++attempt) {
                            // Draw up to 6 random live neighbours; merge their closest pair.
                            // A site outside the target merges only surplus (outside) cloud.
                            std::vector<uint32_t> live;
                            for (std::size_t k = nb.begin(i); k < nb.end(i); ++k)
                                if (!removed[nb.index[k]] &&
                                    (!outsideSite || target.sample(P.p[nb.index[k]]).phi > 0.f))
                                    live.push_back(nb.index[k]);
                            if (live.size() < 2) break;
                            uint64_t r =
                                mix(s.seed ^ mix(uint64_t(frame) * 0x100000001b3ull ^ P.id[i]) ^ uint64_t(attempt));
                            for (std::size_t k = 0; k + 1 < live.size() && k < 6; ++k) {
                                r = mix(r);
                                std::swap(live[k], live[k + std::size_t(r % (live.size() - k))]);
                            }
                            const std::size_t m = std::min<std::size_t>(6, live.size());
                            float best = 1e30f;
                            uint32_t a = 0, b = 0;
                            for (std::size_t u = 0; u < m; ++u)
                                for (std::size_t v = u + 1; v < m; ++v) {
                                    const float d2 = length2(P.p[live[u]] - P.p[live[v]]);
                                    if (d2 < best) best = d2, a = live[u], b = live[v];
                                }
                            if (a > b) std::swap(a, b);  // keep the lower index as the merged particle
                            const float before = P.mass[a] * poly6(length2(P.p[a] - P.p[i]), h) +
                                                 P.mass[b] * poly6(length2(P.p[b] - P.p[i]), h);
                            const float Va = P.mass[a] / rho0, Vb = P.mass[b] / rho0, Vc = 0.5f * (Va + Vb);
                            const float liquid = P.water[a] * Va + P.water[b] * Vb;
                            const float vap = P.vapor[a] * Va + P.vapor[b] * Vb;
                            const float e = std::min(liquid, s.kv * sig * P.water[i] * Vc);  // Eq 20, as mass
                            const Vec3f mid = (P.p[a] + P.p[b]) * 0.5f;
                            const Vec3f vel = (P.v[a] * P.mass[a] + P.v[b] * P.mass[b]) / (P.mass[a] + P.mass[b]);
                            const float mc = 0.5f * (P.mass[a] + P.mass[b]);
                            out.push_back({P.p[b], mc, (0.5f * vap + e) / Vc});
                            P.p[a] = mid;
                            P.x[a] = mid - vel * dt;
                            P.v[a] = vel;
                            if (withTheta)
                                P.theta[a] =
                                    (P.theta[a] * P.mass[a] + P.theta[b] * P.mass[b]) / (P.mass[a] + P.mass[b]);
                            P.mass[a] = mc;
                            P.water[a] = (liquid - e) / Vc;
                            P.vapor[a] = 0.5f * vap / Vc;
                            removed[b] = 1;
                            taken += before - mc * poly6(length2(mid - P.p[i]), h);
                            if (b == i) break;  // the site itself was merged away
                        }
                    }
                });
                for (std::size_t g = base; g < made.size(); ++g) shrinkBudget -= long(made[g].size());
            }
            for (auto& g : made)
                for (auto& a : g) newAir.push_back(a);
        }
    }

    // ---- compaction (stable) and air bookkeeping --------------------------------------
    std::size_t w = 0;
    const std::size_t total = P.size();
    for (std::size_t r = 0; r < total; ++r) {
        if (r < n && removed[r]) {
            ++st.evaporated;
            continue;
        }
        if (w != r) {
            P.x[w] = P.x[r], P.p[w] = P.p[r], P.v[w] = P.v[r], P.mass[w] = P.mass[r];
            P.water[w] = P.water[r], P.vapor[w] = P.vapor[r], P.id[w] = P.id[r];
            if (withTheta) P.theta[w] = P.theta[r];
        }
        ++w;
    }
    P.x.resize(w), P.p.resize(w), P.v.resize(w), P.mass.resize(w), P.water.resize(w), P.vapor.resize(w), P.id.resize(w);
    if (withTheta) P.theta.resize(w);
    if (st.condensed > 0 || !newAir.empty()) {
        AirParcels next;
        for (std::size_t a = 0; a < air.size(); ++a)
            if (!airUsed[a]) {
                next.x.push_back(air.x[a]), next.mass.push_back(air.mass[a]);
                next.vapor.push_back(air.vapor[a]), next.id.push_back(air.id[a]);
            }
        for (const NewAir& a : newAir)
            next.x.push_back(a.x), next.mass.push_back(a.mass), next.vapor.push_back(a.vapor),
                next.id.push_back(nextId++);
        air = std::move(next);
    }
    return st;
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
