// libcloud/control.h - the paper's control force (Section 4, Eqs 12-17) as host/device
// functions, with the readings of METHOD.md as options.
#pragma once

#include <cmath>

#include "libcloud/kernels.h"
#include "libcloud/platform.h"
#include "libcloud/vec.h"

namespace cloud {

enum class Sigmoid : int { Tanh = 0, Logistic = 1 };
enum class FlipRule : int { Inside = 0, Printed = 1, None = 2 };
/// paper (Eqs 12-17), potential (Fig 16), and the two published controls of Figs 13-14
/// (libcloud/controllers.h): control-particles (Madill & Mould), sdf-medial (Yang et al.).
enum class Controller : int { Paper = 0, Potential = 1, ControlParticles = 2, SdfMedial = 3 };

struct ControlParams {
    Controller controller = Controller::Paper;
    float alpha = 0.16f;  ///< drive scale, m/s^2 (Eq 15)
    float beta = 0.76f;   ///< damping scale, m/s^2 (Eq 17)
    Sigmoid sigmoid = Sigmoid::Tanh;
    FlipRule flip = FlipRule::Inside;
    float lengthScale = 1.f;    ///< phi is divided by this in Eq 15, m
    float restDensity = 1.f;    ///< rho0, kg/m^3
    float velocityUnit = 1.f;   ///< u is expressed in this unit in Eq 17's S(|u|^2), m/s
    float densityUnit = 1e-3f;  ///< rho - rho0 is expressed in this unit in Eq 15, kg/m^3 (1e-3: g/m^3)
    float distanceRamp = 0.f;   ///< optional extra pull beyond `rampStart` outside, m/s^2 (0 = off)
    float rampStart = 0.f;      ///< m (the kernel radius h)
    /// Eq 15's rest density: false = rho0 everywhere (as printed); true = the density a
    /// target filled at rho0 shows at the particle's depth, rho0 F(-phi/h) (F: the Poly6
    /// half-space fraction), so that the drive vanishes on a filled target, surface included.
    bool filledProfile = false;
    float h = 0.074f;  ///< kernel radius, m (for the filled profile)
    /// Density deviations up to this fraction of rho0 count as rest in Eq 15 (0 = as printed).
    float deadZone = 0.f;
    /// Eq 17 reads S(|u|/unit) instead of S(|u|^2/unit^2): linear drag at low speed.
    bool linearDamping = false;
    /// control.surface_offset, m: the control force and the cohesion profile read phi +
    /// surfaceOffset (SdfFieldView::phiOffset), so the surface they drive the cloud's particle
    /// centres to lies this far inside the target's (0 = as printed). The phase sites and the
    /// metrics read the target itself (sites on the shrunk target condense ~9% too few).
    float surfaceOffset = 0.f;
};

/// The density a target filled at rest density shows at signed distance phi (kg/m^3).
CLOUD_HD_INLINE float filledDensity(float phi, float h, float rho0) { return rho0 * poly6HalfSpaceFraction(-phi, h); }

/// S(x): tanh reading 2/(1+e^-x) - 1 (0 at 0, saturates at 1) or the logistic 1/(1+e^-x).
CLOUD_HD_INLINE float sigmoid(float x, Sigmoid s) {
    return s == Sigmoid::Tanh ? 2.f / (1.f + expf(-x)) - 1.f : 1.f / (1.f + expf(-x));
}

/// Eq 12: G^ = +grad phi inside the target (push outward to fill), -grad phi outside (pull in).
CLOUD_HD_INLINE Vec3f targetDirection(float phi, const Vec3f& gradPhi) { return phi < 0.f ? gradPhi : -gradPhi; }

/// Eq 14: the direction after the colour-field fix. `n` is the cloud's outward normal N (Eq 13).
CLOUD_HD_INLINE Vec3f fixedDirection(const Vec3f& gHat, const Vec3f& n, float phi, FlipRule rule) {
    const bool against = dot(n, gHat) < 0.f;
    switch (rule) {
        case FlipRule::Inside:
            return (against && phi < 0.f) ? -gHat : gHat;  // METHOD.md's reading
        case FlipRule::Printed:
            return (against && phi > 0.f) ? -gHat : gHat;  // "G^ if N.G^>=0 or phi<=0"
        default:
            return gHat;
    }
}

/// Eqs 15-17: the control acceleration (m/s^2) on a particle at signed distance `phi` (m)
/// with unit gradient `grad`, density `rho`, colour-field normal `n` and velocity `u`.
CLOUD_HD_INLINE Vec3f controlForce(const ControlParams& c, float phi, const Vec3f& grad, float rho, const Vec3f& n,
                                   const Vec3f& u) {
    const Vec3f gHat = targetDirection(phi, grad);
    Vec3f f(0.f, 0.f, 0.f);
    if (c.controller == Controller::Paper) {
        const float rest = c.filledProfile ? filledDensity(phi, c.h, c.restDensity) : c.restDensity;
        const float dev = fmaxf(0.f, fabsf(rho - rest) - c.deadZone * c.restDensity);
        const float mag = c.alpha * sigmoid(fabsf(phi / c.lengthScale) * dev / c.densityUnit, c.sigmoid);
        f = fixedDirection(gHat, n, phi, c.flip) * mag;  // Eq 16
    } else {
        // The geometric potential alone (the paper's Fig 16 comparison): no density term.
        f = gHat * (c.alpha * sigmoid(fabsf(phi / c.lengthScale), c.sigmoid));
    }
    if (c.distanceRamp > 0.f && phi > c.rampStart)
        f += gHat * (c.distanceRamp * sigmoid((phi - c.rampStart) / c.lengthScale, Sigmoid::Tanh));
    // Eq 17: damping, zero at rest (never divides by zero).
    const float s2 = length2(u);
    if (s2 > 0.f) {
        const float sp = sqrtf(s2);
        const float arg = c.linearDamping ? sp / c.velocityUnit : s2 / (c.velocityUnit * c.velocityUnit);
        f -= u * (c.beta * sigmoid(arg, c.sigmoid) / sp);
    }
    return f;
}

}  // namespace cloud
