// vdb/procedural.h - procedural shapes the project makes itself (data/ holds their output).
#pragma once

#include <cstdint>

#include "libcloud/geometry/mesh.h"

namespace cloud {

struct CumulusSettings {
    float width = 2.f;    ///< extent of the base along x, m
    int blobs = 14;       ///< number of spheres in the smooth union
    uint32_t seed = 1;    ///< random layout
    float tower = 1.f;    ///< height of the heap relative to a humilis (1 = as wide as tall/2)
    int resolution = 96;  ///< voxels along the longest side for meshing
};

/// A cumulus: a smooth union of seeded spheres heaped into a dome (bigger and wider at the
/// bottom, a flat base at y = 0), meshed with openvdb::tools::volumeToMesh. Y up, metres.
TriMesh makeCumulus(const CumulusSettings& s);

}  // namespace cloud
