// cloudmorph plot metrics.csv -o metrics.svg: IoU, density and momentum over frames.
#include <iostream>
#include <memory>

#include "libcloud/core/plot.h"
#include "tools/cloudmorph/commands.h"

namespace cloudmorph {

RunFn addPlot(CLI::App& app) {
    struct Opts {
        std::vector<std::string> inputs, labels;
        std::string output, title, x = "frame";
        std::vector<std::string> ys{"iou", "mean_density", "mean_momentum"};
    };
    auto o = std::make_shared<Opts>();
    auto* cmd = app.add_subcommand("plot", "plot per-frame metrics (metrics.csv) as SVG");
    cmd->add_option("inputs", o->inputs, "metrics.csv from simulate; several are overlaid")->required();
    cmd->add_option("--label", o->labels, "legend label per input (repeat, in input order)");
    cmd->add_option("--title", o->title, "plot title [the input path]");
    cmd->add_option("-o,--output", o->output, "output .svg")->required();
    cmd->add_option("--x", o->x, "x column [frame]");
    cmd->add_option("--y", o->ys, "y columns, one panel each [iou mean_density mean_momentum]");
    return [o]() {
        std::vector<cloud::Table> tables;
        std::size_t rows = 0;
        for (const auto& in : o->inputs) tables.push_back(cloud::readCsv(in)), rows += tables.back().rows.size();
        const std::string title = o->title.empty() ? o->inputs.front() : o->title;
        cloud::plotSvgSeries(tables, o->labels, o->x, o->ys, title, o->output);
        std::cout << "plot: " << tables.size() << " input(s), " << rows << " rows -> " << o->output << "\n";
        return 0;
    };
}

}  // namespace cloudmorph
