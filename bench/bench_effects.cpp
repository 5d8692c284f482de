// bench/bench_effects.cpp - what each optional effect costs, and that an effect a scene does
// not use costs nothing: for each configuration, a fresh process (fork) runs the scene and
// reports the stages that ran, ms per frame, the solver's buffers and the process's peak
// resident memory (VmHWM).
//   bench_effects [spacing_m] [frames]      (default 0.03 m, 20 frames)
// Scenes: a box becoming the same box (equal volumes: no phase stage), a box growing into a
// sphere (condensation), the sphere shrinking into the box (evaporation). Prints Markdown.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "vdb/run_scene.h"

using namespace cloud;

namespace {

long peakRssKiB() {
    std::ifstream f("/proc/self/status");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::atol(line.c_str() + 6);
    return -1;
}

struct Config {
    const char* name;
    const char* shape;  // "equal", "grow", "shrink"
    std::vector<std::pair<const char*, const char*>> set;
};

Scene makeScene(const Config& c, const std::string& spacing, int frames, const std::string& dir) {
    const ShapeSpec box = ShapeSpec::box(Vec3f(-0.3f, 0, -0.3f), Vec3f(0.3f, 0.5f, 0.3f));
    const ShapeSpec sphere = ShapeSpec::sphere(Vec3f(0, 0.4f, 0), 0.5f);
    const std::string shape = c.shape;
    Scene sc;
    sc.sources = {shape == "shrink" ? sphere : box};
    sc.targets = {TargetSpec::at(0, shape == "grow" ? sphere : box)};
    sc.params.set("frames", std::to_string(frames));
    sc.params.set("particles.spacing", spacing);
    sc.params.set("output.dir", dir);
    sc.params.set("output.metrics", "false");
    for (const auto& kv : c.set) sc.params.set(kv.first, kv.second);
    return sc;
}

}  // namespace

int main(int argc, char** argv) {
    const std::string spacing = argc > 1 ? argv[1] : "0.03";
    const int frames = argc > 2 ? std::atoi(argv[2]) : 20;
    const std::vector<Config> configs = {
        {"nothing optional (equal volumes)", "equal", {}},
        {"+ XSPH viscosity", "equal", {{"fluid.xsph", "0.05"}}},
        {"+ vorticity confinement", "equal", {{"fluid.vorticity", "0.5"}}},
        {"+ s_corr", "equal", {{"fluid.scorr", "true"}}},
        {"+ liquid/vapor grids", "equal", {{"output.water", "true"}}},
        {"+ Kessler microphysics", "equal", {{"microphysics.kessler", "true"}}},
        {"growth: condensation (auto)", "grow", {}},
        {"growth, condensation off", "grow", {{"phase.condensation", "off"}}},
        {"shrink: evaporation (auto)", "shrink", {}},
        {"shrink, evaporation off", "shrink", {{"phase.evaporation", "off"}}},
    };
    std::printf("Spacing %s m, %d frames, VDB output on (output.vdb), the default parameters otherwise.\n\n",
                spacing.c_str(), frames);
    std::printf(
        "| configuration | particles (start -> end) | air parcels | ms/frame | solver KiB | peak RSS MiB | stages |\n");
    std::printf("|---|---|---|---|---|---|---|\n");
    std::fflush(stdout);
    char tmpl[] = "/tmp/bench_effects.XXXXXX";
    const char* root = mkdtemp(tmpl);
    if (!root) return 1;
    for (std::size_t k = 0; k < configs.size(); ++k) {
        const pid_t pid = fork();
        if (pid == 0) {
            try {
                const std::string dir = std::string(root) + "/" + std::to_string(k);
                RunSummary r = runScene(makeScene(configs[k], spacing, frames, dir), RunOptions());
                double ms = 0;
                for (std::size_t f = 1; f < r.frames.size(); ++f) ms += r.frames[f].msFrame;
                ms /= double(std::max<std::size_t>(1, r.frames.size() - 1));
                std::ostringstream stages;
                for (const auto& kv : r.times.ms) stages << (stages.tellp() > 0 ? ", " : "") << kv.first;
                std::printf("| %s | %zu -> %zu | %zu | %.1f | %.1f | %.1f | %s |\n", configs[k].name,
                            r.frames.front().metrics.count, r.frames.back().metrics.count, r.frames.front().metrics.air,
                            ms, double(r.solverBytes) / 1024, double(peakRssKiB()) / 1024, stages.str().c_str());
                std::fflush(stdout);
                _exit(0);
            } catch (const std::exception& e) {
                std::fprintf(stderr, "bench_effects: %s: %s\n", configs[k].name, e.what());
                _exit(1);
            }
        }
        int status = 0;
        waitpid(pid, &status, 0);
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return 1;
    }
    const std::string rm = std::string("rm -rf ") + root;
    return std::system(rm.c_str()) == 0 ? 0 : 1;
}
