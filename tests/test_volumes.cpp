// Volumes for path tracers: the Mitsuba .vol read back by an independent reader, NanoVDB
// read back with the NanoVDB API, and the preview's disc where the camera math puts it.
#include <catch2/catch.hpp>

#include <cstring>
#include <fstream>

#include <nanovdb/util/IO.h>

#include "testutil.h"
#include "vdb/render.h"
#include "vdb/run_scene.h"
#include "vdb/volumes.h"

using namespace cloud;

namespace {
// A fog sphere of density 1 with a soft edge, radius R around c.
openvdb::FloatGrid::Ptr fogSphere(const openvdb::Vec3d& c, double R, double vs) {
    SparseVoxels v;
    v.voxelSize = float(vs);
    const int r = int(std::ceil(R / vs)) + 1;
    const openvdb::Coord cc = openvdb::Coord::round(c / vs);
    for (int k = -r; k <= r; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) {
                openvdb::Vec3d p = openvdb::Vec3d(cc[0] + i, cc[1] + j, cc[2] + k) * vs;
                const double d = (p - c).length();
                if (d < R)
                    v.ijk.push_back({cc[0] + i, cc[1] + j, cc[2] + k}), v.value.push_back(float(1.0 - d / R * 0.3));
            }
    return densityGrid(v);
}
}  // namespace

TEST_CASE("Mitsuba .vol: an independent reader gets the VDB's voxel values back", "[volumes]") {
    testutil::TempDir dir("vol");
    auto g = fogSphere(openvdb::Vec3d(0.3, -0.2, 0.5), 0.4, 0.05);
    writeMitsubaVol(*g, dir / "s.vol");
    // Independent reader: the byte layout of Mitsuba 3's documentation.
    std::ifstream is(dir / "s.vol", std::ios::binary);
    char magic[4];
    is.read(magic, 4);
    REQUIRE(std::string(magic, 3) == "VOL");
    REQUIRE(int(magic[3]) == 3);
    int32_t enc, nx, ny, nz, ch;
    is.read(reinterpret_cast<char*>(&enc), 4);
    is.read(reinterpret_cast<char*>(&nx), 4);
    is.read(reinterpret_cast<char*>(&ny), 4);
    is.read(reinterpret_cast<char*>(&nz), 4);
    is.read(reinterpret_cast<char*>(&ch), 4);
    float b[6];
    is.read(reinterpret_cast<char*>(b), sizeof b);
    CHECK(enc == 1);
    CHECK(ch == 1);
    std::vector<float> data(std::size_t(nx) * ny * nz);
    is.read(reinterpret_cast<char*>(data.data()), std::streamsize(data.size() * 4));
    REQUIRE(is.good());
    // Voxel (x, y, z) of the file has its centre at lo + (x + 1/2) * cell.
    const double cx = (b[3] - b[0]) / nx, cy = (b[4] - b[1]) / ny, cz = (b[5] - b[2]) / nz;
    CHECK(cx == Approx(0.05).epsilon(1e-4));
    CHECK(cy == Approx(0.05).epsilon(1e-4));
    CHECK(cz == Approx(0.05).epsilon(1e-4));
    auto acc = g->getConstAccessor();
    std::size_t compared = 0, wrong = 0;
    double sumFile = 0, sumGrid = 0;
    for (int z = 0; z < nz; ++z)
        for (int y = 0; y < ny; ++y)
            for (int x = 0; x < nx; ++x) {
                openvdb::Vec3d p(b[0] + (x + 0.5) * cx, b[1] + (y + 0.5) * cy, b[2] + (z + 0.5) * cz);
                const float fv = data[(std::size_t(z) * ny + y) * nx + x];
                const float gv = acc.getValue(g->transform().worldToIndexNodeCentered(p));
                ++compared;
                wrong += fv != gv;
                sumFile += fv;
            }
    for (auto it = g->cbeginValueOn(); it; ++it) sumGrid += *it;
    CHECK(compared > 1000);
    CHECK(wrong == 0);
    CHECK(sumFile == Approx(sumGrid).epsilon(1e-6));
}

TEST_CASE("NanoVDB output reads back with the NanoVDB API", "[volumes]") {
    testutil::TempDir dir("nvdb");
    auto g = fogSphere(openvdb::Vec3d(0, 0, 0), 0.3, 0.05);
    g->setName("density");
    writeNanoVdb(*g, dir / "s.nvdb");
    auto handle = nanovdb::io::readGrid(dir / "s.nvdb");
    const nanovdb::NanoGrid<float>* ng = handle.grid<float>();
    REQUIRE(ng);
    CHECK(std::string(ng->gridName()) == "density");
    CHECK(ng->activeVoxelCount() == g->activeVoxelCount());
    auto acc = ng->getAccessor();
    auto oacc = g->getConstAccessor();
    std::size_t wrong = 0;
    for (auto it = g->cbeginValueOn(); it; ++it) {
        const auto c = it.getCoord();
        wrong += acc.getValue(nanovdb::Coord(c[0], c[1], c[2])) != oacc.getValue(c);
    }
    CHECK(wrong == 0);
}

TEST_CASE("Mitsuba scene XML references the volume and frames it", "[volumes]") {
    testutil::TempDir dir("xml");
    auto g = fogSphere(openvdb::Vec3d(1, 2, 3), 0.3, 0.05);
    const DenseVolume v = denseVolume(*g);
    CHECK(((v.lo + v.hi) * 0.5 - openvdb::Vec3d(1, 2, 3)).length() < 0.06);  // within a voxel or so
    writeMitsubaScene(v, "s.vol", dir / "s.xml");
    const std::string xml = testutil::slurp(dir / "s.xml");
    CHECK_THAT(xml, Catch::Contains("type=\"gridvolume\"") && Catch::Contains("value=\"s.vol\"") &&
                        Catch::Contains("type=\"heterogeneous\"") && Catch::Contains("<lookat origin="));
}

TEST_CASE("The preview of a known sphere has its disc where the camera math says", "[volumes][render]") {
    const openvdb::Vec3d c(0.4, 0.1, -0.2);
    const double R = 0.3;
    auto g = fogSphere(c, R, 0.02);
    for (const char* view : {"front", "left", "top"}) {
        RenderSettings s;
        s.width = s.height = 200;
        s.view = view;
        s.haveFrame = true;
        s.frameLo = Vec3f(-1, -1, -1);
        s.frameHi = Vec3f(1, 1, 1);
        Image img = renderDensity(*g, s);
        Image sky = renderDensity(*openvdb::FloatGrid::create(0.f), s);  // the background alone
        // A pixel is cloud where it differs from the background.
        double sx = 0, sy = 0, n = 0;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const std::size_t i = 3 * (std::size_t(y) * img.width + x);
                int diff = 0;
                for (int k = 0; k < 3; ++k) diff = std::max(diff, std::abs(int(img.rgb[i + k]) - int(sky.rgb[i + k])));
                if (diff > 8) sx += x + 0.5, sy += y + 0.5, ++n;
            }
        float px, py, qx, qy;
        projectPoint(s, s.frameLo, s.frameHi, Vec3f(float(c[0]), float(c[1]), float(c[2])), px, py);
        // A point on the sphere's rim, perpendicular to the view: its distance is the disc radius.
        projectPoint(s, s.frameLo, s.frameHi,
                     Vec3f(float(c[0]), float(c[1]), float(c[2])) +
                         (std::string(view) == "top" ? Vec3f(float(R), 0, 0) : Vec3f(0, float(R), 0)),
                     qx, qy);
        const double rPix = std::hypot(qx - px, qy - py);
        INFO(view << ": centroid (" << sx / n << ", " << sy / n << ") expected (" << px << ", " << py << "), area " << n
                  << " expected ~" << M_PI * rPix * rPix);
        REQUIRE(n > 100);
        CHECK(std::abs(sx / n - px) < 2.0);
        CHECK(std::abs(sy / n - py) < 2.0);
        CHECK(n == Approx(M_PI * rPix * rPix).epsilon(0.25));
    }
}
