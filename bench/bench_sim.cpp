// bench/bench_sim.cpp - ms per step and per stage of the CPU simulator.
//   bench_sim [particles...]      (default 25000 85000 100000)
// A cube of particles at the paper's spacing (m = 0.0512 g -> d = 3.71 cm), h = 2d, 4 PBF
// iterations, a target box 10% larger (so the control force is active), 3 warm-up steps,
// then 10 timed steps. Prints a Markdown table.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "libcloud/params.h"
#include "libcloud/simulation.h"
#include "libcloud/shapes.h"
#include "vdb/dense_field.h"
#include "vdb/mesh_to_sdf.h"

using namespace cloud;

int main(int argc, char** argv) {
    std::vector<int> counts;
    for (int i = 1; i < argc; ++i) counts.push_back(std::atoi(argv[i]));
    if (counts.empty()) counts = {25000, 85000, 100000};
    std::printf(
        "| particles | skin (h) | list entries/particle | rebuilds/step | ms/step | neighbors | density | color-normal "
        "| control | pbf (4 it) | velocity+commit |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (int count : counts)
        for (const char* skin : {"0", "0.2"}) {
            ParamSet p;
            p.set("fluid.skin", skin);
            SimSettings s = SimSettings::fromParams(p);
            const int m = int(std::round(std::cbrt(double(count))));
            ParticleStore P;
            for (int k = 0; k < m; ++k)
                for (int j = 0; j < m; ++j)
                    for (int i = 0; i < m; ++i) P.x.push_back(Vec3f(float(i), float(j), float(k)) * s.spacing);
            const float L = m * s.spacing;
            SdfSettings ss;
            ss.resolution = 64;
            SdfResult r = meshToSdf(makeBox(Vec3f(-0.05f, -0.05f, -0.05f) * L, Vec3f(1.05f, 1.05f, 1.05f) * L), ss);
            auto field = std::make_shared<SdfField>(toDenseField(*r.sdf, r.gradient.get()));
            Simulation sim(s, std::move(P));
            sim.setTarget(field);
            for (int i = 0; i < 3; ++i) sim.step();
            sim.stageTimes().clear();
            const long rebuilds0 = sim.neighborRebuilds();
            const int steps = 10;
            const auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < steps; ++i) sim.step();
            const double ms =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / steps;
            auto st = [&](const char* n) {
                auto it = sim.stageTimes().ms.find(n);
                return it == sim.stageTimes().ms.end() ? 0.0 : it->second / steps;
            };
            std::printf("| %zu | %s | %.1f | %.2f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n",
                        sim.particles().size(), skin, double(sim.grid().neighborCount()) / sim.particles().size(),
                        double(sim.neighborRebuilds() - rebuilds0) / steps, ms,
                        st("neighbors") + st("neighbors-filter"), st("density"), st("color-normal"), st("control"),
                        st("pbf"), st("velocity") + st("commit"));
            std::fflush(stdout);
        }
    return 0;
}
