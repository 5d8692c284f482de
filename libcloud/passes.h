// libcloud/passes.h - the simulation step as named passes, each one parallel-for over
// particles, written once for the TBB and the CUDA side (template over the executor).
// Equation numbers refer to the paper (METHOD.md) or to Macklin & Müller 2013 [MM13].
#pragma once

#include "libcloud/control.h"
#include "libcloud/kernels.h"
#include "libcloud/microphysics.h"
#include "libcloud/neighbor_grid.h"
#include "libcloud/particles.h"
#include "libcloud/sdf_field.h"

namespace cloud {

struct FluidParams {
    float h = 0.074f;         ///< kernel radius, m
    float restDensity = 1.f;  ///< rho0, kg/m^3
    float relaxation = 1.f;   ///< epsilon of the lambda denominator, 1/m^2
    bool unilateral = true;   ///< clamp C_i at 0 (only over-density is corrected)
    float cohesion = 0.f;     ///< unilateral: C_i < 0 is scaled by this (0 = clamped)
    /// Per particle, the density under-density is measured against (nullptr: rho0): the
    /// filled-target profile, so that cohesion does not pull in a surface lying on the target's.
    const float* cohesionRest = nullptr;
    float scorrK = 0.f, scorrN = 4.f, scorrW = 1.f;  ///< s_corr: k, n, 1/W(dq)
};

/// Eq 9: rho_i = sum_j m_j W(x_i - x_j, h), the particle itself included.
template <typename Exec>
void densityPass(const Exec& ex, std::size_t n, const Vec3f* x, const float* mass, NeighborView nb, float h,
                 float* rho) {
    ex.parallelFor("density", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f xi = x[i];
        float r = mass[i] * poly6(0.f, h);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            r += mass[j] * poly6(length2(xi - x[j]), h);
        }
        rho[i] = r;
    });
}

/// Eq 13: N_i = -sum_j m_j / rho_j grad W(x_i - x_j, h), the cloud's outward normal.
template <typename Exec>
void colorNormalPass(const Exec& ex, std::size_t n, const Vec3f* x, const float* mass, const float* rho,
                     NeighborView nb, float h, Vec3f* normal) {
    ex.parallelFor("color-normal", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f xi = x[i];
        Vec3f s(0.f, 0.f, 0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            s += spikyGrad(xi - x[j], h) * (mass[j] / rho[j]);
        }
        normal[i] = -s;
    });
}

/// The density a filled target shows at each particle's predicted position (see control.h).
template <typename Exec>
void filledRestPass(const Exec& ex, std::size_t n, const Vec3f* p, SdfFieldView sdf, float h, float rho0, float* rest) {
    ex.parallelFor("filled-rest", n,
                   [=] CLOUD_HD(std::size_t i) { rest[i] = filledDensity(sdf.sample(p[i]).phi, h, rho0); });
}

/// Algorithm 1 step 2: v += dt F_con (Eqs 15-17); predict p = x + dt v.
template <typename Exec>
void controlPredictPass(const Exec& ex, ParticlesView P, const float* rho, const Vec3f* normal, SdfFieldView sdf,
                        ControlParams c, float dt, bool haveTarget) {
    ex.parallelFor("control", P.n, [=] CLOUD_HD(std::size_t i) {
        Vec3f v = P.v[i];
        if (haveTarget) {
            const SdfSample s = sdf.sample(P.x[i]);
            v += controlForce(c, s.phi, s.grad, rho[i], normal[i], v) * dt;
        }
        P.v[i] = v;
        P.p[i] = P.x[i] + v * dt;
    });
}

/// The Kessler scheme (Eqs 4-6, libcloud/microphysics.h) at the start positions x: vapor and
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
    ex.parallelFor("pbf-lambda", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f pi = p[i];
        float r = mass[i] * poly6(0.f, f.h);
        Vec3f gi(0.f, 0.f, 0.f);
        float sum2 = 0.f;
        const float inv = 1.f / f.restDensity;
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            const Vec3f d = pi - p[j];
            r += mass[j] * poly6(length2(d), f.h);
            const Vec3f gj = spikyGrad(d, f.h) * (mass[j] * inv);  // -grad_{p_j} C_i
            gi += gj;
            sum2 += length2(gj);
        }
        sum2 += length2(gi);
        rho[i] = r;
        float C = r * inv - 1.f;
        if (f.unilateral && C < 0.f) {
            const float rest = f.cohesionRest ? f.cohesionRest[i] : f.restDensity;
            C = r < rest ? (r / rest - 1.f) * f.cohesion : 0.f;
        }
        lambda[i] = -C / (sum2 + f.relaxation);
    });
}

/// [MM13] Eqs 12-14: dp_i = 1/rho0 sum_j m_j (lambda_i + lambda_j [+ s_corr]) grad W.
/// SCorr is a template flag so that the artificial pressure costs nothing when off.
template <bool SCorr, typename Exec>
void deltaPass(const Exec& ex, std::size_t n, const Vec3f* p, const float* mass, const float* lambda, NeighborView nb,
               FluidParams f, Vec3f* dp) {
    ex.parallelFor(SCorr ? "pbf-delta-scorr" : "pbf-delta", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f pi = p[i];
        const float li = lambda[i];
        Vec3f d(0.f, 0.f, 0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            const Vec3f r = pi - p[j];
            float s = li + lambda[j];
            if (SCorr) {
                const float w = poly6(length2(r), f.h) * f.scorrW;
                s -= f.scorrK * powf(w, f.scorrN);
            }
            d += spikyGrad(r, f.h) * (mass[j] * s);
        }
        dp[i] = d * (1.f / f.restDensity);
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
    ex.parallelFor("xsph", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f pi = p[i], vi = v[i];
        Vec3f s(0.f, 0.f, 0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            s += (v[j] - vi) * (mass[j] / rho[j] * poly6(length2(pi - p[j]), h));
        }
        vOut[i] = vi + s * c;
    });
}

/// Vorticity [MM13 Eq 15]: omega_i = sum_j m_j/rho_j (v_j - v_i) x grad_j W_ij.
template <typename Exec>
void vorticityPass(const Exec& ex, std::size_t n, const Vec3f* p, const Vec3f* v, const float* mass, const float* rho,
                   NeighborView nb, float h, Vec3f* omega) {
    ex.parallelFor("vorticity", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f pi = p[i], vi = v[i];
        Vec3f w(0.f, 0.f, 0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            w += cross(v[j] - vi, -spikyGrad(pi - p[j], h)) * (mass[j] / rho[j]);
        }
        omega[i] = w;
    });
}

/// Vorticity confinement [MM13 Eq 16]: f = eps (N x omega), N = eta/|eta|, eta = grad|omega|.
template <typename Exec>
void confinementPass(const Exec& ex, std::size_t n, const Vec3f* p, const Vec3f* omega, const float* mass,
                     const float* rho, NeighborView nb, float h, float eps, float dt, Vec3f* v) {
    ex.parallelFor("vorticity-confine", n, [=] CLOUD_HD(std::size_t i) {
        const Vec3f pi = p[i];
        Vec3f eta(0.f, 0.f, 0.f);
        for (std::size_t k = nb.begin(i), ke = nb.end(i); k < ke; ++k) {
            const uint32_t j = nb.index[k];
            eta += spikyGrad(pi - p[j], h) * (mass[j] / rho[j] * length(omega[j]));
        }
        const float l = length(eta);
        if (l > 1e-12f) v[i] += cross(eta / l, omega[i]) * (eps * dt);
    });
}

}  // namespace cloud
