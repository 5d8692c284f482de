// libcloud/scene/scene.h - the scene file (JSON): sources, a timeline of targets, parameters.
//
//   { "particles": {"spacing": 0.04, "seed": 1},
//     "sources": [{"mesh": "a.obj", "scale": 1.0, "translate": [0,0,0]},
//                 {"box": {"min": [0,0,0], "max": [1,1,1]}}],
//     "targets": [{"frame": 0, "mesh": "b.obj"}, {"frame": 30, "vdb": "c.vdb"}],
//     "frames": 120, "fps": 30, "output": {"dir": "out", "name": "cloud"} }
//
// Every other key is a parameter of the table (libcloud/core/params.h), nested objects giving
// the dotted name ("particles": {"spacing": ..} is particles.spacing). Paths are relative to
// the scene file; units are metres and seconds. Unknown keys are errors that name the file
// and suggest the nearest known key; malformed JSON reports line and column.
#pragma once

#include <string>
#include <vector>

#include "libcloud/geometry/mesh.h"
#include "libcloud/core/params.h"

namespace cloud {

struct ShapeSpec {
    enum class Kind { Mesh, Vdb, Box, Sphere };
    Kind kind = Kind::Box;
    std::string path;                ///< Mesh, Vdb: ${VAR} expanded, relative to the scene's dir
    MeshPlacement placement;         ///< Mesh (up axis, fit, scale, translate); Vdb: translate only
    Vec3f lo{0, 0, 0}, hi{1, 1, 1};  ///< Box, m
    Vec3f centre{0, 0, 0};           ///< Sphere, m
    float radius = 0.5f;             ///< Sphere, m
    std::string where;               ///< "scene.json: sources[1]" for messages

    /// A key that identifies the shape and its placement (SDF cache key).
    std::string key() const;

    /// Primitives, for code that builds scenes (metres).
    static ShapeSpec box(const Vec3f& lo, const Vec3f& hi, const std::string& where = "box");
    static ShapeSpec sphere(const Vec3f& centre, float radius, const std::string& where = "sphere");
};

struct TargetSpec {
    int frame = 0;
    ShapeSpec shape;
    /// control.approach = arrive: the frame by which the cloud is to have formed the target
    /// (-1: the next target's frame, or the last frame).
    int arrive = -1;
    /// The target `shape` from frame `frame` on.
    static TargetSpec at(int frame, ShapeSpec shape) { return {frame, std::move(shape), -1}; }
};

struct Scene {
    std::string file;     ///< the scene file ("" for a scene built from the command line)
    std::string baseDir;  ///< directory paths are relative to
    ParamSet params;
    std::vector<ShapeSpec> sources;
    std::vector<TargetSpec> targets;  ///< sorted by frame; the first is at frame 0

    /// Check cross-key rules (targets within frames, a target at frame 0, ...).
    /// @throw ValueError naming the file and key.
    void validate() const;
};

/// Parse a scene file. @throw IoError (unreadable), ValueError (malformed or invalid), with
/// the file, the key or the line and column, and what was expected.
Scene loadScene(const std::string& path);
/// Parse scene text; `path` is used for messages and to resolve relative paths.
Scene parseScene(const std::string& text, const std::string& path);

/// The whole scene (every parameter value, shapes with resolved paths) as JSON text, and
/// back: what a checkpoint stores, so `simulate --resume DIR` needs nothing else.
std::string sceneToJson(const Scene& scene);
Scene sceneFromJson(const std::string& text, const std::string& where);

/// Parse one shape object ({"mesh": ...}, {"box": ...}, ...), for scenes and the CLI.
ShapeSpec parseShapeJson(const std::string& json, const std::string& baseDir, const std::string& where);

}  // namespace cloud
