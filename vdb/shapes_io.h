// vdb/shapes_io.h - scene shapes to particles (sources) and to target fields.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "libcloud/sph/particles.h"
#include "libcloud/scene/scene.h"
#include "libcloud/geometry/sdf_field.h"
#include "vdb/mesh_to_sdf.h"

namespace cloud {

/// Sample the union of `shapes` on the lattice (i + 1/2) d, i integer (one global lattice,
/// so overlapping sources never stack particles), keep the points inside, and offset each by
/// a seeded uniform jitter of +-jitter*d per axis. Positions only; order is deterministic.
/// @throw ValueError/IoError naming the shape, ResourceError beyond `maxParticles`.
ParticleStore sampleSources(const std::vector<ShapeSpec>& shapes, float spacing, float jitter, uint64_t seed,
                            std::size_t maxParticles = 200000000);

/// Points of the source lattice (i + 1/2) d inside `field` (phi < 0), in lattice order.
std::vector<Vec3f> latticeInside(const SdfFieldView& field, float spacing);

/// The signed distance field of a shape (mesh2sdf for meshes and primitives; VDB level
/// sets read and densified).
std::shared_ptr<SdfField> buildTargetField(const ShapeSpec& shape, const SdfSettings& settings);

/// Target fields cached by shape key: a timeline that returns to a shape builds it once.
class TargetCache {
public:
    explicit TargetCache(SdfSettings s) : mSettings(s) {}
    std::shared_ptr<const SdfField> get(const ShapeSpec& shape);
    std::size_t size() const { return mCache.size(); }

private:
    SdfSettings mSettings;
    std::map<std::string, std::shared_ptr<const SdfField>> mCache;
};

}  // namespace cloud
