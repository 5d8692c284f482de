#include "vdb/mesh_to_sdf.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <tbb/parallel_for.h>

#include "libcloud/error.h"
#include "libcloud/fileutil.h"
#include "libcloud/geometry.h"
#include "libcloud/mesh_query.h"
#include "libcloud/params.h"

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
SdfResult meshToSdfImpl(const TriMesh& mesh, const SdfSettings& s) {
    using namespace openvdb;
    openvdb::initialize();
    validateMesh(mesh);
    const std::string where = mesh.source.empty() ? std::string("mesh") : qpath(mesh.source);
    double voxel = 0;
    Coord dims;
    const double bytes = estimateSdfBytes(mesh, s, &voxel, &dims);
    if (bytes > s.maxMemoryGiB * double(1ull << 30))
        CLOUD_THROW(ResourceError, where << ": voxel size " << voxel << " m gives a " << dims[0] << "x" << dims[1]
                                         << "x" << dims[2] << " box needing about " << bytes / double(1ull << 30)
                                         << " GiB, over the limit of " << s.maxMemoryGiB
                                         << " GiB (raise sdf.max_memory / --max-memory or use a larger voxel size)");
    const Layout L = layoutFor(mesh, s);

    math::Transform::Ptr xform = math::Transform::createLinearTransform(L.voxel);
    std::vector<Vec3s> points(mesh.vertices.size());
    for (size_t i = 0; i < points.size(); ++i)
        points[i] = Vec3s(mesh.vertices[i].x, mesh.vertices[i].y, mesh.vertices[i].z);
    std::vector<Vec3I> tris(mesh.triangles.size());
    for (size_t t = 0; t < tris.size(); ++t)
        tris[t] = Vec3I(mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]);

    // 1. unsigned distances in the band (the band's topology and an upper bound)
    FloatGrid::Ptr grid =
        tools::meshToUnsignedDistanceField<FloatGrid>(*xform, points, tris, std::vector<Vec4I>(), float(L.band));
    // OpenVDB builds its band by dilation, and ~0.1% of its voxels are off by up to 0.6
    // voxel (a distance to a triangle, but not the nearest). Make every band voxel exact
    // with an Embree closest-point query bounded by that value.
    MeshQuery query(mesh);
    {
        std::vector<FloatTree::LeafNodeType*> leaves;
        grid->tree().getNodes(leaves);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i < r.end(); ++i)
                for (auto it = leaves[i]->beginValueOn(); it; ++it) {
                    const Vec3d w = grid->indexToWorld(it.getCoord());
                    const float bound = std::abs(*it) * 1.0001f + 1e-7f;
                    it.setValue(query.closestDistance(cloud::Vec3f{float(w[0]), float(w[1]), float(w[2])}, bound));
                }
        });
    }

    // 2. signs from the Embree vote over the dense box
    const int n[3] = {L.dims[0], L.dims[1], L.dims[2]};
    const Vec3f origin(float(L.lo[0] * L.voxel), float(L.lo[1] * L.voxel), float(L.lo[2] * L.voxel));
    std::vector<uint8_t> in = query.classifyLattice(origin, float(L.voxel), n);
    if (std::find(in.begin(), in.end(), uint8_t(1)) == in.end())
        CLOUD_THROW(ValueError, where << ": the mesh encloses no volume at voxel size " << L.voxel
                                      << " m (an open sheet, or thinner than a voxel?)");
    auto insideAt = [&](const Coord& c) -> bool {
        Coord r = c - L.lo;
        if (r[0] < 0 || r[1] < 0 || r[2] < 0 || r[0] >= n[0] || r[1] >= n[1] || r[2] >= n[2]) return false;
        return in[size_t(r[0]) + size_t(n[0]) * (r[1] + size_t(n[1]) * r[2])];
    };
    const float background = float(L.band * L.voxel);
    {
        std::vector<FloatTree::LeafNodeType*> leaves;
        grid->tree().getNodes(leaves);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i < r.end(); ++i)
                for (auto it = leaves[i]->beginValueOn(); it; ++it) {
                    float d = std::min(std::abs(*it), background);
                    it.setValue(insideAt(it.getCoord()) ? -d : d);
                }
        });
    }
    grid->tree().root().setBackground(background, /*updateChildNodes=*/true);
    grid->setGridClass(GRID_LEVEL_SET);
    tools::signedFloodFill(grid->tree());

    // 3. extend into the dense box by fast sweeping
    MaskGrid mask(false);
    mask.setTransform(xform->copy());
    mask.tree().denseFill(CoordBBox(L.lo, L.lo + L.dims - Coord(1)), true, true);
    FloatGrid::Ptr dense = tools::maskSdf(*grid, mask, /*ignoreActiveTiles=*/false, /*nIter=*/1);
    if (!dense) CLOUD_THROW(Error, where << ": fast sweeping failed to extend the distance field");
    // Fast sweeping keeps the sign of each voxel's initial value; make the sign of every
    // voxel of the box agree with the vote (the flood fill above is only topological).
    {
        std::vector<FloatTree::LeafNodeType*> leaves;
        dense->tree().getNodes(leaves);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i < r.end(); ++i)
                for (auto it = leaves[i]->beginValueOn(); it; ++it) {
                    const float a = std::abs(*it);
                    it.setValue(insideAt(it.getCoord()) ? -a : a);
                }
        });
    }
    dense->setName("sdf");
    dense->setGridClass(GRID_LEVEL_SET);
    dense->setTransform(xform->copy());

    SdfResult res;
    res.sdf = dense;
    res.gradient = sdfGradient(*dense);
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
