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
#include "vdb/mesh_to_sdf.h"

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
    CHECK_THROWS_WITH(p.set("fluid.surface_rest", "1.5"),
                      Catch::Contains("'fluid.surface_rest' = '1.5': expected a number in [0, 1] rho0"));
    CHECK_THROWS_WITH(p.set("control.surface_steer", "sideways"),
                      Catch::Contains("'control.surface_steer' = 'sideways': expected one of guide|inward"));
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
    // The same for the phase settings.
    for (const char* key : {"phase.condensed_water", "phase.rest_profile", "phase.budget"}) {
        const cloud::ParamInfo* info = cloud::findParam(key);
        REQUIRE(info);
        for (const std::string& choice : info->choices) {
            cloud::ParamSet p;
            p.set(key, choice);
            INFO(key << " = " << choice);
            CHECK_NOTHROW(cloud::phaseSettingsFromParams(p, cloud::SimSettings::fromParams(p)));
        }
    }
    // Distinct choices give distinct settings.
    cloud::ParamSet a, b;
    a.set("control.flip", "inside"), b.set("control.flip", "none");
    CHECK(cloud::SimSettings::fromParams(a).control.flip != cloud::SimSettings::fromParams(b).control.flip);
    a.set("control.approach", "arrive"), b.set("control.approach", "printed");
    CHECK(cloud::SimSettings::fromParams(a).control.approach != cloud::SimSettings::fromParams(b).control.approach);
}

TEST_CASE("A settings struct built without a ParamSet holds the table's defaults, field by field", "[params]") {
    // The table decides every default; the structs' initialisers repeat them so that code and
    // tests can build one without a ParamSet. A field read from one row compares exactly; one
    // derived from several (libcloud/core/defaults.h: h from the spacing, the calibrated
    // mass, ...) to float rounding, whatever the build's instruction set.
    const ParamSet p;
    const SimSettings t = SimSettings::fromParams(p), d;
    auto derived = [](float v) { return Approx(v).epsilon(1e-6); };
    SECTION("SimSettings") {
        CHECK(d.spacing == derived(t.spacing));
        CHECK(d.h == derived(t.h));
        CHECK(d.mass == derived(t.mass));
        CHECK(d.nominalMass == t.nominalMass);
        CHECK(d.latticeRho == derived(t.latticeRho));
        CHECK(d.fps == t.fps);
        CHECK(d.substeps == t.substeps);
        CHECK(d.iterations == t.iterations);
        CHECK(d.maxSpeed == t.maxSpeed);
        CHECK(d.skin == t.skin);
        CHECK(d.xsph == t.xsph);
        CHECK(d.vorticity == t.vorticity);
        CHECK(d.scorr == t.scorr);
        CHECK(d.cudaGraphs == t.cudaGraphs);
        CHECK(d.water == t.water);
        CHECK(d.vapor == t.vapor);
    }
    SECTION("FluidParams") {
        const FluidParams &a = t.fluid, &b = d.fluid;
        CHECK(b.h == derived(a.h));
        CHECK(b.restDensity == a.restDensity);
        CHECK(b.relaxation == derived(a.relaxation));
        CHECK(b.unilateral == a.unilateral);
        CHECK(b.cohesion == a.cohesion);
        CHECK(b.cohesionRest == a.cohesionRest);
        CHECK(b.scorrK == a.scorrK);
        CHECK(b.scorrN == a.scorrN);
        CHECK(b.scorrW == derived(a.scorrW));
    }
    SECTION("ControlParams") {
        const ControlParams &a = t.control, &b = d.control;
        CHECK(b.controller == a.controller);
        CHECK(b.alpha == a.alpha);
        CHECK(b.beta == a.beta);
        CHECK(b.sigmoid == a.sigmoid);
        CHECK(b.flip == a.flip);
        CHECK(b.lengthScale == a.lengthScale);
        CHECK(b.restDensity == a.restDensity);
        CHECK(b.velocityUnit == a.velocityUnit);
        CHECK(b.densityUnit == a.densityUnit);
        CHECK(b.distanceRamp == a.distanceRamp);
        CHECK(b.rampStart == derived(a.rampStart));
        CHECK(b.filledProfile == a.filledProfile);
        CHECK(b.h == derived(a.h));
        CHECK(b.deadZone == a.deadZone);
        CHECK(b.linearDamping == a.linearDamping);
        CHECK(b.surfaceOffset == a.surfaceOffset);
        CHECK(b.approach == a.approach);
        CHECK(b.approachSpeed == a.approachSpeed);
        CHECK(b.fillScale == a.fillScale);
        CHECK(b.approachRate == a.approachRate);
        CHECK(b.responseRate == a.responseRate);
        CHECK(b.restShare == a.restShare);
        CHECK(b.fillSpeed == a.fillSpeed);
        CHECK(b.fillLength == derived(a.fillLength));
        CHECK(b.coastLength == derived(a.coastLength));
        CHECK(b.insideDrive == a.insideDrive);
    }
    SECTION("ShapeControlParams") {
        const ShapeControlParams &a = t.shape, &b = d.shape;
        CHECK(b.cpFraction == a.cpFraction);
        CHECK(b.cpTravelTime == a.cpTravelTime);
        CHECK(b.cpRadius == a.cpRadius);
        CHECK(b.cpStiffness == a.cpStiffness);
        CHECK(b.cpDrag == a.cpDrag);
        CHECK(b.medialThreshold == a.medialThreshold);
        CHECK(b.medialMinDepth == a.medialMinDepth);
        CHECK(b.medialCell == a.medialCell);
        CHECK(b.medialShapeGain == a.medialShapeGain);
        CHECK(b.medialBoundaryGain == a.medialBoundaryGain);
        CHECK(b.seed == a.seed);
    }
    SECTION("KesslerParams") {
        const KesslerParams &a = t.kessler, &b = d.kessler;
        CHECK(b.on == a.on);
        CHECK(b.surfacePressure == a.surfacePressure);
        CHECK(b.surfaceTemperature == a.surfaceTemperature);
        CHECK(b.lapseRate == a.lapseRate);
        CHECK(b.altitude == a.altitude);
        CHECK(b.heightScale == a.heightScale);
        CHECK(b.latentHeat == a.latentHeat);
        CHECK(b.evaporationRate == a.evaporationRate);
        CHECK(b.waterUnit == a.waterUnit);
        CHECK(b.ambientHumidity == a.ambientHumidity);
        CHECK(b.buoyancy == a.buoyancy);
        CHECK(b.thetaOffset == a.thetaOffset);
    }
    SECTION("PhaseSettings") {
        const PhaseSettings a = phaseSettingsFromParams(p, t), b;
        CHECK(b.condense == a.condense);
        CHECK(b.evaporate == a.evaporate);
        CHECK(b.eta == a.eta);
        CHECK(b.kc == a.kc);
        CHECK(b.kv == a.kv);
        CHECK(b.h == derived(a.h));
        CHECK(b.spacing == derived(a.spacing));
        CHECK(b.restDensity == a.restDensity);
        CHECK(b.densityUnit == a.densityUnit);
        CHECK(b.sigmoid == a.sigmoid);
        CHECK(b.condensedWater == a.condensedWater);
        CHECK(b.minDistance == derived(a.minDistance));
        CHECK(b.seed == a.seed);
        CHECK(b.filledProfile == a.filledProfile);
        CHECK(b.surplusOffset == a.surplusOffset);
        CHECK(b.fillCount == a.fillCount);
        CHECK(b.budget == a.budget);
    }
    SECTION("SdfSettings") {
        const SdfSettings a = sdfSettingsFromParams(p), b;
        CHECK(b.voxelSize == a.voxelSize);
        CHECK(b.resolution == a.resolution);
        CHECK(b.halfWidth == a.halfWidth);
        CHECK(b.exteriorWidth == a.exteriorWidth);
        CHECK(b.maxMemoryGiB == a.maxMemoryGiB);
    }
}
