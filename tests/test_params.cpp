// The parameter table: defaults valid, ranges enforced, unknown names get a suggestion;
// `cloudmorph params` in text, JSON and Markdown.
#include <catch2/catch.hpp>

#include <algorithm>
#include <sstream>

#include <nlohmann/json.hpp>

#include "libcloud/core/error.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/simulation.h"
#include "testutil.h"

using namespace cloud;

TEST_CASE("Every default is valid and documented", "[params]") {
    ParamSet p;
    for (const auto& info : paramTable()) {
        INFO(info.name);
        CHECK_FALSE(info.help.empty());
        CHECK_FALSE(info.unit.empty());
        CHECK_NOTHROW(p.set(info.name, info.defaultValue));
        CHECK(p.isDefault(info.name));
    }
}

TEST_CASE("The paper's constants are the defaults", "[params]") {
    ParamSet p;
    CHECK(p.getFloat("control.alpha") == 0.16);
    CHECK(p.getFloat("control.beta") == 0.76);
    CHECK(p.getFloat("phase.eta") == 0.1);
    CHECK(p.getFloat("phase.kc") == 0.6);
    CHECK(p.getFloat("phase.kv") == 0.8);
    CHECK(p.getFloat("particles.mass") == 5.12e-5);
    CHECK(p.getFloat("fluid.rest_density") == 1.0);
}

TEST_CASE("Values are checked against kind and range, with the key in the message", "[params]") {
    ParamSet p;
    CHECK_THROWS_WITH(p.set("control.alpha", "-1", "scene.json"),
                      Catch::StartsWith("scene.json: 'control.alpha' = '-1': expected a number in [0, 10000] m/s^2"));
    CHECK_THROWS_WITH(p.set("fluid.iterations", "2.5"),
                      Catch::Contains("'fluid.iterations' = '2.5': expected an integer"));
    CHECK_THROWS_WITH(p.set("control.sigmoid", "relu"), Catch::Contains("expected one of tanh|logistic"));
    CHECK_THROWS_WITH(p.set("fluid.scorr", "maybe"), Catch::Contains("expected true or false"));
    CHECK_THROWS_WITH(p.set("fps", "nan"), Catch::Contains("expected a finite number"));
    CHECK_THROWS_AS(p.set("fps", "1e999"), ValueError);
    p.setAssignment("fluid.iterations=8");
    CHECK(p.getInt("fluid.iterations") == 8);
    CHECK_FALSE(p.isDefault("fluid.iterations"));
}

TEST_CASE("Unknown names suggest the nearest known one", "[params]") {
    ParamSet p;
    CHECK_THROWS_WITH(p.set("control.alpah", "1"), Catch::Contains("did you mean 'control.alpha'"));
    CHECK_THROWS_WITH(p.set("iterations", "1"), Catch::Contains("did you mean 'fluid.iterations'"));
    CHECK(editDistance("kitten", "sitting") == 3);
}

namespace {

// The rows of `cloudmorph params` text split at the header's column starts.
std::vector<std::vector<std::string>> splitAtHeader(const std::string& text, std::vector<std::size_t>& starts) {
    std::istringstream is(text);
    std::string header, line;
    std::getline(is, header);
    starts = {0};
    for (const char* col : {"unit", "default", "range", "help"}) starts.push_back(header.find(col));
    std::vector<std::vector<std::string>> rows;
    while (std::getline(is, line)) {
        std::vector<std::string> cells;
        for (std::size_t c = 0; c < starts.size(); ++c) {
            std::string cell =
                c + 1 < starts.size() ? line.substr(starts[c], starts[c + 1] - starts[c]) : line.substr(starts[c]);
            cell.erase(cell.find_last_not_of(' ') + 1);
            cells.push_back(cell);
        }
        // Two spaces before every column start: no two columns ever touch.
        for (std::size_t c = 1; c < starts.size(); ++c) cells.push_back(line.substr(starts[c] - 2, 2));
        rows.push_back(cells);
    }
    return rows;
}

}  // namespace

TEST_CASE("cloudmorph params: every column starts two spaces after the longest entry before it", "[params][cli]") {
    auto r = testutil::runCli("params");
    REQUIRE(r.exitCode == 0);
    std::vector<std::size_t> starts;
    const auto rows = splitAtHeader(r.out, starts);
    REQUIRE(rows.size() == paramTable().size());
    std::size_t longestName = 0, longestUnit = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        const ParamInfo& p = paramTable()[i];
        INFO(p.name);
        CHECK(rows[i][0] == p.name);
        CHECK(rows[i][1] == p.unit);
        CHECK(rows[i][2] == p.defaultValue);
        CHECK(rows[i][4] == p.help);
        for (std::size_t c = 5; c < rows[i].size(); ++c) CHECK(rows[i][c] == "  ");
        longestName = std::max(longestName, p.name.size());
        longestUnit = std::max(longestUnit, p.unit.size());
    }
    // The long entries that ran into the next column in fixed widths are in the table.
    CHECK(findParam("control.medial_threshold") != nullptr);
    CHECK(starts[1] == longestName + 2);
    CHECK(starts[2] == starts[1] + longestUnit + 2);
    // A prefix narrows the rows and the columns with them.
    auto c = testutil::runCli("params control.alpha");
    REQUIRE(c.exitCode == 0);
    CHECK(c.out.substr(0, c.out.find('\n')) == "name           unit   default  range       help");
}

TEST_CASE("cloudmorph params --format json and markdown list the same table", "[params][cli]") {
    auto j = testutil::runCli("params --format json");
    REQUIRE(j.exitCode == 0);
    const auto list = nlohmann::json::parse(j.out);
    REQUIRE(list.is_array());
    REQUIRE(list.size() == paramTable().size());
    for (std::size_t i = 0; i < list.size(); ++i) {
        const ParamInfo& p = paramTable()[i];
        INFO(p.name);
        CHECK(list[i].at("name") == p.name);
        CHECK(list[i].at("unit") == p.unit);
        CHECK(list[i].at("default") == p.defaultValue);
        CHECK(list[i].at("help") == p.help);
        if (p.kind == ParamKind::Choice) CHECK(list[i].at("choices").get<std::vector<std::string>>() == p.choices);
        if (p.kind == ParamKind::Float) CHECK(list[i].at("max").get<double>() == p.max);
    }
    auto m = testutil::runCli("params --format markdown control.sigmoid");
    REQUIRE(m.exitCode == 0);
    CHECK(m.out ==
          "| name | unit | default | range | help |\n"
          "|---|---|---|---|---|\n"
          "| `control.sigmoid` | 1 | tanh | tanh\\|logistic | " +
              findParam("control.sigmoid")->help + " |\n");
    auto all = testutil::runCli("params --format markdown");
    REQUIRE(all.exitCode == 0);
    CHECK(std::size_t(std::count(all.out.begin(), all.out.end(), '\n')) == paramTable().size() + 2);
}

TEST_CASE("cloudmorph params --format: an unknown format names the option and the accepted values", "[params][cli]") {
    auto r = testutil::runCli("params --format yaml");
    CHECK(r.exitCode == 1);
    CHECK(r.out.empty());
    CHECK(r.err == "cloudmorph: error: --format: unknown format 'yaml' (expected text, json or markdown)\n");
    CHECK_THROWS_WITH(parseParamFormat("Text"), "--format: unknown format 'Text' (expected text, json or markdown)");
    CHECK(parseParamFormat("markdown") == ParamFormat::Markdown);
}

TEST_CASE("Every choice the table lists for a setting's key is handled by SimSettings::fromParams", "[params]") {
    // The keys read into enums and flags: a choice added to the table without the code to
    // read it is an error naming the key, not a silent fallback (this test then fails).
    for (const char* key : {"fluid.calibrate", "fluid.constraint", "control.controller", "control.sigmoid",
                            "control.flip", "control.rest_profile", "control.damping_speed", "control.approach"}) {
        const cloud::ParamInfo* info = cloud::findParam(key);
        REQUIRE(info);
        REQUIRE(info->choices.size() >= 2);
        for (const std::string& choice : info->choices) {
            cloud::ParamSet p;
            p.set(key, choice);
            INFO(key << " = " << choice);
            CHECK_NOTHROW(cloud::SimSettings::fromParams(p));
        }
    }
    // Distinct choices give distinct settings.
    cloud::ParamSet a, b;
    a.set("control.flip", "inside"), b.set("control.flip", "none");
    CHECK(cloud::SimSettings::fromParams(a).control.flip != cloud::SimSettings::fromParams(b).control.flip);
    a.set("control.approach", "arrive"), b.set("control.approach", "printed");
    CHECK(cloud::SimSettings::fromParams(a).control.approach != cloud::SimSettings::fromParams(b).control.approach);
}
