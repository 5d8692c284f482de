// cloudmorph shape KIND -o OUT.obj: shapes the project makes itself (cumulus, box, sphere).
#include <iostream>
#include <memory>

#include "libcloud/core/error.h"
#include "libcloud/geometry/shapes.h"
#include "tools/cloudmorph/commands.h"
#include "vdb/procedural.h"

namespace cloudmorph {

namespace {
struct ShapeOptions {
    std::string kind, output;
    cloud::CumulusSettings cumulus;
    double size = 1.0;
    int subdivisions = 4;
};
}  // namespace

RunFn addShape(CLI::App& app) {
    auto o = std::make_shared<ShapeOptions>();
    auto* cmd = app.add_subcommand("shape", "write a procedural shape as OBJ: cumulus | box | sphere");
    cmd->add_option("kind", o->kind, "cumulus | box | sphere")
        ->required()
        ->check(CLI::IsMember({"cumulus", "box", "sphere"}));
    cmd->add_option("-o,--output", o->output, "output .obj")->required();
    cmd->add_option("--width", o->cumulus.width, "cumulus: base width in metres [2]");
    cmd->add_option("--blobs", o->cumulus.blobs, "cumulus: spheres in the union [14]");
    cmd->add_option("--seed", o->cumulus.seed, "cumulus: random layout [1]");
    cmd->add_option("--tower", o->cumulus.tower, "cumulus: relative height (1 humilis, 2 congestus) [1]");
    cmd->add_option("--resolution", o->cumulus.resolution, "cumulus: meshing voxels along the longest side [96]");
    cmd->add_option("--size", o->size, "box: edge length, sphere: diameter, metres [1]");
    cmd->add_option("--subdivisions", o->subdivisions, "sphere: icosphere subdivisions [4]");
    return [o]() {
        cloud::TriMesh m;
        if (o->kind == "cumulus")
            m = cloud::makeCumulus(o->cumulus);
        else if (o->kind == "box") {
            const float a = float(o->size) / 2;
            m = cloud::makeBox(cloud::Vec3f(-a, -a, -a), cloud::Vec3f(a, a, a));
        } else {
            m = cloud::makeIcosphere(float(o->size) / 2, o->subdivisions);
        }
        cloud::writeObj(m, o->output);
        cloud::Vec3f lo = m.boundsMin(), hi = m.boundsMax();
        std::cout << "shape: " << o->kind << " -> " << o->output << ": " << m.triangles.size() << " triangles, bbox ("
                  << lo.x << ", " << lo.y << ", " << lo.z << ") .. (" << hi.x << ", " << hi.y << ", " << hi.z
                  << "), volume " << m.signedVolume() << " m^3\n";
        return 0;
    };
}

}  // namespace cloudmorph
