// libcloud/control/control.h - the paper's control force (Section 4, Eqs 12-17) as host/device
// functions, with the readings of METHOD.md as options.
#pragma once

#include <cmath>

#include "libcloud/core/defaults.h"
#include "libcloud/sph/kernels.h"
#include "libcloud/core/platform.h"
#include "libcloud/geometry/sdf_field.h"
#include "libcloud/core/vec.h"

namespace cloud {

enum class Sigmoid : int { Tanh = 0, Logistic = 1 };
enum class FlipRule : int { Inside = 0, Printed = 1, None = 2 };
/// paper (Eqs 12-17), potential (Fig 16), and the two published controls of Figs 13-14
/// (libcloud/control/controllers.h): control-particles (Madill & Mould), sdf-medial (Yang et al.).
enum class Controller : int { Paper = 0, Potential = 1, ControlParticles = 2, SdfMedial = 3 };
/// How the paper's controller travels and comes to rest (control.approach): Arrive = a
/// desired velocity u* (toward the target outside it, toward its unfilled parts inside) that
/// the particle follows at `responseRate`, with Eq 16's drive inside the target; Printed =
/// Eqs 15-17 alone.
enum class Approach : int { Arrive = 0, Printed = 1 };

/// What the frame loop sets for control.approach = arrive (vdb/run_scene.cpp): the travel
/// and fill speeds when a target starts, and the fill speed's share with each fill guide
/// (falling from 1 as the target's last unfilled parts fill, so that the cloud slows before
/// it is formed instead of stopping all at once).
struct ArrivalSteer {
    float approachSpeed = 1.f;  ///< m/s
    float fillSpeed = 0.5f;     ///< m/s (libcloud/control/arrival.h fillSpeedFor)
    float fillScale = 1.f;      ///< [0, 1]
    /// control.fill_patience: the lowest unfilled share of the current target's cells seen
    /// (-1: none yet) and the frame it last fell by kFillProgress (libcloud/control/arrival.h).
    float bestUnfilled = -1.f;
    int improvedFrame = 0;
    /// control.settle_time: the frames at the end of the target's that the cloud rests in
    /// (libcloud/control/arrival.h settleSecondsFor), and the frame they end at (the next
    /// target's, or the shot's last, as planned when the target started).
    float settleFrames = 0.f;
    int endFrame = 0;
    /// The cloud's count when the guide was last built: a clump (FillGuideSettings::clumpVolume)
    /// is looked for only while the count holds between two guides; while the phase
    /// transitions still change it they are still filling (thinning) the target.
    uint64_t guideCount = 0;
};

/// Default-constructed: the parameter table's defaults (SimSettings::fromParams fills it).
struct ControlParams {
    Controller controller = Controller::Paper;
    float alpha = 0.16f;  ///< drive scale, m/s^2 (Eq 15)
    float beta = 0.76f;   ///< damping scale, m/s^2 (Eq 17)
    Sigmoid sigmoid = Sigmoid::Tanh;
    FlipRule flip = FlipRule::Inside;
    float lengthScale = 1.f;    ///< phi is divided by this in Eq 15, m
    float restDensity = 1.f;    ///< rho0, kg/m^3
    float velocityUnit = 0.1f;  ///< u is expressed in this unit in Eq 17's S(|u|^2), m/s
    float densityUnit = 1e-3f;  ///< rho - rho0 is expressed in this unit in Eq 15, kg/m^3 (1e-3: g/m^3)
    float distanceRamp = 0.f;   ///< optional extra pull beyond `rampStart` outside, m/s^2 (0 = off)
    /// m (the kernel radius h)
    float rampStart = defaults::kH;
    /// Eq 15's rest density: false = rho0 everywhere (as printed); true = the density a
    /// target filled at rho0 shows at the particle's depth, rho0 F(-phi/h) (F: the Poly6
    /// half-space fraction), so that the drive vanishes on a filled target, surface included.
    bool filledProfile = true;
    float h = defaults::kH;  ///< kernel radius, m (for the filled profile)
    /// Density deviations up to this fraction of rho0 count as rest in Eq 15 (0 = as printed).
    float deadZone = 0.1f;
    /// Eq 17 reads S(|u|/unit) instead of S(|u|^2/unit^2): linear drag at low speed.
    bool linearDamping = false;
    /// control.surface_offset, m: the control force and the cohesion profile read phi +
    /// surfaceOffset (SdfFieldView::phiOffset), so the surface they drive the cloud's particle
    /// centres to lies this far inside the target's: half a spacing by default, where a
    /// lattice fill's outer layer lies (0 = as printed). The phase sites and the metrics read
    /// the target itself (sites on the shrunk target would condense ~9% too few).
    float surfaceOffset = 0.5f * defaults::kSpacing;

    // --- control.approach = arrive (libcloud/control/arrival.h builds the fill guide) -------------
    Approach approach = Approach::Arrive;
    float approachSpeed = 0.3f;  ///< m/s, the travel speed cap for the current target (ArrivalSteer)
    float fillScale = 1.f;       ///< the fill speed's share while the target fills (ArrivalSteer)
    float approachRate = 4.f;    ///< 1/s, u* = min(approachSpeed, approachRate phi) outside
    float responseRate = 16.f;   ///< 1/s, a = responseRate (u* - u): at least 4 x approachRate, no overshoot
    float restShare = 1.f;       ///< inside a target with no unfilled part (u* = 0) the rate is restShare responseRate
    float fillSpeed = 0.5f;      ///< m/s, |u*| toward the nearest unfilled part of the target (ArrivalSteer)
    /// control.surface_steer = inward: within fillLength outside the control's surface the
    /// guide's path gives way to -grad phi (arrivalVelocity); guide: the path all the way in.
    bool steerInward = false;
    /// m, u* toward a hole falls off linearly within this of it
    float fillLength = 2.f * defaults::kH;
    /// m, within this of a hole's cell centre the cloud coasts (no steering)
    float coastLength = 0.5f * defaults::kSpacing;
    /// control.inside_drive: the share of Eq 16's drive that acts inside the target (the fill
    /// guide does the filling; at 1 the drive spreads a resting cloud's surface outward and
    /// thins its interior)
    float insideDrive = 0.f;
};

/// The density a target filled at rest density shows at signed distance phi (kg/m^3).
CLOUD_HD_INLINE float filledDensity(float phi, float h, float rho0) { return rho0 * poly6HalfSpaceFraction(-phi, h); }

/// The rest density of the unilateral constraint at signed distance phi (fluid.surface_rest):
/// inside the target the density a filled target shows there, but no less than floorShare
/// rho0; outside it rising linearly to rho0 over `ramp` m. With rho0 everywhere a cloud's outer
/// layer, whose kernel support is half empty, packs until its density reaches rho0: it then
/// holds more particles than a fill puts there, and a cloud of the fill's count leaves the
/// target's far parts short (docs/READINGS.md). A travelling cloud (phi >= ramp) keeps rho0.
CLOUD_HD_INLINE float surfaceRestDensity(float phi, float h, float rho0, float floorShare, float ramp) {
    const float lowest = floorShare * rho0;
    if (phi <= 0.f) return fmaxf(lowest, filledDensity(phi, h, rho0));
    const float atSurface = fmaxf(lowest, filledDensity(0.f, h, rho0));
    return atSurface + (rho0 - atSurface) * fminf(1.f, phi / ramp);
}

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

/// The velocity a particle at signed distance `phi` (m, unit gradient `grad`) is steered to
/// under control.approach = arrive. `fill` is the fill guide there (libcloud/control/arrival.h: the
/// distance, m, to the nearest unfilled part of the target along the guide's paths, and its
/// unit gradient; fill.phi < 0: the target has no unfilled part; fill.phi = kBeyondGuide: it
/// has, but the particle is beyond the guide's box).
///  * Outside the target: along -grad phi (or the guide's path where the guide reaches) at
///    min(approachSpeed, approachRate phi), which falls to zero at the surface (no overshoot)
///    when the target is full, and to no less than fillSpeed while it lacks cloud. With
///    steerInward, within fillLength of the surface the guide's path gives way to -grad phi
///    at the settling speed plus the inside's speed toward the holes: a particle of the outer
///    layer (phi + offset > 0) is held in while the target fills, instead of streaming along
///    the surface at approachRate phi for as long as any part lacks cloud (docs/READINGS.md).
///  * Inside: toward the nearest unfilled part at fillSpeed (falling off linearly within
///    fillLength of it); zero (at rest) when the target is full.
constexpr float kBeyondGuide = 1e30f;
CLOUD_HD_INLINE Vec3f arrivalVelocity(const ControlParams& c, float phi, const Vec3f& grad, const SdfSample& fill) {
    const bool lacking = fill.phi >= 0.f, reached = lacking && fill.phi < kBeyondGuide;
    const float fillSpeed = c.fillSpeed * c.fillScale;
    const float toHoles = reached ? fillSpeed * fminf(1.f, fill.phi / c.fillLength) : 0.f;
    if (phi > 0.f) {
        const float speed = fminf(c.approachSpeed, fmaxf(lacking ? fillSpeed : 0.f, c.approachRate * phi));
        if (!reached || !c.steerInward) return (reached ? fill.grad : grad) * -speed;
        const float t = fminf(1.f, phi / c.fillLength);  // 0 at the surface, 1 from fillLength out
        const Vec3f near = grad * -fminf(c.approachSpeed, c.approachRate * phi) - fill.grad * toHoles;
        return fill.grad * (-speed * t) + near * (1.f - t);
    }
    return fill.grad * -toHoles;
}

/// Eqs 15-16: the paper's drive on a particle at signed distance `phi` with target direction
/// `gHat` (Eq 12), density `rho` and colour-field normal `n`.
CLOUD_HD_INLINE Vec3f paperDrive(const ControlParams& c, float phi, const Vec3f& gHat, float rho, const Vec3f& n) {
    const float rest = c.filledProfile ? filledDensity(phi, c.h, c.restDensity) : c.restDensity;
    const float dev = fmaxf(0.f, fabsf(rho - rest) - c.deadZone * c.restDensity);
    const float mag = c.alpha * sigmoid(fabsf(phi / c.lengthScale) * dev / c.densityUnit, c.sigmoid);
    return fixedDirection(gHat, n, phi, c.flip) * mag;  // Eq 16
}

/// Whether controlForce reads the colour-field normal (Eq 16's flip): the paper's controller
/// with a flip rule, unless the arrival steering has switched Eq 16 off.
inline bool controlReadsNormal(const ControlParams& c) {
    if (c.controller != Controller::Paper || c.flip == FlipRule::None) return false;
    return c.approach != Approach::Arrive || c.insideDrive > 0.f;
}

/// The control acceleration (m/s^2) on a particle at signed distance `phi` (m) with unit
/// gradient `grad`, density `rho`, colour-field normal `n` and velocity `u`; `fill` is the fill
/// guide sampled there (arrivalVelocity; fill.phi < 0: none).
/// control.approach = arrive (controller paper): Eq 16's drive inside the target (scaled by
/// insideDrive), and responseRate (u* - u) in place of Eq 15's travel outside and of Eq 17's
/// damping.
/// control.approach = printed: Eqs 15-17 (or the potential's drive), with the optional ramp.
CLOUD_HD_INLINE Vec3f controlForce(const ControlParams& c, float phi, const Vec3f& grad, float rho, const Vec3f& n,
                                   const Vec3f& u, const SdfSample& fill = SdfSample{-1.f, Vec3f(0.f, 0.f, 0.f)}) {
    const Vec3f gHat = targetDirection(phi, grad);
    if (c.controller == Controller::Paper && c.approach == Approach::Arrive) {
        const Vec3f drive =
            phi <= 0.f && c.insideDrive > 0.f ? paperDrive(c, phi, gHat, rho, n) * c.insideDrive : Vec3f(0.f, 0.f, 0.f);
        // In an unfilled part of the target the cloud coasts on while the fill drive runs
        // (steered to rest there, the front would stop at the hole's edge and the holes fill
        // only as fast as pressure pushes); as the drive fades (fillScale: the target formed,
        // or control.fill_patience) the damping returns, so that the cloud comes to rest.
        // Inside a target with no unfilled part the steering only brings the cloud to rest,
        // at restShare of the rate: against a strong one the packed outer layer relaxes
        // inward (pressure) only slowly.
        const float rate = phi <= 0.f && fill.phi < 0.f ? c.responseRate * c.restShare
                           : phi <= 0.f && fill.phi < c.coastLength
                               ? c.responseRate * (1.f - fminf(1.f, fmaxf(0.f, c.fillScale)))
                               : c.responseRate;
        return drive + (arrivalVelocity(c, phi, grad, fill) - u) * rate;
    }
    Vec3f f = c.controller == Controller::Paper
                  ? paperDrive(c, phi, gHat, rho, n)
                  // The geometric potential alone (the paper's Fig 16 comparison): no density term.
                  : gHat * (c.alpha * sigmoid(fabsf(phi / c.lengthScale), c.sigmoid));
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
