// vdb/mesh_to_sdf.h - triangle mesh -> signed distance field (OpenVDB level set) with a
// robust sign and a usable far field.
//
// How the field is built (and what it costs):
//  1. Exact unsigned distances in a narrow band of max(halfWidth, exteriorWidth/voxelSize)
//     voxels around the surface: openvdb::tools::meshToUnsignedDistanceField gives the
//     band's voxels and an upper bound, an Embree closest-point query makes each exact.
//  2. The sign of every voxel of the dense box [mesh bounds padded by that band] from the
//     Embree ray-parity vote of libcloud/geometry/mesh_query.h (robust to holes; 3 rays per lattice line).
//  3. The distances are extended from the band into the whole dense box by fast sweeping
//     (openvdb::tools::maskSdf, first-order Eikonal solver): every voxel in the box, inside
//     deep or outside in a corner, has a distance and a gradient.
//  4. Beyond the box the field continues analytically (see libcloud/geometry/sdf_field.h):
//     phi(x) = phi(c) + |x - c| with c the closest point of the box, gradient (x - c)/|x - c|.
//     That is finite everywhere, continuous at the box, and always points back toward the
//     shape, so a source 10 m away is still pulled in, at no storage cost.
// Cost: memory ~ 33 bytes per voxel of the dense box (estimated before allocating and
// checked against a limit); time is dominated by step 1 for fine voxels and by step 3 for
// large boxes (bench/bench_sdf measures both).
#pragma once

#include <string>

#include <openvdb/openvdb.h>

#include "libcloud/geometry/mesh.h"

namespace cloud {

struct SdfSettings {
    double voxelSize = 0.0;      ///< world metres; 0 = longest mesh side / resolution
    int resolution = 128;        ///< voxels along the longest side when voxelSize is 0
    double halfWidth = 3.0;      ///< exact band on each side of the surface, in voxel units
    double exteriorWidth = 0.0;  ///< extra exterior margin with exact distances, world metres
    double maxMemoryGiB = 8.0;   ///< refuse fields whose estimate exceeds this
};

/// Read the settings from the parameter table's "sdf.*" entries.
class ParamSet;
SdfSettings sdfSettingsFromParams(const ParamSet& params);

struct SdfResult {
    openvdb::FloatGrid::Ptr sdf;       ///< grid "sdf", class level set, world metres
    openvdb::Vec3fGrid::Ptr gradient;  ///< grid "sdf_gradient", unit vectors (outward normal)
    std::size_t fallbackVoxels = 0;    ///< voxels whose sign needed the 7-ray fallback
};

/// Estimated peak memory in bytes for the given mesh and settings (before allocating).
double estimateSdfBytes(const TriMesh& mesh, const SdfSettings& s, double* voxelSizeOut = nullptr,
                        openvdb::Coord* dimsOut = nullptr);

/// Build the signed distance field and its unit gradient.
/// @throw ValueError for bad settings or meshes, ResourceError when the estimate exceeds
///        s.maxMemoryGiB (the message gives both).
SdfResult meshToSdf(const TriMesh& mesh, const SdfSettings& s);

/// Unit gradient of `sdf` by central differences (one-sided at the edge of the active
/// region), as a grid with the same topology named "sdf_gradient".
openvdb::Vec3fGrid::Ptr sdfGradient(const openvdb::FloatGrid& sdf);

}  // namespace cloud
