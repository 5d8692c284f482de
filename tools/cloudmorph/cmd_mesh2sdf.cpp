// cloudmorph mesh2sdf IN -o OUT.vdb: mesh -> target signed-distance VDB.
#include <chrono>
#include <iostream>
#include <memory>

#include "libcloud/core/error.h"
#include "libcloud/geometry/mesh.h"
#include "libcloud/core/params.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/grid_io.h"
#include "vdb/mesh_to_sdf.h"

namespace cloudmorph {

namespace {
struct Mesh2SdfOptions {
    std::string input, output;
    std::string voxelSize, resolution, halfWidth, exteriorWidth, maxMemory;
    std::string upAxis = "y";
    double fit = 0, scale = 1;
    std::vector<double> translate{0, 0, 0};
    bool quiet = false;
};
}  // namespace

RunFn addMesh2Sdf(CLI::App& app) {
    auto o = std::make_shared<Mesh2SdfOptions>();
    auto* cmd = app.add_subcommand("mesh2sdf",
                                   "mesh (any format assimp reads) -> signed distance VDB (grids sdf, sdf_gradient)");
    cmd->add_option("input", o->input, "mesh file (OBJ, PLY, STL, glTF, FBX, ...)")->required();
    cmd->add_option("-o,--output", o->output, "output .vdb")->required();
    auto* vs = addParamOption(*cmd, "--voxel-size", "sdf.voxel_size", o->voxelSize);
    addParamOption(*cmd, "--resolution", "sdf.resolution", o->resolution)->excludes(vs);
    addParamOption(*cmd, "--half-width", "sdf.half_width", o->halfWidth);
    addParamOption(*cmd, "--exterior-width", "sdf.exterior_width", o->exteriorWidth);
    addParamOption(*cmd, "--max-memory", "sdf.max_memory", o->maxMemory);
    cmd->add_option("--up-axis", o->upAxis, "the file's up axis, rotated to +Y: x|y|z [default y]");
    cmd->add_option("--fit", o->fit, "scale so the longest side is this many metres, centred at the origin [0 = off]");
    cmd->add_option("--scale", o->scale, "uniform scale applied after --fit [default 1]");
    cmd->add_option("--translate", o->translate, "translation in metres, applied last: X Y Z")->expected(3);
    cmd->add_flag("-q,--quiet", o->quiet, "print nothing on success");
    return [o]() {
        cloud::ParamSet params;
        auto setIf = [&](const char* name, const std::string& v) {
            if (!v.empty()) params.set(name, v, "--" + std::string(name).substr(4));
        };
        setIf("sdf.voxel_size", o->voxelSize);
        setIf("sdf.resolution", o->resolution);
        setIf("sdf.half_width", o->halfWidth);
        setIf("sdf.exterior_width", o->exteriorWidth);
        setIf("sdf.max_memory", o->maxMemory);
        if (!o->voxelSize.empty() && params.getFloat("sdf.voxel_size") <= 0)
            throw cloud::ValueError("--voxel-size " + o->voxelSize + ": expected a number > 0 (metres)");
        cloud::MeshPlacement pl;
        pl.upAxis = o->upAxis;
        pl.fit = o->fit;
        pl.scale = o->scale;
        pl.translate = cloud::Vec3f(float(o->translate[0]), float(o->translate[1]), float(o->translate[2]));
        const auto t0 = std::chrono::steady_clock::now();
        cloud::TriMesh mesh = cloud::loadMesh(o->input, pl);
        cloud::SdfResult r = cloud::meshToSdf(mesh, cloud::sdfSettingsFromParams(params));
        cloud::writeGrids(o->output, {r.sdf, r.gradient});
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        if (!o->quiet) {
            auto bb = r.sdf->evalActiveVoxelBoundingBox();
            std::cout << "mesh2sdf: " << o->input << " (" << mesh.triangles.size() << " triangles) -> " << o->output
                      << ": voxel " << r.sdf->voxelSize()[0] << " m, box " << bb.dim() << ", "
                      << r.sdf->activeVoxelCount() << " voxels, " << r.fallbackVoxels << " fallback signs, " << ms
                      << " ms\n";
        }
        return 0;
    };
}

}  // namespace cloudmorph
