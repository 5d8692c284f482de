// cloudmorph simulate SCENE.json | --source A --target B: scene -> VDB sequence.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <unistd.h>

#include "libcloud/core/device.h"
#include "libcloud/core/error.h"
#include "libcloud/scene/scene.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/run_scene.h"

namespace cloudmorph {

namespace {
// Set by the SIGINT/SIGTERM handler, read by the run after each frame (RunOptions::
// wasInterrupted); lock-free, so that setting it from a handler is async-signal-safe.
std::atomic<bool> gStopRequested{false};
static_assert(std::atomic<bool>::is_always_lock_free, "a signal handler may only set a lock-free atomic");
void requestStop(int) { gStopRequested.store(true); }

struct SimOptions {
    std::string scene, outDir, device = "auto", spacing, resume;
    std::vector<std::string> sources, targets, sets;
    int frames = -1;
    bool quiet = false, progress = false;
};

cloud::ShapeSpec shapeFromArg(const std::string& arg, const std::string& where) {
    // A file path (mesh or .vdb) or an inline JSON shape object.
    if (!arg.empty() && arg[0] == '{') return cloud::parseShapeJson(arg, "", where);
    cloud::ShapeSpec s;
    s.where = where;
    const bool vdb = arg.size() > 4 && arg.compare(arg.size() - 4, 4, ".vdb") == 0;
    s.kind = vdb ? cloud::ShapeSpec::Kind::Vdb : cloud::ShapeSpec::Kind::Mesh;
    s.path = arg;
    return s;
}
}  // namespace

RunFn addSimulate(CLI::App& app) {
    auto o = std::make_shared<SimOptions>();
    auto* cmd = app.add_subcommand(
        "simulate",
        "scene -> simulated VDB sequence (density grids, metrics).\n"
        "  cloudmorph simulate SCENE.json [-o DIR] [--frames N] [--device cpu|cuda|auto] [--set k=v]...\n"
        "  cloudmorph simulate --source A.obj [--source B.obj] --target C.obj --frames N --spacing D -o DIR\n"
        "Every parameter: `cloudmorph params`.");
    cmd->add_option("scene", o->scene, "scene file (JSON)");
    cmd->add_option("-o,--output", o->outDir, "output directory (overrides output.dir)");
    cmd->add_option("--frames", o->frames, "frames to simulate (overrides 'frames')");
    cmd->add_option("--device", o->device, "cpu | cuda | auto (auto: CUDA when a device is present)")
        ->check(CLI::IsMember({"cpu", "cuda", "auto"}));
    cmd->add_option("--set", o->sets, "override a parameter: key=value (repeatable)");
    cmd->add_option("--source", o->sources, "source shape: mesh, .vdb or JSON object (no scene file)");
    cmd->add_option("--target", o->targets, "target shape: mesh, .vdb or JSON (no scene file); repeat as FRAME:PATH");
    cmd->add_option("--spacing", o->spacing, "particle spacing in metres (particles.spacing)");
    cmd->add_option("--resume", o->resume,
                    "continue the run in DIR from its checkpoint (DIR/checkpoint.cmck); the scene comes from it")
        ->expected(0, 1);
    cmd->add_flag("-q,--quiet", o->quiet, "no progress and no stage table");
    cmd->add_flag("--progress", o->progress, "progress line even when stderr is not a terminal");
    return [o, cmd]() {
        cloud::Scene scene;
        const bool resume = cmd->count("--resume") > 0;
        if (resume && o->resume.empty() && o->outDir.empty())
            throw cloud::ValueError("--resume: give the run's directory (--resume DIR, or -o DIR with the scene)");
        if (resume && !o->resume.empty()) {
            if (!o->outDir.empty() && o->outDir != o->resume)
                throw cloud::ValueError("--resume " + o->resume + " and -o " + o->outDir +
                                        " name different directories");
            o->outDir = o->resume;
        }
        if (resume && o->scene.empty() && o->sources.empty()) {
            scene = cloud::sceneFromCheckpoint(o->outDir);
        } else if (!o->scene.empty()) {
            if (!o->sources.empty() || !o->targets.empty())
                throw cloud::ValueError("give a scene file or --source/--target, not both");
            scene = cloud::loadScene(o->scene);
        } else {
            // No --target is left to Scene::validate: allowed with --set microphysics.kessler=true.
            if (o->sources.empty())
                throw cloud::ValueError("without a scene file, give at least one --source and one --target");
            for (std::size_t i = 0; i < o->sources.size(); ++i)
                scene.sources.push_back(shapeFromArg(o->sources[i], "--source " + o->sources[i]));
            for (std::size_t i = 0; i < o->targets.size(); ++i) {
                std::string arg = o->targets[i];
                cloud::TargetSpec t;
                auto colon = arg.find(':');
                if (i > 0 && colon != std::string::npos && arg[0] != '{') {
                    t.frame = std::stoi(arg.substr(0, colon));
                    arg = arg.substr(colon + 1);
                } else if (i > 0) {
                    throw cloud::ValueError("--target " + arg + ": every target after the first needs FRAME:PATH");
                }
                t.shape = shapeFromArg(arg, "--target " + o->targets[i]);
                scene.targets.push_back(t);
            }
        }
        if (!o->spacing.empty()) scene.params.set("particles.spacing", o->spacing, "--spacing");
        if (o->frames >= 0) scene.params.set("frames", std::to_string(o->frames), "--frames");
        for (const auto& s : o->sets) scene.params.setAssignment(s, "--set");
        scene.validate();

        cloud::RunOptions ro;
        ro.outDir = o->outDir;
        ro.resume = resume;
        // SIGINT/SIGTERM: finish the frame, write a checkpoint, stop (exit 130).
        std::signal(SIGINT, requestStop);
        std::signal(SIGTERM, requestStop);
        ro.wasInterrupted = [] { return gStopRequested.load(); };
        const cloud::CudaDeviceInfo dev = cloud::queryCudaDevices();
        if (o->device == "cuda") {
            if (dev.count == 0) throw cloud::CudaError("--device cuda: no CUDA device (" + dev.whyNone + ")");
            ro.backend = cloud::Backend::Cuda;
        } else if (o->device == "auto") {
            ro.backend = dev.count > 0 ? cloud::Backend::Cuda : cloud::Backend::Cpu;
            if (!o->quiet) {
                if (dev.count > 0)
                    std::cerr << "simulate: device auto -> cuda (" << dev.name << ", "
                              << dev.totalMemory / double(1ull << 30) << " GiB)\n";
                else
                    std::cerr << "simulate: device auto -> cpu (" << dev.whyNone << ")\n";
            }
        }
        const bool tty = o->progress || ::isatty(2);
        if (!o->quiet && tty)
            ro.onFrame = [](const cloud::FrameReport& r, int total) {
                static double sumMs = 0;
                sumMs += r.msFrame;
                const double per = sumMs / (r.frame + 1);
                std::fprintf(stderr, "\rframe %d/%d  %.1f ms/frame  ETA %.0f s  particles %zu  IoU %.3f   ", r.frame,
                             total, r.msFrame, per * (total - r.frame) / 1000.0, r.metrics.count, r.metrics.iou);
                if (r.frame == total) std::fprintf(stderr, "\n");
            };
        ro.onArrival = [quiet = o->quiet](const cloud::ArrivalPlan& a) {
            if (quiet && !a.late) return;
            char settle[96] = "";
            if (a.settle > 0.f)
                std::snprintf(settle, sizeof settle, "; it comes to rest over the last %.3g s of the target's frames",
                              a.settle);
            std::fprintf(stderr,
                         "%starget %d (frame %d): the cloud is up to %.3g m away; travel at %.3g m/s, %d frames, and "
                         "fill at %.3g m/s to form it by frame %d%s%s\n",
                         a.late ? "warning: " : "", a.target, a.frame, a.distance, a.speed, a.travelFrames, a.fillSpeed,
                         a.arriveFrame,
                         a.late
                             ? " is not possible at control.max_approach_speed: raise it, or give the target a later "
                               "\"arrive\" frame"
                             : "",
                         settle);
        };
        cloud::RunSummary sum = cloud::runScene(scene, ro);
        if (!o->quiet) {
            const auto& S = sum.settings;
            const int steps = int(sum.frames.size() - 1) * S.substeps;
            std::cout << "simulate: " << sum.particles << " particles, spacing " << S.spacing << " m, h " << S.h
                      << " m, mass " << S.mass << " kg, dt " << S.dt() << " s, " << S.iterations << " iterations, "
                      << sum.frames.size() - 1 << " frames -> " << sum.outDir << "\n";
            std::cout << "targets: lattice points inside at the spacing:";
            for (std::size_t t : sum.targetParticles) std::cout << " " << t;
            std::cout << "; condensation " << (sum.condensation ? "on" : "off") << ", evaporation "
                      << (sum.evaporation ? "on" : "off") << "; controller "
                      << scene.params.getString("control.controller") << "\n";
            const auto& last = sum.frames.back().metrics;
            std::cout << "final: IoU " << last.iou << ", coverage " << last.coverage << ", mean density "
                      << last.meanDensity << ", leakage " << last.leakage << ", mean momentum " << last.meanMomentum
                      << "\n";
            if (last.hasTheta) {
                const auto& first = sum.frames.front().metrics;
                std::cout << "microphysics: mean theta " << first.meanTheta << " -> " << last.meanTheta << " K, liquid "
                          << first.liquid << " -> " << last.liquid << ", vapor " << first.vapor << " -> " << last.vapor
                          << " (w, v as kg at microphysics.water_unit = 1 kg/m^3)\n";
            }
            std::cout << std::left << std::setw(18) << "stage" << std::right << std::setw(12) << "total ms"
                      << std::setw(10) << "calls" << std::setw(14) << "ms/step\n";
            for (const auto& kv : sum.times.ms)
                std::cout << std::left << std::setw(18) << kv.first << std::right << std::setw(12) << std::fixed
                          << std::setprecision(1) << kv.second << std::setw(10) << sum.times.calls.at(kv.first)
                          << std::setw(13) << std::setprecision(3) << (steps ? kv.second / steps : 0.0) << "\n";
        }
        return 0;
    };
}

}  // namespace cloudmorph
