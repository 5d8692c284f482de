// tests/phase_util.h - what a phase round needs besides the particles: exact neighbour lists
// at the predicted positions and the densities there (as the simulation's step 3 builds them).
#pragma once

#include <vector>

#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/core/parallel.h"
#include "libcloud/sph/particles.h"
#include "libcloud/pbf/passes.h"

namespace testutil {

/// Builds in `g` the exact lists of P at P.p (radius h); returns rho at P.p (kg/m^3).
inline std::vector<float> exactDensities(cloud::NeighborGrid& g, const cloud::ParticleStore& P, float h) {
    const std::size_t n = P.p.size();
    g.build(P.p.data(), n, h);
    g.buildNeighbors(P.p.data(), n, h);
    g.filterNeighbors(P.p.data(), n, h);
    std::vector<float> rho(n);
    cloud::densityPass(cloud::TbbExec{}, n, P.p.data(), P.mass.data(), g.neighbors(), h, rho.data());
    return rho;
}

}  // namespace testutil
