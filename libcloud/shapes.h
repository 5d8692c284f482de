// libcloud/shapes.h - generated shapes: analytic meshes for sources, targets and tests.
#pragma once

#include "libcloud/mesh.h"
#include "libcloud/sdf_field.h"

namespace cloud {

/// An icosphere of `radius` metres centred at `centre`: the icosahedron subdivided
/// `subdivisions` times, vertices on the sphere (faces lie inside it by at most
/// radius * (1 - cos(edge angle / 2)) or so; tests measure it).
TriMesh makeIcosphere(float radius, int subdivisions, const Vec3f& centre = {0, 0, 0});

/// An axis-aligned box [lo, hi] (metres) as 12 outward-facing triangles.
TriMesh makeBox(const Vec3f& lo, const Vec3f& hi);

/// Largest distance from the sphere of `radius` to the faces of an icosphere mesh
/// centred at `centre`: the faceting error of makeIcosphere.
float icosphereFacetError(const TriMesh& mesh, float radius, const Vec3f& centre = {0, 0, 0});

/// The exact signed distance of a sphere (phi = |x - centre| - radius, grad = unit radial) on
/// a dense cube of `res`^3 voxels, half-width `halfWidth` metres around the centre: a target
/// for tests and benchmarks that needs no mesh and no OpenVDB.
SdfField sphereSdfField(const Vec3f& centre, float radius, float halfWidth, int res);

}  // namespace cloud
