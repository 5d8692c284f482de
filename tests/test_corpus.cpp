// The fuzz corpus as regression tests: every file in fuzz/corpus/<front end>/ (the seeds and
// every finding's input) goes through its front end and must come back accepted or rejected
// with a cloud::Error, never a crash or another exception.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include "fuzz/fuzz_inputs.h"
#include "testutil.h"
#include "vdb/grid_io.h"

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
            if (std::string(kind) == "scene")
                r = cloudfuzz::scene(d, bytes.size(), &why);
            else if (std::string(kind) == "vdb")
                r = cloudfuzz::vdb(d, bytes.size(), &why);
            else
                r = cloudfuzz::mesh(d, bytes.size(), e.path().extension().string().c_str(), &why);
            INFO(e.path().string() << ": " << (r ? why : "accepted"));
            CHECK((r == 0 || !why.empty()));
            ++files;
            rejected += r;
        }
    }
    CHECK(files >= 20);
    CHECK(rejected >= 10);  // most of the corpus is hostile by design
}

TEST_CASE("Through the CLI, every rejected corpus input exits non-zero, names the input, writes nothing",
          "[fuzz][bad-input][cli]") {
    const fs::path root = fs::path(CLOUD_SOURCE_DIR) / "fuzz" / "corpus";
    testutil::TempDir dir("corpuscli");
    int checked = 0;
    for (const auto& e : fs::directory_iterator(root / "mesh")) {
        std::ifstream is(e.path(), std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
        std::string why;
        if (cloudfuzz::mesh(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(),
                            e.path().extension().string().c_str(), &why) == 0)
            continue;
        const std::string out = dir / "out.vdb";
        auto r = testutil::runCli("mesh2sdf '" + e.path().string() + "' -o '" + out + "' --resolution 16");
        INFO(e.path() << ": " << r.err);
        CHECK(r.exitCode == 1);
        CHECK_THAT(r.err, Catch::StartsWith("cloudmorph: error: '" + e.path().string() + "'"));
        CHECK_FALSE(fs::exists(out));
        ++checked;
    }
    for (const auto& e : fs::directory_iterator(root / "vdb")) {
        if (e.path().filename() == "tetra.vdb") continue;  // the valid seed
        const std::string out = dir / "seq";
        auto r =
            testutil::runCli("simulate --source '{\"sphere\": {\"center\": [0,0,0], \"radius\": 0.2}}' --target '" +
                             e.path().string() + "' --frames 1 --spacing 0.05 -q -o '" + out + "'");
        INFO(e.path() << ": " << r.err);
        CHECK(r.exitCode == 1);
        CHECK_THAT(r.err, Catch::StartsWith("cloudmorph: error: ") && Catch::Contains(e.path().filename().string()));
        CHECK_FALSE(fs::exists(out));
        ++checked;
    }
    CHECK(checked >= 15);
}

TEST_CASE("A scene beyond the particle memory limit is refused with the estimate", "[bad-input][cli]") {
    testutil::TempDir dir("memlimit");
    auto r = testutil::runCli(
        R"(simulate --source '{"box": {"min": [0,0,0], "max": [1,1,1]}}' --target '{"box": {"min": [0,0,0], "max": [1,1,1]}}' --frames 1 --spacing 0.02 -q --set particles.max_memory=0.01 -o ')" +
        (dir / "out") + "'");
    CHECK(r.exitCode == 1);
    CHECK_THAT(r.err, Catch::Contains("particles and 0 air parcels need about") &&
                          Catch::Contains("GiB, over particles.max_memory = 0.01 GiB"));
    CHECK_FALSE(fs::exists(dir / "out"));
}

TEST_CASE("Valid VDB files of every layout OpenVDB writes pass the reader's preflight", "[fuzz][vdb]") {
    // The preflight (vdb/grid_io.cpp) walks the file's structure before OpenVDB reads it; it
    // must follow every layout: both writers (io::File stores grid offsets and delayed-load
    // metadata), every compression, half floats, instances, root and internal tiles, several
    // value types and transforms.
    openvdb::initialize();
    testutil::TempDir dir("vdblayouts");
    auto fill = [](auto grid, auto value, const std::string& name) {
        auto acc = grid->getAccessor();
        for (int i = -20; i < 20; i += 3)
            for (int j = 0; j < 9; ++j) acc.setValue(openvdb::Coord(i * 7, j * 5, i - j), value);
        grid->tree().addTile(1, openvdb::Coord(4096, 0, 0), value, true);   // an internal-node tile
        grid->tree().addTile(3, openvdb::Coord(-8192, 0, 0), value, true);  // a root tile
        grid->setName(name);
        return grid;
    };
    auto f = fill(openvdb::FloatGrid::create(3.f), 1.f, "sdf");
    f->setGridClass(openvdb::GRID_LEVEL_SET);
    auto half = openvdb::gridPtrCast<openvdb::FloatGrid>(f->deepCopyGrid());
    half->setName("half");
    half->setSaveFloatAsHalf(true);
    auto inst = f->copyGrid();  // shares the tree: written as an instance
    inst->setName("instance");
    auto v = fill(openvdb::Vec3SGrid::create(), openvdb::Vec3s(1, 2, 3), "v");
    v->setSaveFloatAsHalf(true);
    auto d = fill(openvdb::DoubleGrid::create(), 2.0, "d");
    d->setTransform(openvdb::math::Transform::createFrustumTransform(
        openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(10)), 0.5, 2.0, 0.1));
    auto i = fill(openvdb::Int32Grid::create(), 7, "i");
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preRotate(openvdb::math::X_AXIS, 0.3);
    i->setTransform(openvdb::math::Transform::createLinearTransform(m));
    const openvdb::GridPtrVec grids{f, half, inst, v, d, i};
    openvdb::Index64 want = 0;
    for (const auto& g : grids) want += g->activeVoxelCount();
    openvdb::MetaMap meta;
    meta.insertMeta("creator", openvdb::StringMetadata("test"));
    for (uint32_t c :
         {uint32_t(openvdb::io::COMPRESS_NONE), uint32_t(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK),
          uint32_t(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK)})
        for (bool viaFile : {false, true}) {
            const std::string p = dir / ("layout" + std::to_string(c) + (viaFile ? "file" : "stream") + ".vdb");
            if (viaFile) {
                openvdb::io::File out(p);
                out.setCompression(c);
                out.write(grids, meta);
            } else {
                std::ofstream os(p, std::ios::binary);
                openvdb::io::Stream out(os);
                out.setCompression(c);
                out.write(grids, meta);
            }
            INFO(p);
            openvdb::GridPtrVec back;
            REQUIRE_NOTHROW(back = cloud::readGrids(p));
            CHECK(back.size() == grids.size());
            openvdb::Index64 got = 0;
            for (const auto& g : back) got += g->activeVoxelCount();
            CHECK(got == want);
        }
}
