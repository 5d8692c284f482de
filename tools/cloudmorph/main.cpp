// cloudmorph - one CLI over libcloud: mesh2sdf, simulate, info, params, ...
// A thin layer: parse options, call the library, print errors, return an exit code.
#include <cstdlib>
#include <iostream>
#include <vector>

#include "libcloud/core/error.h"
#include "libcloud/core/params.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/run_scene.h"

namespace cloudmorph {

CLI::Option* addParamOption(CLI::App& cmd, const std::string& flag, const std::string& param, std::string& target) {
    const cloud::ParamInfo* p = cloud::findParam(param);
    std::string help = p ? p->help + " [" + p->unit + ", default " + p->defaultValue + "; param " + param + "]"
                         : std::string("(unknown parameter)");
    return cmd.add_option(flag, target, help);
}

RunFn addParams(CLI::App& app) {
    auto* cmd = app.add_subcommand("params", "list every parameter: name, unit, default, range, help");
    auto prefix = std::make_shared<std::string>();
    auto format = std::make_shared<std::string>("text");
    cmd->add_option("prefix", *prefix, "only names starting with this (e.g. control.)");
    cmd->add_option("--format", *format, "text (aligned columns, the default), json or markdown");
    return [prefix, format]() {
        std::cout << cloud::formatParamTable(*prefix, cloud::parseParamFormat(*format));
        return 0;
    };
}

}  // namespace cloudmorph

int main(int argc, char** argv) {
    CLI::App app{"cloudmorph " CLOUD_VERSION
                 ": target-driven cloud evolution with position-based fluids.\n"
                 "Meshes to signed distance VDBs, scenes to simulated VDB sequences, volumes for path tracers.\n"
                 "The equations as implemented, their readings and defaults: docs/METHOD.md."};
    app.require_subcommand(1);
    app.set_version_flag("--version", std::string("cloudmorph ") + CLOUD_VERSION);
    std::vector<std::pair<CLI::App*, cloudmorph::RunFn>> commands;
    auto reg = [&](cloudmorph::RunFn fn) { commands.emplace_back(app.get_subcommands({}).back(), std::move(fn)); };
    reg(cloudmorph::addSimulate(app));
    reg(cloudmorph::addMesh2Sdf(app));
    reg(cloudmorph::addShape(app));
    reg(cloudmorph::addRender(app));
    reg(cloudmorph::addPlot(app));
    reg(cloudmorph::addExport(app));
    reg(cloudmorph::addCoverage(app));
    reg(cloudmorph::addStudy(app, argv[0]));
    reg(cloudmorph::addInfo(app));
    reg(cloudmorph::addParams(app));
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        for (auto& [cmd, fn] : commands)
            if (cmd->parsed()) return fn();
    } catch (const cloud::Interrupted& e) {
        std::cerr << "cloudmorph: " << e.what() << "\n";
        return 130;
    } catch (const cloud::Error& e) {
        std::cerr << "cloudmorph: error: " << e.what() << "\n";
        return EXIT_FAILURE;
    } catch (const std::bad_alloc&) {
        std::cerr << "cloudmorph: error: out of memory\n";
        return EXIT_FAILURE;
    } catch (const std::exception& e) {
        std::cerr << "cloudmorph: error: " << e.what() << "\n";
        return EXIT_FAILURE;
    }
    return EXIT_FAILURE;
}
