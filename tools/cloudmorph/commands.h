// tools/cloudmorph/commands.h - each subcommand registers its options and a run function.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace cloudmorph {

using RunFn = std::function<int()>;

RunFn addMesh2Sdf(CLI::App& app);
RunFn addInfo(CLI::App& app);
RunFn addParams(CLI::App& app);
RunFn addSimulate(CLI::App& app);
RunFn addShape(CLI::App& app);
RunFn addRender(CLI::App& app);
RunFn addPlot(CLI::App& app);
RunFn addExport(CLI::App& app);
RunFn addCoverage(CLI::App& app);
RunFn addStudy(CLI::App& app, const std::string& self);

/// Add an option whose help text, unit and default come from the parameter table.
CLI::Option* addParamOption(CLI::App& cmd, const std::string& flag, const std::string& param, std::string& target);

}  // namespace cloudmorph
