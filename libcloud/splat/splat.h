// libcloud/splat/splat.h - particles -> density on a sparse voxel lattice with the Poly6 kernel.
//
// Each voxel sums the particles within h in one fixed order (libcloud/splat/splat_step.h), so
// every voxel value is identical run after run, whatever the thread count and on either
// backend (no float atomics). Voxel (i, j, k) has its centre at world (i, j, k) * voxelSize
// (OpenVDB's convention). Only voxels within h of a particle are visited: the cells of
// size h that hold particles, dilated by one cell.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "libcloud/sph/particles.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

/// Which per-particle field a splat sums.
enum class SplatField { Density, Liquid, Vapor };

struct SparseVoxels {
    float voxelSize = 0.f;                    ///< m
    std::vector<std::array<int32_t, 3>> ijk;  ///< voxel coordinates, sorted by cell
    std::vector<float> value;                 ///< density / rho0 (dimensionless)
};

/// Splat `n` particles at `x` with masses `mass` (kg), kernel radius h (m), onto voxels of
/// `voxelSize` (m). Values are SPH densities divided by `restDensity`; only values > 0 kept.
SparseVoxels splatDensity(const Vec3f* x, const float* mass, std::size_t n, float h, float voxelSize,
                          float restDensity);

/// Same, for a per-particle quantity q (kg/m^3, e.g. w or v): sum_j m_j/rho0 q_j W.
SparseVoxels splatQuantity(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float voxelSize,
                           float restDensity);

/// Fields one splat pass sums at most (the density, the liquid and the vapour).
constexpr int kMaxSplatFields = 3;

/// Several splats in one pass over the bricks and their candidates: out[f] for q[f]
/// (nullptr: splatDensity, else splatQuantity of q[f]), f < `fields` (1 .. kMaxSplatFields),
/// each the voxels and value bits of that splat alone. Throws ValueError for another
/// field count.
std::vector<SparseVoxels> splatFields(const Vec3f* x, const float* mass, const float* const* q, int fields,
                                      std::size_t n, float h, float voxelSize, float restDensity);

/// The per-particle arrays that `fields` splat, for splatFields or the device's splatRound:
/// nullptr for the density, `water` for the liquid, `vapor` for the vapour. Throws ValueError
/// unless there are 1 .. kMaxSplatFields fields.
std::vector<const float*> splatFieldArrays(const std::vector<SplatField>& fields, const float* water,
                                           const float* vapor);

struct OverlapStats {
    double iou = 0;       ///< |A and B| / |A or B|
    double coverage = 0;  ///< |A and B| / |B|
    std::size_t cloudVoxels = 0, targetVoxels = 0, both = 0;
};

/// The voxels of the lattice `voxelSize` (m) whose centre is inside the target (phi < 0), as
/// one bit each over the lattice voxels within the target's box: what overlap() tests for
/// every cloud voxel, sampled once a target instead of once a frame.
struct TargetInterior {
    SdfFieldView target;  ///< the field's storage must outlive this

    float voxelSize = 0.f;  ///< m
    int lo[3] = {0, 0, 0};  ///< the box's first lattice voxel
    int dim[3] = {0, 0, 0};
    std::size_t count = 0;  ///< voxels inside, |B|
    std::size_t rowWords = 0;
    std::vector<uint64_t> bits;  ///< row (j, k) of x bits at (j + dim[1] k) rowWords

    /// Whether lattice voxel c is inside: its bit within the box; beyond it, the field sampled.
    bool inside(const std::array<int32_t, 3>& c) const;
};

/// The interior of `target` on the lattice `voxelSize` (m). An invalid target has none.
TargetInterior targetInterior(const SdfFieldView& target, float voxelSize);

/// A = voxels with value > threshold; B = lattice voxels inside the target (phi < 0), on the
/// lattice of `interior` (v.voxelSize).
OverlapStats overlap(const SparseVoxels& v, float threshold, const TargetInterior& interior);

}  // namespace cloud
