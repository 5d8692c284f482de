// SPH kernels: normalisation and zero-sum gradients on a fine lattice.
#include <catch2/catch.hpp>

#include "libcloud/kernels.h"

using namespace cloud;

TEST_CASE("Poly6 integrates to one; Spiky's gradient sums to zero and matches the value's slope", "[kernels]") {
    for (float h : {0.05f, 0.074f, 1.f}) {
        const int m = 80;  // lattice points per h
        const float dx = h / m;
        double sumW = 0, sumS = 0, sumAbsG = 0;
        Vec3f sumG(0, 0, 0);
        // Offset the lattice so the centre is not a lattice point (exercise asymmetry).
        const Vec3f off(0.31f * dx, 0.17f * dx, 0.43f * dx);
        for (int k = -m - 1; k <= m + 1; ++k)
            for (int j = -m - 1; j <= m + 1; ++j)
                for (int i = -m - 1; i <= m + 1; ++i) {
                    Vec3f r = Vec3f(float(i), float(j), float(k)) * dx + off;
                    sumW += poly6(length2(r), h);
                    sumS += spiky(length(r), h);
                    sumG += spikyGrad(r, h);
                    sumAbsG += length(spikyGrad(r, h));
                }
        const double dv = double(dx) * dx * dx;
        INFO("h = " << h);
        CHECK(std::abs(sumW * dv - 1.0) < 1e-4);
        CHECK(std::abs(sumS * dv - 1.0) < 1e-3);  // Spiky's cusp converges more slowly
        // Relative to the integral of |grad W| (~ 1/h), the sum of gradients vanishes.
        CHECK(length(sumG) / sumAbsG < 1e-4);
    }
    // The gradient is the derivative of the value.
    const float h = 0.1f, r = 0.037f, e = 1e-4f;
    const float slope = (spiky(r + e, h) - spiky(r - e, h)) / (2 * e);
    CHECK(spikyGrad(Vec3f(r, 0, 0), h).x == Approx(slope).epsilon(1e-3));
    CHECK(spikyGrad(Vec3f(0, 0, 0), h).x == 0.f);
    CHECK(poly6(h * h, h) == 0.f);
}
