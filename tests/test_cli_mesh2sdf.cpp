// cloudmorph mesh2sdf / info from the outside: outputs, and every bad input rejected with
// a message naming the file, a non-zero exit, and no output file.
#include <catch2/catch.hpp>

#include "libcloud/geometry/shapes.h"
#include "testutil.h"
#include "vdb/grid_io.h"

using testutil::runCli;

TEST_CASE("mesh2sdf writes sdf and sdf_gradient with metadata: info describes them", "[cli][sdf]") {
    testutil::TempDir dir("m2s");
    cloud::writeObj(cloud::makeIcosphere(1.f, 3), dir / "ball.obj");
    auto r = runCli("mesh2sdf '" + (dir / "ball.obj") + "' -o '" + (dir / "ball.vdb") +
                    "' --resolution 24 --up-axis z --scale 2 --translate 1 0 0");
    INFO(r.err);
    REQUIRE(r.exitCode == 0);
    auto grids = cloud::readGrids(dir / "ball.vdb");
    REQUIRE(grids.size() == 2);
    CHECK(grids[0]->getName() == "sdf");
    CHECK(grids[0]->getGridClass() == openvdb::GRID_LEVEL_SET);
    CHECK(grids[1]->getName() == "sdf_gradient");
    CHECK(grids[1]->valueType() == "vec3s");
    CHECK(grids[0]->metaValue<std::string>("units") == "metres");
    CHECK(grids[0]->metaValue<std::string>("source_file") == dir / "ball.obj");
    CHECK(grids[0]->metaValue<double>("voxel_size") == Approx(4.0 / 24).epsilon(0.01));
    // The placed sphere has radius 2 around (1,0,0).
    auto sdf = openvdb::gridPtrCast<openvdb::FloatGrid>(grids[0]);
    auto acc = sdf->getConstAccessor();
    CHECK(acc.getValue(sdf->transform().worldToIndexNodeCentered(openvdb::Vec3d(1, 0, 0))) < -1.5f);
    auto info = runCli("info '" + (dir / "ball.vdb") + "'");
    REQUIRE(info.exitCode == 0);
    CHECK_THAT(info.out, Catch::Contains("grid 'sdf'") && Catch::Contains("class: level set") &&
                             Catch::Contains("active voxels:") && Catch::Contains("value range:") &&
                             Catch::Contains("grid 'sdf_gradient'"));
}

TEST_CASE("mesh2sdf rejects bad input with a clear message and leaves no output", "[cli][sdf][bad-input]") {
    testutil::TempDir dir("bad");
    using testutil::writeText;
    writeText(dir / "nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    writeText(dir / "inf.obj", "v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n");
    writeText(dir / "nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    writeText(dir / "zero.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
    writeText(dir / "junk.obj", "this is not a mesh\n");
    writeText(dir / "notes.txt", "hello\n");
    cloud::writeObj(cloud::makeIcosphere(1.f, 1), dir / "ok.obj");
    struct Case {
        std::string input, extra, expect;
    };
    const Case cases[] = {
        {dir / "missing.obj", "", "missing.obj': no such file"},
        {dir / "junk.obj", "", "junk.obj': the mesh has no faces"},  // assimp reads any text as OBJ
        {dir / "notes.txt", "", "notes.txt': not a mesh file assimp can read"},
        {dir / "nofaces.obj", "", "nofaces.obj': the mesh has no faces"},
        {dir / "nan.obj", "", "nan.obj': vertex 0 has a NaN or infinite coordinate"},
        {dir / "inf.obj", "", "inf.obj': vertex 1 has a NaN or infinite coordinate"},
        {dir / "zero.obj", "", "zero.obj': every face has zero area"},
        {dir / "ok.obj", "--voxel-size 0.0001", "GiB, over the limit of 8 GiB"},
        {dir / "ok.obj", "--voxel-size -1", "'sdf.voxel_size' = '-1': expected a number in [0, 100] m"},
        {dir / "ok.obj", "--up-axis w", "up axis 'w': expected one of x|y|z"},
        {dir.path.string(), "", "is a directory, expected a mesh file"},
    };
    for (const auto& c : cases) {
        const std::string out = dir / "out.vdb";
        auto r = runCli("mesh2sdf '" + c.input + "' -o '" + out + "' " + c.extra);
        INFO("input " << c.input << " " << c.extra << "\nstderr: " << r.err);
        CHECK(r.exitCode != 0);
        CHECK_THAT(r.err, Catch::StartsWith("cloudmorph: error: ") && Catch::Contains(c.expect));
        CHECK_FALSE(std::filesystem::exists(out));
    }
    // Nothing else (no temporary) was left in the directory.
    int leftovers = 0;
    for (auto& e : std::filesystem::directory_iterator(dir.path))
        leftovers += e.path().filename().string().find(".tmp.") != std::string::npos;
    CHECK(leftovers == 0);
}
