// cloudmorph info FILE.vdb: grids, classes, voxel size, bbox, active voxels, value range.
#include <iostream>
#include <memory>

#include "tools/cloudmorph/commands.h"
#include "vdb/grid_io.h"

namespace cloudmorph {

RunFn addInfo(CLI::App& app) {
    auto files = std::make_shared<std::vector<std::string>>();
    auto* cmd = app.add_subcommand("info", "describe VDB files: grids, classes, voxel size, bbox, values");
    cmd->add_option("files", *files, "VDB files")->required();
    return [files]() {
        for (const auto& f : *files) std::cout << cloud::describeVdb(f);
        return 0;
    };
}

}  // namespace cloudmorph
