// libcloud/geometry/sdf_nano.h - the target SDF read through NanoVDB trees instead of dense arrays.
//
// The item 3 asks for the target on the device as NanoVDB or as a dense array,
// whichever measures faster. Both layouts hold the same voxels (the field's whole box,
// every voxel active, as mesh2sdf and toLevelSetGrids write it) and go through the same
// sampler (sampleSdfBox in libcloud/geometry/sdf_field.h), so they give the same bits; what differs is
// how a voxel is found: an index into an array, or a NanoVDB ReadAccessor walking root ->
// upper -> lower -> leaf (cached between the 8 corners of a sample). bench_gpu --sdf times
// both inside the control pass on the device (bench/RESULTS.md says which won); the
// simulation uses the dense layout.
//
// Host and device alike: the grids are the bytes of a NanoVDB GridHandle (vdb/nano_field.h
// builds them from the dense field through OpenVDB), in host or device memory.
#pragma once

#include <cstdint>
#include <vector>

#include <nanovdb/NanoVDB.h>

#include "libcloud/geometry/sdf_field.h"

namespace cloud {

/// The two NanoVDB grids of a target: "sdf" (float) and "sdf_gradient" (Vec3f), as bytes.
struct NanoSdfBytes {
    std::vector<uint8_t> phi;
    std::vector<uint8_t> grad;  ///< empty when the field has no gradient
};

struct NanoSdfView {
    Vec3f origin;          ///< world position of voxel (0,0,0), m (the dense field's)
    float voxel = 1.f;     ///< m
    int n[3] = {0, 0, 0};  ///< the box, voxels
    const nanovdb::FloatGrid* phi = nullptr;
    const nanovdb::Vec3fGrid* grad = nullptr;

    CLOUD_HD_INLINE bool valid() const { return phi != nullptr && n[0] >= 2 && n[1] >= 2 && n[2] >= 2; }

    /// Both grids through their ReadAccessors (cached between a sample's 8 corners).
    struct Fetch {
        nanovdb::DefaultReadAccessor<float> a;
        nanovdb::DefaultReadAccessor<nanovdb::Vec3f> ga;
        CLOUD_HD_INLINE void operator()(int i, int j, int k, float w, float& ph, Vec3f& g) const {
            const nanovdb::Coord ijk(i, j, k);
            ph += w * a.getValue(ijk);
            const nanovdb::Vec3f v = ga.getValue(ijk);
            g += Vec3f(v[0], v[1], v[2]) * w;
        }
    };
    struct FetchPhi {
        nanovdb::DefaultReadAccessor<float> a;
        CLOUD_HD_INLINE void operator()(int i, int j, int k, float w, float& ph, Vec3f&) const {
            ph += w * a.getValue(nanovdb::Coord(i, j, k));
        }
    };
    /// Signed distance and unit gradient at world point p (m): SdfFieldView::sample's bits.
    CLOUD_HD SdfSample sample(const Vec3f& p) const {
        if (grad) return sampleSdfBox(origin, voxel, n, Fetch{phi->getAccessor(), grad->getAccessor()}, p);
        return sampleSdfBox(origin, voxel, n, FetchPhi{phi->getAccessor()}, p);
    }
};

/// A view of `bytes` (host or device memory holding NanoSdfBytes' contents) for the field
/// whose box is `f`'s.
inline NanoSdfView nanoSdfView(const SdfField& f, const void* phiBytes, const void* gradBytes) {
    NanoSdfView v;
    v.origin = f.origin;
    v.voxel = f.voxel;
    for (int a = 0; a < 3; ++a) v.n[a] = f.n[a];
    v.phi = reinterpret_cast<const nanovdb::FloatGrid*>(phiBytes);
    v.grad = reinterpret_cast<const nanovdb::Vec3fGrid*>(gradBytes);
    return v;
}

}  // namespace cloud
