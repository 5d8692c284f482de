// libcloud/core/vec.h - a minimal 3-vector usable on host and device.
#pragma once

#include <cmath>

#include "libcloud/core/platform.h"

namespace cloud {

struct Vec3f {
    float x = 0.f, y = 0.f, z = 0.f;

    CLOUD_HD_INLINE Vec3f() = default;
    CLOUD_HD_INLINE Vec3f(float a, float b, float c) : x(a), y(b), z(c) {}
    CLOUD_HD_INLINE float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    CLOUD_HD_INLINE float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    CLOUD_HD_INLINE Vec3f operator+(const Vec3f& o) const { return {x + o.x, y + o.y, z + o.z}; }
    CLOUD_HD_INLINE Vec3f operator-(const Vec3f& o) const { return {x - o.x, y - o.y, z - o.z}; }
    CLOUD_HD_INLINE Vec3f operator-() const { return {-x, -y, -z}; }
    CLOUD_HD_INLINE Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
    CLOUD_HD_INLINE Vec3f operator/(float s) const { return {x / s, y / s, z / s}; }
    CLOUD_HD_INLINE Vec3f& operator+=(const Vec3f& o) {
        x += o.x;
        y += o.y;
        z += o.z;
        return *this;
    }
    CLOUD_HD_INLINE Vec3f& operator-=(const Vec3f& o) {
        x -= o.x;
        y -= o.y;
        z -= o.z;
        return *this;
    }
    CLOUD_HD_INLINE Vec3f& operator*=(float s) {
        x *= s;
        y *= s;
        z *= s;
        return *this;
    }
};

CLOUD_HD_INLINE Vec3f operator*(float s, const Vec3f& v) { return v * s; }
CLOUD_HD_INLINE float dot(const Vec3f& a, const Vec3f& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
CLOUD_HD_INLINE Vec3f cross(const Vec3f& a, const Vec3f& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
CLOUD_HD_INLINE float length2(const Vec3f& a) { return dot(a, a); }
CLOUD_HD_INLINE float length(const Vec3f& a) { return sqrtf(dot(a, a)); }
CLOUD_HD_INLINE Vec3f vmin(const Vec3f& a, const Vec3f& b) {
    return {fminf(a.x, b.x), fminf(a.y, b.y), fminf(a.z, b.z)};
}
CLOUD_HD_INLINE Vec3f vmax(const Vec3f& a, const Vec3f& b) {
    return {fmaxf(a.x, b.x), fmaxf(a.y, b.y), fmaxf(a.z, b.z)};
}
CLOUD_HD_INLINE bool isFinite(float a) {
#if defined(__CUDA_ARCH__)
    return isfinite(a);
#else
    return std::isfinite(a);
#endif
}
CLOUD_HD_INLINE bool isFinite(const Vec3f& a) { return isFinite(a.x) && isFinite(a.y) && isFinite(a.z); }

/// A point in double precision (host code: scene origins and world positions far from 0, m).
struct DVec3 {
    double x = 0, y = 0, z = 0;
    DVec3() = default;
    DVec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    explicit DVec3(const Vec3f& v) : x(v.x), y(v.y), z(v.z) {}
    DVec3 operator+(const DVec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    DVec3 operator-(const DVec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    DVec3 operator*(double s) const { return {x * s, y * s, z * s}; }
    DVec3 operator/(double s) const { return {x / s, y / s, z / s}; }
};

}  // namespace cloud
