// bench/bench_cube.h - the benchmarks' scene: a cube of about `count` particles on the lattice
// of the spacing (m^3 for m = round(cbrt(count))), with a target box 10% larger than the cube
// (so that the control force is active).
#pragma once

#include <cmath>
#include <memory>

#include "libcloud/geometry/shapes.h"
#include "libcloud/pbf/simulation.h"
#include "vdb/dense_field.h"
#include "vdb/mesh_to_sdf.h"

namespace cloud {

inline std::unique_ptr<Simulation> cubeSimulation(const SimSettings& s, int count) {
    const int m = int(std::round(std::cbrt(double(count))));
    ParticleStore P;
    for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
            for (int i = 0; i < m; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * s.spacing);
    const float L = m * s.spacing;
    SdfSettings ss;
    ss.resolution = 64;
    SdfResult r = meshToSdf(makeBox(Vec3f(-0.05f, -0.05f, -0.05f) * L, Vec3f(1.05f, 1.05f, 1.05f) * L), ss);
    auto sim = std::make_unique<Simulation>(s, std::move(P));
    sim->setTarget(std::make_shared<SdfField>(toDenseField(*r.sdf, r.gradient.get())));
    return sim;
}

}  // namespace cloud
