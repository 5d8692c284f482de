#include "vdb/volumes.h"

#include <cmath>
#include <cstdint>
#include <fstream>

#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"

namespace cloud {

DenseVolume denseVolume(const openvdb::FloatGrid& grid) {
    DenseVolume v;
    openvdb::CoordBBox bb = grid.evalActiveVoxelBoundingBox();
    if (bb.empty()) bb = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(1));
    bb.expand(1);
    for (int a = 0; a < 3; ++a) v.n[a] = bb.dim()[a];
    const double vs = grid.voxelSize()[0];
    // Voxel centres at index * vs; a cell spans +-vs/2 around it.
    v.lo = grid.indexToWorld(bb.min()) - openvdb::Vec3d(0.5 * vs);
    v.hi = grid.indexToWorld(bb.max()) + openvdb::Vec3d(0.5 * vs);
    v.data.resize(std::size_t(v.n[0]) * v.n[1] * v.n[2]);
    auto acc = grid.getConstAccessor();
    for (int z = 0; z < v.n[2]; ++z)
        for (int y = 0; y < v.n[1]; ++y)
            for (int x = 0; x < v.n[0]; ++x)
                v.data[(std::size_t(z) * v.n[1] + y) * v.n[0] + x] = acc.getValue(bb.min() + openvdb::Coord(x, y, z));
    return v;
}

void writeMitsubaVol(const openvdb::FloatGrid& grid, const std::string& path) {
    const DenseVolume v = denseVolume(grid);
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream os(tmp, std::ios::binary);
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        const char magic[4] = {'V', 'O', 'L', 3};
        os.write(magic, 4);
        const int32_t header[5] = {1, v.n[0], v.n[1], v.n[2], 1};
        os.write(reinterpret_cast<const char*>(header), sizeof header);
        const float bounds[6] = {float(v.lo[0]), float(v.lo[1]), float(v.lo[2]),
                                 float(v.hi[0]), float(v.hi[1]), float(v.hi[2])};
        os.write(reinterpret_cast<const char*>(bounds), sizeof bounds);
        os.write(reinterpret_cast<const char*>(v.data.data()), std::streamsize(v.data.size() * sizeof(float)));
        if (!os.flush()) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

void writeMitsubaScene(const DenseVolume& v, const std::string& volFile, const std::string& xmlPath, int width,
                       int height, int spp) {
    const openvdb::Vec3d c = (v.lo + v.hi) * 0.5, e = (v.hi - v.lo) * 0.5;
    const double r = e.length();
    // Camera in front (+z), slightly above, looking at the centre; fov frames the sphere of radius r.
    const double dist = r / std::tan(0.5 * 40.0 * M_PI / 180.0) * 1.15;
    const openvdb::Vec3d eye = c + openvdb::Vec3d(0.0, 0.25, 1.0).unit() * dist;
    writeAtomically(xmlPath, [&](const std::string& tmp) {
        std::ofstream os(tmp);
        os.precision(9);
        os << "<scene version=\"3.0.0\">\n"
           << "  <!-- written by cloudmorph " << CLOUD_VERSION << ": render with `mitsuba` (scalar_rgb) -->\n"
           << "  <default name=\"resx\" value=\"" << width << "\"/>\n"
           << "  <default name=\"resy\" value=\"" << height << "\"/>\n"
           << "  <default name=\"spp\" value=\"" << spp << "\"/>\n"
           << "  <integrator type=\"volpath\"><integer name=\"max_depth\" value=\"16\"/></integrator>\n"
           << "  <sensor type=\"perspective\">\n"
           << "    <float name=\"fov\" value=\"40\"/>\n"
           << "    <transform name=\"to_world\"><lookat origin=\"" << eye[0] << ", " << eye[1] << ", " << eye[2]
           << "\" target=\"" << c[0] << ", " << c[1] << ", " << c[2] << "\" up=\"0, 1, 0\"/></transform>\n"
           << "    <sampler type=\"independent\"><integer name=\"sample_count\" value=\"$spp\"/></sampler>\n"
           << "    <film type=\"hdrfilm\"><integer name=\"width\" value=\"$resx\"/>"
           << "<integer name=\"height\" value=\"$resy\"/><rfilter type=\"box\"/></film>\n"
           << "  </sensor>\n"
           << "  <emitter type=\"directional\"><vector name=\"direction\" value=\"-0.4, -0.8, -0.45\"/>"
           << "<rgb name=\"irradiance\" value=\"3.0\"/></emitter>\n"
           << "  <emitter type=\"constant\"><rgb name=\"radiance\" value=\"0.35, 0.45, 0.6\"/></emitter>\n"
           << "  <shape type=\"cube\">\n"
           << "    <transform name=\"to_world\"><scale x=\"" << e[0] << "\" y=\"" << e[1] << "\" z=\"" << e[2]
           << "\"/><translate x=\"" << c[0] << "\" y=\"" << c[1] << "\" z=\"" << c[2] << "\"/></transform>\n"
           << "    <bsdf type=\"null\"/>\n"
           << "    <medium type=\"heterogeneous\" name=\"interior\">\n"
           << "      <volume type=\"gridvolume\" name=\"sigma_t\"><string name=\"filename\" value=\"" << volFile
           << "\"/>\n"
           << "        <transform name=\"to_world\"><scale x=\"" << 2 * e[0] << "\" y=\"" << 2 * e[1] << "\" z=\""
           << 2 * e[2] << "\"/><translate x=\"" << v.lo[0] << "\" y=\"" << v.lo[1] << "\" z=\"" << v.lo[2]
           << "\"/></transform></volume>\n"
           << "      <float name=\"scale\" value=\"30\"/>\n"
           << "      <rgb name=\"albedo\" value=\"0.95\"/>\n"
           << "    </medium>\n"
           << "  </shape>\n"
           << "</scene>\n";
        if (!os.flush()) CLOUD_THROW(IoError, qpath(xmlPath) << ": write failed");
    });
}

void writeNanoVdb(const openvdb::FloatGrid& grid, const std::string& path) {
    auto handle = nanovdb::openToNanoVDB(grid);
    writeAtomically(path, [&](const std::string& tmp) {
        try {
            nanovdb::io::writeGrid(tmp, handle);
        } catch (const std::exception& e) {
            CLOUD_THROW(IoError, qpath(path) << ": cannot write NanoVDB: " << e.what());
        }
    });
}

}  // namespace cloud
