// libcloud/sph/particles.h - particle state as structure-of-arrays, handed to kernels as spans.
//
// The arrays are declared once, in ParticleArrays (the cloud) and AirArrays (the parcels
// condensation draws on), over an array template: std::vector on the host, DeviceBuffer on
// the device (cuda/device_ops.cuh). `forEach` visits them in one order; storage, growth,
// upload and download, the re-sort by cell, checkpoints and the byte counts all iterate it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "libcloud/core/platform.h"
#include "libcloud/core/vec.h"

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

/// Which arrays a visit covers: theta exists only with microphysics.kessler.
enum class WithTheta : bool { No = false, Yes = true };

/// The cloud's per-particle arrays. `id` is a stable identity (the solver sorts particles by
/// cell every step, so an index is not one). The order is the checkpoint's.
template <template <typename> class Array>
struct ParticleArrays {
    Array<Vec3f> x, v, p;
    Array<float> mass, water, vapor;
    Array<uint32_t> id;
    /// Potential temperature, K: allocated only with microphysics.kessler (empty otherwise).
    Array<float> theta;

    /// f(name, array) for each array (theta only with `theta`).
    template <typename F>
    void forEach(WithTheta theta, F&& f) {
        visit(*this, *this, theta, [&](const char* name, auto& a, auto&) { f(name, a); });
    }
    template <typename F>
    void forEach(WithTheta theta, F&& f) const {
        visit(*this, *this, theta, [&](const char* name, const auto& a, const auto&) { f(name, a); });
    }
    /// f(name, this's array, o's array) pairwise (upload, download, swap with a spare set).
    template <typename O, typename F>
    void zip(O& o, WithTheta theta, F&& f) {
        visit(*this, o, theta, f);
    }

private:
    template <typename A, typename B, typename F>
    static void visit(A& a, B& b, WithTheta theta, F&& f) {
        f("x", a.x, b.x), f("v", a.v, b.v), f("p", a.p, b.p);
        f("mass", a.mass, b.mass), f("water", a.water, b.water), f("vapor", a.vapor, b.vapor);
        f("id", a.id, b.id);
        if (theta == WithTheta::Yes) f("theta", a.theta, b.theta);
    }
};

/// The air parcels' arrays (phase transitions: condensation draws on them).
template <template <typename> class Array>
struct AirArrays {
    Array<Vec3f> x;      ///< fixed positions, m
    Array<float> mass;   ///< kg
    Array<float> vapor;  ///< q_v, kg/m^3
    Array<uint32_t> id;

    template <typename F>
    void forEach(F&& f) {
        visit(*this, *this, [&](const char* name, auto& a, auto&) { f(name, a); });
    }
    template <typename F>
    void forEach(F&& f) const {
        visit(*this, *this, [&](const char* name, const auto& a, const auto&) { f(name, a); });
    }
    template <typename O, typename F>
    void zip(O& o, F&& f) {
        visit(*this, o, f);
    }

private:
    template <typename A, typename B, typename F>
    static void visit(A& a, B& b, F&& f) {
        f("x", a.x, b.x), f("mass", a.mass, b.mass), f("vapor", a.vapor, b.vapor), f("id", a.id, b.id);
    }
};

template <typename T>
using HostArray = std::vector<T>;
template <typename T>
T* dataOf(std::vector<T>& a) {
    return a.data();
}

/// The kernels' view of n particles of a table (dataOf: the host's vectors, the device's buffers).
template <template <typename> class Array>
ParticlesView viewOf(ParticleArrays<Array>& a, std::size_t n, WithTheta theta) {
    return {n,
            dataOf(a.x),
            dataOf(a.v),
            dataOf(a.p),
            dataOf(a.mass),
            dataOf(a.water),
            dataOf(a.vapor),
            theta == WithTheta::Yes ? dataOf(a.theta) : nullptr};
}

/// An array's element type, for tables probed only for their sizes (ElementOf<T>).
template <typename T>
struct ElementOf {
    using value_type = T;
};

/// Bytes per entry summed over a table's arrays (the fit estimates read this).
template <typename Table, typename... Args>
std::size_t bytesPerEntry(Args... args) {
    std::size_t b = 0;
    Table().forEach(args...,
                    [&](const char*, const auto& a) { b += sizeof(typename std::decay_t<decltype(a)>::value_type); });
    return b;
}

/// Host-owned particle arrays.
struct ParticleStore : ParticleArrays<HostArray> {
    std::size_t size() const { return x.size(); }
    bool hasTheta() const { return !theta.empty(); }
    WithTheta withTheta() const { return WithTheta(hasTheta()); }
    void resize(std::size_t n) {
        forEach(withTheta(), [&](const char*, auto& a) { a.resize(n); });
    }
    ParticlesView view() { return viewOf(*this, size(), withTheta()); }
    /// Bytes held (capacity) by the arrays.
    std::size_t bytes() const {
        std::size_t b = 0;
        forEach(WithTheta::Yes, [&](const char*, const auto& a) { b += a.capacity() * sizeof(a[0]); });
        return b;
    }
};

}  // namespace cloud
