// libcloud/geometry/sdf_field.h - the target signed distance field as both backends read it.
//
// A dense box of signed distances (world metres, negative inside, OpenVDB's convention)
// and unit gradients, sampled trilinearly. Beyond the box the field continues as
// phi(x) = phi(c) + |x - c|, gradient (x - c)/|x - c|, with c the closest point of the box:
// finite everywhere and always pointing back toward the shape (mesh2sdf makes the box
// cover the shape plus its band, see vdb/mesh_to_sdf.h). Host or device memory alike.
#pragma once

#include <vector>

#include "libcloud/core/platform.h"
#include "libcloud/core/vec.h"

namespace cloud {

struct SdfSample {
    float phi;   ///< signed distance, m
    Vec3f grad;  ///< unit gradient of phi (outward normal); zero only where undefined
};

/// The box sampler both field layouts share: trilinear at the closest point c of the box
/// [origin, origin + (n - 1) voxel], continued beyond it as phi(c) + |p - c|. `fetch(i, j, k,
/// w, phi, grad)` adds w times voxel (i, j, k)'s distance and gradient; the arithmetic is the
/// same whatever the storage (dense arrays here, NanoVDB trees in libcloud/geometry/sdf_nano.h).
template <typename Fetch>
CLOUD_HD SdfSample sampleSdfBox(const Vec3f& origin, float voxel, const int n[3], const Fetch& fetch, const Vec3f& p) {
    const Vec3f lo = origin, hi = origin + Vec3f(float(n[0] - 1), float(n[1] - 1), float(n[2] - 1)) * voxel;
    const Vec3f c = vmin(vmax(p, lo), hi);
    // Trilinear weights at c.
    float u[3];
    int i0[3];
    for (int a = 0; a < 3; ++a) {
        float f = (c[a] - origin[a]) / voxel;
        int i = int(floorf(f));
        i = i < 0 ? 0 : (i > n[a] - 2 ? n[a] - 2 : i);
        i0[a] = i;
        float t = f - float(i);
        u[a] = t < 0.f ? 0.f : (t > 1.f ? 1.f : t);
    }
    float ph = 0.f;
    Vec3f g(0.f, 0.f, 0.f);
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                const float w = (dx ? u[0] : 1.f - u[0]) * (dy ? u[1] : 1.f - u[1]) * (dz ? u[2] : 1.f - u[2]);
                fetch(i0[0] + dx, i0[1] + dy, i0[2] + dz, w, ph, g);
            }
    const Vec3f d = p - c;
    const float dl = length(d);
    SdfSample s;
    if (dl > 0.f) {
        s.phi = ph + dl;
        s.grad = d / dl;
    } else {
        s.phi = ph;
        const float gl = length(g);
        s.grad = gl > 0.f ? g / gl : Vec3f(0.f, 0.f, 0.f);
    }
    return s;
}

struct SdfFieldView {
    Vec3f origin;          ///< world position of voxel (0,0,0), m
    float voxel = 1.f;     ///< voxel size, m
    int n[3] = {0, 0, 0};  ///< box dimensions in voxels
    const float* phi = nullptr;
    const Vec3f* grad = nullptr;
    float phiOffset = 0.f;  ///< m, added to every distance sampled (control.surface_offset)

    CLOUD_HD_INLINE bool valid() const { return phi != nullptr && n[0] >= 2 && n[1] >= 2 && n[2] >= 2; }
    /// The same field read with `offset` (m) added to phi (control.surface_offset).
    SdfFieldView offsetBy(float offset) const {
        SdfFieldView v = *this;
        v.phiOffset = offset;
        return v;
    }
    CLOUD_HD_INLINE Vec3f boxMin() const { return origin; }
    CLOUD_HD_INLINE Vec3f boxMax() const {
        return origin + Vec3f(float(n[0] - 1), float(n[1] - 1), float(n[2] - 1)) * voxel;
    }
    /// Whether p (m) lies within the box of voxels.
    CLOUD_HD_INLINE bool contains(const Vec3f& p) const {
        const Vec3f lo = boxMin(), hi = boxMax();
        return p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y && p.z <= hi.z;
    }
    CLOUD_HD_INLINE std::size_t index(int i, int j, int k) const {
        return std::size_t(i) + std::size_t(n[0]) * (std::size_t(j) + std::size_t(n[1]) * std::size_t(k));
    }

    struct Fetch {
        const SdfFieldView* f;
        CLOUD_HD_INLINE void operator()(int i, int j, int k, float w, float& ph, Vec3f& g) const {
            const std::size_t id = f->index(i, j, k);
            ph += w * f->phi[id];
            if (f->grad) g += f->grad[id] * w;
        }
    };
    /// Fetch's distance alone (no gradient read).
    struct PhiFetch {
        const SdfFieldView* f;
        CLOUD_HD_INLINE void operator()(int i, int j, int k, float w, float& ph, Vec3f&) const {
            ph += w * f->phi[f->index(i, j, k)];
        }
    };
    /// Signed distance and unit gradient at world point p (m).
    CLOUD_HD SdfSample sample(const Vec3f& p) const {
        SdfSample s = sampleSdfBox(origin, voxel, n, Fetch{this}, p);
        s.phi += phiOffset;
        return s;
    }
    /// sample(p).phi, the same bits, without reading the gradients (m).
    CLOUD_HD float phiAt(const Vec3f& p) const {
        return sampleSdfBox(origin, voxel, n, PhiFetch{this}, p).phi + phiOffset;
    }
};

/// Host-owned storage behind an SdfFieldView.
struct SdfField {
    Vec3f origin;
    float voxel = 1.f;
    int n[3] = {0, 0, 0};
    std::vector<float> phi;
    std::vector<Vec3f> grad;

    SdfFieldView view() const {
        SdfFieldView v;
        v.origin = origin;
        v.voxel = voxel;
        for (int a = 0; a < 3; ++a) v.n[a] = n[a];
        v.phi = phi.data();
        v.grad = grad.empty() ? nullptr : grad.data();
        return v;
    }
};

}  // namespace cloud
