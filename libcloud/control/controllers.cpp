#include "libcloud/control/controllers.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "libcloud/core/error.h"
#include "libcloud/core/params.h"

namespace cloud {

ShapeControlParams shapeControlFromParams(const ParamSet& p) {
    ShapeControlParams s;
    s.cpFraction = float(p.getFloat("control.cp_fraction"));
    s.cpTravelTime = float(p.getFloat("control.cp_travel_time"));
    s.cpRadius = float(p.getFloat("control.cp_radius"));
    s.cpStiffness = float(p.getFloat("control.cp_stiffness"));
    s.cpDrag = float(p.getFloat("control.cp_drag"));
    s.medialThreshold = float(p.getFloat("control.medial_threshold"));
    s.medialMinDepth = float(p.getFloat("control.medial_min_depth"));
    s.medialCell = float(p.getFloat("control.medial_cell"));
    s.medialShapeGain = float(p.getFloat("control.medial_shape_gain"));
    s.medialBoundaryGain = float(p.getFloat("control.medial_boundary_gain"));
    s.seed = uint64_t(p.getInt("particles.seed"));
    return s;
}

// ---------------------------------------------------------------------------- buckets

void PointBuckets::build(const Vec3f* points, std::size_t m, float cellSize) {
    if (!(cellSize > 0.f)) CLOUD_THROW(ValueError, "point buckets: cell size " << cellSize << " m must be > 0");
    point = points;
    count = uint32_t(m);
    Vec3f lo(0, 0, 0), hi(0, 0, 0);
    if (m) lo = hi = points[0];
    for (std::size_t i = 1; i < m; ++i) lo = vmin(lo, points[i]), hi = vmax(hi, points[i]);
    // At most ~2^22 cells: a sparse set over a huge box gets larger cells (still exact).
    cell = cellSize;
    for (;;) {
        double total = 1;
        for (int a = 0; a < 3; ++a) total *= double(int((hi[a] - lo[a]) / cell) + 1);
        if (total <= double(1 << 22)) break;
        cell *= 2.f;
    }
    origin = lo;
    for (int a = 0; a < 3; ++a) n[a] = int((hi[a] - lo[a]) / cell) + 1;
    const std::size_t cells = std::size_t(n[0]) * n[1] * n[2];
    start.assign(cells + 1, 0);
    index.resize(m);
    const PointBucketsView v = view();
    std::vector<uint32_t> cid(m);
    for (std::size_t i = 0; i < m; ++i) {
        cid[i] = v.cellIndex(v.cellCoord(points[i].x, 0), v.cellCoord(points[i].y, 1), v.cellCoord(points[i].z, 2));
        ++start[cid[i] + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < m; ++i) index[fill[cid[i]]++] = uint32_t(i);  // index order within a cell
}

PointBucketsView PointBuckets::view() const {
    PointBucketsView v;
    v.origin = origin;
    v.cell = cell;
    for (int a = 0; a < 3; ++a) v.n[a] = n[a];
    v.start = start.data();
    v.index = index.data();
    v.point = point;
    v.count = count;
    return v;
}

// ---------------------------------------------------------------------------- control particles

namespace {

// A portable seeded stream (std::shuffle's distribution is implementation-defined).
uint64_t nextRandom(uint64_t& s) {
    const uint64_t r = splitmix64(s);
    s += kSplitMixGamma;
    return r;
}

struct CellPick {
    std::size_t point;
    float d2;
};

// One representative per occupied cell of size `cell` over the box from `lo` (the member
// nearest the cell centre; ties: lower index), in ascending cell-key order.
std::vector<std::size_t> representatives(const std::vector<Vec3f>& pts, const Vec3f& lo, float cell) {
    std::unordered_map<uint64_t, CellPick> best;
    best.reserve(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        uint64_t key = 0;
        float d2 = 0.f;
        for (int a = 0; a < 3; ++a) {
            const float f = (pts[i][a] - lo[a]) / cell;
            const uint64_t c = uint64_t(std::max(0.f, std::floor(f)));
            const float off = (f - (float(c) + 0.5f)) * cell;
            d2 += off * off;
            key = key * 2097152ull + std::min<uint64_t>(c, 2097151ull);
        }
        auto it = best.find(key);
        if (it == best.end())
            best.emplace(key, CellPick{i, d2});
        else if (d2 < it->second.d2)
            it->second = CellPick{i, d2};
    }
    std::vector<std::pair<uint64_t, std::size_t>> sorted;
    sorted.reserve(best.size());
    for (const auto& kv : best) sorted.emplace_back(kv.first, kv.second.point);
    std::sort(sorted.begin(), sorted.end());
    std::vector<std::size_t> out;
    out.reserve(sorted.size());
    for (const auto& s : sorted) out.push_back(s.second);
    return out;
}

}  // namespace

std::vector<Vec3f> sampleRepresentatives(const std::vector<Vec3f>& pts, std::size_t n, uint64_t seed, float* cellOut) {
    if (n == 0) return {};
    if (pts.size() < n)
        CLOUD_THROW(ValueError, "control particles: " << n << " wanted from only " << pts.size() << " points");
    Vec3f lo = pts[0], hi = pts[0];
    for (const auto& p : pts) lo = vmin(lo, p), hi = vmax(hi, p);
    const Vec3f ext = hi - lo;
    float big = std::max({ext.x, ext.y, ext.z, 1e-6f}) * 1.001f, small = big * 1e-6f;
    if (representatives(pts, lo, small).size() < n)
        CLOUD_THROW(ValueError, "control particles: fewer than " << n << " distinct points to sample from");
    // Largest cell that still gives n occupied cells (bisection; the count is not strictly
    // monotone in the cell size, so keep the last size that worked).
    for (int it = 0; it < 24; ++it) {
        const float mid = std::sqrt(big * small);
        if (representatives(pts, lo, mid).size() >= n)
            small = mid;
        else
            big = mid;
    }
    std::vector<std::size_t> reps = representatives(pts, lo, small);
    // A seeded subset of exactly n (partial Fisher-Yates), then back in cell order.
    uint64_t s = seed * 0x2545F4914F6CDD1Dull + 0x5851F42D4C957F2Dull;
    for (std::size_t k = 0; k < n; ++k) {
        const std::size_t j = k + std::size_t(nextRandom(s) % uint64_t(reps.size() - k));
        std::swap(reps[k], reps[j]);
    }
    reps.resize(n);
    std::sort(reps.begin(), reps.end());
    std::vector<Vec3f> out;
    out.reserve(n);
    for (std::size_t r : reps) out.push_back(pts[r]);
    if (cellOut) *cellOut = small;
    return out;
}

namespace {

Vec3f principalAxis(const std::vector<Vec3f>& a, const std::vector<uint32_t>& ia, const std::vector<Vec3f>& b,
                    const std::vector<uint32_t>& ib, std::size_t lo, std::size_t hi) {
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    auto add = [&](const std::vector<Vec3f>& p, const std::vector<uint32_t>& idx) {
        Eigen::Vector3d m = Eigen::Vector3d::Zero();
        for (std::size_t k = lo; k < hi; ++k) m += Eigen::Vector3f(&p[idx[k]].x).cast<double>();
        m /= double(hi - lo);
        for (std::size_t k = lo; k < hi; ++k) {
            const Eigen::Vector3d d = Eigen::Vector3f(&p[idx[k]].x).cast<double>() - m;
            C += d * d.transpose();
        }
    };
    add(a, ia);
    add(b, ib);
    // The eigenvector of the largest eigenvalue (Eigen sorts them increasing), its sign fixed
    // so that its largest component is positive: the same axis for the same sets.
    const Eigen::Vector3d v = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(2);
    Eigen::Index big = 0;
    v.cwiseAbs().maxCoeff(&big);
    const double sign = v[big] < 0 ? -1.0 : 1.0;
    return Vec3f(float(sign * v[0]), float(sign * v[1]), float(sign * v[2]));
}

void matchRange(const std::vector<Vec3f>& a, std::vector<uint32_t>& ia, const std::vector<Vec3f>& b,
                std::vector<uint32_t>& ib, std::size_t lo, std::size_t hi) {
    if (hi - lo <= 1) return;
    const Vec3f axis = principalAxis(a, ia, b, ib, lo, hi);
    auto byAxis = [&](const std::vector<Vec3f>& p) {
        return [&p, axis](uint32_t x, uint32_t y) {
            const float px = dot(p[x], axis), py = dot(p[y], axis);
            return px != py ? px < py : x < y;
        };
    };
    const std::size_t mid = lo + (hi - lo) / 2;
    std::nth_element(ia.begin() + long(lo), ia.begin() + long(mid), ia.begin() + long(hi), byAxis(a));
    std::nth_element(ib.begin() + long(lo), ib.begin() + long(mid), ib.begin() + long(hi), byAxis(b));
    matchRange(a, ia, b, ib, lo, mid);
    matchRange(a, ia, b, ib, mid, hi);
}

}  // namespace

std::vector<uint32_t> matchPrincipalAxes(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
    if (a.size() != b.size())
        CLOUD_THROW(ValueError, "control particles: cannot match " << a.size() << " sources to " << b.size()
                                                                   << " targets one to one");
    std::vector<uint32_t> ia(a.size()), ib(b.size());
    std::iota(ia.begin(), ia.end(), 0u);
    std::iota(ib.begin(), ib.end(), 0u);
    matchRange(a, ia, b, ib, 0, a.size());
    std::vector<uint32_t> perm(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) perm[ia[k]] = ib[k];
    return perm;
}

ControlParticleSet buildControlParticles(const std::vector<Vec3f>& cloud, const std::vector<Vec3f>& targetPoints,
                                         const ShapeControlParams& p) {
    std::size_t n = std::max<std::size_t>(8, std::size_t(std::lround(double(p.cpFraction) * double(cloud.size()))));
    n = std::min({n, cloud.size(), targetPoints.size()});
    if (n == 0) CLOUD_THROW(ValueError, "control particles: the cloud or the target is empty");
    float cellA = 0, cellB = 0;
    ControlParticleSet set;
    set.from = sampleRepresentatives(cloud, n, p.seed, &cellA);
    std::vector<Vec3f> to = sampleRepresentatives(targetPoints, n, p.seed + 1, &cellB);
    const std::vector<uint32_t> perm = matchPrincipalAxes(set.from, to);
    set.to.resize(n);
    for (std::size_t k = 0; k < n; ++k) set.to[k] = to[perm[k]];
    set.spacing = std::max(cellA, cellB);
    set.travelTime = p.cpTravelTime;
    set.update(0.f, p.cpRadius * set.spacing);
    return set;
}

void ControlParticleSet::update(float t, float radius) {
    elapsed = t;
    const std::size_t n = size();
    pos.resize(n);
    vel.resize(n);
    const float u = t / travelTime;
    const float s = cpEase(u), r = cpEaseRate(u) / travelTime;
    for (std::size_t k = 0; k < n; ++k) {
        const Vec3f d = to[k] - from[k];
        pos[k] = u >= 1.f ? to[k] : from[k] + d * s;  // exactly at the target once T is over
        vel[k] = d * r;
    }
    buckets.build(pos.data(), n, radius);
}

std::size_t ControlParticleSet::bytes() const {
    return (from.capacity() + to.capacity() + pos.capacity() + vel.capacity()) * sizeof(Vec3f) + buckets.bytes();
}

// ---------------------------------------------------------------------------- medial axis

MedialAxis extractMedialAxis(const SdfField& f, float threshold, float minDepthVoxels, float cellVoxels) {
    const int nx = f.n[0], ny = f.n[1], nz = f.n[2];
    const float v = f.voxel;
    const SdfFieldView view = f.view();
    const float minDepth = minDepthVoxels * v;
    const int c = std::max(1, int(std::lround(cellVoxels)));
    struct Pick {
        float depth;
        std::size_t voxel;
    };
    std::unordered_map<uint64_t, Pick> cells;
    MedialAxis m;
    std::size_t deepest = ~std::size_t(0);
    float deepestDepth = 0.f;
    const float inv2v = 1.f / (2.f * v);
    for (int k = 1; k + 1 < nz; ++k)
        for (int j = 1; j + 1 < ny; ++j)
            for (int i = 1; i + 1 < nx; ++i) {
                const std::size_t id = view.index(i, j, k);
                const float depth = -f.phi[id];
                if (depth <= 0.f) continue;
                if (depth > deepestDepth) deepestDepth = depth, deepest = id;
                if (depth < minDepth) continue;
                const Vec3f g((f.phi[view.index(i + 1, j, k)] - f.phi[view.index(i - 1, j, k)]) * inv2v,
                              (f.phi[view.index(i, j + 1, k)] - f.phi[view.index(i, j - 1, k)]) * inv2v,
                              (f.phi[view.index(i, j, k + 1)] - f.phi[view.index(i, j, k - 1)]) * inv2v);
                if (length(g) >= threshold) continue;
                ++m.candidates;
                const uint64_t key = (uint64_t(i / c) << 42) | (uint64_t(j / c) << 21) | uint64_t(k / c);
                auto it = cells.find(key);
                if (it == cells.end())
                    cells.emplace(key, Pick{depth, id});
                else if (depth > it->second.depth)  // scan order: the first of equals stays
                    it->second = Pick{depth, id};
            }
    if (deepest == ~std::size_t(0)) CLOUD_THROW(ValueError, "medial axis: the target has no interior voxel");
    std::vector<std::size_t> ids;
    ids.reserve(cells.size());
    for (const auto& kv : cells) ids.push_back(kv.second.voxel);
    if (ids.empty()) ids.push_back(deepest);  // thinner than minDepth everywhere: its deepest point
    std::sort(ids.begin(), ids.end());
    for (std::size_t id : ids) {
        const int i = int(id % std::size_t(nx)), j = int((id / std::size_t(nx)) % std::size_t(ny)),
                  k = int(id / (std::size_t(nx) * std::size_t(ny)));
        m.points.push_back(f.origin + Vec3f(float(i), float(j), float(k)) * v);
        m.depth.push_back(-f.phi[id]);
    }
    m.buckets.build(m.points.data(), m.points.size(), float(c) * v * 2.f);
    return m;
}

}  // namespace cloud
