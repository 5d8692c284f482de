// libcloud/scene/metrics_step.h - the per-frame metrics written once for both backends.
//
// Each particle adds its terms (density ratio, momentum, leakage, water, ...) to the sums of
// its block of kMetricsBlock particles, one thread a block, in index order; the block sums
// are summed again in blocks of kMetricsBlock until at most kMetricsBlock remain, which the
// host adds in order. The order of every addition is fixed by the indices alone: the same
// bits for any thread count, and on the device only the last few hundred sums (a few tens
// of KiB) reach the host instead of the particles. The air parcels add their mass and
// vapor the same way.
#pragma once

#include <cmath>
#include <vector>

#include "libcloud/control/control.h"
#include "libcloud/sph/particles.h"
#include "libcloud/core/platform.h"
#include "libcloud/geometry/sdf_field.h"

namespace cloud {

constexpr std::size_t kMetricsBlock = 256;
inline std::size_t metricsBlocks(std::size_t count) { return (count + kMetricsBlock - 1) / kMetricsBlock; }

/// The sums behind Metrics (doubles; `finite` is a count of non-finite particles).
struct MetricsSums {
    double rho = 0, err = 0, below = 0, above = 0, mom = 0, ke = 0, leak = 0, liquid = 0, vapor = 0, theta = 0, y = 0;
    double deepRho = 0, deep = 0, profRho = 0, inside = 0;
    double mass = 0, water = 0;  ///< kg: cloud + air, and (w + v) m / rho0 + q_v m / rho0
    double nonFinite = 0;

    CLOUD_HD_INLINE void add(const MetricsSums& o) {
        rho += o.rho, err += o.err, below += o.below, above += o.above, mom += o.mom, ke += o.ke, leak += o.leak;
        liquid += o.liquid, vapor += o.vapor, theta += o.theta, y += o.y;
        deepRho += o.deepRho, deep += o.deep, profRho += o.profRho, inside += o.inside;
        mass += o.mass, water += o.water, nonFinite += o.nonFinite;
    }
};

struct MetricsInput {
    std::size_t n = 0;
    const Vec3f* x = nullptr;
    const Vec3f* v = nullptr;
    const float* mass = nullptr;
    const float* water = nullptr;
    const float* vapor = nullptr;
    const float* theta = nullptr;  ///< null unless microphysics.kessler
    const float* rho = nullptr;    ///< densities at x
    SdfFieldView target;           ///< invalid: no target
    float h = 0, rho0 = 1, eta = 0.1f;
};

/// One particle's terms.
CLOUD_HD_INLINE void addParticleMetrics(const MetricsInput& in, std::size_t i, MetricsSums& a) {
    const double q = in.rho[i] / in.rho0;
    a.rho += q;
    a.err += fabs(q - 1.0);
    a.below += q < 1.0 - in.eta;
    a.above += q > 1.0 + in.eta;
    const Vec3f vi = in.v[i];
    const double sp = length(vi);
    const double m = in.mass[i];
    a.mom += m * sp;
    a.ke += 0.5 * m * sp * sp;
    if (in.target.valid()) {
        const float phi = in.target.phiAt(in.x[i]);
        a.leak += phi > in.h;
        if (phi < 0.f) {
            a.inside += 1;
            a.profRho += in.rho[i] / filledDensity(phi, in.h, in.rho0);
            if (phi < -in.h) a.deep += 1, a.deepRho += q;
        }
    }
    a.nonFinite += !(isFinite(in.x[i]) && isFinite(vi));
    a.liquid += double(in.water[i]) * m / in.rho0;
    a.vapor += double(in.vapor[i]) * m / in.rho0;
    a.mass += m;
    a.water += double(in.water[i] + in.vapor[i]) * m / in.rho0;
    if (in.theta) a.theta += in.theta[i], a.y += in.x[i].y;
}

/// out[b] = the terms of items [b kMetricsBlock, (b + 1) kMetricsBlock) of `count`, added in
/// index order by add(i, sums); one thread a block.
template <typename Exec, typename Add>
void blockSumsPass(const Exec& ex, const char* name, std::size_t count, const Add& add, MetricsSums* out) {
    const std::size_t nb = metricsBlocks(count);
    ex.parallelFor(
        name, nb,
        [=] CLOUD_HD(std::size_t b) {
            MetricsSums a;
            const std::size_t end = (b + 1) * kMetricsBlock < count ? (b + 1) * kMetricsBlock : count;
            for (std::size_t i = b * kMetricsBlock; i < end; ++i) add(i, a);
            out[b] = a;
        },
        1);
}

struct AddParticle {
    MetricsInput in;
    CLOUD_HD_INLINE void operator()(std::size_t i, MetricsSums& a) const { addParticleMetrics(in, i, a); }
};
struct AddAirParcel {
    const float* mass;
    const float* vapor;
    float rho0;
    CLOUD_HD_INLINE void operator()(std::size_t i, MetricsSums& a) const {
        a.mass += mass[i];
        a.water += double(vapor[i]) * mass[i] / rho0;
    }
};
struct AddSums {
    const MetricsSums* in;
    CLOUD_HD_INLINE void operator()(std::size_t i, MetricsSums& a) const { a.add(in[i]); }
};

/// Block sums of the particles into out[0 .. ceil(n / kMetricsBlock)).
template <typename Exec>
void metricsBlocksPass(const Exec& ex, const MetricsInput& in, MetricsSums* out) {
    blockSumsPass(ex, "metrics", in.n, AddParticle{in}, out);
}

/// Block sums of the air parcels' mass and water (q_v m / rho0).
template <typename Exec>
void airMetricsBlocksPass(const Exec& ex, std::size_t na, const float* mass, const float* vapor, float rho0,
                          MetricsSums* out) {
    blockSumsPass(ex, "metrics-air", na, AddAirParcel{mass, vapor, rho0}, out);
}

/// Sums of `count` block sums in blocks of kMetricsBlock: out[0 .. ceil(count / kMetricsBlock)).
template <typename Exec>
void metricsReducePass(const Exec& ex, const MetricsSums* in, std::size_t count, MetricsSums* out) {
    blockSumsPass(ex, "metrics-reduce", count, AddSums{in}, out);
}

/// Reduce `count` sums held in `buf` (room for count + ceil(count / kMetricsBlock) more) until
/// at most kMetricsBlock remain; returns where they start and sets count. `Exec` decides where
/// the memory lives (host for TbbExec, device for CudaExec).
template <typename Exec>
MetricsSums* metricsReduce(const Exec& ex, MetricsSums* buf, std::size_t& count) {
    MetricsSums* cur = buf;
    MetricsSums* next = buf + count;
    while (count > kMetricsBlock) {
        metricsReducePass(ex, cur, count, next);
        const std::size_t nb = metricsBlocks(count);
        cur = next;
        next = cur + nb;
        count = nb;
    }
    return cur;
}

/// Room metricsReduce needs for `count` block sums.
inline std::size_t metricsScratch(std::size_t count) {
    std::size_t total = count;
    while (count > kMetricsBlock) {
        count = metricsBlocks(count);
        total += count;
    }
    return total;
}

/// Room sumMetrics needs: the cloud's sums, then the air's.
inline std::size_t metricsRoom(std::size_t n, std::size_t airCount) {
    return metricsScratch(metricsBlocks(n)) + metricsScratch(metricsBlocks(airCount));
}

/// The whole reduction, both backends: the cloud's and the air's block sums into `buf`
/// (metricsRoom entries, where Exec's memory lives), reduced to <= kMetricsBlock each; `read(cloud,
/// c, cloudDst, air, ca, airDst)` copies both remainders to the host (a copy on the host, one
/// device read-back), which adds them in order. The air adds its mass and water.
template <typename Exec, typename Read>
MetricsSums sumMetrics(const Exec& ex, const MetricsInput& in, std::size_t airCount, const float* airMass,
                       const float* airVapor, MetricsSums* buf, const Read& read) {
    std::size_t c = metricsBlocks(in.n), ca = metricsBlocks(airCount);
    MetricsSums* cloud = buf;
    MetricsSums* air = buf + metricsScratch(c);
    metricsBlocksPass(ex, in, cloud);
    airMetricsBlocksPass(ex, airCount, airMass, airVapor, in.rho0, air);
    const MetricsSums* rc = metricsReduce(ex, cloud, c);
    const MetricsSums* ra = metricsReduce(ex, air, ca);
    std::vector<MetricsSums> hc(c), ha(ca);
    read(rc, c, hc.data(), ra, ca, ha.data());
    MetricsSums a, b;
    for (const MetricsSums& x : hc) a.add(x);
    for (const MetricsSums& x : ha) b.add(x);
    a.mass += b.mass, a.water += b.water;
    return a;
}

}  // namespace cloud
