// SPH kernels: normalisation and zero-sum gradients on a fine lattice.
#include <catch2/catch.hpp>

#include "libcloud/sph/kernels.h"

using namespace cloud;

TEST_CASE("Poly6 integrates to one: Spiky's gradient sums to zero and matches the value's slope", "[kernels]") {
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

TEST_CASE("Poly6's half-space fraction matches the kernel integrated over a half-space", "[kernels]") {
    const float h = 0.08f;
    CHECK(poly6HalfSpaceFraction(0.f, h) == Approx(0.5f).margin(1e-6));
    CHECK(poly6HalfSpaceFraction(h, h) == Approx(1.f).margin(1e-6));
    CHECK(poly6HalfSpaceFraction(-h, h) == Approx(0.f).margin(1e-6));
    CHECK(poly6HalfSpaceFraction(2 * h, h) == 1.f);
    CHECK(poly6HalfSpaceFraction(-3 * h, h) == 0.f);
    // Midpoint-rule integral of Poly6 over the points less than `depth` above the centre.
    const int m = 60;
    const float dx = h / m;
    for (float depth : {-0.7f * h, -0.25f * h, 0.1f * h, 0.5f * h, 0.9f * h}) {
        double s = 0;
        for (int k = -m; k < m; ++k) {
            const float z = (float(k) + 0.5f) * dx;
            if (z >= depth) continue;
            for (int j = -m; j < m; ++j)
                for (int i = -m; i < m; ++i) {
                    const Vec3f r((float(i) + 0.5f) * dx, (float(j) + 0.5f) * dx, z);
                    s += poly6(length2(r), h);
                }
        }
        INFO("depth " << depth / h << " h");
        // The plane falls between lattice layers: half a layer of error at most.
        CHECK(std::abs(s * dx * dx * dx - poly6HalfSpaceFraction(depth, h)) < 2e-3);
    }
    float prev = -1.f;
    for (int k = -20; k <= 20; ++k) {  // monotone
        const float f = poly6HalfSpaceFraction(float(k) / 20.f * h, h);
        CHECK(f >= prev);
        prev = f;
    }
}
