// cloudmorph study SCENE.json --vary key=v1,v2 ... -o DIR [--jobs] | --merge DIR
#include <iostream>
#include <memory>

#include "libcloud/core/error.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/study.h"

namespace cloudmorph {

RunFn addStudy(CLI::App& app, const std::string& self) {
    struct Opts {
        std::string scene, outDir, merge;
        std::vector<std::string> vary, sets;
        int frames = -1;
        bool jobs = false;
    };
    auto o = std::make_shared<Opts>();
    auto* cmd = app.add_subcommand("study", "run a scene over a grid of settings: accuracy against time (CSV, SVG)");
    cmd->add_option("scene", o->scene, "scene file");
    cmd->add_option("--vary", o->vary, "key=v1,v2,... (repeatable; the grid is every combination)");
    cmd->add_option("--set", o->sets, "fixed override key=value for every run");
    cmd->add_option("--frames", o->frames, "frames per run (overrides 'frames')");
    cmd->add_option("-o,--output", o->outDir, "study directory: run_NNN/, study.csv, study.svg");
    cmd->add_flag("--jobs", o->jobs, "print the runs as shell commands (one a line) instead of running them");
    cmd->add_option("--merge", o->merge, "collect DIR/run_*/ (from --jobs) into DIR/study.csv and study.svg");
    return [o, self]() {
        if (!o->merge.empty()) {
            auto rows = cloud::mergeStudy(o->merge);
            std::cout << "study: merged " << rows.size() << " runs -> " << o->merge << "/study.csv\n";
            return 0;
        }
        if (o->scene.empty() || o->outDir.empty() || o->vary.empty())
            throw cloud::ValueError("study: give SCENE, -o DIR and at least one --vary key=v1,v2");
        std::vector<cloud::Variation> vars;
        for (const auto& v : o->vary) vars.push_back(cloud::parseVariation(v));
        if (o->jobs) {
            auto vs = o->vary;
            for (auto& line : cloud::studyJobs(self, o->scene, vars, o->outDir)) {
                for (const auto& s : o->sets) line += " --set " + s;
                if (o->frames >= 0) line += " --frames " + std::to_string(o->frames);
                std::cout << line << "\n";
            }
            std::cout << "# then: " << self << " study --merge " << o->outDir << "\n";
            return 0;
        }
        cloud::Scene scene = cloud::loadScene(o->scene);
        for (const auto& s : o->sets) scene.params.setAssignment(s, "--set");
        if (o->frames >= 0) scene.params.set("frames", std::to_string(o->frames), "--frames");
        scene.validate();
        auto rows = cloud::runStudy(scene, vars, o->outDir);
        std::cout << "setting | particles | ms/frame | final IoU | frames to IoU 0.9 | density error | pareto\n";
        for (const auto& r : rows)
            std::cout << r.setting << " | " << r.particles << " | " << r.msFrame << " | " << r.finalIou << " | "
                      << r.framesToIou90 << " | " << r.densityError << " | " << (r.pareto ? "*" : "") << "\n";
        return 0;
    };
}

}  // namespace cloudmorph
