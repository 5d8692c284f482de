// Scene files: keys, types, paths; and every bad scene rejected with a clear message, a
// non-zero exit, and no output directory.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "libcloud/core/error.h"
#include "libcloud/scene/scene.h"
#include "libcloud/geometry/shapes.h"
#include "testutil.h"

using namespace cloud;
using testutil::runCli;

TEST_CASE("A scene parses into parameters, sources and a target timeline", "[scene]") {
    Scene s = parseScene(R"({
        "particles": {"spacing": 0.04, "seed": 3},
        "sources": [{"mesh": "a.obj", "scale": 2.0, "translate": [1, 0, 0]}, {"box": {"min": [0,0,0], "max": [1,1,1]}}],
        "targets": [{"frame": 0, "mesh": "b.obj"}, {"frame": 30, "vdb": "c.vdb"}],
        "frames": 120, "fps": 24, "control": {"alpha": 0.2}, "output": {"dir": "o", "name": "n"} })",
                         "/scenes/x.json");
    CHECK(s.params.getFloat("particles.spacing") == 0.04);
    CHECK(s.params.getInt("particles.seed") == 3);
    CHECK(s.params.getInt("frames") == 120);
    CHECK(s.params.getFloat("fps") == 24);
    CHECK(s.params.getFloat("control.alpha") == Approx(0.2));
    REQUIRE(s.sources.size() == 2);
    CHECK(s.sources[0].kind == ShapeSpec::Kind::Mesh);
    CHECK(s.sources[0].path == "/scenes/a.obj");
    CHECK(s.sources[0].placement.scale == 2.0);
    CHECK(s.sources[1].kind == ShapeSpec::Kind::Box);
    REQUIRE(s.targets.size() == 2);
    CHECK(s.targets[1].frame == 30);
    CHECK(s.targets[1].shape.kind == ShapeSpec::Kind::Vdb);
    CHECK(s.targets[1].shape.path == "/scenes/c.vdb");
}

TEST_CASE("Shape paths expand ${VAR} and ${VAR:-default} from the environment at load time", "[scene]") {
    const std::string text = R"({"sources": [{"mesh": "${CLOUD_TEST_MESHES:-../m}/a.obj"}],
        "targets": [{"frame": 0, "vdb": "${CLOUD_TEST_MESHES}/b.vdb"}], "frames": 1})";
    ::unsetenv("CLOUD_TEST_MESHES");
    CHECK_THROWS_WITH(parseScene(text, "/scenes/x.json"),
                      "/scenes/x.json: targets[0].vdb: environment variable CLOUD_TEST_MESHES is not set (in "
                      "'${CLOUD_TEST_MESHES}/b.vdb')");
    ::setenv("CLOUD_TEST_MESHES", "/data/meshes", 1);
    Scene s = parseScene(text, "/scenes/x.json");
    CHECK(s.sources[0].path == "/data/meshes/a.obj");
    CHECK(s.targets[0].shape.path == "/data/meshes/b.vdb");
    // Unset, the default is taken relative to the scene file like any path.
    ::setenv("CLOUD_TEST_MESHES", "", 1);
    CHECK(parseScene(R"({"sources": [{"mesh": "${CLOUD_TEST_MESHES:-../m}/a.obj"}],
        "targets": [{"frame": 0, "box": {"min": [0,0,0], "max": [1,1,1]}}], "frames": 1})",
                     "/scenes/x.json")
              .sources[0]
              .path == "/m/a.obj");
    ::unsetenv("CLOUD_TEST_MESHES");
    CHECK_THROWS_WITH(parseScene(R"({"sources": [{"mesh": "${CLOUD_TEST_MESHES/a.obj"}],
        "targets": [{"frame": 0, "box": {"min": [0,0,0], "max": [1,1,1]}}], "frames": 1})",
                                 "/scenes/x.json"),
                      Catch::Contains("'${' without '}'"));
}

TEST_CASE("Bad scene text is rejected with the file, the key or the line", "[scene][bad-input]") {
    const std::string ok = R"("sources": [{"box": {"min": [0,0,0], "max": [1,1,1]}}], "targets": [{"mesh": "t.obj"}])";
    struct Case {
        std::string text, expect;
    };
    const Case cases[] = {
        {"{\n  \"frames\": 10,\n  \"fps\": ,\n}", "s.json:3:10: malformed JSON"},
        {"{" + ok + ", \"particles\": {\"spacng\": 0.1}}",
         "s.json: unknown key 'particles.spacng' (did you mean 'particles.spacing'?)"},
        {"{" + ok + ", \"frames\": \"ten\"}", "s.json: key 'frames': expected an integer, got a string"},
        {"{" + ok + ", \"particles\": {\"spacing\": -0.1}}",
         "'particles.spacing' = '-0.1': expected a number in [0, 100] m"},
        {"{" + ok + ", \"frames\": 10, \"targets\": [{\"mesh\": \"a.obj\"}, {\"frame\": 20, \"mesh\": \"b.obj\"}]}",
         "targets[1].frame: target switch at frame 20 is beyond 'frames' = 10"},
        {"{" + ok + ", \"sources\": []}", "key 'sources': expected a non-empty array"},
        {R"({"sources": [{"box": {"min": [0,0,0], "max": [1,1,1]}, "scael": 2}], "targets": [{"mesh": "t.obj"}]})",
         "sources[0]: unknown key 'scael' (did you mean 'scale'?)"},
        {R"({"sources": [{"box": {"min": [0,0,0], "max": [1,1]}}], "targets": [{"mesh": "t.obj"}]})",
         "sources[0].box.max: expected an array of 3 numbers"},
        {"[1, 2]", "s.json: expected a JSON object at the top level"},
    };
    for (const auto& c : cases) {
        INFO(c.text);
        CHECK_THROWS_WITH(parseScene(c.text, "s.json"), Catch::Contains(c.expect));
    }
}

TEST_CASE("simulate rejects bad scenes: message, non-zero exit, no output directory", "[scene][cli][bad-input]") {
    testutil::TempDir dir("scene");
    writeObj(makeIcosphere(0.3f, 2), dir / "ball.obj");
    using testutil::writeText;
    const std::string src = R"("sources": [{"mesh": "ball.obj"}])";
    writeText(dir / "malformed.json", "{\n \"frames\": 3\n \"fps\": 30 }");
    writeText(dir / "unknown.json", "{" + src + R"(, "targets": [{"mesh": "ball.obj"}], "contrl": {"alpha": 1}})");
    writeText(dir / "type.json", "{" + src + R"(, "targets": [{"mesh": "ball.obj"}], "fps": [30]})");
    writeText(dir / "spacing.json",
              "{" + src + R"(, "targets": [{"mesh": "ball.obj"}], "particles": {"spacing": -1}})");
    writeText(dir / "missing.json", "{" + src + R"(, "targets": [{"mesh": "nothere.obj"}], "frames": 2})");
    writeText(dir / "switch.json",
              "{" + src + R"(, "targets": [{"mesh": "ball.obj"}, {"frame": 50, "mesh": "ball.obj"}], "frames": 5})");
    struct Case {
        std::string file, expect;
    };
    const Case cases[] = {
        {"malformed.json", "malformed.json:3:6: malformed JSON (syntax error while parsing object"},
        {"unknown.json", "unknown key 'contrl.alpha' (did you mean 'control.alpha'?)"},
        {"type.json", "key 'fps': expected a number in 1/s, got an array"},
        {"spacing.json", "'particles.spacing' = '-1': expected a number in [0, 100] m"},
        {"missing.json", "nothere.obj': no such file"},
        {"switch.json", "target switch at frame 50 is beyond 'frames' = 5"},
        {"absent.json", "absent.json': no such scene file"},
    };
    for (const auto& c : cases) {
        const std::string out = dir / ("out-" + c.file);
        auto r = runCli("simulate '" + (dir / c.file) + "' -o '" + out + "' -q");
        INFO(c.file << ": " << r.err);
        CHECK(r.exitCode != 0);
        CHECK_THAT(r.err, Catch::StartsWith("cloudmorph: error: ") && Catch::Contains(c.expect));
        CHECK_FALSE(std::filesystem::exists(out));
    }
    // --set goes through the same table.
    auto r = runCli("simulate '" + (dir / "missing.json") + "' -o '" + (dir / "o2") + "' --set control.alpah=1");
    CHECK(r.exitCode != 0);
    CHECK_THAT(r.err, Catch::Contains("--set: unknown parameter 'control.alpah' (did you mean 'control.alpha'?"));
}

TEST_CASE("simulate writes a 4-digit VDB sequence with metrics in one-line mode", "[scene][cli]") {
    testutil::TempDir dir("simcli");
    writeObj(makeIcosphere(0.25f, 2), dir / "ball.obj");
    auto r = runCli(
        "simulate --source '" + (dir / "ball.obj") +
        R"(' --target '{"box": {"min": [-0.2,-0.2,-0.2], "max": [0.2,0.2,0.2]}}' --frames 3 --spacing 0.05 -o ')" +
        (dir / "out") + "' --set sdf.resolution=32");
    INFO(r.err);
    REQUIRE(r.exitCode == 0);
    for (int f = 0; f <= 3; ++f) CHECK(std::filesystem::exists(dir / ("out/cloud.000" + std::to_string(f) + ".vdb")));
    const std::string csv = testutil::slurp(dir / "out/metrics.csv");
    CHECK_THAT(csv, Catch::StartsWith("frame,time_s,count,mean_density,frac_below,frac_above,mean_momentum"));
    CHECK(std::count(csv.begin(), csv.end(), '\n') == 5);
    CHECK(std::filesystem::exists(dir / "out/metrics.jsonl"));
    CHECK_THAT(r.out, Catch::Contains("stage") && Catch::Contains("pbf") && Catch::Contains("neighbors"));
    // The stage columns are the union of the frames' stages (frame 0 runs no PBF), every row
    // has the header's cells, and a frame's stage time is the one its JSON line holds.
    auto cells = [](const std::string& line) {
        std::vector<std::string> out(1);
        for (char ch : line)
            if (ch == ',')
                out.emplace_back();
            else
                out.back().push_back(ch);
        return out;
    };
    std::istringstream rows(csv), json(testutil::slurp(dir / "out/metrics.jsonl"));
    std::string line;
    std::getline(rows, line);
    const std::vector<std::string> header = cells(line);
    const auto pbf = std::find(header.begin(), header.end(), "ms_pbf");
    REQUIRE(pbf != header.end());
    for (int f = 0; f <= 3; ++f) {
        INFO("frame " << f);
        REQUIRE(std::getline(rows, line));
        const std::vector<std::string> row = cells(line);
        CHECK(row.size() == header.size());
        REQUIRE(std::getline(json, line));
        const std::size_t at = line.find("\"pbf\":");
        const std::string inJson =
            at == std::string::npos ? "0" : line.substr(at + 6, line.find_first_of(",}", at) - at - 6);
        CHECK(row[pbf - header.begin()] == inJson);
        CHECK((f == 0) == (at == std::string::npos));
    }
}
