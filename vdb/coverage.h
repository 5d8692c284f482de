// vdb/coverage.h - how much of chosen parts of a target a density frame fills: the paper's
// thin-feature claim (Fig 14: the bunny's ears and legs) as a number.
#pragma once

#include <string>
#include <vector>

#include <openvdb/openvdb.h>

#include "libcloud/geometry/sdf_field.h"

namespace cloud {

/// A box given in fractions of the target's interior bounding box (0..1 per axis).
struct CoverageRegion {
    std::string name;
    Vec3f lo{0, 0, 0}, hi{1, 1, 1};
};

struct RegionCoverage {
    std::string name;
    Vec3f lo, hi;                  ///< the region in world metres
    std::size_t targetVoxels = 0;  ///< density-lattice voxels in the box inside the target (phi < 0)
    std::size_t filled = 0;        ///< of those, voxels with density > threshold
    double fraction() const { return targetVoxels ? double(filled) / double(targetVoxels) : 0.0; }
};

/// World bounding box of the voxel centres of `target` with phi < 0.
/// @throw ValueError when there is none.
void interiorBounds(const SdfFieldView& target, Vec3f& lo, Vec3f& hi);

/// For each region: the target-interior voxels of the density grid's lattice (centres at
/// ijk * voxel size) in the box, and how many of them hold density > `threshold`.
std::vector<RegionCoverage> regionCoverage(const openvdb::FloatGrid& density, const SdfFieldView& target,
                                           const std::vector<CoverageRegion>& regions, float threshold);

/// Parse "NAME=x0,y0,z0,x1,y1,z1" (fractions of the target's interior box).
/// @throw ValueError naming the text and what was expected.
CoverageRegion parseCoverageRegion(const std::string& text);

}  // namespace cloud
