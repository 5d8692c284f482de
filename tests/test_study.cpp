// The study: a grid of settings, each an independent run, summarised with the Pareto front;
// the job list and the merge give the same table as running in-process.
#include <catch2/catch.hpp>

#include "libcloud/core/error.h"
#include "libcloud/core/plot.h"
#include "libcloud/geometry/shapes.h"
#include "testutil.h"
#include "vdb/study.h"

using namespace cloud;

TEST_CASE("Variations parse against the parameter table and span every combination", "[study]") {
    auto v = parseVariation("fluid.iterations=1,2,4");
    CHECK(v.first == "fluid.iterations");
    CHECK(v.second == std::vector<std::string>{"1", "2", "4"});
    CHECK_THROWS_WITH(parseVariation("fluid.iteratons=1"), Catch::Contains("did you mean 'fluid.iterations'"));
    CHECK_THROWS_WITH(parseVariation("fluid.iterations=1,x"), Catch::Contains("expected an integer"));
    CHECK_THROWS_WITH(parseVariation("fluid.iterations"), Catch::Contains("expected key=v1,v2"));
    auto g = settingGrid({v, parseVariation("fluid.substeps=1,2")});
    REQUIRE(g.size() == 6);
    CHECK(g[0] == std::vector<std::string>{"fluid.iterations=1", "fluid.substeps=1"});
    CHECK(g[5] == std::vector<std::string>{"fluid.iterations=4", "fluid.substeps=2"});
}

TEST_CASE("The Pareto front keeps exactly the rows no other row beats on both time and IoU", "[study]") {
    std::vector<StudyRow> rows(4);
    rows[0].msFrame = 1, rows[0].finalIou = 0.5;
    rows[1].msFrame = 2, rows[1].finalIou = 0.8;
    rows[2].msFrame = 3, rows[2].finalIou = 0.7;  // beaten by row 1
    rows[3].msFrame = 4, rows[3].finalIou = 0.9;
    markPareto(rows);
    CHECK(rows[0].pareto);
    CHECK(rows[1].pareto);
    CHECK_FALSE(rows[2].pareto);
    CHECK(rows[3].pareto);
}

TEST_CASE("A study runs every setting: its job list and merge give the same table", "[study][cli]") {
    testutil::TempDir dir("study");
    writeObj(makeIcosphere(0.25f, 2), dir / "ball.obj");
    testutil::writeText(dir / "scene.json", R"({"sources": [{"mesh": "ball.obj"}],
        "targets": [{"box": {"min": [-0.2,-0.2,-0.2], "max": [0.2,0.2,0.2]}}],
        "particles": {"spacing": 0.05}, "sdf": {"resolution": 32}, "frames": 6})");
    auto r = testutil::runCli("study '" + (dir / "scene.json") +
                              "' --vary fluid.iterations=1,4 --vary fluid.substeps=1,2 -o '" + (dir / "s") + "'");
    INFO(r.err);
    REQUIRE(r.exitCode == 0);
    Table t = readCsv(dir / "s/study.csv");
    REQUIRE(t.rows.size() == 4);
    CHECK(t.column("final_iou") >= 0);
    CHECK(t.column("ms_pbf") >= 0);
    int front = 0;
    for (const auto& row : t.rows) front += int(row[t.column("pareto")]);
    CHECK(front >= 1);
    CHECK(std::filesystem::exists(dir / "s/study.svg"));
    // The job list: one shell command per setting, then a merge.
    auto jobs =
        testutil::runCli("study '" + (dir / "scene.json") +
                         "' --vary fluid.iterations=1,4 --vary fluid.substeps=1,2 -o '" + (dir / "j") + "' --jobs");
    REQUIRE(jobs.exitCode == 0);
    std::stringstream ss(jobs.out);
    int lines = 0;
    for (std::string line; std::getline(ss, line);)
        if (line.rfind("mkdir", 0) == 0) {
            ++lines;
            REQUIRE(std::system(line.c_str()) == 0);
        }
    CHECK(lines == 4);
    auto m = testutil::runCli("study --merge '" + (dir / "j") + "'");
    REQUIRE(m.exitCode == 0);
    Table u = readCsv(dir / "j/study.csv");
    REQUIRE(u.rows.size() == 4);
    // Same physics either way (timings differ): final IoU and particle counts agree.
    for (std::size_t k = 0; k < 4; ++k) {
        CHECK(u.rows[k][u.column("final_iou")] == t.rows[k][t.column("final_iou")]);
        CHECK(u.rows[k][u.column("particles")] == t.rows[k][t.column("particles")]);
    }
}
