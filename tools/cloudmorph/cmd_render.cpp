// cloudmorph render FRAME.vdb... -o out.png: the built-in preview (single scattering), one
// frame or a contact sheet of a sequence, with an optional target silhouette contour.
#include <algorithm>
#include <iostream>
#include <memory>

#include "libcloud/core/error.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/dense_field.h"
#include "vdb/grid_io.h"
#include "vdb/render.h"
#include "vdb/volumes.h"

#include <filesystem>

namespace cloudmorph {

namespace {
struct RenderOptions {
    std::vector<std::string> inputs;
    std::string output, target, grid = "density";
    cloud::RenderSettings rs;
    int every = 1, columns = 4;
};

openvdb::FloatGrid::Ptr findGrid(const std::string& path, const std::string& name) {
    for (auto& g : cloud::readGrids(path))
        if (g->getName() == name) {
            if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g)) return f;
            throw cloud::ValueError("'" + path + "': grid '" + name + "' is not a float grid");
        }
    throw cloud::ValueError("'" + path + "': no grid named '" + name + "'");
}
}  // namespace

RunFn addRender(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    auto* cmd = app.add_subcommand("render", "preview render of density VDBs to PNG (one frame, or a contact sheet)");
    cmd->add_option("inputs", o->inputs, "VDB frame(s); several make a contact sheet")->required();
    cmd->add_option("-o,--output", o->output, "output .png")->required();
    cmd->add_option("--view", o->rs.view, "front|back|left|right|top|three-quarter [front]");
    cmd->add_option("--size", o->rs.width, "image width and height in pixels [512]");
    cmd->add_option("--target", o->target, "target SDF .vdb: draw its silhouette contour in red");
    cmd->add_option("--grid", o->grid, "grid to render [density]");
    cmd->add_option("--every", o->every, "contact sheet: every Nth input [1]");
    cmd->add_option("--columns", o->columns, "contact sheet: columns [4]");
    cmd->add_option("--extinction", o->rs.extinction, "1/m per unit density [30]");
    return [o]() {
        o->rs.height = o->rs.width;
        std::unique_ptr<cloud::SdfField> target;
        if (!o->target.empty()) target = std::make_unique<cloud::SdfField>(cloud::loadSdfField(o->target));
        const cloud::SdfFieldView tv = target ? target->view() : cloud::SdfFieldView();
        std::vector<std::string> frames;
        for (std::size_t i = 0; i < o->inputs.size(); i += std::max(1, o->every)) frames.push_back(o->inputs[i]);
        if (frames.size() > 1 && o->rs.width > 256 && o->rs.width == 512) o->rs.width = o->rs.height = 256;
        // One camera for the whole sheet: frame the union of the grids' boxes.
        std::vector<openvdb::FloatGrid::Ptr> grids;
        cloud::Vec3f lo(1e30f, 1e30f, 1e30f), hi(-1e30f, -1e30f, -1e30f);
        for (const auto& f : frames) {
            grids.push_back(findGrid(f, o->grid));
            auto bb = grids.back()->evalActiveVoxelBoundingBox();
            if (bb.empty()) continue;
            auto a = grids.back()->indexToWorld(bb.min()), b = grids.back()->indexToWorld(bb.max());
            lo = cloud::vmin(lo, cloud::Vec3f(float(a[0]), float(a[1]), float(a[2])));
            hi = cloud::vmax(hi, cloud::Vec3f(float(b[0]), float(b[1]), float(b[2])));
        }
        if (target) lo = cloud::vmin(lo, tv.boxMin()), hi = cloud::vmax(hi, tv.boxMax());
        if (lo.x <= hi.x) o->rs.haveFrame = true, o->rs.frameLo = lo, o->rs.frameHi = hi;
        std::vector<cloud::Image> images;
        for (auto& g : grids) images.push_back(cloud::renderDensity(*g, o->rs, target ? &tv : nullptr));
        cloud::writePng(images.size() == 1 ? images[0] : cloud::contactSheet(images, o->columns), o->output);
        std::cout << "render: " << frames.size() << " frame(s) -> " << o->output << "\n";
        return 0;
    };
}

}  // namespace cloudmorph

namespace cloudmorph {

RunFn addExport(CLI::App& app) {
    struct Opts {
        std::vector<std::string> inputs;
        std::string grid = "density";
        bool vol = false, nvdb = false;
    };
    auto o = std::make_shared<Opts>();
    auto* cmd =
        app.add_subcommand("export", "convert density VDBs for other renderers: --vol (Mitsuba 3 + scene XML), --nvdb");
    cmd->add_option("inputs", o->inputs, "VDB files; outputs go beside them (NAME.vol, NAME.xml, NAME.nvdb)")
        ->required();
    cmd->add_option("--grid", o->grid, "grid to export [density]");
    cmd->add_flag("--vol", o->vol, "Mitsuba 3 .vol and a scene .xml that renders it");
    cmd->add_flag("--nvdb", o->nvdb, "NanoVDB .nvdb");
    return [o]() {
        if (!o->vol && !o->nvdb) throw cloud::ValueError("export: give --vol and/or --nvdb");
        for (const auto& in : o->inputs) {
            auto g = findGrid(in, o->grid);
            const std::string stem =
                in.size() > 4 && in.compare(in.size() - 4, 4, ".vdb") == 0 ? in.substr(0, in.size() - 4) : in;
            if (o->vol) {
                cloud::writeMitsubaVol(*g, stem + ".vol");
                cloud::writeMitsubaScene(cloud::denseVolume(*g),
                                         std::filesystem::path(stem + ".vol").filename().string(), stem + ".xml");
            }
            if (o->nvdb) cloud::writeNanoVdb(*g, stem + ".nvdb");
        }
        std::cout << "export: " << o->inputs.size() << " file(s)\n";
        return 0;
    };
}

}  // namespace cloudmorph
