// cloudmorph coverage FRAME.vdb --target T.vdb --region NAME=x0,y0,z0,x1,y1,z1: how much of
// parts of the target (boxes in fractions of its interior box) a density frame fills.
#include <iomanip>
#include <iostream>
#include <memory>

#include "libcloud/core/error.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/coverage.h"
#include "vdb/dense_field.h"
#include "vdb/grid_io.h"

namespace cloudmorph {

RunFn addCoverage(CLI::App& app) {
    struct Opts {
        std::string input, target, grid = "density";
        std::vector<std::string> regions;
        float threshold = 0.5f;
    };
    auto o = std::make_shared<Opts>();
    auto* cmd = app.add_subcommand(
        "coverage", "fraction of target-interior voxels in given boxes that a density frame fills (thin features)");
    cmd->add_option("input", o->input, "density VDB frame")->required();
    cmd->add_option("--target", o->target, "target SDF .vdb (grid sdf)")->required();
    cmd->add_option("--region", o->regions,
                    "NAME=x0,y0,z0,x1,y1,z1 in fractions of the target's interior box (repeat) [whole=0,0,0,1,1,1]");
    cmd->add_option("--threshold", o->threshold, "density/rho0 above which a voxel counts as filled [0.5]");
    cmd->add_option("--grid", o->grid, "density grid name [density]");
    return [o]() {
        std::vector<cloud::CoverageRegion> regions;
        for (const auto& r : o->regions) regions.push_back(cloud::parseCoverageRegion(r));
        if (regions.empty()) regions.push_back(cloud::parseCoverageRegion("whole=0,0,0,1,1,1"));
        openvdb::FloatGrid::Ptr density;
        for (auto& g : cloud::readGrids(o->input))
            if (g->getName() == o->grid) density = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!density) throw cloud::ValueError("'" + o->input + "': no float grid named '" + o->grid + "'");
        const cloud::SdfField target = cloud::loadSdfField(o->target);
        std::cout << "region,target_voxels,filled,fraction\n" << std::setprecision(6);
        for (const auto& c : cloud::regionCoverage(*density, target.view(), regions, o->threshold))
            std::cout << c.name << "," << c.targetVoxels << "," << c.filled << "," << c.fraction() << "\n";
        return 0;
    };
}

}  // namespace cloudmorph
