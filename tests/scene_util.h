// tests/scene_util.h - a small scene for the simulator tests: no files written.
#pragma once

#include <string>
#include <vector>

#include "libcloud/scene/scene.h"

namespace testutil {

/// Sources and timed targets at `spacing` m for `frames` frames; SDF resolution 48, no VDB
/// and no metrics files.
inline cloud::Scene quietScene(std::vector<cloud::ShapeSpec> sources, std::vector<cloud::TargetSpec> targets,
                               int frames, float spacing) {
    cloud::Scene sc;
    sc.sources = std::move(sources);
    sc.targets = std::move(targets);
    sc.params.set("frames", std::to_string(frames));
    sc.params.set("particles.spacing", std::to_string(spacing));
    sc.params.set("sdf.resolution", "48");
    sc.params.set("output.vdb", "false");
    sc.params.set("output.metrics", "false");
    return sc;
}

}  // namespace testutil
