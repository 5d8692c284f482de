// libcloud/core/defaults.h - what the parameter table's defaults (core/params.cpp) give for the
// quantities SimSettings::fromParams derives from several rows, so that a settings struct
// built without a ParamSet (SimSettings, FluidParams, ControlParams, PhaseSettings) holds the
// default scene's values. tests/test_params.cpp checks every struct's initialisers against
// the table, these included: a change of a default there shows here.
#pragma once

namespace cloud::defaults {

/// Lattice spacing d = (particles.mass / fluid.rest_density)^(1/3), m.
constexpr float kSpacing = 0.0371327102f;
/// Kernel radius h = fluid.h_factor d, m.
constexpr float kH = 0.0742654204f;
/// Particle mass after fluid.calibrate = mass: rho0 over the Poly6 sum of a full lattice, kg.
constexpr float kMass = 5.07043587e-5f;
/// That Poly6 sum with the nominal mass (particles.mass), kg/m^3.
constexpr float kLatticeRho = 1.00977516f;
/// PBF relaxation epsilon: fluid.relaxation times the lambda denominator at rest, 1/m^2.
constexpr float kRelaxation = 2.65585995f;
/// s_corr's 1/W(dq) at dq = fluid.scorr_dq h, m^3.
constexpr float kScorrW = 2.95505481e-4f;

}  // namespace cloud::defaults
