// libcloud/phase/microphysics.h - the natural warm-cloud microphysics the paper's controllers
// replace (Section 3.2, Kessler scheme, Eqs 4-6), with an ambient atmosphere, potential
// temperature, the Exner function, latent heat and buoyancy. An optional effect
// (`microphysics.kessler`, off by default): with it off nothing here is allocated or run.
//
// Per cloud particle: potential temperature theta (K, ParticleStore::theta), liquid water w
// and vapor v (ParticleStore::water, ::vapor, in units of `waterUnit` kg/m^3; they travel
// with the particle). The environment is a standard atmosphere, not simulated:
//   z      = altitude + heightScale * y               (y is the scene's up axis, m)
//   T_a(z) = T0 - Gamma z                              (K, floored at 100 K)
//   p(z)   = p0 (T_a/T0)^(g/(R_d Gamma))               (Gamma > 0; p0 exp(-g z/(R_d T0)) at Gamma = 0)
//   Pi(z)  = (p/p0)^(R_d/c_p)                          (Exner function, referenced to p0)
//   theta_a(z) = T_a / Pi                              (ambient potential temperature)
// A particle's temperature is T = Pi theta; its mixing ratios (kg/kg of dry air) are
//   q_v = v waterUnit / rho_r,  q_w = w waterUnit / rho_r,  rho_r = p(0) / (R_d T_a(0)),
// the ambient air density at the scene's y = 0: a particle's volume is fixed (PBF keeps it at
// rest density), so w and v are read as densities at that reference, and its mixing ratios
// are conserved by motion (as a rising parcel's are) and by heating.
// One application (every time step, before the prediction of Algorithm 1 step 2):
//   (5) q_s = (380.16 / p) exp(17.25 (T - 273) / (T - 36))     (p in Pa, q_s in kg/kg;
//       380.16 Pa = 0.622 x 611.2 Pa, the saturation vapour pressure at 273 K)
//   f   = (L/c_p) dq_s/dT / q_s = (L/c_p) 17.25 (273 - 36) / (T - 36)^2     (1/(kg/kg))
//   (4) q_v > q_s: C = min{q_v, (q_v - q_s) / (1 + f q_s)}   (saturation adjustment,
//       linearised: afterwards q_v = q_s(T + L C/c_p) to second order in the warming)
//   (6) q_v < q_s: E = min{q_w, (q_s - q_v) / (1 + f q_s), K_e dt q_w (q_s - q_v) / q_s}
//       (never past saturation, never more than the liquid there, at rate K_e)
//   v -= (C - E) rho_r / waterUnit,  w += the same,  theta += L (C - E) / (c_p Pi)
//   B = scale g [(theta - theta_a)/theta_a + 0.61 (q_v - q_va) - q_w]  (virtual temperature
//       with liquid loading, q_va = RH q_s(T_a, p) the environment's vapor), added to v_y.
// heightScale stretches the atmosphere only (a scene of metres can span the pressure drop
// of hundreds of metres); the buoyancy acceleration is in scene m/s^2.
#pragma once

#include <cmath>

#include "libcloud/core/platform.h"

namespace cloud {

class ParamSet;

/// Constants of dry air and water (SI).
namespace atmos {
constexpr float kGravity = 9.81f;               ///< m/s^2
constexpr float kRd = 287.05f;                  ///< gas constant of dry air, J/(kg K)
constexpr float kCp = 1004.6f;                  ///< specific heat of dry air at constant pressure, J/(kg K)
constexpr float kVirtual = 0.61f;               ///< R_v/R_d - 1 (virtual temperature)
constexpr float kEq5A = 17.25f;                 ///< Eq 5 exponent scale
constexpr float kEq5T1 = 273.f, kEq5T2 = 36.f;  ///< Eq 5 temperatures, K
constexpr float kEq5P = 380.16f;                ///< Eq 5 numerator, Pa (gives kg/kg)
constexpr float kMinT = 100.f;                  ///< floor of temperatures fed to Eq 5, K
}  // namespace atmos

/// Settings of the Kessler effect (every field from the parameter table, microphysics.*).
struct KesslerParams {
    bool on = false;
    float surfacePressure = 101325.f;    ///< p0, Pa (also the Exner reference pressure)
    float surfaceTemperature = 288.15f;  ///< T0 at z = 0, K
    float lapseRate = 0.0065f;           ///< Gamma, K/m
    float altitude = 1000.f;             ///< altitude of scene y = 0, m
    float heightScale = 1.f;             ///< atmosphere metres per scene metre (profile only)
    float latentHeat = 2.5e6f;           ///< L, J/kg
    float evaporationRate = 1.f;         ///< K_e of Eq 6, 1/s
    float waterUnit = 1e-3f;             ///< kg/m^3 per unit of w and v (1e-3: g/m^3)
    float ambientHumidity = 0.5f;        ///< relative humidity of the environment (buoyancy only), 1
    float buoyancy = 1.f;                ///< buoyancy scale, 1 = physical, 0 = off
    float thetaOffset = 0.f;             ///< initial theta - theta_a of every cloud particle, K
};

/// @throw ValueError on an unusable combination (the message names the keys).
KesslerParams kesslerFromParams(const ParamSet& p);

struct AmbientState {
    float T = 0;      ///< K
    float p = 0;      ///< Pa
    float exner = 1;  ///< Pi, 1
    float theta = 0;  ///< theta_a = T/Pi, K
};

/// The ambient atmosphere at scene height y (m).
CLOUD_HD_INLINE AmbientState ambientAt(const KesslerParams& k, float y) {
    using namespace atmos;
    const float z = k.altitude + k.heightScale * y;
    AmbientState a;
    a.T = fmaxf(k.surfaceTemperature - k.lapseRate * z, kMinT);
    a.p = k.lapseRate > 0.f ? k.surfacePressure * powf(a.T / k.surfaceTemperature, kGravity / (kRd * k.lapseRate))
                            : k.surfacePressure * expf(-kGravity * z / (kRd * k.surfaceTemperature));
    a.exner = powf(a.p / k.surfacePressure, kRd / kCp);
    a.theta = a.T / a.exner;
    return a;
}

/// rho_r: the ambient dry-air density at the scene's y = 0, kg/m^3.
CLOUD_HD_INLINE float referenceAirDensity(const KesslerParams& k) {
    const AmbientState a = ambientAt(k, 0.f);
    return a.p / (atmos::kRd * a.T);
}

/// Eq 5: the saturation mixing ratio (kg/kg) at temperature T (K) and pressure p (Pa).
CLOUD_HD_INLINE float saturationMixingRatio(float T, float p) {
    using namespace atmos;
    T = fmaxf(T, kMinT);
    return kEq5P / p * expf(kEq5A * (T - kEq5T1) / (T - kEq5T2));
}

/// f of Eq 4: (L/c_p) (dq_s/dT)/q_s, from Eq 5's derivative (1/(kg/kg)).
CLOUD_HD_INLINE float saturationFactor(float T, float latentHeat) {
    using namespace atmos;
    const float d = fmaxf(T, kMinT) - kEq5T2;
    return latentHeat / kCp * kEq5A * (kEq5T1 - kEq5T2) / (d * d);
}

/// One particle after one application (see the header comment).
struct KesslerResult {
    float theta, water, vapor;  ///< K, waterUnit, waterUnit
    float accel;                ///< buoyancy, m/s^2 along +y
};

/// Mixing ratio (kg/kg) per unit of w or v: waterUnit / rho_r.
CLOUD_HD_INLINE float mixingRatioPerUnit(const KesslerParams& k) { return k.waterUnit / referenceAirDensity(k); }

/// Eqs 4-6 and the buoyancy for a particle at height y (m) with potential temperature theta
/// (K), liquid w and vapor v (waterUnit) over a step of dt (s); `toMix` is
/// mixingRatioPerUnit(k). Water is moved, never made: w + v is conserved to rounding.
CLOUD_HD_INLINE KesslerResult kesslerApply(const KesslerParams& k, float toMix, float y, float theta, float w, float v,
                                           float dt) {
    using namespace atmos;
    const AmbientState a = ambientAt(k, y);
    const float T = fmaxf(a.exner * theta, kMinT);
    const float qv = v * toMix, qw = w * toMix;
    const float qs = saturationMixingRatio(T, a.p);
    const float f = saturationFactor(T, k.latentHeat);
    float dq = 0.f;  // condensed (> 0) or evaporated (< 0), kg/kg
    if (qv > qs) {
        dq = fminf(qv, (qv - qs) / (1.f + f * qs));  // Eq 4
    } else if (qw > 0.f && qv < qs) {
        const float toSat = (qs - qv) / (1.f + f * qs);
        dq = -fminf(fminf(qw, toSat), k.evaporationRate * dt * qw * (qs - qv) / qs);  // Eq 6
    }
    KesslerResult r;
    const float moved = dq / toMix;
    r.vapor = fmaxf(v - moved, 0.f);
    r.water = fmaxf(w + (v - r.vapor), 0.f);
    r.theta = theta + k.latentHeat / (kCp * a.exner) * dq;
    const float qvN = r.vapor * toMix, qwN = r.water * toMix;
    const float qva = k.ambientHumidity * saturationMixingRatio(a.T, a.p);
    r.accel = k.buoyancy * kGravity * ((r.theta - a.theta) / a.theta + kVirtual * (qvN - qva) - qwN);
    return r;
}

}  // namespace cloud
