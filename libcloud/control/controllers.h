// libcloud/control/controllers.h - the two published controls the paper compares itself with
// (its Figs 13-16), reimplemented in the same PBF: they replace only the control force of
// Algorithm 1 step 2; PBF, sources, phase transitions, output and metrics are shared.
//
//  control-particles (Madill & Mould 2013, "Target particle control of smoke simulation"):
//    N control particles are sampled in the source (the cloud as it is when the target is
//    set) and N target particles in the target, matched one to one, and each control
//    particle moves from its source point to its target along a straight path over a fixed
//    time T (smoothstep in time, so it starts and ends at rest). A fluid particle within
//    radius R of control particles is pulled toward their kernel-weighted mean position
//    and velocity (a spring and a velocity drag: the "bulk velocity field interpolated from
//    the control particles"); a fluid particle farther than R from all of them feels none.
//  sdf-medial (Yang et al., unified smoke control based on a signed distance field):
//    a boundary force along -grad phi outside the target, and a shape force toward the
//    nearest medial-axis point of the target, plus the damping of Eq 17 (so that it can
//    come to rest, as the paper's own variants do). The medial axis is extracted once per
//    target from its SDF (extractMedialAxis below) and swapped with it.
//
// The force kernels are CLOUD_HD and read only device-safe views (spans), in the style of
// passes.h; the builders (sampling, matching, medial-axis extraction, bucket grids) run on
// the host once per target (bucket grids of moving control particles once per step).
#pragma once

#include <cstdint>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/sph/kernels.h"
#include "libcloud/sph/particles.h"
#include "libcloud/core/platform.h"
#include "libcloud/geometry/sdf_field.h"
#include "libcloud/core/vec.h"

namespace cloud {

class ParamSet;

/// Settings of the two comparison controllers (parameter table: control.cp_*, control.medial_*).
struct ShapeControlParams {
    // control-particles
    float cpFraction = 0.1f;   ///< N = round(cpFraction * source particles), at least 8
    float cpTravelTime = 2.f;  ///< T: time the control particles take to reach their targets, s
    float cpRadius = 2.f;      ///< R as a multiple of the control lattice spacing
    float cpStiffness = 16.f;  ///< spring toward the weighted control position, 1/s^2
    float cpDrag = 8.f;        ///< drag toward the weighted control velocity, 1/s
    // sdf-medial
    float medialThreshold = 0.8f;      ///< medial voxel: central-difference |grad phi| below this
    float medialMinDepth = 1.5f;       ///< medial voxel: -phi at least this many voxels
    float medialCell = 2.f;            ///< thinning: at most one point per cell of this many voxels
    float medialShapeGain = 0.16f;     ///< shape force scale, m/s^2
    float medialBoundaryGain = 0.16f;  ///< boundary force scale, m/s^2
    uint64_t seed = 1;
};

/// Read control.cp_* and control.medial_* (and particles.seed) from the parameter table.
ShapeControlParams shapeControlFromParams(const ParamSet& p);

// ------------------------------------------------------------------------------------
// A uniform bucket grid over a point set (counting sort), device-safe, with an exact
// nearest-point query and a radius loop.
struct PointBucketsView {
    Vec3f origin;                     ///< world position of cell (0,0,0)'s low corner, m
    float cell = 1.f;                 ///< cell size, m
    int n[3] = {0, 0, 0};             ///< cells per axis
    const uint32_t* start = nullptr;  ///< n0*n1*n2 + 1 offsets into `index`
    const uint32_t* index = nullptr;  ///< point indices, grouped by cell
    const Vec3f* point = nullptr;     ///< the points (in their own order)
    uint32_t count = 0;

    CLOUD_HD_INLINE int cellCoord(float x, int a) const {
        int c = int(floorf((x - origin[a]) / cell));
        return c < 0 ? 0 : (c >= n[a] ? n[a] - 1 : c);
    }
    CLOUD_HD_INLINE uint32_t cellIndex(int i, int j, int k) const {
        return uint32_t(i) + uint32_t(n[0]) * (uint32_t(j) + uint32_t(n[1]) * uint32_t(k));
    }

    /// Index of the point nearest p (exact), or UINT32_MAX when there is none.
    CLOUD_HD uint32_t nearest(const Vec3f& p, float* dist2Out = nullptr) const {
        if (count == 0) return 0xFFFFFFFFu;
        // Clamp p into the grid box: for q in the box, |p-q|^2 >= e^2 + |c-q|^2 (projection
        // onto a convex set), and points in ring r are at least (r-1) cells from c.
        const Vec3f hi = origin + Vec3f(float(n[0]), float(n[1]), float(n[2])) * cell;
        const Vec3f c = vmin(vmax(p, origin), hi);
        const float e2 = length2(p - c);
        const int ci = cellCoord(c.x, 0), cj = cellCoord(c.y, 1), ck = cellCoord(c.z, 2);
        int rmax = n[0];
        if (n[1] > rmax) rmax = n[1];
        if (n[2] > rmax) rmax = n[2];
        float best = 3.4e38f;
        uint32_t bestI = 0xFFFFFFFFu;
        for (int r = 0; r <= rmax; ++r) {
            const float lb = r > 0 ? float(r - 1) * cell : 0.f;
            if (bestI != 0xFFFFFFFFu && best <= e2 + lb * lb) break;
            for (int k = ck - r; k <= ck + r; ++k) {
                if (k < 0 || k >= n[2]) continue;
                for (int j = cj - r; j <= cj + r; ++j) {
                    if (j < 0 || j >= n[1]) continue;
                    const bool edge = (k == ck - r || k == ck + r || j == cj - r || j == cj + r);
                    for (int i = ci - r; i <= ci + r; i += (edge || r == 0) ? 1 : 2 * r) {
                        if (i < 0 || i >= n[0]) continue;
                        const uint32_t cid = cellIndex(i, j, k);
                        for (uint32_t s = start[cid], se = start[cid + 1]; s < se; ++s) {
                            const uint32_t q = index[s];
                            const float d2 = length2(point[q] - p);
                            if (d2 < best || (d2 == best && q < bestI)) best = d2, bestI = q;
                        }
                    }
                }
            }
        }
        if (dist2Out) *dist2Out = best;
        return bestI;
    }

    /// Call f(q, d2) for every point q within `radius` of p (radius <= cell is cheapest).
    template <typename F>
    CLOUD_HD void forEachWithin(const Vec3f& p, float radius, const F& f) const {
        if (count == 0) return;
        const float r2 = radius * radius;
        const int lo[3] = {int(floorf((p.x - radius - origin.x) / cell)), int(floorf((p.y - radius - origin.y) / cell)),
                           int(floorf((p.z - radius - origin.z) / cell))};
        const int hi[3] = {int(floorf((p.x + radius - origin.x) / cell)), int(floorf((p.y + radius - origin.y) / cell)),
                           int(floorf((p.z + radius - origin.z) / cell))};
        for (int k = lo[2] < 0 ? 0 : lo[2]; k <= hi[2] && k < n[2]; ++k)
            for (int j = lo[1] < 0 ? 0 : lo[1]; j <= hi[1] && j < n[1]; ++j)
                for (int i = lo[0] < 0 ? 0 : lo[0]; i <= hi[0] && i < n[0]; ++i) {
                    const uint32_t cid = cellIndex(i, j, k);
                    for (uint32_t s = start[cid], se = start[cid + 1]; s < se; ++s) {
                        const uint32_t q = index[s];
                        const float d2 = length2(point[q] - p);
                        if (d2 <= r2) f(q, d2);
                    }
                }
    }
};

/// Host storage behind a PointBucketsView. `points` must outlive the view.
struct PointBuckets {
    Vec3f origin;
    float cell = 1.f;
    int n[3] = {0, 0, 0};
    std::vector<uint32_t> start, index;
    const Vec3f* point = nullptr;
    uint32_t count = 0;

    /// Bucket `count` points into cells of `cell` metres over their bounding box.
    /// @throw ValueError for a cell <= 0.
    void build(const Vec3f* points, std::size_t count, float cell);
    PointBucketsView view() const;
    std::size_t bytes() const { return (start.capacity() + index.capacity()) * sizeof(uint32_t); }
};

// ------------------------------------------------------------------------------------
// control-particles (Madill & Mould)

/// Smoothstep easing of the path: s(u) = 3u^2 - 2u^3 on [0, 1] (at rest at both ends).
CLOUD_HD_INLINE float cpEase(float u) {
    u = u < 0.f ? 0.f : (u > 1.f ? 1.f : u);
    return u * u * (3.f - 2.f * u);
}
/// ds/du.
CLOUD_HD_INLINE float cpEaseRate(float u) { return (u <= 0.f || u >= 1.f) ? 0.f : 6.f * u * (1.f - u); }

/// A matched set: control particle k travels from `from[k]` to `to[k]`.
struct ControlParticleSet {
    std::vector<Vec3f> from, to;  ///< source and target points, m (equal sizes, matched by index)
    std::vector<Vec3f> pos, vel;  ///< at the current time (updated by update()), m, m/s
    float spacing = 0.f;          ///< the control lattice spacing the samples came from, m
    float travelTime = 1.f;       ///< T, s
    float elapsed = 0.f;          ///< s since the target was set
    PointBuckets buckets;         ///< over `pos`, cell = the attraction radius

    std::size_t size() const { return from.size(); }
    /// Positions and velocities at time t (s since the target was set), rebucketed.
    void update(float t, float radius);
    std::size_t bytes() const;
    PointBucketsView view() const {
        PointBucketsView v = buckets.view();
        v.point = pos.data();
        return v;
    }
};

/// Pick exactly `n` representatives of `points` (deterministic from `seed`): one per
/// occupied cell of a coarse lattice (the member nearest the cell centre), the cell size
/// bisected until at least n cells are occupied, then a seeded random subset of n.
/// Returns the chosen points; `cellOut` receives the lattice cell size (m).
/// @throw ValueError when there are fewer than n points.
std::vector<Vec3f> sampleRepresentatives(const std::vector<Vec3f>& points, std::size_t n, uint64_t seed,
                                         float* cellOut = nullptr);

/// One-to-one matching of two equal-size point sets by recursive median splits along the
/// principal axis of their pooled (each centred on its own centroid) covariance: both sets
/// are sorted along that axis and split at the same rank, down to single points. Returns
/// perm with b[perm[k]] matched to a[k]; perm is a permutation of 0..n-1.
/// @throw ValueError when the sizes differ.
std::vector<uint32_t> matchPrincipalAxes(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b);

/// Build the control set for `cloud` (current particle positions) and `target`: N =
/// max(8, round(fraction * cloud size)) samples in the cloud, N in the target's interior
/// lattice points `targetPoints` (the source lattice inside the target), matched.
/// @throw ValueError when the target holds fewer than N lattice points.
ControlParticleSet buildControlParticles(const std::vector<Vec3f>& cloud, const std::vector<Vec3f>& targetPoints,
                                         const ShapeControlParams& p);

/// The control acceleration on a fluid particle at x with velocity v, from the control
/// particles within `radius` (Poly6-like weights (1 - r^2/R^2)^3): a = k (c - x) + kd (u - v),
/// c and u the weighted mean control position and velocity; zero when none is within R.
CLOUD_HD_INLINE Vec3f controlParticleForce(const PointBucketsView& cp, const Vec3f* cpVel, const Vec3f& x,
                                           const Vec3f& v, float radius, float stiffness, float drag) {
    float wsum = 0.f;
    Vec3f c(0.f, 0.f, 0.f), u(0.f, 0.f, 0.f);
    const float inv2 = 1.f / (radius * radius);
    cp.forEachWithin(x, radius, [&](uint32_t q, float d2) {
        const float t = 1.f - d2 * inv2;
        const float w = t * t * t;
        wsum += w;
        c += cp.point[q] * w;
        u += cpVel[q] * w;
    });
    if (wsum <= 0.f) return Vec3f(0.f, 0.f, 0.f);
    c = c / wsum;
    u = u / wsum;
    return (c - x) * stiffness + (u - v) * drag;
}

/// Algorithm 1 step 2 for control-particles: v += dt a; predict p = x + dt v.
template <typename Exec>
void controlParticlesPredictPass(const Exec& ex, ParticlesView P, PointBucketsView cp, const Vec3f* cpVel, float radius,
                                 float stiffness, float drag, float dt) {
    ex.parallelFor("control-particles", P.n, [=] CLOUD_HD(std::size_t i) {
        Vec3f v = P.v[i];
        v += controlParticleForce(cp, cpVel, P.x[i], v, radius, stiffness, drag) * dt;
        P.v[i] = v;
        P.p[i] = P.x[i] + v * dt;
    });
}

// ------------------------------------------------------------------------------------
// sdf-medial (Yang et al.)

/// Medial-axis points of a target, with the bucket grid for nearest queries.
struct MedialAxis {
    std::vector<Vec3f> points;  ///< world positions (voxel centres), m
    std::vector<float> depth;   ///< -phi at each point, m
    PointBuckets buckets;
    std::size_t candidates = 0;  ///< voxels that passed the criterion before thinning
    std::size_t bytes() const { return points.capacity() * sizeof(Vec3f) + depth.capacity() * 4 + buckets.bytes(); }
    PointBucketsView view() const {
        PointBucketsView v = buckets.view();
        v.point = points.data();
        return v;
    }
};

/// Extract the medial axis of the target from its SDF: a voxel is a medial candidate when it
/// is inside (-phi >= minDepth voxels) and the central-difference gradient of phi there has
/// |grad phi| < threshold (a true distance field has |grad phi| = 1 except where two or more
/// boundary points are nearest: on the medial axis the differences taken across the ridge
/// cancel; the Laplacian of phi is large there too, the paper's "Laplacian criteria"). The
/// candidates are thinned to at most one per cell of `cell` voxels (the deepest, ties by
/// voxel order). If no voxel passes (a target thinner than minDepth), the deepest interior
/// voxel is taken. @throw ValueError when the target has no interior voxel.
MedialAxis extractMedialAxis(const SdfField& sdf, float threshold, float minDepthVoxels, float cellVoxels);

/// The sdf-medial acceleration at x: boundary force k_b S(phi/h) (-grad phi) outside the
/// target, shape force k_s S(|m - x|/h) (m - x)/|m - x| toward the nearest medial point m,
/// and Eq 17's damping.
CLOUD_HD_INLINE Vec3f sdfMedialForce(const ControlParams& c, float kShape, float kBoundary, float h, const SdfSample& s,
                                     const Vec3f& m, bool haveM, const Vec3f& x, const Vec3f& u) {
    Vec3f f(0.f, 0.f, 0.f);
    if (s.phi > 0.f) f -= s.grad * (kBoundary * sigmoid(s.phi / h, Sigmoid::Tanh));
    if (haveM) {
        const Vec3f d = m - x;
        const float l = length(d);
        if (l > 0.f) f += d * (kShape * sigmoid(l / h, Sigmoid::Tanh) / l);
    }
    const float s2 = length2(u);
    if (s2 > 0.f) f -= u * (c.beta * sigmoid(s2 / (c.velocityUnit * c.velocityUnit), c.sigmoid) / sqrtf(s2));
    return f;
}

/// Algorithm 1 step 2 for sdf-medial: v += dt a; predict p = x + dt v.
template <typename Exec>
void sdfMedialPredictPass(const Exec& ex, ParticlesView P, SdfFieldView sdf, PointBucketsView medial, ControlParams c,
                          float kShape, float kBoundary, float h, float dt) {
    ex.parallelFor("sdf-medial", P.n, [=] CLOUD_HD(std::size_t i) {
        Vec3f v = P.v[i];
        const Vec3f x = P.x[i];
        const SdfSample s = sdf.sample(x);
        const uint32_t q = medial.nearest(x);
        const bool have = q != 0xFFFFFFFFu;
        v += sdfMedialForce(c, kShape, kBoundary, h, s, have ? medial.point[q] : x, have, x, v) * dt;
        P.v[i] = v;
        P.p[i] = x + v * dt;
    });
}

}  // namespace cloud
