#include "vdb/grid_io.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/math/Stats.h>
#include <openvdb/tools/Statistics.h>

#include "libcloud/error.h"
#include "libcloud/fileutil.h"

namespace cloud {

void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids) {
    openvdb::initialize();
    writeAtomically(path, [&](const std::string& tmp) {
        // Through a stream we own, so that a short write (a full disk) is seen: io::File does
        // not report it on every path.
        std::ofstream os(tmp, std::ios::binary);
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        try {
            openvdb::io::Stream(os).write(grids);
        } catch (const openvdb::Exception& e) {
            CLOUD_THROW(IoError, qpath(path) << ": cannot write VDB: " << e.what());
        }
        os.flush();
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
        os.close();
        if (os.fail()) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

openvdb::GridPtrVec readGrids(const std::string& path) {
    openvdb::initialize();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) CLOUD_THROW(IoError, qpath(path) << ": no such file");
    try {
        openvdb::io::File file(path);
        file.open();
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        return grids ? *grids : openvdb::GridPtrVec();
    } catch (const openvdb::Exception& e) {
        CLOUD_THROW(IoError, qpath(path) << ": not a readable VDB file (" << e.what() << ")");
    } catch (const std::exception& e) {
        CLOUD_THROW(IoError, qpath(path) << ": not a readable VDB file (" << e.what() << ")");
    }
}

openvdb::FloatGrid::Ptr readLevelSet(const std::string& path) { return findLevelSet(readGrids(path), path); }

openvdb::FloatGrid::Ptr findLevelSet(const openvdb::GridPtrVec& grids, const std::string& path) {
    openvdb::FloatGrid::Ptr found, onlyLs;
    int levelSets = 0;
    for (auto& g : grids) {
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "sdf") {
            if (!f)
                CLOUD_THROW(ValueError, qpath(path) << ": grid 'sdf' is of type " << g->valueType()
                                                    << ", expected a float level set");
            found = f;
        }
        if (f && g->getGridClass() == openvdb::GRID_LEVEL_SET) ++levelSets, onlyLs = f;
    }
    if (!found && levelSets == 1) found = onlyLs;
    if (!found)
        CLOUD_THROW(ValueError, qpath(path) << ": no float level set grid named 'sdf' (found " << grids.size()
                                            << " grid(s); `cloudmorph mesh2sdf` writes one)");
    if (!found->hasUniformVoxels())
        CLOUD_THROW(ValueError, qpath(path) << ": grid '" << found->getName() << "' has non-uniform voxels");
    if (found->activeVoxelCount() == 0)
        CLOUD_THROW(ValueError, qpath(path) << ": grid '" << found->getName() << "' has no active voxels");
    return found;
}

namespace {

template <typename GridT>
void describeScalar(std::ostream& os, const GridT& g) {
    auto ex = openvdb::tools::extrema(g.cbeginValueOn());
    os << "    value range: [" << ex.min() << ", " << ex.max() << "]\n";
}

void describeVector(std::ostream& os, const openvdb::Vec3fGrid& g) {
    double lo = 1e300, hi = -1e300;
    for (auto it = g.cbeginValueOn(); it; ++it) {
        double l = it->length();
        lo = std::min(lo, l), hi = std::max(hi, l);
    }
    if (lo > hi) lo = hi = 0;
    os << "    |value| range: [" << lo << ", " << hi << "]\n";
}

}  // namespace

std::string describeVdb(const std::string& path) {
    openvdb::GridPtrVec grids = readGrids(path);
    std::ostringstream os;
    os << path << ": " << grids.size() << " grid(s)\n";
    for (auto& g : grids) {
        os << "  grid '" << g->getName() << "'\n";
        os << "    type: " << g->valueType() << ", class: " << openvdb::GridBase::gridClassToString(g->getGridClass())
           << "\n";
        openvdb::Vec3d vs = g->voxelSize();
        os << "    voxel size: " << vs[0] << (g->hasUniformVoxels() ? "" : " (non-uniform)") << " m\n";
        openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
        os << "    active voxels: " << g->activeVoxelCount() << "\n";
        if (!bb.empty()) {
            openvdb::Vec3d wlo = g->indexToWorld(bb.min()), whi = g->indexToWorld(bb.max());
            os << "    bbox (index): " << bb.min() << " .. " << bb.max() << "\n";
            os << "    bbox (world, m): " << wlo << " .. " << whi << "\n";
        }
        if (auto f = openvdb::gridConstPtrCast<openvdb::FloatGrid>(g))
            describeScalar(os, *f);
        else if (auto v = openvdb::gridConstPtrCast<openvdb::Vec3fGrid>(g))
            describeVector(os, *v);
        for (auto m = g->beginMeta(); m != g->endMeta(); ++m) {
            const std::string& k = m->first;
            if (k == "class" || k == "name" || k == "file_bbox_min" || k == "file_bbox_max" || k == "file_mem_bytes" ||
                k == "file_voxel_count" || k == "file_compression" || k == "file_delayed_load" ||
                k == "is_saved_as_half_float" || k == "vector_type")
                continue;
            os << "    meta " << k << ": " << m->second->str() << "\n";
        }
    }
    return os.str();
}

}  // namespace cloud
