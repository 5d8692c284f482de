// libcloud/geometry/shapes.h - generated shapes: analytic meshes for sources, targets and tests.
#pragma once

#include "libcloud/geometry/mesh.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

/// An icosphere of `radius` metres centred at `centre`: the icosahedron subdivided
/// `subdivisions` times, vertices on the sphere (faces lie inside it by at most
/// radius * (1 - cos(edge angle / 2)) or so; tests measure it).
TriMesh makeIcosphere(float radius, int subdivisions, const Vec3f& centre = {0, 0, 0});

/// An axis-aligned box [lo, hi] (metres) as 12 outward-facing triangles.
TriMesh makeBox(const Vec3f& lo, const Vec3f& hi);

/// A torus about the y axis through `centre`: tube centre line a circle of `majorRadius`, tube
/// radius `minorRadius`, `segments` rings of `sides` vertices. Closed, genus 1 (V - E + F = 0),
/// outward-facing, 2 x segments x sides triangles.
/// @throw ValueError unless 0 < minorRadius < majorRadius and segments, sides >= 3.
TriMesh makeTorus(float majorRadius, float minorRadius, int segments, int sides, const Vec3f& centre = {0, 0, 0});

/// A tube of `radius` around the trefoil knot (sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t),
/// t in [0, 2 pi): about 5.5 x 5.1 x 2 plus the tube, strands at least 1.2 apart, so any radius
/// below 0.6 gives a closed, genus-1, self-intersection-free figure that is thin everywhere (a
/// stand-in for the Stanford dragon's thin parts and handle). 2 x segments x sides triangles.
/// @throw ValueError unless 0 < radius < 0.6 and segments, sides >= 3.
TriMesh makeTrefoilTube(float radius, int segments, int sides);

/// `mesh` with holes: every triangle whose centroid lies within `holeRadius` of one of
/// `centres` is removed and unused vertices are dropped, leaving an open mesh with a boundary
/// loop per hole (like the scanned Stanford bunny's base).
/// @throw ValueError if holeRadius <= 0 or nothing (or everything) would be removed.
TriMesh cutHoles(const TriMesh& mesh, const std::vector<Vec3f>& centres, float holeRadius);

/// Largest distance from the sphere of `radius` to the faces of an icosphere mesh
/// centred at `centre`: the faceting error of makeIcosphere.
float icosphereFacetError(const TriMesh& mesh, float radius, const Vec3f& centre = {0, 0, 0});

/// The exact signed distance of a sphere (phi = |x - centre| - radius, grad = unit radial) on
/// a dense cube of `res`^3 voxels, half-width `halfWidth` metres around the centre: a target
/// for tests and benchmarks that needs no mesh and no OpenVDB.
SdfField sphereSdfField(const Vec3f& centre, float radius, float halfWidth, int res);

}  // namespace cloud
