#include "vdb/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <openvdb/tools/Interpolation.h>
#include <png.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"

namespace cloud {

namespace {

// Camera basis for a preset: forward (view direction), right, up.
void basis(const std::string& view, Vec3f& fwd, Vec3f& right, Vec3f& up) {
    up = Vec3f(0, 1, 0);
    if (view == "front")
        fwd = Vec3f(0, 0, -1);
    else if (view == "back")
        fwd = Vec3f(0, 0, 1);
    else if (view == "left")
        fwd = Vec3f(1, 0, 0);
    else if (view == "right")
        fwd = Vec3f(-1, 0, 0);
    else if (view == "top")
        fwd = Vec3f(0, -1, 0), up = Vec3f(0, 0, -1);
    else if (view == "three-quarter")
        fwd = Vec3f(-0.6f, -0.35f, -0.72f);
    else
        CLOUD_THROW(ValueError, "view '" << view << "': expected front|back|left|right|top|three-quarter");
    fwd = fwd / length(fwd);
    right = cross(fwd, up);
    right = right / length(right);
    up = cross(right, fwd);
}

struct Frame {
    Vec3f fwd, right, up, centre;
    float halfW, halfH, depth;
};

Frame makeFrame(const RenderSettings& s, const Vec3f& lo, const Vec3f& hi) {
    Frame f;
    basis(s.view, f.fwd, f.right, f.up);
    f.centre = (lo + hi) * 0.5f;
    const Vec3f e = (hi - lo) * 0.5f;
    // Half extents of the box's projection on right and up.
    const float er = std::abs(e.x * f.right.x) + std::abs(e.y * f.right.y) + std::abs(e.z * f.right.z);
    const float eu = std::abs(e.x * f.up.x) + std::abs(e.y * f.up.y) + std::abs(e.z * f.up.z);
    const float aspect = float(s.width) / float(s.height);
    float hw = er * (1 + 2 * s.margin), hh = eu * (1 + 2 * s.margin);
    if (hw / hh < aspect)
        hw = hh * aspect;
    else
        hh = hw / aspect;
    f.halfW = std::max(hw, 1e-6f), f.halfH = std::max(hh, 1e-6f);
    f.depth = length(e) * 1.01f + 1e-6f;
    return f;
}

float srgb(float v) {
    v = std::max(0.f, std::min(1.f, v));
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

}  // namespace

void projectPoint(const RenderSettings& s, const Vec3f& lo, const Vec3f& hi, const Vec3f& p, float& px, float& py) {
    Frame f = makeFrame(s, lo, hi);
    const Vec3f d = p - f.centre;
    px = (dot(d, f.right) / f.halfW * 0.5f + 0.5f) * s.width;
    py = (0.5f - dot(d, f.up) / f.halfH * 0.5f) * s.height;
}

namespace {

// The density at p: the dense copy sampled, 0 outside its box.
float densityAt(const SdfFieldView& dv, const Vec3f& p) {
    if (!dv.valid()) return 0.f;
    const Vec3f a = dv.boxMin(), b = dv.boxMax();
    if (p.x < a.x || p.y < a.y || p.z < a.z || p.x > b.x || p.y > b.y || p.z > b.z) return 0.f;
    return std::max(0.f, dv.sample(p).phi);
}

// The box the camera frames: the settings' frame, else the active voxels' (`bb`), else
// -1..1 m.
void framedBox(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& bb, const RenderSettings& s, Vec3f& lo,
               Vec3f& hi) {
    if (s.haveFrame)
        lo = s.frameLo, hi = s.frameHi;
    else if (!bb.empty()) {
        auto wlo = grid.indexToWorld(bb.min()), whi = grid.indexToWorld(bb.max());
        lo = Vec3f(float(wlo[0]), float(wlo[1]), float(wlo[2])),
        hi = Vec3f(float(whi[0]), float(whi[1]), float(whi[2]));
    } else {
        lo = Vec3f(-1, -1, -1), hi = Vec3f(1, 1, 1);
    }
}

// Dense copy of the active box `bb` grown by a voxel (preview sizes are small); no voxels
// give an empty field.
SdfField denseCopy(const openvdb::FloatGrid& grid, openvdb::CoordBBox bb) {
    SdfField dens;
    if (bb.empty()) return dens;
    bb.expand(1);
    auto o = grid.indexToWorld(bb.min());
    dens.origin = Vec3f(float(o[0]), float(o[1]), float(o[2]));
    dens.voxel = float(grid.voxelSize()[0]);
    for (int a = 0; a < 3; ++a) dens.n[a] = bb.dim()[a];
    dens.phi.resize(std::size_t(dens.n[0]) * dens.n[1] * dens.n[2]);
    auto acc = grid.getConstAccessor();
    for (int k = 0; k < dens.n[2]; ++k)
        for (int j = 0; j < dens.n[1]; ++j)
            for (int i = 0; i < dens.n[0]; ++i)
                dens.phi[dens.view().index(i, j, k)] = acc.getValue(bb.min() + openvdb::Coord(i, j, k));
    return dens;
}

// Sun transmittance per density voxel, by marching toward the sun: a field on the lattice
// of `dens`.
SdfField sunTransmittance(const SdfField& dens, const Vec3f& sun, float step, float extinction) {
    const SdfFieldView dv = dens.view();
    const float vs = dens.voxel;
    std::vector<float> tsun(dens.phi.size(), 1.f);
    if (dv.valid()) {
        tbb::parallel_for(0, dv.n[2], [&](int k) {
            for (int j = 0; j < dv.n[1]; ++j)
                for (int i = 0; i < dv.n[0]; ++i) {
                    const std::size_t id = dv.index(i, j, k);
                    Vec3f p = dv.origin + Vec3f(float(i), float(j), float(k)) * vs;
                    float tau = 0.f;
                    for (int n = 1; n < 4 * (dv.n[0] + dv.n[1] + dv.n[2]); ++n) {
                        const Vec3f q = p + sun * (n * step);
                        const Vec3f a = dv.boxMin(), b = dv.boxMax();
                        if (q.x < a.x || q.y < a.y || q.z < a.z || q.x > b.x || q.y > b.y || q.z > b.z) break;
                        tau += densityAt(dv, q) * extinction * step;
                        if (tau > 20.f) break;
                    }
                    tsun[id] = std::exp(-tau);
                }
        });
    }
    SdfField tfield = dens;
    tfield.phi = tsun;
    return tfield;
}

/// What a pixel's ray reads: the camera, the density and its sun transmittance.
struct PixelRays {
    const RenderSettings& s;
    const Frame& f;
    SdfFieldView dv, tv;
    float step;

    // Where the ray of pixel (x, y) starts, in front of the framed box.
    Vec3f rayOrigin(int x, int y) const {
        const float u = ((x + 0.5f) / s.width * 2.f - 1.f) * f.halfW;
        const float v = (1.f - (y + 0.5f) / s.height * 2.f) * f.halfH;
        return f.centre + f.right * u + f.up * v - f.fwd * f.depth;
    }

    // The colour of pixel (x, y): its ray from o through the density, over a soft sky gradient.
    void shade(Image& img, int x, int y, const Vec3f& o) const {
        float T = 1.f, L = 0.f;
        const int steps = int(2.f * f.depth / step) + 1;
        for (int n = 0; n < steps && T > 1e-3f; ++n) {
            const Vec3f p = o + f.fwd * ((n + 0.5f) * step);
            const float d = densityAt(dv, p);
            if (d <= 0.f) continue;
            const float sigma = d * s.extinction;
            const float ts = dv.valid() ? std::max(0.f, std::min(1.f, tv.sample(p).phi)) : 1.f;
            // Single scattering, isotropic phase (1/4pi) times the sun's solid-angle-weighted
            // radiance folded into `sun`; sky light as a constant ambient term.
            const float Ls = s.albedo * 0.25f * (s.sun * ts + s.sky);
            const float a = std::exp(-sigma * step);
            L += T * (1.f - a) * Ls;
            T *= a;
        }
        const float bg = 0.25f + 0.35f * (1.f - float(y) / s.height);
        const float r = L + T * bg * 0.55f, g = L + T * bg * 0.7f, b = L + T * bg;
        img.set(x, y, uint8_t(255 * srgb(r)), uint8_t(255 * srgb(g)), uint8_t(255 * srgb(b)));
    }

    // Whether the ray from o passes inside the target (its smallest phi is negative).
    bool hitsTarget(const SdfFieldView& target, const Vec3f& o) const {
        float minPhi = 1e30f;
        const float tstep = std::max(0.5f * target.voxel, step);
        const int tsteps = int(2.f * f.depth / tstep) + 1;
        for (int n = 0; n < tsteps; ++n) minPhi = std::min(minPhi, target.sample(o + f.fwd * ((n + 0.5f) * tstep)).phi);
        return minPhi < 0.f;
    }
};

// The target's silhouette outlined in red: the pixels inside it with a neighbour outside.
void outlineTarget(Image& img, const std::vector<uint8_t>& inTarget) {
    const int w = img.width, h = img.height;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const bool in = inTarget[std::size_t(y) * w + x];
            bool edge = false;
            for (int dy = -1; dy <= 1 && !edge; ++dy)
                for (int dx = -1; dx <= 1 && !edge; ++dx) {
                    const int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
                    edge = inTarget[std::size_t(yy) * w + xx] != in;
                }
            if (edge && in) img.set(x, y, 230, 30, 30);
        }
}

}  // namespace

Image renderDensity(const openvdb::FloatGrid& grid, const RenderSettings& s, const SdfFieldView* target) {
    if (s.width < 1 || s.height < 1 || s.width > 16384 || s.height > 16384)
        CLOUD_THROW(ValueError, "image size " << s.width << "x" << s.height << ": expected 1..16384 pixels a side");
    Image img;
    img.width = s.width, img.height = s.height;
    img.rgb.assign(std::size_t(s.width) * s.height * 3, 0);
    const openvdb::CoordBBox bb = grid.evalActiveVoxelBoundingBox();
    Vec3f lo, hi;
    framedBox(grid, bb, s, lo, hi);
    const Frame f = makeFrame(s, lo, hi);
    const Vec3f sun = s.sunDir / length(s.sunDir);
    const float step = 0.5f * float(grid.voxelSize()[0]);
    const SdfField dens = denseCopy(grid, bb);
    const SdfField tfield = sunTransmittance(dens, sun, step, s.extinction);
    const PixelRays view{s, f, dens.view(), tfield.view(), step};
    std::vector<uint8_t> inTarget(target ? img.rgb.size() / 3 : 0, 0);
    tbb::parallel_for(0, s.height, [&](int y) {
        for (int x = 0; x < s.width; ++x) {
            const Vec3f o = view.rayOrigin(x, y);
            view.shade(img, x, y, o);
            if (target) inTarget[std::size_t(y) * s.width + x] = view.hitsTarget(*target, o);
        }
    });
    if (target) outlineTarget(img, inTarget);
    return img;
}

Image contactSheet(const std::vector<Image>& images, int columns) {
    Image out;
    if (images.empty()) return out;
    columns = std::max(1, std::min(columns, int(images.size())));
    const int rows = (int(images.size()) + columns - 1) / columns;
    const int w = images[0].width, h = images[0].height;
    out.width = w * columns, out.height = h * rows;
    out.rgb.assign(std::size_t(out.width) * out.height * 3, 255);
    for (std::size_t n = 0; n < images.size(); ++n) {
        const int ox = int(n % columns) * w, oy = int(n / columns) * h;
        for (int y = 0; y < std::min(h, images[n].height); ++y)
            for (int x = 0; x < std::min(w, images[n].width); ++x) {
                const std::size_t s = 3 * (std::size_t(y) * images[n].width + x);
                out.set(ox + x, oy + y, images[n].rgb[s], images[n].rgb[s + 1], images[n].rgb[s + 2]);
            }
    }
    return out;
}

void writePng(const Image& img, const std::string& path) {
    writeAtomically(path, [&](const std::string& tmp) {
        FILE* fp = std::fopen(tmp.c_str(), "wb");
        if (!fp) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
        png_infop info = png ? png_create_info_struct(png) : nullptr;
        if (!png || !info || setjmp(png_jmpbuf(png))) {
            if (png) png_destroy_write_struct(&png, info ? &info : nullptr);
            std::fclose(fp);
            CLOUD_THROW(IoError, qpath(path) << ": PNG encoding failed");
        }
        png_init_io(png, fp);
        png_set_IHDR(png, info, img.width, img.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
        png_write_info(png, info);
        for (int y = 0; y < img.height; ++y)
            png_write_row(png, const_cast<png_bytep>(img.rgb.data() + 3 * std::size_t(y) * img.width));
        png_write_end(png, nullptr);
        png_destroy_write_struct(&png, &info);
        if (std::fclose(fp) != 0) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

}  // namespace cloud
