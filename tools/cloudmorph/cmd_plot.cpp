// cloudmorph plot metrics.csv -o metrics.svg: IoU, density and momentum over frames.
#include <iostream>
#include <memory>

#include "libcloud/plot.h"
#include "tools/cloudmorph/commands.h"

namespace cloudmorph {

RunFn addPlot(CLI::App& app) {
    struct Opts {
        std::string input, output, x = "frame";
        std::vector<std::string> ys{"iou", "mean_density", "mean_momentum"};
    };
    auto o = std::make_shared<Opts>();
    auto* cmd = app.add_subcommand("plot", "plot per-frame metrics (metrics.csv) as SVG");
    cmd->add_option("input", o->input, "metrics.csv from simulate")->required();
    cmd->add_option("-o,--output", o->output, "output .svg")->required();
    cmd->add_option("--x", o->x, "x column [frame]");
    cmd->add_option("--y", o->ys, "y columns, one panel each [iou mean_density mean_momentum]");
    return [o]() {
        cloud::Table t = cloud::readCsv(o->input);
        cloud::plotSvg(t, o->x, o->ys, o->input, o->output);
        std::cout << "plot: " << t.rows.size() << " rows -> " << o->output << "\n";
        return 0;
    };
}

}  // namespace cloudmorph
