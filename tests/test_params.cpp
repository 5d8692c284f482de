// The parameter table: defaults valid, ranges enforced, unknown names get a suggestion.
#include <catch2/catch.hpp>

#include "libcloud/error.h"
#include "libcloud/params.h"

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
