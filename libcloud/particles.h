// libcloud/particles.h - particle state as structure-of-arrays, handed to kernels as spans.
#pragma once

#include <vector>

#include "libcloud/platform.h"
#include "libcloud/vec.h"

namespace cloud {

/// Device-safe views of the per-particle arrays (host or device memory alike).
struct ParticlesView {
    std::size_t n = 0;
    Vec3f* x = nullptr;      ///< position at the start of the step, m
    Vec3f* v = nullptr;      ///< velocity, m/s
    Vec3f* p = nullptr;      ///< predicted position, m
    float* mass = nullptr;   ///< kg
    float* water = nullptr;  ///< liquid water density w, kg/m^3 (travels with the particle)
    float* vapor = nullptr;  ///< vapor density v, kg/m^3
    float* theta = nullptr;  ///< potential temperature, K (null unless microphysics.kessler)
};

/// Host-owned particle arrays. `id` is a stable identity (the solver sorts particles by
/// cell every step, so an index is not one).
struct ParticleStore {
    std::vector<Vec3f> x, v, p;
    std::vector<float> mass, water, vapor;
    /// Potential temperature, K: allocated only with microphysics.kessler (empty otherwise).
    std::vector<float> theta;
    std::vector<uint32_t> id;

    std::size_t size() const { return x.size(); }
    bool hasTheta() const { return !theta.empty(); }
    void resize(std::size_t n) {
        x.resize(n), v.resize(n), p.resize(n), mass.resize(n), water.resize(n), vapor.resize(n), id.resize(n);
        if (hasTheta()) theta.resize(n);
    }
    ParticlesView view() {
        return {size(),      x.data(),     v.data(),     p.data(),
                mass.data(), water.data(), vapor.data(), hasTheta() ? theta.data() : nullptr};
    }
};

}  // namespace cloud
