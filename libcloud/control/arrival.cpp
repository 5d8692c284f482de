#include "libcloud/control/arrival.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "libcloud/core/radix_queue.h"

namespace cloud {

namespace {

/// The radius (m) of a sphere of the volume that `fillCount` lattice points at `spacing` m
/// fill: how far the fill carries cloud across a target.
double fillRadius(std::size_t fillCount, float spacing) {
    const double volume = double(fillCount) * double(spacing) * spacing * spacing;
    return std::cbrt(3.0 * volume / (4.0 * double(kPi)));
}

}  // namespace

FillGuide buildFillGuide(const SdfFieldView& target, const Vec3f* x, std::size_t n, const FillGuideSettings& s,
                         std::size_t fillCount) {
    FillGuide out;
    if (!target.valid() || !(s.spacing > 0.f)) return out;
    const Vec3f lo = target.boxMin(), hi = target.boxMax();
    const Vec3f ext = hi - lo;
    float c = s.spacing;
    int dim[3];
    for (;;) {
        for (int a = 0; a < 3; ++a) dim[a] = std::max(2, int(std::ceil(ext[a] / c)) + 1);
        if (std::size_t(dim[0]) * dim[1] * dim[2] <= s.maxCells) break;
        c *= 1.25f;
    }
    const std::size_t nx = dim[0], ny = dim[1], nz = dim[2], cells = nx * ny * nz;
    auto index = [&](int i, int j, int k) { return std::size_t(i) + nx * (std::size_t(j) + ny * std::size_t(k)); };
    // Cell (i, j, k) spans lo + [i, i+1) c; its centre is the guide's node (i, j, k).
    const Vec3f origin = lo + Vec3f(0.5f, 0.5f, 0.5f) * c;

    // Particles per cell (a lattice fill at spacing d puts (c/d)^3 in each).
    std::vector<float> count(cells, 0.f);
    for (std::size_t p = 0; p < n; ++p) {
        const Vec3f q = (x[p] - lo) / c;
        const int i = int(std::floor(q.x)), j = int(std::floor(q.y)), k = int(std::floor(q.z));
        if (i < 0 || j < 0 || k < 0 || i >= dim[0] || j >= dim[1] || k >= dim[2]) continue;
        count[index(i, j, k)] += 1.f;
    }
    // Which cells lie in the target (centre inside) and well inside (half a cell deep).
    std::vector<float> phi(cells);
    tbb::parallel_for(std::size_t(0), nz, [&](std::size_t k) {
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
                phi[index(int(i), int(j), int(k))] = target.phiAt(origin + Vec3f(float(i), float(j), float(k)) * c);
    });
    // A cell's part inside the target, estimated from its centre's distance (1/2 on the
    // surface), and the particles a fill puts there: (c/d)^3 a cell inside, scaled so that
    // the target holds fillCount.
    std::vector<float> room(cells);
    tbb::parallel_for(std::size_t(0), cells,
                      [&](std::size_t id) { room[id] = std::clamp(0.5f - phi[id] / c, 0.f, 1.f); });
    float perCell = std::pow(c / s.spacing, 3.f);
    if (fillCount > 0) {
        const double inside = tbb::parallel_reduce(
            tbb::blocked_range<std::size_t>(0, cells), 0.0,
            [&](const tbb::blocked_range<std::size_t>& r, double a) {
                for (std::size_t id = r.begin(); id < r.end(); ++id) a += room[id];
                return a;
            },
            [](double a, double b) { return a + b; });
        if (inside > 0.0) perCell = float(double(fillCount) / inside);
    }
    // The cells that can be unfilled: those at least `depth` cells deep, and the cells of a
    // part too thin to hold one (an ear, a spout: inside, with no deep cell within thinReach
    // cells along each axis). A thick part's surface layer lies next to its deep cells and is
    // left out: its cells hold the half share a surface cell has room for, and testing them
    // would stir the cloud toward it for the rest of the shot (docs/READINGS.md).
    std::vector<uint8_t> eligible(cells, 0), near(cells, 0);
    for (std::size_t id = 0; id < cells; ++id) near[id] = eligible[id] = phi[id] < -s.depth * c;
    const int reach = s.thinReach;
    if (reach > 0) {
        // The deep cells dilated by `reach` along each axis in turn (a cube of side 2 reach + 1).
        std::vector<uint8_t> tmp(cells);
        for (int a = 0; a < 3; ++a) {
            const std::size_t stride = a == 0 ? 1 : a == 1 ? nx : nx * ny;
            const int len = dim[a];
            tbb::parallel_for(std::size_t(0), cells, [&](std::size_t id) {
                const int pos = int(a == 0 ? id % nx : a == 1 ? (id / nx) % ny : id / (nx * ny));
                uint8_t v = 0;
                for (int d = -reach; d <= reach && !v; ++d)
                    if (pos + d >= 0 && pos + d < len)
                        v = near[std::size_t(int64_t(id) + int64_t(d) * int64_t(stride))];
                tmp[id] = v;
            });
            near.swap(tmp);
        }
        for (std::size_t id = 0; id < cells; ++id) eligible[id] |= phi[id] < 0.f && !near[id];
    }
    std::vector<uint8_t> hole(cells, 0);
    std::vector<float> fullness(cells, INFINITY);
    tbb::parallel_for(std::size_t(0), nz, [&](std::size_t k) {
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i) {
                const std::size_t id = index(int(i), int(j), int(k));
                if (!eligible[id]) continue;
                // Particles around the cell against what a fill puts there.
                float have = 0.f, want = 0.f;
                for (int dk = -1; dk <= 1; ++dk)
                    for (int dj = -1; dj <= 1; ++dj)
                        for (int di = -1; di <= 1; ++di) {
                            const int a = int(i) + di, b = int(j) + dj, e = int(k) + dk;
                            if (a < 0 || b < 0 || e < 0 || a >= dim[0] || b >= dim[1] || e >= dim[2]) continue;
                            const std::size_t m = index(a, b, e);
                            have += count[m];
                            want += room[m];
                        }
                hole[id] = have < s.holeFraction * perCell * want;
                fullness[id] = have / (perCell * want);  // cells not tested keep the full speed
            }
    });
    for (std::size_t id = 0; id < cells; ++id) {
        out.insideCells += eligible[id];
        out.holeCells += hole[id];
    }
    if (out.holeCells == 0) return out;
    // Below slowFraction the fill slows with the share of unfilled cells, and a part the cloud
    // has not reached may be too small to count in it: the sets of them linked by steps of at
    // most clumpGap cells along each axis.
    const double clumpCells = double(s.clumpVolume) / (double(c) * c * c);
    if (s.clumpVolume > 0.f && double(out.holeCells) <= double(s.slowFraction) * double(out.insideCells)) {
        std::vector<uint8_t> seen(cells, 0);
        std::vector<uint32_t> stack;
        const int r = std::max(1, s.clumpGap), span = 2 * r + 1;  // the cube of cells one clump spans a step
        for (std::size_t id = 0; id < cells; ++id) {
            if (!hole[id] || seen[id]) continue;
            std::size_t size = 0;
            seen[id] = 1;
            stack.assign(1, uint32_t(id));
            while (!stack.empty()) {
                const uint32_t q = stack.back();
                stack.pop_back();
                ++size;
                const int i = int(q % nx), j = int((q / nx) % ny), k = int(q / (nx * ny));
                for (int d = 0; d < span * span * span; ++d) {
                    const int a = i + d % span - r, b = j + (d / span) % span - r, e = k + d / (span * span) - r;
                    if (a < 0 || b < 0 || e < 0 || a >= dim[0] || b >= dim[1] || e >= dim[2]) continue;
                    const std::size_t m = index(a, b, e);
                    if (hole[m] && !seen[m]) seen[m] = 1, stack.push_back(uint32_t(m));
                }
            }
            out.largestClump = std::max(out.largestClump, size);
        }
        out.clump = double(out.largestClump) >= clumpCells;
    }
    const bool formed = double(out.holeCells) <= double(s.formedFraction) * double(out.insideCells);
    if (formed && !out.clump) return out;
    out.clumpFill = formed;

    // Dijkstra from the unfilled cells over the 26-neighbourhood; a step through a cell outside
    // the target costs outsideCost times its length.
    std::vector<float> dist(cells, INFINITY);
    // A step's cost is positive and float addition is monotone, so Dijkstra's distances are
    // the least float path sums whatever order equal keys pop in.
    RadixQueue queue;
    for (std::size_t id = 0; id < cells; ++id)
        if (hole[id]) dist[id] = 0.f, queue.push(0.f, uint32_t(id));
    // Each step's cost inside and outside the target, and its offset in the cell array.
    float stepIn[27], stepOut[27];
    int64_t stepOffset[27];
    for (int d = 0; d < 27; ++d) {
        const int di = d % 3 - 1, dj = (d / 3) % 3 - 1, dk = d / 9 - 1;
        stepIn[d] = c * std::sqrt(float(di * di + dj * dj + dk * dk));
        stepOut[d] = stepIn[d] * s.outsideCost;
        stepOffset[d] = int64_t(di) + int64_t(nx) * (int64_t(dj) + int64_t(ny) * int64_t(dk));
    }
    while (!queue.empty()) {
        const auto [dq, id] = queue.pop();
        if (dq > dist[id]) continue;
        const int i = int(id % nx), j = int((id / nx) % ny), k = int(id / (nx * ny));
        // A cell off the box's faces has all 26 neighbours.
        const bool inner = i > 0 && j > 0 && k > 0 && i + 1 < dim[0] && j + 1 < dim[1] && k + 1 < dim[2];
        for (int d = 0; d < 27; ++d) {
            if (d == 13) continue;
            if (!inner) {
                const int a = i + d % 3 - 1, b = j + (d / 3) % 3 - 1, e = k + d / 9 - 1;
                if (a < 0 || b < 0 || e < 0 || a >= dim[0] || b >= dim[1] || e >= dim[2]) continue;
            }
            const std::size_t m = std::size_t(int64_t(id) + stepOffset[d]);
            const float w = phi[m] < 0.f ? stepIn[d] : stepOut[d];
            if (dq + w < dist[m]) {
                dist[m] = dq + w;
                queue.push(dist[m], uint32_t(m));
            }
        }
    }
    // Unit gradients by central differences (one-sided at the box's faces).
    auto f = std::make_shared<SdfField>();
    f->origin = origin;
    f->voxel = c;
    f->n[0] = dim[0], f->n[1] = dim[1], f->n[2] = dim[2];
    f->grad.assign(cells, Vec3f(0, 0, 0));
    tbb::parallel_for(std::size_t(0), nz, [&](std::size_t k) {
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i) {
                const int ijk[3] = {int(i), int(j), int(k)};
                Vec3f g;
                for (int a = 0; a < 3; ++a) {
                    int m[3] = {ijk[0], ijk[1], ijk[2]}, p[3] = {ijk[0], ijk[1], ijk[2]};
                    m[a] = std::max(0, ijk[a] - 1), p[a] = std::min(dim[a] - 1, ijk[a] + 1);
                    const float span = float(p[a] - m[a]) * c;
                    g[a] = (dist[index(p[0], p[1], p[2])] - dist[index(m[0], m[1], m[2])]) / span;
                }
                const float l = length(g);
                f->grad[index(int(i), int(j), int(k))] = l > 0.f && std::isfinite(l) ? g / l : Vec3f(0, 0, 0);
            }
    });
    // The speed toward the holes, fillSpeed min(1, phi / fillLength), is capped at the cell's
    // share, (fullness - holeFraction) / (sendFraction - holeFraction) within [0, 1], through
    // the distance it reads (the gradient keeps the path's direction); toward a clump of a formed
    // target only the cells over their share send (clumpSendFrom, clumpSendFull).
    if (s.fillLength > 0.f) {
        const float lo = out.clumpFill ? s.clumpSendFrom : s.holeFraction;
        const float span = std::max(1e-6f, (out.clumpFill ? s.clumpSendFull : s.sendFraction) - lo);
        tbb::parallel_for(std::size_t(0), cells, [&](std::size_t id) {
            dist[id] = std::min(dist[id], s.fillLength * std::clamp((fullness[id] - lo) / span, 0.f, 1.f));
        });
    }
    f->phi = std::move(dist);
    out.field = std::move(f);
    return out;
}

float fillScaleFor(const FillGuide& g, const FillGuideSettings& s, float settle) {
    if (!g.field || g.insideCells == 0) return 0.f;
    const double f = double(g.holeCells) / double(g.insideCells);
    // In the settle the share that counts as formed rises from formedFraction to slowFraction.
    const double t = std::clamp(double(settle), 0.0, 1.0);
    const double formed = double(s.formedFraction) + (1.0 - t) * double(s.slowFraction - s.formedFraction);
    const double span = double(s.slowFraction) - formed;
    if (span <= 1e-9) return f > double(s.slowFraction) ? 1.f : 0.f;
    return float(std::clamp((f - formed) / span, 0.0, 1.0));
}

float clumpScaleFor(const FillGuide& g, const FillGuideSettings& s, float settle) {
    return g.field && g.clump ? std::clamp(settle, 0.f, 1.f) * s.clumpScale : 0.f;
}

float fillPatienceFor(ArrivalSteer& p, const FillGuide& g, int frame, const FillGuideSettings& s) {
    const float share = g.insideCells ? float(double(g.holeCells) / double(g.insideCells)) : 0.f;
    if (p.bestUnfilled < 0.f || share < p.bestUnfilled - kFillProgress) p.bestUnfilled = share, p.improvedFrame = frame;
    if (!(s.patienceFrames > 0.f)) return 1.f;
    const float waited = float(frame - p.improvedFrame) - s.patienceFrames;
    return std::clamp(1.f - waited / s.patienceFrames, 0.f, 1.f);
}

float settleShareFor(int frame, int endFrame, float settleFrames, int every) {
    if (!(settleFrames > 0.f)) return 1.f;
    // The share at the end of the frames this guide drives, so that none of them fills late.
    const float last = float(frame + std::max(1, every));
    const float left = float(endFrame) - settleFrames - last;
    return std::clamp(left / (0.5f * settleFrames), 0.f, 1.f);
}

float settleSecondsFor(std::size_t fillCount, float spacing, float seconds, float travelShare, float fillSpeed,
                       float settleTime, float spareSeconds) {
    if (!(settleTime > 0.f)) return 0.f;
    if (!(fillSpeed > 0.f)) return settleTime;  // no fill drive: nothing to fade
    const double radius = fillRadius(fillCount, spacing);
    const double slack = double(seconds) * (1.0 - double(travelShare)) - radius / double(fillSpeed) +
                         double(std::max(0.f, spareSeconds));
    return float(std::clamp(slack, 0.0, double(settleTime)));
}

float farthestFrom(const SdfFieldView& target, const Vec3f* x, std::size_t n) {
    if (!target.valid()) return 0.f;
    return tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, n), 0.f,
        [&](const tbb::blocked_range<std::size_t>& r, float m) {
            for (std::size_t i = r.begin(); i < r.end(); ++i) m = std::max(m, target.phiAt(x[i]));
            return m;
        },
        [](float a, float b) { return std::max(a, b); });
}

float approachSpeedFor(float distance, float seconds, float travelShare, float minSpeed, float maxSpeed, bool* late) {
    const float need = seconds > 0.f && travelShare > 0.f ? distance / (travelShare * seconds) : INFINITY;
    if (late) *late = need > maxSpeed;
    return std::min(maxSpeed, std::max(minSpeed, need));
}

float fillSpeedFor(std::size_t fillCount, float spacing, float seconds, float travelShare, float minSpeed,
                   float maxSpeed) {
    if (!(minSpeed > 0.f)) return 0.f;  // control.fill_speed 0: no fill drive
    const double radius = fillRadius(fillCount, spacing);
    const double formSeconds = double(seconds) * (1.0 - double(travelShare));
    const double need = formSeconds > 0.0 ? radius / formSeconds : double(maxSpeed);
    return float(std::max(double(minSpeed), std::min(double(maxSpeed), need)));
}

}  // namespace cloud
