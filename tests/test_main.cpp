// The Catch2 main of the test executables: a run whose tests all passed but one or more of
// them found no optional mesh exits 77, which ctest shows as a skip (SKIP_RETURN_CODE).
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "meshes.h"

int main(int argc, char** argv) {
    const int failed = Catch::Session().run(argc, argv);
    return failed == 0 && testutil::meshSkips() > 0 ? 77 : failed;
}
