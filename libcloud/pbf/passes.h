// libcloud/pbf/passes.h - the simulation step as named passes, each one parallel-for over
// particles, written once for the TBB and the CUDA side (template over the executor).
// Equation numbers refer to the paper (METHOD.md) or to Macklin & Müller 2013 [MM13].
#pragma once

#include <type_traits>

#include "libcloud/control/control.h"
#include "libcloud/core/defaults.h"
#include "libcloud/sph/kernels.h"
#include "libcloud/phase/microphysics.h"
#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/sph/particles.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

struct FluidParams {
    float h = defaults::kH;   ///< kernel radius, m
    float restDensity = 1.f;  ///< rho0, kg/m^3
    /// epsilon of the lambda denominator, 1/m^2
    float relaxation = defaults::kRelaxation;
    bool unilateral = true;  ///< clamp C_i at 0 (only over-density is corrected)
    float cohesion = 0.f;    ///< unilateral: C_i < 0 is scaled by this (0 = clamped)
    /// Per particle, the density under-density is measured against (nullptr: rho0): the
    /// filled-target profile, so that cohesion does not pull in a surface lying on the target's.
    const float* cohesionRest = nullptr;
    /// fluid.surface_rest: the share of rho0 below which the surface profile does not fall
    /// (1: off), and per particle the density over-density is then measured against
    /// (surfaceRestDensity; nullptr: rho0).
    float surfaceFloor = 1.f;
    const float* surfaceRest = nullptr;
    float scorrK = 0.f, scorrN = 4.f, scorrW = defaults::kScorrW;  ///< s_corr: k, n, 1/W(dq)
};

/// The lanes a neighbour loop of this executor runs on (lanes.h): eight neighbours a step
/// on an AVX2 host, one on the device.
template <typename Exec>
using LanesFor = std::conditional_t<Exec::backend == Backend::Cpu, HostLanes, ScalarLanes>;

/// Eq 9: rho_i = sum_j m_j W(x_i - x_j, h), the particle itself included.
template <typename L>
CLOUD_HD_INLINE float densityAt(std::size_t i, const Vec3f* x, const float* mass, NeighborView nb,
                                const SphKernel& kn) {
    using F = typename L::F;
    const LaneVec<F> xi(x[i]);
    F r = L::first(mass[i] * poly6(0.f, kn));
    for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
        const auto b = L::block(nb.index, k, ke, i, nb.n);
        r += L::gather(mass, b) * poly6(length2(xi - L::gather(x, b)), kn);
    }
    return L::sum(r);
}

template <typename Exec>
void densityPass(const Exec& ex, std::size_t n, const Vec3f* x, const float* mass, NeighborView nb, float h,
                 float* rho) {
    const SphKernel kn(h);
    ex.parallelFor("density", n,
                   [=] CLOUD_HD(std::size_t i) { rho[i] = densityAt<LanesFor<Exec>>(i, x, mass, nb, kn); });
}

/// sum_j w_j grad W(x_i - x_j, h), with w_j = weight(block) for a lane block of neighbours.
template <typename L, typename Weight>
CLOUD_HD_INLINE Vec3f weightedGradSum(std::size_t i, const Vec3f* x, NeighborView nb, const SphKernel& kn,
                                      const Weight& weight) {
    using F = typename L::F;
    const LaneVec<F> xi(x[i]);
    LaneVec<F> s;
    for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
        const auto b = L::block(nb.index, k, ke, i, nb.n);
        const LaneVec<F> r = xi - L::gather(x, b);
        s += r * (spikyGradFactor(length2(r), kn) * weight(b));
    }
    return L::sum(s);
}

/// Eq 13: N_i = -sum_j m_j / rho_j grad W(x_i - x_j, h), the cloud's outward normal.
template <typename Exec>
void colorNormalPass(const Exec& ex, std::size_t n, const Vec3f* x, const float* mass, const float* rho,
                     NeighborView nb, float h, Vec3f* normal) {
    using L = LanesFor<Exec>;
    const SphKernel kn(h);
    ex.parallelFor("color-normal", n, [=] CLOUD_HD(std::size_t i) {
        normal[i] = -weightedGradSum<L>(
            i, x, nb, kn, [&](const typename L::Block& b) { return L::gather(mass, b) / L::gatherOwn(rho, b); });
    });
}

/// The density a filled target shows at each particle's predicted position (see control.h).
template <typename Exec>
void filledRestPass(const Exec& ex, std::size_t n, const Vec3f* p, SdfFieldView sdf, float h, float rho0, float* rest) {
    ex.parallelFor("filled-rest", n,
                   [=] CLOUD_HD(std::size_t i) { rest[i] = filledDensity(sdf.phiAt(p[i]), h, rho0); });
}

/// The density over-density is measured against near the target (fluid.surface_rest).
template <typename Exec>
void surfaceRestPass(const Exec& ex, std::size_t n, const Vec3f* p, SdfFieldView sdf, float h, float rho0,
                     float floorShare, float ramp, float* rest) {
    ex.parallelFor("surface-rest", n, [=] CLOUD_HD(std::size_t i) {
        rest[i] = surfaceRestDensity(sdf.phiAt(p[i]), h, rho0, floorShare, ramp);
    });
}

/// Algorithm 1 step 2: v += dt F_con (Eqs 15-17); predict p = x + dt v.
/// Field: SdfFieldView (what the simulation uses) or NanoSdfView (libcloud/geometry/sdf_nano.h).
/// `guide`: the fill guide of control.approach = arrive (libcloud/control/arrival.h); invalid: none.
/// `normal` may be null where controlReadsNormal(c) is false.
template <typename Exec, typename Field>
void controlPredictPass(const Exec& ex, ParticlesView P, const float* rho, const Vec3f* normal, Field sdf,
                        ControlParams c, float dt, bool haveTarget, SdfFieldView guide = SdfFieldView()) {
    const bool useGuide = guide.valid();
    ex.parallelFor("control", P.n, [=] CLOUD_HD(std::size_t i) {
        Vec3f v = P.v[i];
        if (haveTarget) {
            const SdfSample s = sdf.sample(P.x[i]);
            const SdfSample g = !useGuide                ? SdfSample{-1.f, Vec3f(0.f, 0.f, 0.f)}
                                : guide.contains(P.x[i]) ? guide.sample(P.x[i])
                                                         : SdfSample{kBeyondGuide, Vec3f(0.f, 0.f, 0.f)};
            const Vec3f n = normal ? normal[i] : Vec3f(0.f, 0.f, 0.f);
            v += controlForce(c, s.phi, s.grad, rho[i], n, v, g) * dt;
        }
        P.v[i] = v;
        P.p[i] = P.x[i] + v * dt;
    });
}

/// The Kessler scheme (Eqs 4-6, libcloud/phase/microphysics.h) at the start positions x: vapor and
/// liquid exchanged, latent heat into theta, and v_y += dt B (the buoyancy), before Algorithm 1
/// step 2 predicts. Needs P.theta; each particle reads and writes only its own values.
template <typename Exec>
void microphysicsPass(const Exec& ex, ParticlesView P, KesslerParams k, float dt) {
    const float toMix = mixingRatioPerUnit(k);
    ex.parallelFor("microphysics", P.n, [=] CLOUD_HD(std::size_t i) {
        const KesslerResult r = kesslerApply(k, toMix, P.x[i].y, P.theta[i], P.water[i], P.vapor[i], dt);
        P.theta[i] = r.theta;
        P.water[i] = r.water;
        P.vapor[i] = r.vapor;
        P.v[i].y += r.accel * dt;
    });
}

/// [MM13] Eqs 8-11: lambda_i = -C_i / (sum_k |grad_k C_i|^2 + eps), C_i = rho_i/rho0 - 1.
template <typename Exec>
void lambdaPass(const Exec& ex, std::size_t n, const Vec3f* p, const float* mass, NeighborView nb, FluidParams f,
                float* rho, float* lambda) {
    using L = LanesFor<Exec>;
    const SphKernel kn(f.h);
    ex.parallelFor("pbf-lambda", n, [=] CLOUD_HD(std::size_t i) {
        using F = typename L::F;
        const LaneVec<F> pi(p[i]);
        const float inv = 1.f / f.restDensity;
        F rl = L::first(mass[i] * poly6(0.f, kn));
        LaneVec<F> gl;
        F sl(0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
            const auto b = L::block(nb.index, k, ke, i, nb.n);
            const LaneVec<F> d = pi - L::gather(p, b);
            const F mj = L::gather(mass, b);
            const F d2 = length2(d);
            rl += mj * poly6(d2, kn);
            const LaneVec<F> gj = d * (spikyGradFactor(d2, kn) * (mj * inv));  // -grad_{p_j} C_i
            gl += gj;
            sl += length2(gj);
        }
        const Vec3f gi = L::sum(gl);
        const float sum2 = L::sum(sl) + length2(gi);
        const float r = L::sum(rl);
        rho[i] = r;
        float C = (f.surfaceRest ? r / f.surfaceRest[i] : r * inv) - 1.f;
        if (f.unilateral && C < 0.f) {
            const float rest = f.cohesionRest ? f.cohesionRest[i] : f.restDensity;
            C = r < rest ? (r / rest - 1.f) * f.cohesion : 0.f;
        }
        lambda[i] = -C / (sum2 + f.relaxation);
    });
}

/// [MM13] Eqs 12-14: dp_i = 1/rho0 sum_j m_j (lambda_i + lambda_j [+ s_corr]) grad W.
/// SCorr is a template flag so that the artificial pressure costs nothing when off; its
/// exponent n is a whole number (fluid.scorr_n), taken by repeated multiplication.
template <bool SCorr, typename Exec>
void deltaPass(const Exec& ex, std::size_t n, const Vec3f* p, const float* mass, const float* lambda, NeighborView nb,
               FluidParams f, Vec3f* dp) {
    using L = LanesFor<Exec>;
    const SphKernel kn(f.h);
    const int scorrN = int(f.scorrN);
    ex.parallelFor(SCorr ? "pbf-delta-scorr" : "pbf-delta", n, [=] CLOUD_HD(std::size_t i) {
        using F = typename L::F;
        const LaneVec<F> pi(p[i]);
        const float li = lambda[i];
        LaneVec<F> d;
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
            const auto b = L::block(nb.index, k, ke, i, nb.n);
            const LaneVec<F> r = pi - L::gather(p, b);
            const F r2 = length2(r);
            F s = li + L::gather(lambda, b);
            if (SCorr) {
                const F w = poly6(r2, kn) * f.scorrW;
                F wn = w;
                for (int e = 1; e < scorrN; ++e) wn = wn * w;
                s -= f.scorrK * wn;
            }
            d += r * (spikyGradFactor(r2, kn) * (L::gather(mass, b) * s));
        }
        dp[i] = L::sum(d) * (1.f / f.restDensity);
    });
}

template <typename Exec>
void applyDeltaPass(const Exec& ex, std::size_t n, const Vec3f* dp, Vec3f* p) {
    ex.parallelFor("pbf-apply", n, [=] CLOUD_HD(std::size_t i) { p[i] += dp[i]; });
}

/// Algorithm 1 step 5: v = (p - x) / dt, optionally clamped; then x = p.
template <typename Exec>
void velocityPass(const Exec& ex, ParticlesView P, float invDt, float maxSpeed) {
    ex.parallelFor("velocity", P.n, [=] CLOUD_HD(std::size_t i) {
        Vec3f v = (P.p[i] - P.x[i]) * invDt;
        if (maxSpeed > 0.f) {
            const float s = length(v);
            if (s > maxSpeed) v *= maxSpeed / s;
        }
        P.v[i] = v;
    });
}

template <typename Exec>
void commitPositionsPass(const Exec& ex, ParticlesView P) {
    ex.parallelFor("commit", P.n, [=] CLOUD_HD(std::size_t i) { P.x[i] = P.p[i]; });
}

/// XSPH viscosity [MM13 Eq 17]: v_i += c sum_j m_j/rho_j (v_j - v_i) W_ij. Reads v, writes vOut.
template <typename Exec>
void xsphPass(const Exec& ex, std::size_t n, const Vec3f* p, const Vec3f* v, const float* mass, const float* rho,
              NeighborView nb, float h, float c, Vec3f* vOut) {
    using L = LanesFor<Exec>;
    const SphKernel kn(h);
    ex.parallelFor("xsph", n, [=] CLOUD_HD(std::size_t i) {
        using F = typename L::F;
        const LaneVec<F> pi(p[i]), vi(v[i]);
        LaneVec<F> s;
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
            const auto b = L::block(nb.index, k, ke, i, nb.n);
            const F w = L::gather(mass, b) / L::gatherOwn(rho, b) * poly6(length2(pi - L::gather(p, b)), kn);
            s += (L::gather(v, b) - vi) * w;
        }
        vOut[i] = v[i] + L::sum(s) * c;
    });
}

/// Vorticity [MM13 Eq 15]: omega_i = sum_j m_j/rho_j (v_j - v_i) x grad_j W_ij.
template <typename Exec>
void vorticityPass(const Exec& ex, std::size_t n, const Vec3f* p, const Vec3f* v, const float* mass, const float* rho,
                   NeighborView nb, float h, Vec3f* omega) {
    using L = LanesFor<Exec>;
    const SphKernel kn(h);
    ex.parallelFor("vorticity", n, [=] CLOUD_HD(std::size_t i) {
        using F = typename L::F;
        const LaneVec<F> pi(p[i]), vi(v[i]);
        LaneVec<F> w;
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; k += L::width * nb.step()) {
            const auto b = L::block(nb.index, k, ke, i, nb.n);
            const LaneVec<F> r = pi - L::gather(p, b);
            const LaneVec<F> gradJ = r * -spikyGradFactor(length2(r), kn);  // grad_j W_ij
            w += cross(L::gather(v, b) - vi, gradJ) * (L::gather(mass, b) / L::gatherOwn(rho, b));
        }
        omega[i] = L::sum(w);
    });
}

/// Vorticity confinement [MM13 Eq 16]: f = eps (N x omega), N = eta/|eta|, eta = grad|omega|.
template <typename Exec>
void confinementPass(const Exec& ex, std::size_t n, const Vec3f* p, const Vec3f* omega, const float* mass,
                     const float* rho, NeighborView nb, float h, float eps, float dt, Vec3f* v) {
    using L = LanesFor<Exec>;
    const SphKernel kn(h);
    ex.parallelFor("vorticity-confine", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f eta = weightedGradSum<L>(i, p, nb, kn, [&](const typename L::Block& b) {
            return L::gather(mass, b) / L::gatherOwn(rho, b) * laneSqrt(length2(L::gather(omega, b)));
        });
        const float l = length(eta);
        if (l > 1e-12f) v[i] += cross(eta / l, omega[i]) * (eps * dt);
    });
}

}  // namespace cloud
