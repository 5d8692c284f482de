#include "libcloud/pbf/simulation.h"

#include <cmath>
#include <algorithm>
#include <initializer_list>
#include <numeric>

#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include "libcloud/core/error.h"
#include "libcloud/scene/metrics_step.h"
#include "libcloud/core/params.h"
#include "libcloud/pbf/step.h"
#include "libcloud/scene/checkpoint.h"

namespace cloud {

float latticeDensity(float d, float h, float mass) {
    const int r = int(std::ceil(h / d));
    double s = 0;
    for (int k = -r; k <= r; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) s += poly6(d * d * float(i * i + j * j + k * k), h);
    return float(s * mass);
}

float latticeGradSum(float d, float h, float mass, float rho0) {
    const int r = int(std::ceil(h / d));
    Vec3f gi(0, 0, 0);
    double sum2 = 0;
    for (int k = -r; k <= r; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) {
                Vec3f g = spikyGrad(Vec3f(float(i), float(j), float(k)) * d, h) * (mass / rho0);
                gi += g;
                sum2 += length2(g);
            }
    return float(sum2 + length2(gi));
}

namespace {
/// The value of choice parameter `key`: `choices` pairs every choice the table lists with its
/// value. A choice the table accepts that this code does not handle is an error naming the
/// key, never a silent fallback to some default.
template <typename T>
T choiceOf(const ParamSet& p, const char* key, std::initializer_list<std::pair<const char*, T>> choices) {
    const std::string v = p.getString(key);
    std::string known;
    for (const auto& c : choices) {
        if (v == c.first) return c.second;
        known += (known.empty() ? "" : ", ") + std::string(c.first);
    }
    CLOUD_THROW(ValueError, key << ": '" << v << "' is not handled by this build (it handles " << known << ")");
}
}  // namespace

SimSettings SimSettings::fromParams(const ParamSet& p) {
    SimSettings s;
    const float rho0 = float(p.getFloat("fluid.rest_density"));
    const float givenMass = float(p.getFloat("particles.mass"));
    const float givenSpacing = float(p.getFloat("particles.spacing"));
    s.spacing = givenSpacing > 0 ? givenSpacing : std::cbrt(givenMass / rho0);
    s.h = float(p.getFloat("fluid.h_factor")) * s.spacing;
    s.nominalMass = givenSpacing > 0 ? rho0 * s.spacing * s.spacing * s.spacing : givenMass;
    s.latticeRho = latticeDensity(s.spacing, s.h, s.nominalMass);
    const bool calibrate = choiceOf<bool>(p, "fluid.calibrate", {{"mass", true}, {"none", false}});
    s.mass = calibrate ? s.nominalMass * rho0 / s.latticeRho : s.nominalMass;
    s.fps = float(p.getFloat("fps"));
    s.substeps = p.getInt("fluid.substeps");
    s.iterations = p.getInt("fluid.iterations");
    s.maxSpeed = float(p.getFloat("fluid.max_speed"));
    s.skin = float(p.getFloat("fluid.skin"));
    s.xsph = float(p.getFloat("fluid.xsph"));
    s.vorticity = float(p.getFloat("fluid.vorticity"));
    s.scorr = p.getBool("fluid.scorr");
    s.cudaGraphs = p.getBool("cuda.graphs");
    s.water = float(p.getFloat("particles.water"));
    s.vapor = float(p.getFloat("particles.vapor"));

    s.fluid.h = s.h;
    s.fluid.restDensity = rho0;
    s.fluid.unilateral = choiceOf<bool>(p, "fluid.constraint", {{"unilateral", true}, {"bilateral", false}});
    s.fluid.cohesion = float(p.getFloat("fluid.cohesion"));
    s.fluid.surfaceFloor = float(p.getFloat("fluid.surface_rest"));
    // epsilon relative to the denominator at rest, so the softening is scale-free.
    s.fluid.relaxation = float(p.getFloat("fluid.relaxation")) * latticeGradSum(s.spacing, s.h, s.mass, rho0);
    const float dq = float(p.getFloat("fluid.scorr_dq")) * s.h;
    s.fluid.scorrK = s.scorr ? float(p.getFloat("fluid.scorr_k")) : 0.f;
    s.fluid.scorrN = float(p.getInt("fluid.scorr_n"));
    s.fluid.scorrW = 1.f / poly6(dq * dq, s.h);

    ControlParams& c = s.control;
    c.controller = choiceOf<Controller>(p, "control.controller",
                                        {{"paper", Controller::Paper},
                                         {"potential", Controller::Potential},
                                         {"control-particles", Controller::ControlParticles},
                                         {"sdf-medial", Controller::SdfMedial}});
    s.shape = shapeControlFromParams(p);
    s.kessler = kesslerFromParams(p);
    c.alpha = float(p.getFloat("control.alpha"));
    c.beta = float(p.getFloat("control.beta"));
    c.sigmoid = choiceOf<Sigmoid>(p, "control.sigmoid", {{"tanh", Sigmoid::Tanh}, {"logistic", Sigmoid::Logistic}});
    c.flip = choiceOf<FlipRule>(
        p, "control.flip", {{"inside", FlipRule::Inside}, {"printed", FlipRule::Printed}, {"none", FlipRule::None}});
    c.lengthScale = float(p.getFloat("control.length_scale"));
    c.restDensity = rho0;
    c.densityUnit = float(p.getFloat("control.density_unit"));
    c.velocityUnit = float(p.getFloat("control.velocity_unit"));
    c.distanceRamp = float(p.getFloat("control.distance_ramp"));
    c.rampStart = s.h;
    c.filledProfile = choiceOf<bool>(p, "control.rest_profile", {{"filled", true}, {"constant", false}});
    c.h = s.h;
    c.deadZone = float(p.getFloat("control.dead_zone"));
    c.surfaceOffset = float(p.getFloat("control.surface_offset")) * s.spacing;
    c.linearDamping = choiceOf<bool>(p, "control.damping_speed", {{"squared", false}, {"linear", true}});
    c.approach =
        choiceOf<Approach>(p, "control.approach", {{"arrive", Approach::Arrive}, {"printed", Approach::Printed}});
    c.approachSpeed = float(p.getFloat("control.min_approach_speed"));
    c.approachRate = float(p.getFloat("control.approach_rate"));
    c.responseRate = float(p.getFloat("control.response_rate"));
    c.restShare = float(p.getFloat("control.rest_share"));
    c.fillSpeed = float(p.getFloat("control.fill_speed"));
    c.fillLength = float(p.getFloat("control.fill_length")) * s.h;
    c.steerInward = choiceOf<bool>(p, "control.surface_steer", {{"guide", false}, {"inward", true}});
    c.coastLength = 0.5f * s.spacing;  // half a fill-guide cell (libcloud/control/arrival.h)
    c.insideDrive = float(p.getFloat("control.inside_drive"));
    if (!(s.spacing > 0) || !std::isfinite(s.spacing))
        CLOUD_THROW(ValueError, "particles.spacing/particles.mass give a spacing of " << s.spacing << " m");
    return s;
}

PhaseSettings phaseSettingsFromParams(const ParamSet& p, const SimSettings& s) {
    PhaseSettings ph;
    ph.eta = float(p.getFloat("phase.eta"));
    ph.kc = float(p.getFloat("phase.kc"));
    ph.kv = float(p.getFloat("phase.kv"));
    ph.h = s.h;
    ph.spacing = s.spacing;
    ph.restDensity = s.fluid.restDensity;
    ph.densityUnit = s.control.densityUnit;
    ph.sigmoid = s.control.sigmoid;
    ph.condensedWater = choiceOf<CondensedWater>(p, "phase.condensed_water",
                                                 {{"site", CondensedWater::Site}, {"eq18", CondensedWater::Eq18}});
    ph.minDistance = float(p.getFloat("phase.min_distance")) * s.spacing;
    ph.cellSpots = choiceOf<bool>(p, "phase.air_spots", {{"cell", true}, {"point", false}});
    ph.seed = uint64_t(p.getInt("particles.seed"));
    ph.filledProfile = choiceOf<bool>(p, "phase.rest_profile", {{"filled", true}, {"constant", false}});
    ph.surplusOffset = s.control.surfaceOffset;
    ph.budget = choiceOf<bool>(p, "phase.budget", {{"target", true}, {"none", false}});
    return ph;
}

uint32_t prepareParticles(const SimSettings& s, ParticleStore& P) {
    const std::size_t n = P.x.size();
    if (P.v.size() != n) P.v.assign(n, Vec3f(0, 0, 0));
    if (P.p.size() != n) P.p = P.x;
    if (P.mass.size() != n) P.mass.assign(n, s.mass);
    if (P.water.size() != n) P.water.assign(n, s.water);
    if (P.vapor.size() != n) P.vapor.assign(n, s.vapor);
    if (s.kessler.on && P.theta.size() != n) {
        P.theta.resize(n);
        for (std::size_t i = 0; i < n; ++i) P.theta[i] = ambientAt(s.kessler, P.x[i].y).theta + s.kessler.thetaOffset;
    }
    if (P.id.size() != n) {
        P.id.resize(n);
        std::iota(P.id.begin(), P.id.end(), 0u);
    }
    return n ? *std::max_element(P.id.begin(), P.id.end()) + 1 : 0;
}

Simulation::Simulation(const SimSettings& s, ParticleStore particles) : mP(std::move(particles)) {
    mC.S = s;
    mC.nextId = prepareParticles(mC.S, mP);
}

void Simulation::enablePhaseTransitions(const PhaseSettings& s, AirParcels air) {
    enablePhase(mC, s, air);
    mAir = std::move(air);
}

void Simulation::setTarget(std::shared_ptr<const SdfField> target, std::size_t fillCount) {
    mC.target = std::move(target);
    mC.phase.fillCount = fillCount;
    setComparisonTarget();
}

void Simulation::setArrival(std::shared_ptr<const SdfField> guide, const ArrivalSteer& steer) {
    mC.guide = std::move(guide);
    setSteer(mC, steer);
}

template <typename T>
void Simulation::gather(std::vector<T>& a, const std::vector<uint32_t>& order) {
    std::vector<T>& tmp = mW.spareFor(a);
    tmp.resize(a.size());
    const T* src = a.data();
    T* dst = tmp.data();
    const uint32_t* o = order.data();
    TbbExec{}.parallelFor("reorder", a.size(), [=](std::size_t k) { dst[k] = src[o[k]]; });
    a.swap(tmp);
}

void Simulation::reorder(const std::vector<uint32_t>& order) {
    mP.forEach(mP.withTheta(), [&](const char*, auto& a) { gather(a, order); });
}

/// The host backend of Algorithm 1 (libcloud/pbf/step.h): the simulation's vectors, TBB and
/// NeighborGrid.
struct HostStep {
    Simulation& s;

    TbbExec ex() const { return {}; }
    StepState& state() { return s.mC; }
    std::size_t count() const { return s.mP.size(); }
    void prepareStep() {
        const std::size_t n = count();
        s.mP.p.resize(n), s.mW.rho.resize(n), s.mW.lambda.resize(n), s.mW.dp.resize(n);
    }
    ParticlesView view() { return s.mP.view(); }
    float* rho() { return s.mW.rho.data(); }
    float* lambda() { return s.mW.lambda.data(); }
    Vec3f* dp() { return s.mW.dp.data(); }
    Vec3f* normal() { return sized(s.mW.normal); }
    float* rest() { return sized(s.mW.rest); }
    float* surfaceRest() { return sized(s.mW.surfaceRest); }
    Vec3f* omega() { return sized(s.mW.omega); }
    Vec3f* vtmp() { return sized(s.mW.vtmp); }
    void swapVelocity() { s.mP.v.swap(s.mW.vtmp); }
    NeighborView lists() const { return s.mGrid.neighbors(); }
    ScopedStage stage(const char* name) { return ScopedStage(&s.mTimes, name); }

    bool listsValid() const { return s.mW.refPos.size() == count(); }
    float worstDisplacement2(const Vec3f* pos) const {
        const Vec3f* ref = s.mW.refPos.data();
        return tbb::parallel_reduce(
            tbb::blocked_range<std::size_t>(0, count()), 0.f,
            [&](const tbb::blocked_range<std::size_t>& r, float m) {
                for (std::size_t i = r.begin(); i < r.end(); ++i) m = std::max(m, length2(pos[i] - ref[i]));
                return m;
            },
            [](float a, float b) { return std::max(a, b); });
    }
    void filterLists(const Vec3f* pos) { s.mGrid.filterNeighbors(pos, count(), s.mC.S.h); }
    void rebuildLists(bool predicted, float radius) {
        const std::size_t n = count();
        // Re-sort the particles along a Morton curve of their cells, so that neighbours (in
        // adjacent cells too) sit close in memory for every pass; ties keep index order.
        {
            const Vec3f* pos = predicted ? s.mP.p.data() : s.mP.x.data();
            s.mMorton.resize(n);
            const float inv = 1.f / radius;
            uint64_t* key = s.mMorton.data();
            ex().parallelFor("morton", n, [=](std::size_t i) { key[i] = NeighborBodies::mortonKey(pos[i], inv); });
            s.mSortOrder.resize(n);
            std::iota(s.mSortOrder.begin(), s.mSortOrder.end(), 0u);
            // (key, index) pairs are unique: the parallel sort gives the stable order.
            tbb::parallel_sort(s.mSortOrder.begin(), s.mSortOrder.end(),
                               [key](uint32_t a, uint32_t b) { return key[a] != key[b] ? key[a] < key[b] : a < b; });
            s.reorder(s.mSortOrder);
        }
        const std::vector<Vec3f>& pos = predicted ? s.mP.p : s.mP.x;
        s.mGrid.build(pos.data(), n, radius);
        s.mGrid.buildNeighbors(pos.data(), n, radius);
        s.mGrid.filterNeighbors(pos.data(), n, s.mC.S.h);
        s.mW.refPos = pos;
    }

    bool comparisonControl(float dt) { return s.comparisonControlPredict(dt); }
    SdfFieldView targetView() const { return s.mC.target ? s.mC.target->view() : SdfFieldView(); }
    SdfFieldView guideView() const { return s.mC.guide ? s.mC.guide->view() : SdfFieldView(); }
    PhaseStats phaseRound(float dt) {
        if (!s.mPhaseWs) s.mPhaseWs = std::make_unique<PhaseWorkspace>();
        const std::size_t before = count();
        const PhaseStats ps = applyPhaseTransitions(*s.mPhaseWs, s.mC.phase, s.mP, s.mAir, rho(), lists(), targetView(),
                                                    dt, s.mC.frame, s.mC.nextId);
        if (ps.condensed || ps.evaporated) {
            prepareStep();
            s.mRoundFrom = before;  // the lists (and refPos) hold the particles before the round
        }
        return ps;
    }
    bool patchLists(float radius, float keep2) {
        const std::size_t n = count(), before = s.mRoundFrom;
        if (s.mW.refPos.size() != before) return false;
        std::vector<Vec3f>& ref = s.mW.tmpV;
        ref.resize(n);
        const bool ok = s.mGrid.patchNeighbors(s.mW.refPos.data(), before, s.mPhaseWs->newOf(), s.mP.p.data(), n,
                                               radius, keep2, s.mC.S.h, ref.data());
        if (ok) s.mW.refPos.swap(ref);
        return ok;
    }
    void pbf(const FluidParams& fluid) {
        pbfIterations(ex(), s.mC.S, count(), s.mP.p.data(), s.mP.mass.data(), lists(), fluid, rho(), lambda(), dp());
    }
    void frameDone() {}

private:
    template <typename T>
    T* sized(std::vector<T>& a) const {
        a.resize(count());
        return a.data();
    }
};

void Simulation::step() {
    HostStep b{*this};
    algorithm1Step(b);
}

void Simulation::advanceFrame() {
    HostStep b{*this};
    cloud::advanceFrame(b);
}

SparseVoxels Simulation::splat(SplatField field, float voxelSize) const {
    return std::move(splat(std::vector<SplatField>{field}, voxelSize)[0]);
}

std::vector<SparseVoxels> Simulation::splat(const std::vector<SplatField>& fields, float voxelSize) const {
    const ParticleStore& P = mP;
    const std::vector<const float*> q = splatFieldArrays(fields, P.water.data(), P.vapor.data());
    return splatFields(P.x.data(), P.mass.data(), q.data(), int(q.size()), P.size(), mC.S.h, voxelSize,
                       mC.S.fluid.restDensity);
}

Metrics Simulation::metrics(float eta) {
    const std::size_t n = mP.size();
    if (n == 0)
        return metricsOf(mP, nullptr, mAir, mC.framePhase, mC.target.get(), mC.S.h, mC.S.fluid.restDensity, eta);
    HostStep b{*this};
    mW.rho.resize(n);
    metricsDensities(b);
    ScopedStage t(&mTimes, "metrics");
    return metricsOf(mP, mW.rho.data(), mAir, mC.framePhase, mC.target.get(), mC.S.h, mC.S.fluid.restDensity, eta);
}

Metrics metricsFromSums(const MetricsSums& a, std::size_t n, std::size_t air, bool hasTheta, const PhaseStats& frame) {
    Metrics m;
    m.count = n;
    m.air = air;
    m.totalMass = a.mass;
    m.totalWater = a.water;
    m.condensed = frame.condensed;
    m.evaporated = frame.evaporated;
    if (n == 0) return m;
    m.meanDensity = a.rho / n;
    m.densityError = a.err / n;
    m.fracBelow = a.below / n;
    m.fracAbove = a.above / n;
    m.meanMomentum = a.mom / n;
    m.kineticEnergy = a.ke;
    m.leakage = a.leak / n;
    m.interiorDensity = a.deep > 0 ? a.deepRho / a.deep : 0.0;
    m.profileDensity = a.inside > 0 ? a.profRho / a.inside : 0.0;
    m.finite = a.nonFinite == 0;
    m.liquid = a.liquid;
    m.vapor = a.vapor;
    m.hasTheta = hasTheta;
    m.meanTheta = hasTheta ? a.theta / n : 0.0;
    m.meanHeight = hasTheta ? a.y / n : 0.0;
    return m;
}

Metrics metricsOf(const ParticleStore& P, const float* rho, const AirParcels& air, const PhaseStats& frame,
                  const SdfField* target, float h, float rho0, float eta) {
    const std::size_t n = P.size();
    MetricsInput in;
    in.n = rho ? n : 0;  // no densities: no particles to measure (n == 0)
    in.x = P.x.data(), in.v = P.v.data(), in.mass = P.mass.data(), in.water = P.water.data();
    in.vapor = P.vapor.data(), in.theta = P.hasTheta() ? P.theta.data() : nullptr, in.rho = rho;
    in.target = target ? target->view() : SdfFieldView();
    in.h = h, in.rho0 = rho0, in.eta = eta;
    std::vector<MetricsSums> buf(metricsRoom(in.n, air.size()));
    const MetricsSums a =
        sumMetrics(TbbExec{}, in, air.size(), air.mass.data(), air.vapor.data(), buf.data(),
                   [](const MetricsSums* c, std::size_t nc, MetricsSums* cd, const MetricsSums* a, std::size_t na,
                      MetricsSums* ad) { std::copy(c, c + nc, cd), std::copy(a, a + na, ad); });
    return metricsFromSums(a, in.n, air.size(), P.hasTheta(), frame);
}

void Simulation::saveState(std::ostream& os) const {
    SimState st = stateRecord(mC);
    st.refPos = mW.refPos;
    if (mCp && !mCpStale) {
        st.cpFrom = mCp->from, st.cpTo = mCp->to;
        st.cpSpacing = mCp->spacing, st.cpTravelTime = mCp->travelTime, st.cpElapsed = mCp->elapsed;
    }
    writeSimState(os, st, mP, mAir);
}

void Simulation::loadState(std::istream& is) {
    SimState st;
    ParticleStore P;
    AirParcels air;
    readSimState(is, st, P, air, mC.S.kessler.on);  // the state is replaced only once it has been read whole
    mP = std::move(P), mAir = std::move(air);
    restoreRecord(mC, st);
    mC.guide = std::move(st.guide);
    mW.refPos = std::move(st.refPos);
    if (!st.cpFrom.empty() && mC.S.control.controller == Controller::ControlParticles) {
        // The control set as it was (built once per target from the cloud of that time), not
        // one sampled again from the resumed cloud.
        mCp = std::make_unique<ControlParticleSet>();
        mCp->from = std::move(st.cpFrom), mCp->to = std::move(st.cpTo);
        mCp->spacing = st.cpSpacing, mCp->travelTime = st.cpTravelTime;
        mCp->update(st.cpElapsed, mC.S.shape.cpRadius * mCp->spacing);
        mCpStale = false;
        mCpRestored = true;
    }
    // The neighbour lists are a function of the positions they were built at: rebuild them
    // there (the particles are already in that build's order).
    const std::size_t n = mP.size();
    if (!mW.refPos.empty()) {
        const float radius = mC.S.h + mC.S.skin * mC.S.h;
        mGrid.build(mW.refPos.data(), n, radius);
        mGrid.buildNeighbors(mW.refPos.data(), n, radius);
    }
}

std::size_t Simulation::bytes() const {
    std::size_t b = mP.bytes() + mAir.bytes() + mGrid.bytes() + comparisonBytes();
    mW.forEach(nullptr, [&](const char*, const auto& a) { b += a.capacity() * sizeof(a[0]); });
    b += (mSortOrder.capacity() + 2 * mMorton.capacity()) * 4;
    b += mPhaseWs ? mPhaseWs->bytes() : 0;
    return b + (mC.guide ? mC.guide->phi.size() * (sizeof(float) + sizeof(Vec3f)) : 0);
}

}  // namespace cloud
