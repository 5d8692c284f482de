// libcloud/geometry/mesh_query.h - robust inside/outside classification of a triangle mesh with Embree.
//
// OpenVDB's flood fill decides the sign of a level set topologically and leaks through the
// holes of open meshes (the Stanford bunny has five in its base). Here the sign comes from
// ray parity, made robust by voting:
//  * Lattice classification casts one ray per lattice line along each of the three axes
//    and reads the parity of every lattice point on the line from the sorted crossings.
//    A line with an odd number of crossings cannot belong to a closed surface (it passed
//    through a hole or grazed an edge), so it abstains instead of voting.
//  * A point whose votes tie (or that every line abstained on) is decided by the majority
//    of seven rays in fixed, well-spread directions.
// A watertight mesh gets exactly its parity interior; an open mesh with small holes gets
// the interior of its closed twin on >99% of points (tests/test_sdf.cpp measures this
// against a generalized-winding-number reference).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "libcloud/geometry/mesh.h"

namespace cloud {

class MeshQuery {
public:
    /// Builds an Embree BVH over `mesh` (robust, watertight intersection mode). The mesh
    /// must outlive this object.
    /// @throw Error if Embree cannot be initialised.
    explicit MeshQuery(const TriMesh& mesh);
    ~MeshQuery();
    MeshQuery(const MeshQuery&) = delete;
    MeshQuery& operator=(const MeshQuery&) = delete;

    /// Classify the lattice points origin + spacing * (i, j, k), 0 <= i < n[0], ...
    /// @return one byte per point, 1 = inside, index i + n[0] * (j + n[1] * k).
    /// Thread-safe; runs in parallel over lattice lines.
    std::vector<uint8_t> classifyLattice(const Vec3f& origin, float spacing, const int n[3]) const;

    /// Classify one point by the majority of seven ray-parity tests.
    bool inside(const Vec3f& p) const;

    /// Exact distance (m) from p to the nearest triangle, if it is below maxDist; else
    /// maxDist. Embree closest-point query; thread-safe.
    float closestDistance(const Vec3f& p, float maxDist, int* triangle = nullptr) const;

    /// Number of lattice points of the last classifyLattice call decided by the fallback.
    std::size_t lastFallbackCount() const { return mLastFallback; }

private:
    int countCrossings(const Vec3f& org, const Vec3f& dir, std::vector<float>* ts) const;
    struct Impl;
    std::unique_ptr<Impl> mImpl;
    const TriMesh* mMesh;
    Vec3f mLo, mHi;
    mutable std::size_t mLastFallback = 0;
};

}  // namespace cloud
