#include "libcloud/core/params.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "libcloud/core/error.h"

namespace cloud {

namespace {

using K = ParamKind;

// One row of the table per kind: Bool and Choice rows are unitless ("1") and unbounded.
ParamInfo real(const char* name, const char* unit, const char* def, double min, double max, const char* help) {
    return {name, K::Float, unit, def, min, max, {}, help};
}
ParamInfo integer(const char* name, const char* unit, const char* def, double min, double max, const char* help) {
    return {name, K::Int, unit, def, min, max, {}, help};
}
ParamInfo flag(const char* name, const char* def, const char* help) {
    return {name, K::Bool, "1", def, 0, 0, {}, help};
}
ParamInfo choice(const char* name, const char* def, std::vector<std::string> choices, const char* help) {
    return {name, K::Choice, "1", def, 0, 0, std::move(choices), help};
}
ParamInfo text(const char* name, const char* unit, const char* def, const char* help) {
    return {name, K::String, unit, def, 0, 0, {}, help};
}

std::vector<ParamInfo> makeTable() {
    const double inf = 1e30;
    // One row a parameter: name, unit, default, range (real, integer), choices, help.
    // clang-format off
    return {
        // --- target signed distance fields (mesh2sdf, and targets of simulate) ---------
        real("sdf.voxel_size", "m", "0", 0, 100, "SDF voxel size; 0 = derive from sdf.resolution"),
        integer("sdf.resolution", "voxels", "128", 8, 4096, "voxels along the mesh's longest side when sdf.voxel_size is 0"),
        real("sdf.half_width", "voxels", "3", 1, 64, "narrow band of exact distances on each side of the surface"),
        real("sdf.exterior_width", "m", "0", 0, 1000, "extra exterior margin with exact distances (widens the dense box)"),
        real("sdf.max_memory", "GiB", "8", 0.001, 1024, "refuse an SDF whose estimated memory exceeds this"),

        // --- particles --------------------------------------------------------------------
        real("particles.mass", "kg", "5.12e-5", 1e-12, 1e6, "cloud particle mass (paper: 0.0512 g); sets spacing when particles.spacing is 0"),
        real("particles.spacing", "m", "0", 0, 100, "lattice spacing d of sampled sources; 0 = (mass/rest_density)^(1/3)"),
        integer("particles.seed", "1", "1", 0, 2147483647, "seed of every random choice (jitter, phase-transition picks)"),
        real("particles.jitter", "d", "0", 0, 0.5, "random offset of lattice samples, as a fraction of the spacing"),
        real("particles.max_memory", "GiB", "8", 0.001, 4096, "refuse a scene whose particles, air parcels and solver buffers are estimated above this"),
        real("particles.water", "kg/m^3", "0.8", 0, inf, "initial liquid water density w of each cloud particle"),
        real("particles.vapor", "kg/m^3", "0.2", 0, inf, "initial vapor density v of each cloud particle"),

        // --- fluid (PBF) -------------------------------------------------------------------
        real("fluid.rest_density", "kg/m^3", "1", 1e-6, 1e6, "rest density rho0 (paper: 1 kg/m^3)"),
        real("fluid.h_factor", "d", "2", 1.2, 6, "kernel radius h as a multiple of the spacing d"),
        choice("fluid.calibrate", "mass", {"mass", "none"}, "mass: scale m so a full lattice sums to rho0 exactly; none: m = rho0 d^3"),
        real("fluid.skin", "h", "0.2", 0, 1, "neighbour lists cover h(1+skin) and are rebuilt when a particle moved skin*h/2 (0 = every pass)"),
        integer("fluid.iterations", "1", "4", 0, 100, "PBF density-constraint iterations"),
        flag("cuda.graphs", "false", "CUDA backend: replay a step's PBF iterations as one CUDA graph, captured again only when its buffers move (off until measured on a card: bench_gpu --graphs)"),
        integer("fluid.substeps", "1", "2", 1, 100, "time steps per frame (dt = 1/(fps*substeps))"),
        choice("fluid.constraint", "unilateral", {"unilateral", "bilateral"}, "unilateral: only over-density is corrected; bilateral: C_i = 0 both ways"),
        real("fluid.cohesion", "1", "0", 0, 1, "unilateral constraint: under-density C_i < 0 is corrected with this weight (0 = not at all, 1 = bilateral)"),
        real("fluid.surface_rest", "rho0", "0.95", 0, 1, "unilateral constraint, with a target: over-density near the target's surface is measured against the density a filled target shows there, but no less than this share of rho0, so that the cloud's outer layer holds a fill's share instead of packing a dense skin and leaving far parts short (1 = rho0 everywhere, as the paper's PBF; 0.8 fills thin and far parts further but settles slower, docs/READINGS.md)"),
        real("fluid.relaxation", "1", "0.01", 0, 100, "PBF relaxation epsilon, as a fraction of the lambda denominator at rest"),
        flag("fluid.scorr", "false", "PBF artificial pressure s_corr (tensile instability)"),
        real("fluid.scorr_k", "1", "0.001", 0, 1, "s_corr strength k"),
        integer("fluid.scorr_n", "1", "4", 1, 8, "s_corr exponent n"),
        real("fluid.scorr_dq", "h", "0.2", 0, 1, "s_corr reference distance as a fraction of h"),
        real("fluid.xsph", "1", "0", 0, 1, "XSPH viscosity c (0 = off)"),
        real("fluid.vorticity", "1/s", "0", 0, 1e3, "vorticity confinement epsilon (0 = off)"),
        real("fluid.max_speed", "m/s", "50", 0, 1e6, "speed clamp applied after the velocity update (0 = none)"),

        // --- control force (paper Section 4) ------------------------------------------------
        choice("control.controller", "paper", {"paper", "potential", "control-particles", "sdf-medial"}, "paper: Eqs 12-17; potential: drive from the SDF gradient alone (Fig 16); control-particles: Madill & Mould's matched control particles; sdf-medial: Yang et al.'s boundary + medial-axis forces (Figs 13-14)"),
        real("control.alpha", "m/s^2", "0.16", 0, 1e4, "driving force scale alpha (Eq 15)"),
        real("control.beta", "m/s^2", "0.76", 0, 1e4, "damping force scale beta (Eq 17)"),
        choice("control.sigmoid", "tanh", {"tanh", "logistic"}, "S(x): tanh = 2/(1+e^-x)-1 (0 at 0, docs/METHOD.md); logistic = 1/(1+e^-x)"),
        choice("control.flip", "inside", {"inside", "printed", "none"}, "Eq 14 direction fix: inside = flip inside the target when N.G<0; printed = literal; none"),
        real("control.length_scale", "m", "1", 1e-6, 1e6, "phi is divided by this in Eq 15 (scenes in other units behave the same)"),
        real("control.velocity_unit", "m/s", "0.1", 1e-6, 1e6, "u is read in this unit in Eq 17's S(|u|^2): 1 = m/s, 0.1 = dm/s (default: damps cloud speeds of cm/s), 0.01 = cm/s"),
        real("control.density_unit", "kg/m^3", "0.001", 1e-9, 1e6, "rho - rho0 is read in this unit in Eq 15: 0.001 = g/m^3 (paper's 1000 g/m^3), 1 = kg/m^3"),
        choice("control.rest_profile", "filled", {"filled", "constant"}, "Eq 15's rho0: filled = the density a filled target shows at the particle's depth (zero drive on a filled target, surface included); constant = rho0 everywhere (as printed)"),
        real("control.dead_zone", "rho0", "0.1", 0, 1, "density deviations up to this fraction of rho0 count as rest in Eq 15 (default: the paper's eta; 0 = as printed)"),
        choice("control.damping_speed", "squared", {"squared", "linear"}, "Eq 17's argument: squared = S(|u|^2) as printed (quadratic drag at low speed); linear = S(|u|) (drag proportional to speed at low speed, so slow residual motion decays)"),
        real("control.surface_offset", "d", "0.5", 0, 2, "the control force reads phi + offset: particle centres settle this far inside the target's surface (default 0.5: a lattice fill's outer layer, whose d^3 cells end on the surface; 0 = as printed); phase sites read phi"),
        real("control.distance_ramp", "m/s^2", "0", 0, 1e4, "optional extra pull toward the target beyond h outside it (0 = off, not in the paper)"),

        // --- arrival (control.approach = arrive; libcloud/control/arrival.h) ---------------------------
        choice("control.approach", "arrive", {"arrive", "printed"}, "paper controller: arrive = steer toward the target at a speed that falls to zero at its surface and, inside it, toward its unfilled parts (timed by each target's \"arrive\" frame); printed = Eqs 15-17 alone"),
        real("control.approach_rate", "1/s", "4", 0.01, 100, "arrive: outside the target the steered speed is min(travel speed, this x distance)"),
        real("control.response_rate", "1/s", "16", 0.01, 1000, "arrive: the velocity follows the steered one at this rate (>= 4 x approach_rate: no overshoot)"),
        real("control.rest_share", "1", "1", 0.05, 4, "arrive: inside a target with no unfilled part the velocity falls to rest at this share of control.response_rate (below 1 the packed outer layer relaxes sooner; docs/READINGS.md)"),
        real("control.max_approach_speed", "m/s", "3", 0.01, 1e4, "arrive: the travel speed never exceeds this (a target too far for it is reported late)"),
        real("control.min_approach_speed", "m/s", "0.3", 0, 1e4, "arrive: the travel speed is at least this, however much time the shot leaves"),
        real("control.travel_share", "1", "0.5", 0.05, 1, "arrive: the cloud travels to its target in this share of the time to the target's arrival frame (the travel speed: distance over it) and forms it in the rest"),
        real("control.inside_drive", "1", "0", 0, 1, "arrive: the share of Eq 16's drive that acts inside the target (0: the fill guide alone fills it and a resting cloud keeps its density; 1: the paper's drive, which spreads the cloud's surface outward and thins its interior)"),
        real("control.fill_speed", "m/s", "0.5", 0, 1e4, "arrive: speed toward the nearest unfilled part of the target, for cloud inside it (0 = no fill drive); raised for a large target in a short shot to its volume's radius over the time travel leaves (1 - control.travel_share), up to control.max_approach_speed"),
        choice("control.surface_steer", "guide", {"guide", "inward"}, "arrive: outside the target while it lacks cloud, guide = along the fill guide's path up to the surface; inward = within control.fill_length of the surface, held in (-grad phi at the settling speed) plus the inside's speed toward the unfilled parts, so that the outer layer does not stream along the surface (with fluid.surface_rest 0.8: docs/READINGS.md)"),
        real("control.fill_length", "h", "2", 0.01, 100, "arrive: the speed toward an unfilled part falls off linearly within this distance of it; a part holding less than 0.7 of its share of the fill sends its cloud on slower (0 at control.fill_threshold)"),
        real("control.fill_threshold", "1", "0.5", 0, 1, "arrive: a part of the target is unfilled where it holds less than this fraction of its share of the target's lattice fill"),
        integer("control.fill_every", "frames", "4", 1, 1000, "arrive: the fill guide (distance to the unfilled parts) is rebuilt every this many frames"),
        real("control.settle_time", "s", "2", 0, 1e4, "arrive: the cloud comes to rest in the last this-many seconds of a target's frames (to the next target's frame, or the last), as far as the fill has time to spare: before them a target with at most 10% of its parts unfilled stops filling (0 = the fill runs to the end)"),
        real("control.fill_clump", "h^3", "1", 0, 1e3, "arrive: unfilled parts of the target linked (cells at most two apart) over at least this volume are a clump, a part the cloud has not reached (the far tip of a target beside the source); once the cloud's count holds, a target formed but for a clump fills it from the parts holding more than their share, at half the fill speed (0 = the share of unfilled parts alone decides)"),
        real("control.fill_patience", "s", "1", 0, 1e4, "arrive: when the target's unfilled share has not fallen by 0.5% of its cells for this long, the fill drive fades out over as long again: the cloud rests where it cannot fill further (0 = never)"),

        // --- comparison controllers (paper Figs 13-16; libcloud/control/controllers.h) -------------
        real("control.cp_fraction", "1", "0.1", 0.0001, 1, "control-particles: control particles per source particle (N, at least 8; paper: 10,000 of 91,800)"),
        real("control.cp_travel_time", "s", "2", 0.01, 1e4, "control-particles: time a control particle takes from its source point to its target"),
        real("control.cp_radius", "cp spacing", "2", 0.5, 10, "control-particles: attraction radius R, a multiple of the control lattice spacing"),
        real("control.cp_stiffness", "1/s^2", "16", 0, 1e5, "control-particles: spring toward the weighted mean control position within R"),
        real("control.cp_drag", "1/s", "8", 0, 1e4, "control-particles: drag toward the weighted mean control velocity within R (8 = critical for 16)"),
        real("control.medial_threshold", "1", "0.8", 0.05, 0.99, "sdf-medial: an interior voxel is medial where the central-difference |grad phi| is below this"),
        real("control.medial_min_depth", "voxels", "1.5", 0, 100, "sdf-medial: medial voxels lie at least this deep inside the target (prunes surface noise)"),
        real("control.medial_cell", "voxels", "2", 1, 64, "sdf-medial: thinning keeps the deepest medial voxel per cell of this many SDF voxels"),
        real("control.medial_shape_gain", "m/s^2", "0.16", 0, 1e4, "sdf-medial: shape force toward the nearest medial-axis point (default = alpha)"),
        real("control.medial_boundary_gain", "m/s^2", "0.16", 0, 1e4, "sdf-medial: boundary force along -grad phi outside the target (default = alpha)"),

        // --- phase transitions (paper Sections 4.3-5) ----------------------------------------
        real("phase.eta", "1", "0.1", 0, 1, "density threshold eta for phase sites"),
        real("phase.kc", "1", "0.6", 0, 10, "condensation rate Kc (per application)"),
        real("phase.kv", "1", "0.8", 0, 10, "evaporation rate Kv (per application)"),
        choice("phase.condensation", "auto", {"auto", "on", "off"}, "auto: only when the target holds more particles than the sources"),
        choice("phase.evaporation", "auto", {"auto", "on", "off"}, "auto: only when the target holds fewer particles than the sources"),
        real("phase.auto_tolerance", "1", "0.01", 0, 1, "auto mode: condense (evaporate) when a target holds this fraction more (fewer) particles"),
        real("phase.air_vapor", "kg/m^3", "1", 0, 1e3, "vapor density q_v of the air parcels laid out for condensation"),
        choice("phase.rest_profile", "filled", {"filled", "constant"}, "what phase sites compare rho with: filled = the density a filled target shows at the site's depth (its surface layer is not a hole; cloud outside it is surplus); constant = rho0 (as printed)"),
        choice("phase.budget", "target", {"none", "target"}, "target: a frame condenses (evaporates) at most as many particles as the target still lacks (holds too many); none: only the local rates of Eqs 18-21"),
        choice("phase.condensed_water", "site", {"site", "eq18"}, "water of a condensed particle: site = the air parcel's vapor split as its site's w/(w+v) (the paper's text); eq18 = w = Kc w/(w+v) q_v of its site, the rest vapor"),
        real("phase.min_distance", "d", "0.6", 0, 2, "a condensed particle keeps this distance (fraction of the spacing) from every cloud particle"),
        choice("phase.air_spots", "cell", {"cell", "point"}, "where an air parcel condenses: point = at its lattice point only; cell = a site with room at none of its parcels' lattice points tries, for its 8 nearest parcels, the points half a spacing from the lattice point along the axes (inside the target): a disordered cloud comes within min_distance of nearly every lattice point, and a large growth stops short of its count"),

        // --- natural warm-cloud microphysics (paper Section 3.2, Eqs 4-6; libcloud/phase/microphysics.h) ----
        flag("microphysics.kessler", "false", "the Kessler scheme (condensation Eq 4, evaporation Eq 6, latent heat, buoyancy) for free, uncontrolled cloud behaviour; a scene may then have no target"),
        real("microphysics.surface_pressure", "Pa", "101325", 1e3, 1e6, "ambient pressure p0 at altitude 0 (also the Exner reference: Pi = (p/p0)^(R_d/c_p))"),
        real("microphysics.surface_temperature", "K", "288.15", 150, 350, "ambient temperature T0 at altitude 0 (standard atmosphere T = T0 - Gamma z)"),
        real("microphysics.lapse_rate", "K/m", "0.0065", 0, 0.03, "ambient lapse rate Gamma (0.0065 standard; 0.0098 dry adiabatic = neutral; 0 isothermal)"),
        real("microphysics.altitude", "m", "1000", -1000, 20000, "altitude of the scene's y = 0"),
        real("microphysics.height_scale", "1", "1", 0, 1e4, "atmosphere metres per scene metre, for the ambient profile only (forces stay in scene units)"),
        real("microphysics.latent_heat", "J/kg", "2.5e6", 0, 1e7, "latent heat of condensation L"),
        real("microphysics.evaporation_rate", "1/s", "1", 0, 1e4, "Eq 6 rate K_e: subsaturated liquid evaporates at K_e q_w (q_s - q_v)/q_s (never past saturation)"),
        real("microphysics.water_unit", "kg/m^3", "0.001", 1e-9, 10, "particles' w and v are read in this unit (0.001: g/m^3) and divided by the air density to give mixing ratios"),
        real("microphysics.ambient_humidity", "1", "0.5", 0, 1, "relative humidity of the environment, for the buoyancy's vapor term 0.61 (q_v - q_v,ambient)"),
        real("microphysics.buoyancy", "1", "1", 0, 100, "buoyancy scale: B = scale g ((theta - theta_a)/theta_a + 0.61 (q_v - q_va) - q_w) along +y (0 = off)"),
        real("microphysics.theta_offset", "K", "0", -50, 50, "initial potential temperature of the cloud above the ambient one (> 0: a warm bubble)"),

        // --- timeline and output -----------------------------------------------------------
        integer("frames", "1", "120", 0, 1000000, "frames to simulate"),
        real("fps", "1/s", "30", 1, 1000, "frames per second"),
        text("output.dir", "path", "out", "output directory (relative to the scene)"),
        text("output.name", "1", "cloud", "file name stem: DIR/NAME.0001.vdb"),
        real("output.voxel_size", "h", "0.5", 0.05, 4, "density grid voxel size as a fraction of h"),
        flag("output.vdb", "true", "write the per-frame density VDB"),
        integer("output.vdb_every", "frames", "1", 0, 1000000, "write the frame files (VDB, NanoVDB, .vol) every this many frames and always the last (0 = the last only)"),
        flag("output.target_sdf", "false", "also write DIR/target.K.vdb (grids sdf, sdf_gradient) for target K of the timeline (render/coverage --target)"),
        flag("output.nvdb", "false", "also write NAME.NNNN.nvdb (NanoVDB: pbrt-v4, GPU renderers)"),
        flag("output.vol", "false", "also write NAME.NNNN.vol (Mitsuba 3 gridvolume) and NAME.NNNN.xml (a scene rendering it)"),
        flag("output.water", "false", "add grids 'liquid' (w) and 'vapor' (v) beside 'density'"),
        flag("output.metrics", "true", "write metrics.csv and metrics.jsonl"),
        flag("output.overlap_write", "true", "write frame k's files on a thread of their own while frame k+1 is simulated (false: write, then go on)"),
        integer("output.checkpoint_every", "frames", "10", 0, 1000000, "write DIR/checkpoint.cmck every this many frames (0 = only when stopped by a signal)"),
        real("output.iou_threshold", "1", "0.5", 0, 10, "density/rho0 above which a voxel counts as cloud for IoU and coverage"),
    };
    // clang-format on
}

std::string trim(const std::string& s) {
    auto b = s.find_first_not_of(" \t\r\n");
    if (b == std::string::npos) return "";
    auto e = s.find_last_not_of(" \t\r\n");
    return s.substr(b, e - b + 1);
}

std::string rangeText(const ParamInfo& p) {
    std::ostringstream os;
    switch (p.kind) {
        case K::Float:
        case K::Int:
            os << "[" << p.min << ", " << p.max << "]";
            break;
        case K::Bool:
            os << "true|false";
            break;
        case K::Choice:
            for (size_t i = 0; i < p.choices.size(); ++i) os << (i ? "|" : "") << p.choices[i];
            break;
        case K::String:
            os << "text";
            break;
    }
    return os.str();
}

std::string prefixWhere(const std::string& where) { return where.empty() ? "" : where + ": "; }

// Canonical text of `value` for `p`, or throw.
std::string canonical(const ParamInfo& p, const std::string& value, const std::string& where) {
    const std::string v = trim(value);
    auto fail = [&](const std::string& expected) {
        CLOUD_THROW(ValueError, prefixWhere(where) << "'" << p.name << "' = '" << v << "': expected " << expected
                                                   << " (" << p.help << ")");
    };
    switch (p.kind) {
        case K::Float: {
            char* end = nullptr;
            errno = 0;
            double d = std::strtod(v.c_str(), &end);
            if (v.empty() || end != v.c_str() + v.size() || errno == ERANGE || !std::isfinite(d))
                fail("a finite number in " + p.unit);
            if (d < p.min || d > p.max) fail("a number in " + rangeText(p) + " " + p.unit);
            // The shortest text that reads back as the same double (0.76, not 0.76000000000000001).
            for (int prec = 1; prec <= 17; ++prec) {
                std::ostringstream os;
                os << std::setprecision(prec) << d;
                if (std::strtod(os.str().c_str(), nullptr) == d || prec == 17) return os.str();
            }
            return v;
        }
        case K::Int: {
            char* end = nullptr;
            errno = 0;
            long long n = std::strtoll(v.c_str(), &end, 10);
            if (v.empty() || end != v.c_str() + v.size() || errno == ERANGE) fail("an integer");
            if (n < p.min || n > p.max) fail("an integer in " + rangeText(p));
            return std::to_string(n);
        }
        case K::Bool:
            if (v == "true" || v == "1" || v == "on" || v == "yes") return "true";
            if (v == "false" || v == "0" || v == "off" || v == "no") return "false";
            fail("true or false");
            break;
        case K::Choice:
            if (std::find(p.choices.begin(), p.choices.end(), v) == p.choices.end()) fail("one of " + rangeText(p));
            return v;
        case K::String:
            if (v.empty()) fail("a non-empty string");
            return v;
    }
    return v;
}

}  // namespace

const std::vector<ParamInfo>& paramTable() {
    static const std::vector<ParamInfo> table = makeTable();
    return table;
}

const ParamInfo* findParam(const std::string& name) {
    for (const auto& p : paramTable())
        if (p.name == name) return &p;
    return nullptr;
}

std::size_t editDistance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            std::size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
        }
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string nearestParam(const std::string& name) {
    std::string best;
    std::size_t bestD = ~std::size_t(0);
    for (const auto& p : paramTable()) {
        // Compare with the whole name and with its last component, so "alpah" finds
        // "control.alpha" as well as "control.alpah" does.
        std::size_t d = editDistance(name, p.name);
        auto dot = p.name.rfind('.');
        if (dot != std::string::npos) d = std::min(d, editDistance(name, p.name.substr(dot + 1)) + 1);
        if (d < bestD) bestD = d, best = p.name;
    }
    return best;
}

ParamSet::ParamSet() {
    for (const auto& p : paramTable()) mValues[p.name] = canonical(p, p.defaultValue, "");
}

void ParamSet::set(const std::string& name, const std::string& value, const std::string& where) {
    const ParamInfo* p = findParam(name);
    if (!p)
        CLOUD_THROW(ValueError, prefixWhere(where) << "unknown parameter '" << name << "' (did you mean '"
                                                   << nearestParam(name) << "'? `cloudmorph params` lists them all)");
    mValues[name] = canonical(*p, value, where);
}

void ParamSet::setAssignment(const std::string& a, const std::string& where) {
    auto eq = a.find('=');
    if (eq == std::string::npos || eq == 0)
        CLOUD_THROW(ValueError, prefixWhere(where) << "'" << a << "': expected key=value");
    set(trim(a.substr(0, eq)), a.substr(eq + 1), where);
}

const std::string& ParamSet::raw(const std::string& name, ParamKind kind) const {
    const ParamInfo* p = findParam(name);
    if (!p) CLOUD_THROW(ValueError, "internal: unknown parameter '" << name << "'");
    if (p->kind != kind && !(kind == K::String && p->kind == K::Choice))
        CLOUD_THROW(ValueError, "internal: parameter '" << name << "' read with the wrong kind");
    return mValues.at(name);
}

double ParamSet::getFloat(const std::string& n) const { return std::strtod(raw(n, K::Float).c_str(), nullptr); }
int ParamSet::getInt(const std::string& n) const { return std::atoi(raw(n, K::Int).c_str()); }
bool ParamSet::getBool(const std::string& n) const { return raw(n, K::Bool) == "true"; }
std::string ParamSet::getString(const std::string& n) const { return raw(n, K::String); }

bool ParamSet::isDefault(const std::string& name) const {
    const ParamInfo* p = findParam(name);
    return p && canonical(*p, p->defaultValue, "") == mValues.at(name);
}

ParamFormat parseParamFormat(const std::string& name) {
    if (name == "text") return ParamFormat::Text;
    if (name == "json") return ParamFormat::Json;
    if (name == "markdown") return ParamFormat::Markdown;
    CLOUD_THROW(ValueError, "--format: unknown format '" << name << "' (expected text, json or markdown)");
}

namespace {

// One row per listed parameter: name, unit, default, range, help (the header is row 0).
std::vector<std::array<std::string, 5>> tableRows(const std::string& prefix) {
    std::vector<std::array<std::string, 5>> rows{{"name", "unit", "default", "range", "help"}};
    for (const auto& p : paramTable())
        if (p.name.compare(0, prefix.size(), prefix) == 0)
            rows.push_back({p.name, p.unit, p.defaultValue, rangeText(p), p.help});
    return rows;
}

// A Markdown table cell: '|' escaped so that choice lists stay in one column.
std::string markdownCell(const std::string& s) {
    std::string out;
    for (char c : s) {
        if (c == '|') out += '\\';
        out += c;
    }
    return out;
}

}  // namespace

std::string formatParamTable(const std::string& prefix, ParamFormat format) {
    const auto rows = tableRows(prefix);
    std::ostringstream os;
    switch (format) {
        case ParamFormat::Text: {
            // Each column as wide as its longest entry plus two spaces; help is last, unpadded.
            std::array<std::size_t, 4> width{};
            for (const auto& r : rows)
                for (std::size_t c = 0; c < width.size(); ++c) width[c] = std::max(width[c], r[c].size() + 2);
            for (const auto& r : rows) {
                for (std::size_t c = 0; c < width.size(); ++c) os << std::left << std::setw(int(width[c])) << r[c];
                os << r[4] << "\n";
            }
            break;
        }
        case ParamFormat::Markdown:
            for (std::size_t i = 0; i < rows.size(); ++i) {
                os << "|";
                for (std::size_t c = 0; c < rows[i].size(); ++c)
                    os << " " << (i && c == 0 ? "`" + rows[i][c] + "`" : markdownCell(rows[i][c])) << " |";
                os << "\n";
                if (i == 0) os << "|---|---|---|---|---|\n";
            }
            break;
        case ParamFormat::Json: {
            // An array of objects in table order; min/max for numbers, choices for choices.
            auto list = nlohmann::ordered_json::array();
            for (const auto& p : paramTable()) {
                if (p.name.compare(0, prefix.size(), prefix) != 0) continue;
                nlohmann::ordered_json o = {
                    {"name", p.name}, {"unit", p.unit}, {"default", p.defaultValue}, {"range", rangeText(p)}};
                if (p.kind == K::Float || p.kind == K::Int) o["min"] = p.min, o["max"] = p.max;
                if (p.kind == K::Choice) o["choices"] = p.choices;
                o["help"] = p.help;
                list.push_back(std::move(o));
            }
            os << list.dump(2) << "\n";
            break;
        }
    }
    return os.str();
}

}  // namespace cloud
