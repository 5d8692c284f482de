// vdb/render.h - a built-in preview renderer for density grids: single scattering from a
// sun plus sky ambient, orthographic camera presets, optional target silhouette contour
// (the paper's red line in Figs 13-14), and contact sheets. For looking, not for final
// frames: those go to external path tracers (Blender, Houdini, Mitsuba 3).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <openvdb/openvdb.h>

#include "libcloud/geometry/sdf_field.h"

namespace cloud {

struct RenderSettings {
    int width = 512, height = 512;
    std::string view = "front";  ///< front (-z), back, left, right, top, three-quarter
    float extinction = 30.f;     ///< 1/m per unit density (sigma_t = extinction * density)
    float albedo = 0.95f;
    Vec3f sunDir{0.4f, 0.8f, 0.45f};  ///< toward the sun (normalised inside)
    float sun = 3.0f, sky = 0.6f;     ///< radiance scales
    float margin = 0.1f;              ///< fraction of the framed box added on each side
    bool haveFrame = false;           ///< use frameLo/frameHi instead of the grid's bbox
    Vec3f frameLo, frameHi;           ///< world box to frame (so a sequence keeps one camera)
};

struct Image {
    int width = 0, height = 0;
    std::vector<uint8_t> rgb;  ///< 8-bit sRGB, row-major from the top
    void set(int x, int y, uint8_t r, uint8_t g, uint8_t b) {
        const std::size_t i = 3 * (std::size_t(y) * width + x);
        rgb[i] = r, rgb[i + 1] = g, rgb[i + 2] = b;
    }
};

/// Orthographic projection of world point p to pixel coordinates for `s` and `lo`..`hi`
/// (the framed box): the camera math that render() uses (tests check it).
void projectPoint(const RenderSettings& s, const Vec3f& lo, const Vec3f& hi, const Vec3f& p, float& px, float& py);

/// Render a density grid. `target` (optional) draws the target's silhouette contour in red.
Image renderDensity(const openvdb::FloatGrid& density, const RenderSettings& s, const SdfFieldView* target = nullptr);

/// Tile images into a grid of `columns` (a contact sheet).
Image contactSheet(const std::vector<Image>& images, int columns);

/// Write a PNG with libpng (atomically). @throw IoError naming the path.
void writePng(const Image& img, const std::string& path);

}  // namespace cloud
