// libcloud/geometry/mesh.h - triangle meshes: loading (every format assimp reads), placement and
// validation. World space is metres, Y up.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "libcloud/core/vec.h"

namespace cloud {

struct TriMesh {
    std::vector<Vec3f> vertices;                     ///< world space, metres
    std::vector<std::array<uint32_t, 3>> triangles;  ///< indices into vertices
    std::string source;                              ///< file it came from ("" if generated)

    Vec3f boundsMin() const;
    Vec3f boundsMax() const;
    double area() const;          ///< total surface area, m^2
    double signedVolume() const;  ///< enclosed volume, m^3 (> 0 for outward normals of a closed mesh)
    void flip();                  ///< reverse every face's winding
};

/// Where a mesh goes in the world. Applied in this order: up-axis rotation, fit (uniform
/// scale so the longest side is `fit` metres, bounding-box centre moved to the origin),
/// scale, translate.
struct MeshPlacement {
    std::string upAxis = "y";  ///< the file's up axis: "y" (as is), "z" (Z-up: Blender, 3ds Max), "x"
    double fit = 0.0;          ///< metres; 0 = keep the file's size
    double scale = 1.0;        ///< uniform factor, > 0
    Vec3f translate{0, 0, 0};  ///< metres
};

/// Load every mesh of `path` (merged, triangulated, node transforms applied) and place it.
/// @throw IoError if the file is missing or unreadable, ValueError if it holds no usable
///        triangles, non-finite coordinates, or only zero-area faces. Messages name the file.
TriMesh loadMesh(const std::string& path, const MeshPlacement& placement = {});

/// Apply `placement` to a mesh in place (used by loadMesh and by generated shapes).
/// @throw ValueError for an unknown up axis or a non-positive scale.
void placeMesh(TriMesh& mesh, const MeshPlacement& placement);

/// Check the mesh is usable for a signed distance field.
/// @throw ValueError naming `mesh.source` and the problem.
void validateMesh(const TriMesh& mesh);

/// Write a mesh as Wavefront OBJ (atomically: temporary name, then rename).
void writeObj(const TriMesh& mesh, const std::string& path);

}  // namespace cloud
