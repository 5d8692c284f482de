// vdb/volumes.h - volumes for external renderers: Mitsuba 3's dense .vol (with a scene XML
// that renders it as a heterogeneous medium) and NanoVDB (.nvdb: pbrt-v4, GPU renderers).
#pragma once

#include <string>
#include <vector>

#include <openvdb/openvdb.h>

namespace cloud {

/// Dense grid of a sparse float grid over its active box (plus one voxel of zeros).
struct DenseVolume {
    int n[3] = {0, 0, 0};
    openvdb::Vec3d lo, hi;    ///< world bounds of the voxel *cells* (Mitsuba's bbox)
    std::vector<float> data;  ///< x fastest
};
DenseVolume denseVolume(const openvdb::FloatGrid& grid);

/// Write Mitsuba 3's .vol: 'V','O','L',3, int32 encoding 1 (float32), int32 x/y/z
/// resolution, int32 channels (1), 6 float32 bounds (min xyz, max xyz), then the data with
/// x fastest (index ((z * yres + y) * xres + x) * channels + c).
void writeMitsubaVol(const openvdb::FloatGrid& grid, const std::string& path);

/// Write a Mitsuba 3 scene that renders `volFile` (relative to the XML) as a heterogeneous
/// medium inside a cube fitted to its bounds, with a camera and a sun framing it.
void writeMitsubaScene(const DenseVolume& v, const std::string& volFile, const std::string& xmlPath, int width = 512,
                       int height = 512, int spp = 64);

/// Write the grids as NanoVDB (.nvdb).
void writeNanoVdb(const openvdb::FloatGrid& grid, const std::string& path);

}  // namespace cloud
