// The same bits: checksums of the density values (the VDB frames' voxels, not the files'
// bytes) of short runs of the scenes that exercise each part of a step: the default scene
// (a mesh target, the arrival control), growth and shrink (phase transitions), a comparison
// controller and the Kessler microphysics. Recorded from the build that the parameter table
// and the passes were last changed in on purpose; a refactor that keeps the arithmetic keeps
// them. A change that means to change the numbers records new ones and says why in its commit.
//
// The bits depend on the compiler and the instruction set (AVX2 lanes and FMA): they are
// compared in the reference build only (Release, CLOUD_MARCH x86-64-v3, GCC), elsewhere the
// runs are made and only checked to be finite.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <vector>

#include <openvdb/openvdb.h>

#include "libcloud/core/hash.h"
#include "libcloud/scene/scene.h"
#include "testutil.h"
#include "vdb/run_scene.h"

using namespace cloud;

namespace {

/// FNV-1a over (frame, voxel i j k, value bits) of every active voxel of every frame, in
/// coordinate order.
uint64_t densityChecksum(const std::string& dir, int frames, bool& finite) {
    Fnv1a h;
    finite = true;
    for (int f = 0; f <= frames; ++f) {
        openvdb::io::File file(framePath(dir, "cloud", f));
        file.open();
        auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
        file.close();
        REQUIRE(grid);
        std::vector<std::pair<openvdb::Coord, float>> v;
        for (auto it = grid->cbeginValueOn(); it; ++it) v.emplace_back(it.getCoord(), *it);
        std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        h.word(uint32_t(f));
        for (const auto& [c, value] : v) {
            uint32_t bits;
            std::memcpy(&bits, &value, 4);
            h.word(uint32_t(c.x())), h.word(uint32_t(c.y())), h.word(uint32_t(c.z())), h.word(bits);
            finite = finite && std::isfinite(value);
        }
    }
    return h.value;
}

struct GoldenRun {
    const char* name;
    const char* scene;  ///< relative to the source tree
    int frames;
    std::vector<const char*> set;  ///< key=value overrides
    uint64_t expected;
};

}  // namespace

TEST_CASE("Short runs of the reference scenes keep their density bits", "[golden]") {
    openvdb::initialize();
    const bool reference = CLOUD_GOLDEN_REFERENCE_BUILD;
    const bool print = std::getenv("CLOUD_GOLDEN_PRINT") != nullptr;
    const std::vector<GoldenRun> runs = {
        {"default", "data/default.json", 8, {}, 0xf641e6054a856e4eull},
        {"growth", "bench/scenes/growth.json", 10, {}, 0x84e984c443b76648ull},
        {"shrink", "bench/scenes/shrink.json", 10, {}, 0xb55fec2bd5def365ull},
        {"control-particles",
         "bench/scenes/sphere_to_cube.json",
         6,
         {"control.controller=control-particles"},
         0xac9e8d861f1d7d08ull},
        {"kessler", "data/warm_bubble.json", 6, {}, 0x1d65bdf6f34a195bull},
    };
    for (const GoldenRun& r : runs) {
        DYNAMIC_SECTION(r.name) {
            testutil::TempDir dir(std::string("golden-") + r.name);
            Scene scene = loadScene(std::string(CLOUD_SOURCE_DIR) + "/" + r.scene);
            scene.params.set("frames", std::to_string(r.frames));
            scene.params.set("output.vdb", "true");
            scene.params.set("output.name", "cloud");
            for (const char* a : r.set) scene.params.setAssignment(a);
            RunOptions o;
            o.outDir = dir.path.string();
            runScene(scene, o);
            bool finite = false;
            const uint64_t sum = densityChecksum(o.outDir, r.frames, finite);
            CHECK(finite);
            if (print) std::cout << "golden " << r.name << " 0x" << std::hex << sum << std::dec << "\n";
            if (reference) {
                INFO(r.name << ": density checksum 0x" << std::hex << sum);
                CHECK(sum == r.expected);
            } else {
                WARN("not the reference build (Release, x86-64-v3, GCC): the bits are not compared");
            }
        }
    }
}
