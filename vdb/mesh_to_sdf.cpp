#include "vdb/mesh_to_sdf.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"
#include "libcloud/geometry/geometry.h"
#include "libcloud/geometry/mesh_query.h"
#include "libcloud/core/params.h"

namespace cloud {

SdfSettings sdfSettingsFromParams(const ParamSet& p) {
    SdfSettings s;
    s.voxelSize = p.getFloat("sdf.voxel_size");
    s.resolution = p.getInt("sdf.resolution");
    s.halfWidth = p.getFloat("sdf.half_width");
    s.exteriorWidth = p.getFloat("sdf.exterior_width");
    s.maxMemoryGiB = p.getFloat("sdf.max_memory");
    return s;
}

namespace {

struct Layout {
    double voxel;
    int band;                 // voxels of exact distance on each side
    openvdb::Coord lo, dims;  // dense box in index space
};

Layout layoutFor(const TriMesh& mesh, const SdfSettings& s) {
    const std::string where = mesh.source.empty() ? std::string("mesh") : qpath(mesh.source);
    Vec3f lo = mesh.boundsMin(), hi = mesh.boundsMax(), e = hi - lo;
    double longest = std::max({e.x, e.y, e.z});
    if (!(longest > 0)) CLOUD_THROW(ValueError, where << ": the mesh has zero extent");
    Layout L;
    if (s.voxelSize < 0 || !std::isfinite(s.voxelSize))
        CLOUD_THROW(ValueError, "voxel size " << s.voxelSize << " must be a finite number > 0 (metres)");
    if (s.voxelSize == 0 && s.resolution < 1) CLOUD_THROW(ValueError, "resolution " << s.resolution << " must be >= 1");
    L.voxel = s.voxelSize > 0 ? s.voxelSize : longest / s.resolution;
    if (!(s.halfWidth >= 1)) CLOUD_THROW(ValueError, "half width " << s.halfWidth << " must be >= 1 voxel");
    if (!(s.exteriorWidth >= 0)) CLOUD_THROW(ValueError, "exterior width " << s.exteriorWidth << " must be >= 0 m");
    // One voxel beyond the requested band: the gradient's central differences read it.
    L.band = int(std::ceil(std::max(s.halfWidth, s.exteriorWidth / L.voxel))) + 1;
    double bandVox = std::max(s.halfWidth, s.exteriorWidth / L.voxel);
    // Guard against int overflow before computing the box.
    double maxDim = longest / L.voxel + 2 * bandVox + 4;
    if (maxDim > 1e6)
        CLOUD_THROW(ResourceError, where << ": voxel size " << L.voxel << " m would need " << maxDim
                                         << " voxels along the longest side (limit 1e6)");
    for (int a = 0; a < 3; ++a) {
        L.lo[a] = int(std::floor(lo[a] / L.voxel)) - L.band - 1;
        int hiI = int(std::ceil(hi[a] / L.voxel)) + L.band + 1;
        L.dims[a] = hiI - L.lo[a] + 1;
    }
    return L;
}

}  // namespace

double estimateSdfBytes(const TriMesh& mesh, const SdfSettings& s, double* voxelSizeOut, openvdb::Coord* dimsOut) {
    Layout L = layoutFor(mesh, s);
    if (voxelSizeOut) *voxelSizeOut = L.voxel;
    if (dimsOut) *dimsOut = L.dims;
    const double voxels = double(L.dims[0]) * L.dims[1] * L.dims[2];
    // sdf 4 + gradient 12 + sign 1 + fast-sweeping scratch ~8 + tree overhead ~8.
    return voxels * 33.0;
}

openvdb::Vec3fGrid::Ptr sdfGradient(const openvdb::FloatGrid& sdf) {
    using namespace openvdb;
    Vec3fGrid::Ptr grad = Vec3fGrid::create(openvdb::Vec3f(0.f));
    grad->setTransform(sdf.transform().copy());
    grad->tree().topologyUnion(sdf.tree());
    grad->setName("sdf_gradient");
    grad->setGridClass(GRID_UNKNOWN);
    grad->setVectorType(VEC_COVARIANT_NORMALIZE);
    std::vector<Vec3fTree::LeafNodeType*> leaves;
    grad->tree().getNodes(leaves);
    const float inv2dx = float(0.5 / sdf.voxelSize()[0]);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
        FloatGrid::ConstAccessor acc = sdf.getConstAccessor();
        for (size_t n = r.begin(); n < r.end(); ++n) {
            for (auto it = leaves[n]->beginValueOn(); it; ++it) {
                const Coord c = it.getCoord();
                openvdb::Vec3f g;
                for (int a = 0; a < 3; ++a) {
                    Coord cp = c, cm = c;
                    cp[a] += 1;
                    cm[a] -= 1;
                    const bool hp = acc.isValueOn(cp), hm = acc.isValueOn(cm);
                    const float v0 = acc.getValue(c);
                    if (hp && hm)
                        g[a] = (acc.getValue(cp) - acc.getValue(cm)) * inv2dx;
                    else if (hp)
                        g[a] = (acc.getValue(cp) - v0) * 2.f * inv2dx;
                    else if (hm)
                        g[a] = (v0 - acc.getValue(cm)) * 2.f * inv2dx;
                    else
                        g[a] = 0.f;
                }
                const float len = g.length();
                it.setValue(len > 0 ? g / len : openvdb::Vec3f(0.f));
            }
        }
    });
    return grad;
}

namespace {
SdfResult meshToSdfImpl(const TriMesh& mesh, const SdfSettings& s);
}

SdfResult meshToSdf(const TriMesh& mesh, const SdfSettings& s) {
    try {
        return meshToSdfImpl(mesh, s);
    } catch (const openvdb::Exception& e) {
        CLOUD_THROW(ValueError, (mesh.source.empty() ? std::string("mesh") : qpath(mesh.source))
                                    << ": cannot build a signed distance field (" << e.what() << ")");
    }
}

namespace {

using openvdb::Coord;
using openvdb::FloatGrid;
using openvdb::FloatTree;

// f(it) on every active voxel of `grid` (a value iterator: read *it, write it.setValue),
// leaves in parallel.
template <typename F>
void forEachActiveVoxel(FloatGrid& grid, const F& f) {
    std::vector<FloatTree::LeafNodeType*> leaves;
    grid.tree().getNodes(leaves);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i)
            for (auto it = leaves[i]->beginValueOn(); it; ++it) f(it);
    });
}

void checkSdfMemory(const TriMesh& mesh, const SdfSettings& s, const std::string& where) {
    double voxel = 0;
    Coord dims;
    const double bytes = estimateSdfBytes(mesh, s, &voxel, &dims);
    if (bytes > s.maxMemoryGiB * double(1ull << 30))
        CLOUD_THROW(ResourceError, where << ": voxel size " << voxel << " m gives a " << dims[0] << "x" << dims[1]
                                         << "x" << dims[2] << " box needing about " << bytes / double(1ull << 30)
                                         << " GiB, over the limit of " << s.maxMemoryGiB
                                         << " GiB (raise sdf.max_memory / --max-memory or use a larger voxel size)");
}

// Step 1: unsigned distances in the band (the band's topology and an upper bound). OpenVDB
// builds its band by dilation, and ~0.1% of its voxels are off by up to 0.6 voxel (a
// distance to a triangle, but not the nearest): every band voxel is made exact with an
// Embree closest-point query bounded by that value.
FloatGrid::Ptr bandDistances(const TriMesh& mesh, const Layout& L, const openvdb::math::Transform& xform,
                             const MeshQuery& query) {
    using openvdb::Vec3I;
    using openvdb::Vec3s;
    std::vector<Vec3s> points(mesh.vertices.size());
    for (size_t i = 0; i < points.size(); ++i)
        points[i] = Vec3s(mesh.vertices[i].x, mesh.vertices[i].y, mesh.vertices[i].z);
    std::vector<Vec3I> tris(mesh.triangles.size());
    for (size_t t = 0; t < tris.size(); ++t)
        tris[t] = Vec3I(mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]);
    FloatGrid::Ptr grid = openvdb::tools::meshToUnsignedDistanceField<FloatGrid>(
        xform, points, tris, std::vector<openvdb::Vec4I>(), float(L.band));
    forEachActiveVoxel(*grid, [&](auto& it) {
        const openvdb::Vec3d w = grid->indexToWorld(it.getCoord());
        const float bound = std::abs(*it) * 1.0001f + 1e-7f;
        it.setValue(query.closestDistance(cloud::Vec3f{float(w[0]), float(w[1]), float(w[2])}, bound));
    });
    return grid;
}

/// The Embree vote over the dense box: which voxels are inside the mesh.
struct InsideVote {
    Coord lo;
    int n[3];
    std::vector<uint8_t> in;
    bool at(const Coord& c) const {
        Coord r = c - lo;
        if (r[0] < 0 || r[1] < 0 || r[2] < 0 || r[0] >= n[0] || r[1] >= n[1] || r[2] >= n[2]) return false;
        return in[size_t(r[0]) + size_t(n[0]) * (r[1] + size_t(n[1]) * r[2])];
    }
};

InsideVote voteInside(const MeshQuery& query, const Layout& L, const std::string& where) {
    InsideVote v{L.lo, {L.dims[0], L.dims[1], L.dims[2]}, {}};
    const Vec3f origin(float(L.lo[0] * L.voxel), float(L.lo[1] * L.voxel), float(L.lo[2] * L.voxel));
    v.in = query.classifyLattice(origin, float(L.voxel), v.n);
    if (std::find(v.in.begin(), v.in.end(), uint8_t(1)) == v.in.end())
        CLOUD_THROW(ValueError, where << ": the mesh encloses no volume at voxel size " << L.voxel
                                      << " m (an open sheet, or thinner than a voxel?)");
    return v;
}

// Step 2: the band's signs from the vote, clamped to the band, flood-filled into a level set.
void signBand(FloatGrid& grid, const InsideVote& vote, const Layout& L) {
    const float background = float(L.band * L.voxel);
    forEachActiveVoxel(grid, [&](auto& it) {
        float d = std::min(std::abs(*it), background);
        it.setValue(vote.at(it.getCoord()) ? -d : d);
    });
    grid.tree().root().setBackground(background, /*updateChildNodes=*/true);
    grid.setGridClass(openvdb::GRID_LEVEL_SET);
    openvdb::tools::signedFloodFill(grid.tree());
}

// Step 3: the band extended into the dense box by fast sweeping. Fast sweeping keeps the
// sign of each voxel's initial value, so the sign of every voxel of the box is made to agree
// with the vote (the flood fill is only topological).
FloatGrid::Ptr extendToBox(const FloatGrid& grid, const Layout& L, const openvdb::math::Transform& xform,
                           const InsideVote& vote, const std::string& where) {
    openvdb::MaskGrid mask(false);
    mask.setTransform(xform.copy());
    mask.tree().denseFill(openvdb::CoordBBox(L.lo, L.lo + L.dims - Coord(1)), true, true);
    FloatGrid::Ptr dense = openvdb::tools::maskSdf(grid, mask, /*ignoreActiveTiles=*/false, /*nIter=*/1);
    if (!dense) CLOUD_THROW(Error, where << ": fast sweeping failed to extend the distance field");
    forEachActiveVoxel(*dense, [&](auto& it) {
        const float a = std::abs(*it);
        it.setValue(vote.at(it.getCoord()) ? -a : a);
    });
    dense->setName("sdf");
    dense->setGridClass(openvdb::GRID_LEVEL_SET);
    dense->setTransform(xform.copy());
    return dense;
}

SdfResult meshToSdfImpl(const TriMesh& mesh, const SdfSettings& s) {
    using namespace openvdb;
    openvdb::initialize();
    validateMesh(mesh);
    const std::string where = mesh.source.empty() ? std::string("mesh") : qpath(mesh.source);
    checkSdfMemory(mesh, s, where);
    const Layout L = layoutFor(mesh, s);
    math::Transform::Ptr xform = math::Transform::createLinearTransform(L.voxel);
    MeshQuery query(mesh);
    FloatGrid::Ptr grid = bandDistances(mesh, L, *xform, query);
    const InsideVote vote = voteInside(query, L, where);
    signBand(*grid, vote, L);

    SdfResult res;
    res.sdf = extendToBox(*grid, L, *xform, vote, where);
    res.gradient = sdfGradient(*res.sdf);
    res.fallbackVoxels = query.lastFallbackCount();
    for (GridBase* g : {static_cast<GridBase*>(res.sdf.get()), static_cast<GridBase*>(res.gradient.get())}) {
        g->insertMeta("source_file", StringMetadata(mesh.source));
        g->insertMeta("voxel_size", DoubleMetadata(L.voxel));
        g->insertMeta("units", StringMetadata("metres"));
        g->insertMeta("tool_version", StringMetadata(std::string("cloudmorph ") + CLOUD_VERSION));
        g->insertMeta("far_field", StringMetadata("beyond the active box: phi(c)+|x-c|, c = closest point of the box"));
        g->insertMeta("sign", StringMetadata("Embree ray-parity vote (3 axes, odd lines abstain, 7-ray fallback)"));
    }
    return res;
}

}  // namespace

}  // namespace cloud
