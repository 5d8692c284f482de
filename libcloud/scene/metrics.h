// libcloud/scene/metrics.h - the per-frame numbers of a run, declared once in CLOUD_METRICS: the
// Metrics struct, the columns of metrics.csv and metrics.jsonl and the checkpoint's report
// records (libcloud/scene/checkpoint.cpp) are all generated from that one list, in its order.
#pragma once

#include <cstddef>
#include <map>
#include <string>

namespace cloud {

/// Where a metric appears besides the checkpoint's report records (which hold every field).
namespace metric {
constexpr unsigned kFiles = 1;     ///< a column of metrics.csv and a key of metrics.jsonl
constexpr unsigned kTheta = 2;     ///< ... only when the microphysics ran (Metrics::hasTheta)
constexpr unsigned kOptional = 4;  ///< a report record may lack it (read as the initial value)
}  // namespace metric

// X(type, member, initial value, key, flags, help): one field a line, in the files' column
// order; `key` names it in every file, `flags` are metric::k*.
// clang-format off
#define CLOUD_METRICS(X) \
    X(std::size_t, count, 0, "count", metric::kFiles, "cloud particles") \
    X(double, meanDensity, 0, "mean_density", metric::kFiles, "mean rho/rho0") \
    X(double, fracBelow, 0, "frac_below", metric::kFiles, "fraction with rho < (1 - eta) rho0") \
    X(double, fracAbove, 0, "frac_above", metric::kFiles, "fraction with rho > (1 + eta) rho0") \
    X(double, meanMomentum, 0, "mean_momentum", metric::kFiles, "mean |m v|, kg m/s") \
    X(double, kineticEnergy, 0, "kinetic_energy", metric::kFiles, "sum 1/2 m |v|^2, J") \
    X(double, iou, 0, "iou", metric::kFiles, "intersection over union of the splat and the target (splat.h)") \
    X(double, coverage, 0, "coverage", metric::kFiles, "fraction of the target's interior the splat fills (splat.h)") \
    X(double, leakage, 0, "leakage", metric::kFiles, "fraction of particles with phi > h") \
    X(std::size_t, air, 0, "air", metric::kFiles, "air parcels") \
    X(std::size_t, condensed, 0, "condensed", metric::kFiles, "particles condensed this frame") \
    X(std::size_t, evaporated, 0, "evaporated", metric::kFiles, "particles evaporated this frame") \
    X(double, totalMass, 0, "total_mass", metric::kFiles, "kg, cloud + air") \
    X(double, totalWater, 0, "total_water", metric::kFiles, "kg, w and v of the cloud + q_v of the air") \
    X(double, liquid, 0, "liquid", metric::kFiles, "kg, w of the cloud particles (air excluded)") \
    X(double, vapor, 0, "vapor", metric::kFiles, "kg, v of the cloud particles (air excluded)") \
    X(double, densityError, 0, "density_error", metric::kFiles, "mean |rho/rho0 - 1|") \
    X(double, interiorDensity, 0, "interior_density", metric::kFiles | metric::kOptional, \
      "mean rho/rho0 of the particles deeper than h inside the target, whose kernel support lies inside it: " \
      "what \"at rest density\" means for a filled target (0 = none there)") \
    X(double, profileDensity, 0, "profile_density", metric::kFiles | metric::kOptional, \
      "mean rho / (rho0 F(-phi/h)) over the particles inside the target: 1 for a target filled at rest " \
      "density, its surface layer included (control.h filledDensity; 0 = none)") \
    X(double, meanTheta, 0, "mean_theta", metric::kFiles | metric::kTheta, "K, mean potential temperature of the cloud") \
    X(double, meanHeight, 0, "mean_height", metric::kFiles | metric::kTheta, "m, mean y of the cloud (with microphysics)") \
    X(bool, hasTheta, false, "has_theta", 0, "microphysics on: meanTheta is meaningful") \
    X(bool, finite, true, "finite", 0, "no NaN/Inf in positions or velocities")
// clang-format on

/// Per-frame numbers (see the metrics files); the fields are those of CLOUD_METRICS.
struct Metrics {
#define CLOUD_METRIC_MEMBER(type, member, init, key, flags, help) type member = init;
    CLOUD_METRICS(CLOUD_METRIC_MEMBER)
#undef CLOUD_METRIC_MEMBER
};

/// A frame's report: its metrics and times (runScene's summary, the checkpoint's records).
struct FrameReport {
    int frame = 0;    ///< 0 = the initial state
    double time = 0;  ///< s
    Metrics metrics;
    double msFrame = 0;                     ///< wall time of this frame (simulation + output), ms
    std::map<std::string, double> msStage;  ///< this frame's stage times, ms
};

/// The description of one field of Metrics.
struct MetricField {
    const char* key;  ///< its name in metrics.csv, metrics.jsonl and the report records
    unsigned flags;   ///< metric::k*
    const char* help;
};

/// Calls f(field, value) for each field of `m` (a Metrics, const or not) in CLOUD_METRICS order.
template <typename M, typename F>
void forEachMetric(M& m, F&& f) {
#define CLOUD_METRIC_VISIT(type, member, init, key, flags, help) f(MetricField{key, flags, help}, m.member);
    CLOUD_METRICS(CLOUD_METRIC_VISIT)
#undef CLOUD_METRIC_VISIT
}

}  // namespace cloud
