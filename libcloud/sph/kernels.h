// libcloud/sph/kernels.h - SPH smoothing kernels as stateless host/device functions.
// Each takes the support radius h (metres) as an argument: nothing static, so the same
// functions run on the device. Poly6 for densities and splatting, Spiky's gradient for
// gradients, as in Position Based Fluids (Macklin & Müller 2013).
#pragma once

#include "libcloud/sph/lanes.h"
#include "libcloud/core/platform.h"
#include "libcloud/core/vec.h"

namespace cloud {

constexpr float kPi = 3.14159265358979323846f;

/// Poly6 and Spiky-gradient constants for one support radius h (m), computed once per pass
/// rather than once per pair.
struct SphKernel {
    float h, h2;
    float poly6;      ///< 315 / (64 pi h^9), 1/m^9
    float spikyGrad;  ///< -45 / (pi h^6), 1/m^6
    CLOUD_HD_INLINE explicit SphKernel(float radius) : h(radius), h2(radius * radius) {
        const float h3 = h2 * h;
        poly6 = 315.f / (64.f * kPi * h3 * h3 * h3);
        spikyGrad = -45.f / (kPi * h3 * h3);
    }
};

/// Poly6: W(r, h) = 315 / (64 pi h^9) (h^2 - r^2)^3 for r < h; units 1/m^3. Takes r^2.
/// Branch-free over any lane type (float or a SIMD block, see lanes.h).
template <typename F>
CLOUD_HD_INLINE F poly6(F r2, const SphKernel& k) {
    const F d = laneMax(k.h2 - r2, F(0.f));
    return k.poly6 * d * d * d;
}
CLOUD_HD_INLINE float poly6(float r2, float h) { return poly6(r2, SphKernel(h)); }

/// Gradient of Spiky, W = 15 / (pi h^6) (h - r)^3: grad W = -45 / (pi h^6) (h - r)^2 r/|r|.
/// This is the factor s of grad W = s r (r = x_i - x_j), from r^2; 0 at r = 0 and beyond h.
template <typename F>
CLOUD_HD_INLINE F spikyGradFactor(F r2, const SphKernel& k) {
    const F rl = laneSqrt(r2);
    const F d = laneMax(k.h - rl, F(0.f));
    return lanePositiveOr0(r2, k.spikyGrad * d * d / rl);
}
/// `r` is x_i - x_j; units 1/m^4. Zero at r = 0 and beyond h.
CLOUD_HD_INLINE Vec3f spikyGrad(const Vec3f& r, float h) { return r * spikyGradFactor(length2(r), SphKernel(h)); }

/// Spiky value (for tests of the gradient): 15 / (pi h^6) (h - r)^3.
CLOUD_HD_INLINE float spiky(float r, float h) {
    if (r >= h) return 0.f;
    const float d = h - r;
    const float h3 = h * h * h;
    return 15.f / (kPi * h3 * h3) * d * d * d;
}

/// The fraction of Poly6's weight on the inner side of a plane at signed depth `depth` from
/// the kernel centre (depth > 0: the centre lies inside, the plane `depth` away): 1 for
/// depth >= h, 1/2 at 0, 0 for depth <= -h. It is the density (over rho0) that a particle at
/// that depth below the surface of a filled half-space sees, in the continuum limit:
/// integral of (1 - t^2)^4 from -depth/h to 1, over 256/315.
CLOUD_HD_INLINE float poly6HalfSpaceFraction(float depth, float h) {
    const float u = depth / h;
    if (u <= -1.f) return 0.f;
    if (u >= 1.f) return 1.f;
    const float u2 = u * u;
    // G(u) = u - 4u^3/3 + 6u^5/5 - 4u^7/7 + u^9/9 (odd), G(1) = 128/315.
    const float g = u * (1.f + u2 * (-4.f / 3.f + u2 * (6.f / 5.f + u2 * (-4.f / 7.f + u2 * (1.f / 9.f)))));
    return 0.5f + g * (315.f / 256.f);
}

}  // namespace cloud
