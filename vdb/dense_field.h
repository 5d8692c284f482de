// vdb/dense_field.h - OpenVDB level sets <-> the dense SdfField both backends sample.
#pragma once

#include <string>

#include <openvdb/openvdb.h>

#include "libcloud/geometry/sdf_field.h"

namespace cloud {

/// Copy the active bounding box of `sdf` (and `gradient`, computed when null) into a dense
/// field. A narrow-band level set (from Houdini, say) is first extended over its box by
/// fast sweeping, so that the interior has real distances.
/// @throw ResourceError if the box exceeds `maxBytes`.
SdfField toDenseField(const openvdb::FloatGrid& sdf, const openvdb::Vec3fGrid* gradient = nullptr,
                      double maxBytes = 8.0 * (1ull << 30));

/// Load a target SDF from a VDB file (grid "sdf", gradient "sdf_gradient" if present).
SdfField loadSdfField(const std::string& path, double maxBytes = 8.0 * (1ull << 30));

/// The inverse of toDenseField: grid "sdf" (level set, every box voxel active, metres) and
/// "sdf_gradient", voxel (0,0,0) at the field's origin, as mesh2sdf writes them (what
/// `render --target` and `coverage --target` read).
/// `offset` (m) is added to the field's position (the scene's origin, vdb/run_scene.h).
openvdb::GridPtrVec toLevelSetGrids(const SdfField& field, const DVec3& offset = DVec3(0, 0, 0));

}  // namespace cloud
