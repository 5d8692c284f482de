// The fuzz corpus as regression tests: every file in fuzz/corpus/<front end>/ (the seeds and
// every finding's input) goes through its front end and must come back accepted or rejected
// with a cloud::Error, never a crash or another exception.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "fuzz/fuzz_inputs.h"

namespace fs = std::filesystem;

TEST_CASE("Every corpus input is accepted or rejected cleanly", "[fuzz][bad-input]") {
    const fs::path root = fs::path(CLOUD_SOURCE_DIR) / "fuzz" / "corpus";
    REQUIRE(fs::is_directory(root));
    int files = 0, rejected = 0;
    for (const char* kind : {"scene", "mesh", "vdb"}) {
        for (const auto& e : fs::directory_iterator(root / kind)) {
            std::ifstream is(e.path(), std::ios::binary);
            std::string bytes((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
            const auto* d = reinterpret_cast<const uint8_t*>(bytes.data());
            std::string why;
            int r;
            if (std::string(kind) == "scene") r = cloudfuzz::scene(d, bytes.size(), &why);
            else if (std::string(kind) == "vdb") r = cloudfuzz::vdb(d, bytes.size(), &why);
            else r = cloudfuzz::mesh(d, bytes.size(), e.path().extension().string().c_str(), &why);
            INFO(e.path().string() << ": " << (r ? why : "accepted"));
            CHECK((r == 0 || !why.empty()));
            ++files;
            rejected += r;
        }
    }
    CHECK(files >= 20);
    CHECK(rejected >= 10);  // most of the corpus is hostile by design
}
