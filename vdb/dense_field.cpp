#include "vdb/dense_field.h"

#include <openvdb/tools/FastSweeping.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/error.h"
#include "vdb/grid_io.h"
#include "vdb/mesh_to_sdf.h"

namespace cloud {

SdfField toDenseField(const openvdb::FloatGrid& sdfIn, const openvdb::Vec3fGrid* gradIn, double maxBytes) {
    using namespace openvdb;
    CoordBBox bb = sdfIn.evalActiveVoxelBoundingBox();
    if (bb.empty()) CLOUD_THROW(ValueError, "level set '" << sdfIn.getName() << "' has no active voxels");
    if (bb.dim()[0] < 2 || bb.dim()[1] < 2 || bb.dim()[2] < 2) bb.expand(1);  // a box of at least 2 voxels
    const double voxels = double(bb.dim()[0]) * bb.dim()[1] * bb.dim()[2];
    if (voxels * 16 > maxBytes)
        CLOUD_THROW(ResourceError, "level set '" << sdfIn.getName() << "': a dense " << bb.dim() << " box needs "
                                                 << voxels * 16 / double(1ull << 30) << " GiB, over the limit of "
                                                 << maxBytes / double(1ull << 30) << " GiB");
    FloatGrid::ConstPtr sdf = ConstPtrCast<const FloatGrid>(sdfIn.copy());
    if (double(sdfIn.activeVoxelCount()) < voxels) {
        MaskGrid mask(false);
        mask.setTransform(sdfIn.transform().copy());
        mask.tree().denseFill(bb, true, true);
        FloatGrid::Ptr ext = tools::maskSdf(sdfIn, mask, false, 1);
        if (ext) sdf = ext;
    }
    Vec3fGrid::Ptr ownGrad;
    if (!gradIn || gradIn->evalActiveVoxelBoundingBox() != sdfIn.evalActiveVoxelBoundingBox() ||
        sdf->activeVoxelCount() != sdfIn.activeVoxelCount()) {
        ownGrad = sdfGradient(*sdf);
        gradIn = ownGrad.get();
    }
    SdfField f;
    f.voxel = float(sdf->voxelSize()[0]);
    openvdb::Vec3d o = sdf->indexToWorld(bb.min());
    f.origin = cloud::Vec3f(float(o[0]), float(o[1]), float(o[2]));
    for (int a = 0; a < 3; ++a) f.n[a] = bb.dim()[a];
    const std::size_t total = std::size_t(f.n[0]) * f.n[1] * f.n[2];
    f.phi.resize(total);
    f.grad.resize(total);
    tbb::parallel_for(0, f.n[2], [&](int k) {
        auto acc = sdf->getConstAccessor();
        auto gacc = gradIn->getConstAccessor();
        for (int j = 0; j < f.n[1]; ++j)
            for (int i = 0; i < f.n[0]; ++i) {
                Coord c = bb.min() + Coord(i, j, k);
                const std::size_t id = std::size_t(i) + std::size_t(f.n[0]) * (j + std::size_t(f.n[1]) * k);
                f.phi[id] = acc.getValue(c);
                openvdb::Vec3f g = gacc.getValue(c);
                f.grad[id] = cloud::Vec3f(g[0], g[1], g[2]);
            }
    });
    return f;
}

SdfField loadSdfField(const std::string& path, double maxBytes) {
    openvdb::GridPtrVec grids = readGrids(path);
    openvdb::FloatGrid::Ptr sdf = findLevelSet(grids, path);
    openvdb::Vec3fGrid::Ptr grad;
    for (auto& g : grids)
        if (g->getName() == "sdf_gradient") grad = openvdb::gridPtrCast<openvdb::Vec3fGrid>(g);
    return toDenseField(*sdf, grad.get(), maxBytes);
}

openvdb::GridPtrVec toLevelSetGrids(const SdfField& f, const DVec3& offset) {
    using namespace openvdb;
    initialize();
    auto sdf = FloatGrid::create(3.f * f.voxel);
    // Voxel (i, j, k) of the field sits at origin + (i, j, k) * voxel, on or off the lattice.
    math::Transform::Ptr xf = math::Transform::createLinearTransform(f.voxel);
    xf->postTranslate(
        openvdb::Vec3d(double(f.origin.x) + offset.x, double(f.origin.y) + offset.y, double(f.origin.z) + offset.z));
    sdf->setTransform(xf);
    sdf->setName("sdf");
    sdf->setGridClass(GRID_LEVEL_SET);
    auto grad = Vec3fGrid::create(openvdb::Vec3f(0.f));
    grad->setTransform(sdf->transform().copy());
    grad->setName("sdf_gradient");
    const Coord o(0, 0, 0);
    auto acc = sdf->getAccessor();
    auto gacc = grad->getAccessor();
    const SdfFieldView v = f.view();
    for (int k = 0; k < f.n[2]; ++k)
        for (int j = 0; j < f.n[1]; ++j)
            for (int i = 0; i < f.n[0]; ++i) {
                const std::size_t id = v.index(i, j, k);
                acc.setValue(o + Coord(i, j, k), f.phi[id]);
                if (!f.grad.empty())
                    gacc.setValue(o + Coord(i, j, k), openvdb::Vec3f(f.grad[id].x, f.grad[id].y, f.grad[id].z));
            }
    GridPtrVec out{sdf};
    if (!f.grad.empty()) out.push_back(grad);
    return out;
}

}  // namespace cloud
