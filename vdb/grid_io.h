// vdb/grid_io.h - reading, writing (atomically) and describing VDB files.
#pragma once

#include <string>

#include <openvdb/openvdb.h>

namespace cloud {

/// Write `grids` to `path` through a temporary file and a rename.
/// @throw IoError naming the path.
void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids);

/// Read every grid of a VDB file. @throw IoError naming the path and the problem.
openvdb::GridPtrVec readGrids(const std::string& path);

/// The same, among grids already read from `path`.
openvdb::FloatGrid::Ptr findLevelSet(const openvdb::GridPtrVec& grids, const std::string& path);

/// Human-readable description: every grid's name, type, class, voxel size, active bounding
/// box (index and world), active voxel count, value range and metadata.
std::string describeVdb(const std::string& path);

}  // namespace cloud
