// Checkpoint and resume: a stopped run continues to the very same frames, voxel for voxel;
// a checkpoint from another scene or version is refused; a SIGINT stops cleanly.
#include <catch2/catch.hpp>

#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "libcloud/core/error.h"
#include "libcloud/core/hash.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/simulation.h"
#include "testutil.h"
#include "vdb/grid_io.h"
#include "vdb/run_scene.h"

using namespace cloud;
using testutil::runCli;

namespace {

Scene growth(int frames) {
    Scene sc;
    sc.sources = {ShapeSpec::box(Vec3f(-0.2f, 0, -0.2f), Vec3f(0.2f, 0.3f, 0.2f))};
    sc.targets = {TargetSpec::at(0, ShapeSpec::sphere(Vec3f(0, 0.25f, 0), 0.32f)),
                  TargetSpec::at(9, ShapeSpec::sphere(Vec3f(0.1f, 0.25f, 0), 0.32f))};
    sc.params.set("frames", std::to_string(frames));
    sc.params.set("particles.spacing", "0.05");
    sc.params.set("particles.jitter", "0.1");
    sc.params.set("sdf.resolution", "32");
    sc.params.set("output.checkpoint_every", "4");
    return sc;
}

// Same grids, transforms and every voxel value (contents, not file bytes: fresh UUIDs).
std::size_t differingVoxels(const std::string& a, const std::string& b) {
    auto ga = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids(a).at(0));
    auto gb = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids(b).at(0));
    if (!ga || !gb || ga->transform() != gb->transform() || ga->activeVoxelCount() != gb->activeVoxelCount())
        return ~std::size_t(0);
    std::size_t d = 0;
    auto acc = gb->getConstAccessor();
    for (auto it = ga->cbeginValueOn(); it; ++it)
        d += !acc.isValueOn(it.getCoord()) || acc.getValue(it.getCoord()) != *it;
    return d;
}

}  // namespace

TEST_CASE("A stopped run resumes to the same frames, voxel for voxel (phase transitions on)", "[checkpoint]") {
    testutil::TempDir dir("ckpt");
    RunOptions whole;
    whole.outDir = dir / "whole";
    RunSummary ref = runScene(growth(14), whole);
    REQUIRE(ref.condensation);

    RunOptions part;
    part.outDir = dir / "part";
    part.stopAfterFrame = 6;  // the path a SIGINT takes, at a known frame
    CHECK_THROWS_AS(runScene(growth(14), part), Interrupted);
    CHECK(std::filesystem::exists(checkpointPath(dir / "part")));
    CHECK_FALSE(std::filesystem::exists(framePath(dir / "part", "cloud", 7)));
    RunOptions again;
    again.outDir = dir / "part";
    again.resume = true;
    RunSummary res = runScene(growth(14), again);
    REQUIRE(res.frames.size() == ref.frames.size());
    for (int f = 0; f <= 14; ++f) {
        INFO("frame " << f);
        CHECK(differingVoxels(framePath(dir / "whole", "cloud", f), framePath(dir / "part", "cloud", f)) == 0);
        CHECK(res.frames[f].metrics.count == ref.frames[f].metrics.count);
        CHECK(res.frames[f].metrics.air == ref.frames[f].metrics.air);
        CHECK(res.frames[f].metrics.meanMomentum == ref.frames[f].metrics.meanMomentum);
    }
    // The scene recorded in the checkpoint is the scene.
    Scene back = sceneFromCheckpoint(dir / "part");
    CHECK(sceneToJson(back) == sceneToJson(growth(14)));
}

TEST_CASE("A run asks its interrupter after each frame and stops with a checkpoint where it says so", "[checkpoint]") {
    testutil::TempDir dir("ckint");
    RunOptions o;
    o.outDir = dir / "run";
    int asked = 0;
    o.wasInterrupted = [&] { return ++asked == 3; };
    CHECK_THROWS_AS(runScene(growth(10), o), Interrupted);
    CHECK(asked == 3);
    CHECK(std::filesystem::exists(checkpointPath(dir / "run")));
    CHECK(std::filesystem::exists(framePath(dir / "run", "cloud", 3)));
    CHECK_FALSE(std::filesystem::exists(framePath(dir / "run", "cloud", 4)));
}

TEST_CASE("A stopped control-particles run resumes with its control set, not a new one", "[checkpoint][controllers]") {
    // The set is sampled from the cloud once per target (libcloud/control/controllers.h); sampled again
    // from the resumed cloud it would differ, and so would every frame after the resume. The
    // target switches at frame 9, after the stop: the set is rebuilt then, as in the whole run.
    Scene sc = growth(12);
    sc.params.set("control.controller", "control-particles");
    testutil::TempDir dir("ckcp");
    RunOptions whole;
    whole.outDir = dir / "whole";
    RunSummary ref = runScene(sc, whole);
    RunOptions part;
    part.outDir = dir / "part";
    part.stopAfterFrame = 5;
    CHECK_THROWS_AS(runScene(sc, part), Interrupted);
    RunOptions again;
    again.outDir = dir / "part";
    again.resume = true;
    RunSummary res = runScene(sc, again);
    REQUIRE(res.frames.size() == ref.frames.size());
    for (int f = 6; f <= 12; ++f) {
        INFO("frame " << f);
        CHECK(res.frames[f].metrics.count == ref.frames[f].metrics.count);
        CHECK(res.frames[f].metrics.meanMomentum == ref.frames[f].metrics.meanMomentum);
        CHECK(res.frames[f].metrics.meanDensity == ref.frames[f].metrics.meanDensity);
        CHECK(differingVoxels(framePath(dir / "whole", "cloud", f), framePath(dir / "part", "cloud", f)) == 0);
    }
}

TEST_CASE("A checkpoint from another scene, version or file is refused", "[checkpoint][bad-input]") {
    testutil::TempDir dir("ckbad");
    RunOptions o;
    o.outDir = dir / "run";
    o.stopAfterFrame = 2;
    CHECK_THROWS_AS(runScene(growth(10), o), Interrupted);
    RunOptions r = o;
    r.stopAfterFrame = -1;
    r.resume = true;
    Scene other = growth(10);
    other.params.set("control.alpha", "0.2");
    CHECK_THROWS_WITH(runScene(other, r), Catch::Contains("the checkpoint is from another scene"));
    // A longer run of the same scene may continue it (frames are not part of its identity).
    CHECK_NOTHROW(runScene(growth(12), r));
    // Another version: patch the version string.
    const std::string path = checkpointPath(dir / "run");
    std::string bytes = testutil::slurp(path);
    auto at = bytes.find("cloudmorph ");
    REQUIRE(at != std::string::npos);
    bytes[at + 11] = '9';
    testutil::writeText(path, bytes);
    CHECK_THROWS_WITH(sceneFromCheckpoint(dir / "run"), Catch::Contains("a checkpoint resumes only with the version"));
    testutil::writeText(path, "garbage");
    CHECK_THROWS_WITH(sceneFromCheckpoint(dir / "run"), Catch::Contains("not a cloudmorph checkpoint"));
    CHECK_THROWS_WITH(sceneFromCheckpoint(dir / "nowhere"), Catch::Contains("no checkpoint to resume from"));
}

TEST_CASE("A checkpoint written before a parameter existed resumes where the scene keeps its default", "[checkpoint]") {
    const Scene sc = growth(10);
    const std::string key = "control.rest_share";  // any parameter; the record drops it
    nlohmann::json rec = nlohmann::json::parse(sceneToJson(sc));
    REQUIRE(rec["params"].contains(key));
    rec["params"].erase(key);
    CHECK(sameScene(sc, sceneToJson(sc)));
    CHECK(sameScene(sc, rec.dump()));
    Scene longer = sc;
    longer.params.set("frames", "20");
    CHECK(sameScene(longer, rec.dump()));
    Scene set = sc;
    set.params.set(key, "0.5");
    CHECK_FALSE(sameScene(set, rec.dump()));
    Scene other = sc;
    other.params.set("control.alpha", "0.2");
    CHECK_FALSE(sameScene(other, rec.dump()));
    nlohmann::json unknown = rec;
    unknown["params"]["control.gone"] = "1";  // a parameter this version does not have
    CHECK_FALSE(sameScene(sc, unknown.dump()));
    nlohmann::json moved = rec;
    moved["sources"][0]["min"][0] = -0.3;
    CHECK_FALSE(sameScene(sc, moved.dump()));
    CHECK_FALSE(sameScene(sc, "not json"));

    // End to end: a checkpoint whose record lacks the key (as an earlier build wrote it)
    // resumes with the scene, and alone; with the key set otherwise it is refused.
    testutil::TempDir dir("ckold");
    RunOptions o;
    o.outDir = dir / "run";
    o.stopAfterFrame = 2;
    CHECK_THROWS_AS(runScene(growth(10), o), Interrupted);
    const std::string path = checkpointPath(dir / "run");
    std::string bytes = testutil::slurp(path);
    const std::string was = sceneToJson(growth(10)), now = rec.dump();
    const auto at = bytes.find(was);
    REQUIRE(at != std::string::npos);
    REQUIRE(at >= 8);
    {  // the record's hash as sceneHash makes it (what the patch below redoes for `now`)
        nlohmann::json w0 = nlohmann::json::parse(was);
        w0["params"]["frames"] = "0";
        Fnv1a hw;
        hw.bytes(w0.dump());
        uint64_t stored = 0;
        std::memcpy(&stored, &bytes[at + was.size()], sizeof stored);
        REQUIRE(stored == hw.value);
    }
    const uint64_t n = now.size();
    bytes.replace(at, was.size(), now);
    std::memcpy(&bytes[at - 8], &n, sizeof n);  // the record's length before it
    // ... and the hash after it, of the record as that build made it (frames 0: sceneHash).
    nlohmann::json rec0 = rec;
    rec0["params"]["frames"] = "0";
    Fnv1a h;
    h.bytes(rec0.dump());
    std::memcpy(&bytes[at + now.size()], &h.value, sizeof h.value);
    testutil::writeText(path, bytes);
    RunOptions r = o;
    r.stopAfterFrame = -1;
    r.resume = true;
    CHECK_THROWS_WITH(runScene(set, r), Catch::Contains("the checkpoint is from another scene"));
    const Scene alone = sceneFromCheckpoint(dir / "run");
    const RunSummary done = runScene(alone, r);
    CHECK(done.frames.size() == 11);
}

TEST_CASE("A state saved without microphysics does not load into a simulation with it", "[checkpoint][bad-input]") {
    auto sim = [](const char* kessler) {
        ParamSet p;
        p.set("particles.spacing", "0.05");
        p.set("microphysics.kessler", kessler);
        ParticleStore P;
        for (int i = 0; i < 20; ++i) P.x.push_back(Vec3f(0.05f * float(i), 0, 0));
        return std::make_unique<Simulation>(SimSettings::fromParams(p), std::move(P));
    };
    std::stringstream without, with;
    sim("off")->saveState(without);
    sim("on")->saveState(with);
    auto on = sim("on");
    on->advanceFrame();
    const std::vector<Vec3f> before = on->particles().x;
    CHECK_THROWS_WITH(on->loadState(without), "checkpoint: saved with microphysics.kessler off, the scene has it on");
    const std::vector<Vec3f>& after = on->particles().x;  // a refused state leaves the simulation as it was
    REQUIRE(after.size() == before.size());
    CHECK(std::memcmp(after.data(), before.data(), before.size() * sizeof(Vec3f)) == 0);
    CHECK(on->hasThetaBuffer());
    CHECK_THROWS_WITH(sim("off")->loadState(with),
                      "checkpoint: saved with microphysics.kessler on, the scene has it off");
    std::stringstream again(with.str());
    CHECK_NOTHROW(sim("on")->loadState(again));
}

TEST_CASE("SIGINT stops the CLI after a frame with a checkpoint: --resume DIR finishes it identically",
          "[checkpoint][cli]") {
    testutil::TempDir dir("sigint");
    // A resumed run keeps the arrival plan it started with (from how many frames the shot
    // had), so the target names its arrival frame and the shot has no settle: the run
    // stopped in a shot of 100000 frames plans as the straight one of 12 does.
    testutil::writeText(dir / "scene.json", R"({"particles": {"spacing": 0.05}, "sdf": {"resolution": 32},
        "control": {"settle_time": 0}, "output": {"checkpoint_every": 0},
        "sources": [{"sphere": {"center": [0, 0, 0], "radius": 0.3}}],
        "targets": [{"frame": 0, "arrive": 12, "box": {"min": [-0.25, -0.25, -0.25], "max": [0.25, 0.25, 0.25]}}]})");
    const std::string common = " '" + (dir / "scene.json") + "' -q";
    // Run long, signal once frame 3 exists, then resume only to frame 12.
    const std::string script =
        "'" + std::string(CLOUD_CLI) + "' simulate" + common + " --frames 100000 -o '" + (dir / "a") +
        "' & pid=$!; for i in $(seq 1 1500); do [ -f '" + (dir / "a/cloud.0003.vdb") +
        "' ] && break; sleep 0.02; done; kill -INT $pid; wait $pid; echo $? > '" + (dir / "rc") + "'";
    testutil::writeText(dir / "run.sh", script);
    REQUIRE(std::system(("bash '" + (dir / "run.sh") + "'").c_str()) == 0);
    CHECK(std::stoi(testutil::slurp(dir / "rc")) == 130);
    REQUIRE(std::filesystem::exists(checkpointPath(dir / "a")));
    auto r = runCli("simulate --resume '" + (dir / "a") + "' --frames 12 -q");
    INFO(r.err);
    REQUIRE(r.exitCode == 0);
    auto w = runCli("simulate" + common + " --frames 12 -o '" + (dir / "b") + "'");
    REQUIRE(w.exitCode == 0);
    for (int f : {4, 8, 12})
        CHECK(differingVoxels(framePath(dir / "a", "cloud", f), framePath(dir / "b", "cloud", f)) == 0);
}
