// libcloud/geometry/geometry.h - small exact geometric queries.
#pragma once

#include "libcloud/core/platform.h"
#include "libcloud/core/vec.h"

namespace cloud {

/// Squared distance from p to the triangle (a, b, c), by the Voronoi-region walk of
/// Ericson, "Real-Time Collision Detection", 5.1.5. Exact for degenerate triangles too.
CLOUD_HD_INLINE float pointTriangleDistance2(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
    const Vec3f ab = b - a, ac = c - a, ap = p - a;
    const float d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.f && d2 <= 0.f) return length2(ap);
    const Vec3f bp = p - b;
    const float d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.f && d4 <= d3) return length2(bp);
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.f && d1 >= 0.f && d3 <= 0.f) {
        const float v = d1 / (d1 - d3);
        return length2(p - (a + ab * v));
    }
    const Vec3f cp = p - c;
    const float d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.f && d5 <= d6) return length2(cp);
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.f && d2 >= 0.f && d6 <= 0.f) {
        const float w = d2 / (d2 - d6);
        return length2(p - (a + ac * w));
    }
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0.f && (d4 - d3) >= 0.f && (d5 - d6) >= 0.f) {
        const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return length2(p - (b + (c - b) * w));
    }
    const float sum = va + vb + vc;
    if (!(sum > 0.f)) {  // degenerate (zero-area) triangle: nearest of its three edges
        auto seg = [](const Vec3f& q, const Vec3f& s0, const Vec3f& s1) {
            const Vec3f d = s1 - s0;
            const float l2 = length2(d);
            float t = l2 > 0.f ? dot(q - s0, d) / l2 : 0.f;
            t = t < 0.f ? 0.f : (t > 1.f ? 1.f : t);
            return length2(q - (s0 + d * t));
        };
        return fminf(seg(p, a, b), fminf(seg(p, b, c), seg(p, c, a)));
    }
    const float denom = 1.f / sum;
    const float v = vb * denom, w = vc * denom;
    return length2(p - (a + ab * v + ac * w));
}

}  // namespace cloud
