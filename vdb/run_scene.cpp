#include "vdb/run_scene.h"

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <sstream>
#include <thread>

#include "libcloud/control/arrival.h"
#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"
#include "vdb/dense_field.h"
#include "vdb/grid_io.h"
#include "vdb/shapes_io.h"
#include "vdb/volumes.h"

namespace cloud {

std::string framePath(const std::string& dir, const std::string& name, int frame) {
    char buf[32];
    std::snprintf(buf, sizeof buf, ".%04d.vdb", frame);
    return (std::filesystem::path(dir) / (name + buf)).string();
}

openvdb::FloatGrid::Ptr densityGrid(const SparseVoxels& v, const std::string& name, const DVec3& origin) {
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.f);
    auto xf = openvdb::math::Transform::createLinearTransform(v.voxelSize);
    xf->postTranslate(openvdb::Vec3d(origin.x, origin.y, origin.z));
    g->setTransform(xf);
    g->setName(name);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto acc = g->getAccessor();
    for (std::size_t i = 0; i < v.value.size(); ++i)
        acc.setValue(openvdb::Coord(v.ijk[i][0], v.ijk[i][1], v.ijk[i][2]), v.value[i]);
    g->insertMeta("units", openvdb::StringMetadata("density / rest density (dimensionless); voxel size in metres"));
    return g;
}

namespace {

// Calls f(key, value) for the fields of `m` in the metrics files, in CLOUD_METRICS order:
// mean_theta and mean_height only when the microphysics ran (they have no meaning otherwise).
template <typename F>
void forEachFileMetric(const Metrics& m, bool theta, F&& f) {
    forEachMetric(m, [&](const MetricField& field, const auto& v) {
        if ((field.flags & metric::kFiles) && (theta || !(field.flags & metric::kTheta))) f(field.key, v);
    });
}

void csvHeader(std::ostream& os, bool theta, const std::vector<std::string>& stages) {
    os << "frame,time_s";
    forEachFileMetric(Metrics(), theta, [&](const char* key, const auto&) { os << "," << key; });
    os << ",ms_frame";
    for (auto& s : stages) os << ",ms_" << s;
    os << "\n";
}

void csvLine(std::ostream& os, const FrameReport& f, bool theta, const std::vector<std::string>& stages) {
    os << f.frame << "," << f.time;
    forEachFileMetric(f.metrics, theta, [&](const char*, const auto& v) { os << "," << v; });
    os << "," << f.msFrame;
    for (auto& s : stages) {
        auto it = f.msStage.find(s);
        os << "," << (it == f.msStage.end() ? 0.0 : it->second);
    }
    os << "\n";
}

// One JSON object a line, its numbers at 9 significant digits as in metrics.csv (so written
// by hand: nlohmann's dump prints 17).
void jsonlLine(std::ostream& os, const FrameReport& f, bool theta) {
    os << "{\"frame\":" << f.frame << ",\"time\":" << f.time;
    forEachFileMetric(f.metrics, theta, [&](const char* key, const auto& v) { os << ",\"" << key << "\":" << v; });
    os << ",\"ms_frame\":" << f.msFrame << ",\"ms_stage\":{";
    bool first = true;
    for (const auto& kv : f.msStage) os << (first ? "" : ",") << "\"" << kv.first << "\":" << kv.second, first = false;
    os << "}}\n";
}

/// metrics.csv and metrics.jsonl, each rewritten whole (atomically) after every frame from
/// lines formatted once: a frame's lines when it is added, the CSV's again only when a stage
/// appears that earlier frames lacked (its columns are the union of the frames' stages).
/// (Formatting all frames' lines at every frame would cost the square of the frame count.)
class MetricsFiles {
public:
    void write(const std::string& dir, const std::vector<FrameReport>& frames) {
        if (frames.size() < mDone) *this = MetricsFiles();
        if (mDone == 0 && !frames.empty()) mTheta = frames.front().metrics.hasTheta;
        std::vector<std::string> stages = mStages;
        for (std::size_t k = mDone; k < frames.size(); ++k)
            for (const auto& kv : frames[k].msStage)
                if (std::find(stages.begin(), stages.end(), kv.first) == stages.end()) stages.push_back(kv.first);
        std::sort(stages.begin(), stages.end());
        std::ostringstream csv, jsonl;
        csv << std::setprecision(9);
        jsonl << std::setprecision(9);
        const bool reformat = stages != mStages;
        if (reformat) mStages = std::move(stages), mCsv.clear();
        for (std::size_t k = reformat ? 0 : mDone; k < frames.size(); ++k) csvLine(csv, frames[k], mTheta, mStages);
        for (std::size_t k = mDone; k < frames.size(); ++k) jsonlLine(jsonl, frames[k], mTheta);
        mCsv += csv.str();
        mJsonl += jsonl.str();
        mDone = frames.size();
        put(dir, "metrics.csv", [&](std::ostream& os) {
            csvHeader(os, mTheta, mStages);
            os << mCsv;
        });
        put(dir, "metrics.jsonl", [&](std::ostream& os) { os << mJsonl; });
    }

private:
    static void put(const std::string& dir, const char* file, const std::function<void(std::ostream&)>& body) {
        writeAtomically((std::filesystem::path(dir) / file).string(), [&](const std::string& tmp) {
            std::ofstream os(tmp);
            body(os);
            if (!os.flush()) CLOUD_THROW(IoError, qpath(tmp) << ": write failed (disk full?)");
        });
    }

    std::vector<std::string> mStages;
    std::size_t mDone = 0;  ///< frames whose lines are formatted
    bool mTheta = false;
    std::string mCsv, mJsonl;  ///< the files' lines (the CSV's without its header)
};

}  // namespace

namespace {

/// Writes one frame's files on a thread of its own while the next frame is simulated, one
/// frame in flight at most. An error of the write (a full disk, a bad path) comes out of
/// the next wait(), with its message naming the file as before; the time it took is added
/// to the stage "write" then (so a frame's stage table shows the previous frame's write).
class FrameWriter {
public:
    FrameWriter() = default;
    FrameWriter(const FrameWriter&) = delete;
    FrameWriter& operator=(const FrameWriter&) = delete;
    ~FrameWriter() {
        if (mThread.joinable()) mThread.join();  // an error here is lost only while another propagates
    }
    void start(std::function<void()> job) {
        mThread = std::thread([this, job = std::move(job)] {
            const auto t0 = std::chrono::steady_clock::now();
            const double cpu0 = StageTimes::processCpuMs();
            try {
                job();
            } catch (...) {
                mError = std::current_exception();
            }
            mMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            mCpuMs = StageTimes::processCpuMs() - cpu0;
        });
    }
    void wait(StageTimes& times) {
        if (!mThread.joinable()) return;
        mThread.join();
        times.add("write", mMs, mCpuMs);
        if (mError) {
            std::exception_ptr e = mError;
            mError = nullptr;
            std::rethrow_exception(e);
        }
    }

private:
    std::thread mThread;
    std::exception_ptr mError;
    double mMs = 0, mCpuMs = 0;
};

}  // namespace

DVec3 sceneOrigin(const Scene& scene) {
    if (scene.sources.empty()) return DVec3(0, 0, 0);
    const ShapeSpec& s = scene.sources.front();
    DVec3 c(0, 0, 0);
    switch (s.kind) {
        case ShapeSpec::Kind::Box:
            c = (DVec3(s.lo) + DVec3(s.hi)) * 0.5;
            break;
        case ShapeSpec::Kind::Sphere:
            c = DVec3(s.centre);
            break;
        case ShapeSpec::Kind::Mesh: {
            const TriMesh m = loadMesh(s.path, s.placement);
            c = (DVec3(m.boundsMin()) + DVec3(m.boundsMax())) * 0.5;
            break;
        }
        default:
            c = DVec3(s.placement.translate);
    }
    // Whole metres (the lattice and the splat's voxels keep their place relative to the
    // shapes), and altitude kept where the microphysics reads it.
    DVec3 o(std::round(c.x), std::round(c.y), std::round(c.z));
    if (scene.params.getBool("microphysics.kessler")) o.y = 0;
    return o;
}

ShapeSpec shifted(ShapeSpec s, const DVec3& origin) {
    const Vec3f o(float(origin.x), float(origin.y), float(origin.z));
    s.lo -= o, s.hi -= o, s.centre -= o;  // Box, Sphere
    s.placement.translate -= o;           // Mesh, Vdb
    return s;
}

namespace {

using Clock = std::chrono::steady_clock;

// The name the errors give a scene.
std::string sceneName(const Scene& scene) { return scene.file.empty() ? std::string("command line") : scene.file; }

/// The timeline and output parameters a run reads (frames, output.*, phase.eta).
struct OutputSettings {
    int frames = 0;
    float eta = 0;           ///< phase.eta, for the metrics
    float voxel = 0;         ///< m, the splat's voxel size
    float iouThreshold = 0;  ///< density/rho0 of a cloud voxel
    bool vdb = false, metrics = false, nvdb = false, vol = false, water = false, overlapWrite = false;
    int vdbEvery = 0, checkpointEvery = 0;
    std::string name, dir;
};

OutputSettings outputSettings(const Scene& scene, const RunOptions& opt, const SimSettings& S) {
    const ParamSet& P = scene.params;
    OutputSettings o;
    o.frames = P.getInt("frames");
    o.eta = float(P.getFloat("phase.eta"));
    o.voxel = float(P.getFloat("output.voxel_size")) * S.h;
    o.iouThreshold = float(P.getFloat("output.iou_threshold"));
    o.vdb = P.getBool("output.vdb"), o.metrics = P.getBool("output.metrics");
    o.nvdb = P.getBool("output.nvdb"), o.vol = P.getBool("output.vol"), o.water = P.getBool("output.water");
    o.overlapWrite = P.getBool("output.overlap_write");
    o.vdbEvery = P.getInt("output.vdb_every");
    o.checkpointEvery = P.getInt("output.checkpoint_every");
    o.name = P.getString("output.name");
    o.dir = opt.outDir;
    if (o.dir.empty()) {
        std::filesystem::path d(P.getString("output.dir"));
        o.dir =
            d.is_absolute() || scene.baseDir.empty() ? d.string() : (std::filesystem::path(scene.baseDir) / d).string();
    }
    return o;
}

/// Everything runScene decides before the simulation starts.
struct RunPlan {
    RunPlan(const Scene& sc, const RunOptions& o, OutputSettings os) : scene(sc), opt(o), out(std::move(os)) {}
    const Scene& scene;
    const RunOptions& opt;
    OutputSettings out;
    DVec3 origin;  ///< sceneOrigin
    std::vector<std::shared_ptr<const SdfField>> fields;
    std::vector<std::size_t> nTarget;  ///< lattice points inside each target
    std::size_t nSource = 0;           ///< particles the run starts with
    ParticleStore particles;           ///< the sampled sources (empty when resuming)
    std::unique_ptr<std::istream> resumeStream;
    CheckpointInfo resumed;
    PhaseSettings phase;
    AirParcels air;
};

/// Everything that reads input, before anything is written: the targets (SDFs), then the
/// checkpoint (resuming) or the sources.
void readInputs(RunPlan& plan, const SimSettings& S) {
    const Scene& scene = plan.scene;
    const ParamSet& P = scene.params;
    // The simulation runs about the scene's origin (sceneOrigin): sources and targets are
    // moved by -origin, the frames written at +origin.
    plan.origin = sceneOrigin(scene);
    std::vector<ShapeSpec> sources = scene.sources;
    for (auto& s : sources) s = shifted(s, plan.origin);
    TargetCache targets(sdfSettingsFromParams(P));
    for (const auto& t : scene.targets) plan.fields.push_back(targets.get(shifted(t.shape, plan.origin)));
    if (plan.opt.resume) {
        plan.resumeStream = openCheckpoint(scene, plan.out.dir, plan.out.frames, plan.resumed);
        plan.nSource = std::size_t(plan.resumed.nSource);
    } else {
        plan.particles = sampleSources(sources, S.spacing, float(P.getFloat("particles.jitter")),
                                       uint64_t(P.getInt("particles.seed")));
        if (plan.particles.size() == 0)
            CLOUD_THROW(ValueError, sceneName(scene) << ": the sources hold no particle at spacing " << S.spacing
                                                     << " m (a shape smaller than the spacing?)");
        plan.nSource = plan.particles.size();
    }
    for (const auto& f : plan.fields) plan.nTarget.push_back(latticeInside(f->view(), S.spacing).size());
}

/// Phase transitions: only when the volumes call for them (auto), or as the scene says.
/// `grows` is set per target: whether the cloud must grow to fill it.
PhaseSettings phaseSettingsFor(const ParamSet& P, const SimSettings& S, std::size_t nSource,
                               const std::vector<std::size_t>& nTarget, std::vector<bool>& grows) {
    auto decide = [&](const std::string& mode, bool needed) { return mode == "on" || (mode == "auto" && needed); };
    PhaseSettings ph = phaseSettingsFromParams(P, S);
    const double tol = P.getFloat("phase.auto_tolerance");
    // Each target against the count the cloud has when it starts: the source's, then the
    // previous target's (a target switched after a shrink may need growth again).
    grows.assign(nTarget.size(), false);
    bool shrinks = false;
    for (std::size_t t = 0, have = nSource; t < nTarget.size(); have = nTarget[t++]) {
        grows[t] = double(nTarget[t]) > (1 + tol) * double(have);
        shrinks = shrinks || double(nTarget[t]) < (1 - tol) * double(have);
    }
    ph.condense = decide(P.getString("phase.condensation"), std::find(grows.begin(), grows.end(), true) != grows.end());
    ph.evaporate = decide(P.getString("phase.evaporation"), shrinks);
    return ph;
}

/// Air parcels on the source lattice inside every target that needs growth (where
/// condensation can take place: M(-phi)); each carries the particle mass and q_v.
AirParcels airParcelsFor(const ParamSet& P, const SimSettings& S,
                         const std::vector<std::shared_ptr<const SdfField>>& fields, const std::vector<bool>& grows) {
    std::vector<Vec3f> pts;
    for (std::size_t t = 0; t < fields.size(); ++t)
        if (grows[t] || P.getString("phase.condensation") == "on") {
            auto in = latticeInside(fields[t]->view(), S.spacing);
            pts.insert(pts.end(), in.begin(), in.end());
        }
    std::sort(pts.begin(), pts.end(), [](const Vec3f& a, const Vec3f& b) {
        return a.z != b.z ? a.z < b.z : (a.y != b.y ? a.y < b.y : a.x < b.x);
    });
    pts.erase(std::unique(pts.begin(), pts.end(),
                          [](const Vec3f& a, const Vec3f& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }),
              pts.end());
    AirParcels air;
    air.x = pts;
    air.mass.assign(pts.size(), S.mass);
    air.vapor.assign(pts.size(), float(P.getFloat("phase.air_vapor")));
    air.id.assign(pts.size(), 0);
    return air;
}

/// Memory before the solver allocates: per cloud particle Simulation::bytesPerParticle (the
/// state, the step's scratch, the grid and 2 x 64 list slots), per air parcel its arrays.
void checkMemoryLimit(const Scene& scene, std::size_t cloudParticles, std::size_t airParcels) {
    const double nCloud = double(cloudParticles);
    const double bytes = nCloud * double(Simulation::bytesPerParticle()) +
                         double(airParcels) * double(bytesPerEntry<AirArrays<ElementOf>>());
    const double limit = scene.params.getFloat("particles.max_memory") * double(1ull << 30);
    if (bytes > limit)
        CLOUD_THROW(ResourceError, sceneName(scene)
                                       << ": " << nCloud << " particles and " << airParcels
                                       << " air parcels need about " << bytes / double(1ull << 30)
                                       << " GiB, over particles.max_memory = " << limit / double(1ull << 30)
                                       << " GiB (raise it or use a larger particles.spacing)");
}

/// The CUDA backend: the device's own limit, before anything is written.
void checkDeviceFit(const Scene& scene, std::size_t nCloud, std::size_t airParcels, bool phase) {
    const CudaDeviceInfo dev = queryCudaDevices();
    if (dev.count == 0) CLOUD_THROW(CudaError, "CUDA backend: no CUDA device (" << dev.whyNone << ")");
    const std::size_t airBytes = airParcels * CudaSimulation::bytesPerAirParcel();
    const std::size_t room = dev.freeMemory > airBytes ? dev.freeMemory - airBytes : 0;
    const std::size_t fit = CudaSimulation::particlesThatFit(room, 64, phase);
    if (nCloud > fit)
        CLOUD_THROW(ResourceError, sceneName(scene) << ": " << nCloud << " particles do not fit on " << dev.name << " ("
                                                    << dev.freeMemory / double(1ull << 30) << " GiB free, "
                                                    << CudaSimulation::bytesPerParticle(64, phase) << " B a particle"
                                                    << (phase ? " with phase transitions" : "") << "): about " << fit
                                                    << " fit (use a larger particles.spacing or --device cpu)");
}

/// Creates the output directory and writes the targets' SDFs there (output.target_sdf).
void prepareOutputDir(const RunPlan& plan) {
    const std::string& outDir = plan.out.dir;
    std::error_code ec;
    std::filesystem::create_directories(outDir, ec);
    if (ec || !std::filesystem::is_directory(outDir))
        CLOUD_THROW(IoError, qpath(outDir) << ": cannot create the output directory (" << ec.message() << ")");
    if (plan.scene.params.getBool("output.target_sdf"))
        for (std::size_t t = 0; t < plan.fields.size(); ++t)
            writeGrids((std::filesystem::path(outDir) / ("target." + std::to_string(t) + ".vdb")).string(),
                       toLevelSetGrids(*plan.fields[t], plan.origin));
}

/// Reads the inputs, decides the phase transitions and checks the memory; then creates
/// the output directory. Sets what `sum` reports of them.
RunPlan planRun(const Scene& scene, const RunOptions& opt, RunSummary& sum) {
    const ParamSet& P = scene.params;
    const SimSettings& S = sum.settings;
    RunPlan plan(scene, opt, outputSettings(scene, opt, S));
    sum.outDir = plan.out.dir;
    readInputs(plan, S);
    sum.origin = plan.origin;
    sum.particles = plan.nSource;
    sum.targetParticles = plan.nTarget;
    std::vector<bool> grows;
    plan.phase = phaseSettingsFor(P, S, plan.nSource, plan.nTarget, grows);
    if (plan.phase.condense) plan.air = airParcelsFor(P, S, plan.fields, grows);
    // Cloud particles may grow to the largest target's count with condensation.
    std::size_t nMax = 0;
    for (std::size_t n : plan.nTarget) nMax = std::max(nMax, n);
    const std::size_t nCloud = std::max(plan.nSource, plan.phase.condense ? nMax : std::size_t(0));
    checkMemoryLimit(scene, nCloud, plan.air.size());
    if (opt.backend == Backend::Cuda)
        checkDeviceFit(scene, nCloud, plan.air.size(), plan.phase.condense || plan.phase.evaporate);
    prepareOutputDir(plan);
    return plan;
}

/// One frame's splats, written by the FrameWriter's thread (which reads only these).
struct FrameFiles {
    int frame = 0;
    double time = 0;
    int64_t count = 0;
    std::shared_ptr<SparseVoxels> density, liquid, vapor;  ///< liquid, vapor: output.water only

    void write(const OutputSettings& out, const DVec3& origin) const {
        auto g = densityGrid(*density, "density", origin);
        g->insertMeta("frame", openvdb::Int32Metadata(frame));
        g->insertMeta("time_s", openvdb::DoubleMetadata(time));
        g->insertMeta("particles", openvdb::Int64Metadata(count));
        g->insertMeta("tool_version", openvdb::StringMetadata(std::string("cloudmorph ") + CLOUD_VERSION));
        const std::string base = framePath(out.dir, out.name, frame);
        const std::string stem = base.substr(0, base.size() - 4);
        if (out.vdb) {
            openvdb::GridPtrVec grids{g};
            if (liquid) {
                auto w = densityGrid(*liquid, "liquid", origin);
                auto v = densityGrid(*vapor, "vapor", origin);
                w->insertMeta("units", openvdb::StringMetadata("liquid water density w, kg/m^3"));
                v->insertMeta("units", openvdb::StringMetadata("vapor density v, kg/m^3"));
                grids.push_back(w), grids.push_back(v);
            }
            writeGrids(base, grids);
        }
        if (out.nvdb) writeNanoVdb(*g, stem + ".nvdb");
        if (out.vol) {
            writeMitsubaVol(*g, stem + ".vol");
            const std::string volName = std::filesystem::path(stem + ".vol").filename().string();
            writeMitsubaScene(denseVolume(*g), volName, stem + ".xml");
        }
    }
};

// This frame's time in each stage: `now` less `before`, the stages that took none left out.
std::map<std::string, double> stageDelta(const StageTimes& now, const StageTimes& before) {
    std::map<std::string, double> ms;
    for (const auto& kv : now.ms) {
        auto it = before.ms.find(kv.first);
        double d = kv.second - (it == before.ms.end() ? 0.0 : it->second);
        if (d > 0) ms[kv.first] = d;
    }
    return ms;
}

/// The frame loop over either backend (Simulation or CudaSimulation): the timeline's
/// targets, the arrival steering, each frame's metrics and files, the checkpoints.
template <typename Sim>
class FrameLoop {
public:
    FrameLoop(RunPlan& plan, Sim& sim, RunSummary& sum)
        : mPlan(plan), mOut(plan.out), mTargets(plan.scene.targets), mSim(sim), mSum(sum) {
        const ParamSet& P = plan.scene.params;
        const SimSettings& S = sum.settings;
        mArrive = S.control.controller == Controller::Paper && S.control.approach == Approach::Arrive;
        mFillEvery = P.getInt("control.fill_every");
        mMinApproach = float(P.getFloat("control.min_approach_speed"));
        mMaxApproach = float(P.getFloat("control.max_approach_speed"));
        mTravelShare = float(P.getFloat("control.travel_share"));
        mFillSpeed = float(P.getFloat("control.fill_speed"));
        mGuide.spacing = S.spacing;
        mGuide.holeFraction = float(P.getFloat("control.fill_threshold"));
        mGuide.fillLength = S.control.fillLength;
        mGuide.patienceFrames = float(P.getFloat("control.fill_patience")) * S.fps;
        mGuide.clumpVolume = float(P.getFloat("control.fill_clump")) * S.h * S.h * S.h;
        mSettleTime = float(P.getFloat("control.settle_time"));
    }

    void run() {
        const PhaseSettings& ph = mPlan.phase;
        const bool resume = mPlan.opt.resume;
        if (ph.condense || ph.evaporate) mSim.enablePhaseTransitions(ph, resume ? AirParcels() : std::move(mPlan.air));
        if (resume) mSim.loadState(*mPlan.resumeStream);
        mSum.condensation = ph.condense;
        mSum.evaporation = ph.evaporate;
        const int first = resume ? replayTimeline() : initialFrame();
        for (int f = first; f <= mOut.frames; ++f) advance(f);
        mWriter.wait(mSim.stageTimes());
        mSum.times = mSim.stageTimes();
        mSum.solverBytes = mSim.bytes();
    }

private:
    // control.approach = arrive: the travel and fill speeds are set when a target starts (from
    // how far the cloud is, how large the target and how many frames it has), the fill guide
    // rebuilt every fillEvery frames and at a target's start (`fresh`, the target's plan: the
    // fill's progress starts over); a resumed run has all of it from its checkpoint.
    void rebuildGuide(int frame, const ArrivalPlan* fresh = nullptr) {
        ScopedStage t(&mSim.stageTimes(), "fill-guide");
        const ParticleStore& ps = mSim.particles();
        ArrivalSteer s = fresh ? ArrivalSteer{} : mSim.steer();
        if (fresh) {
            s.approachSpeed = fresh->speed, s.fillSpeed = fresh->fillSpeed;
            s.settleFrames = fresh->settle * mSum.settings.fps, s.endFrame = segmentEnd(std::size_t(fresh->target));
        }
        FillGuideSettings gs = mGuide;
        if (ps.size() != s.guideCount) gs.clumpVolume = 0.f;  // the count still changes: no clumps yet
        s.guideCount = ps.size();
        FillGuide g = buildFillGuide(mSim.target()->view(), ps.x.data(), ps.size(), gs, mFillCount);
        const float settle = settleShareFor(frame, s.endFrame, s.settleFrames, mFillEvery);
        // Where the share of unfilled cells reads formed, a clump still fills (clumpScaleFor).
        const float ramp = fillScaleFor(g, mGuide, settle);
        s.fillScale = (ramp > 0.f ? ramp : clumpScaleFor(g, mGuide, settle)) * fillPatienceFor(s, g, frame, mGuide);
        // A fill that has faded out steers nothing: the cloud outside the control's surface
        // (its outer layer) follows -grad phi to rest, not the guide's paths along the surface.
        if (!(s.fillScale > 0.f)) g.field.reset();
        mSim.setArrival(std::move(g.field), s);
    }

    // The frame the target listed at k drives the simulation to: the next target's, or the last.
    int segmentEnd(std::size_t k) const { return k + 1 < mTargets.size() ? mTargets[k + 1].frame : mOut.frames; }

    void startTarget(std::size_t k, int frame) {
        mSim.setTarget(mPlan.fields[k], mPlan.nTarget[k]);
        mFillCount = mPlan.nTarget[k];
        if (!mArrive) return;
        const ParticleStore& ps = mSim.particles();
        ArrivalPlan a;
        a.target = int(k);
        a.frame = frame;
        const int end = segmentEnd(k);
        a.arriveFrame = mTargets[k].arrive >= 0 ? mTargets[k].arrive : end;
        a.distance = farthestFrom(mPlan.fields[k]->view(), ps.x.data(), ps.size());
        const float fps = mSum.settings.fps;
        const float seconds = float(a.arriveFrame - frame) / fps;
        a.speed = approachSpeedFor(a.distance, seconds, mTravelShare, mMinApproach, mMaxApproach, &a.late);
        a.travelFrames = int(std::ceil(a.distance / a.speed * fps));
        a.fillSpeed = fillSpeedFor(mFillCount, mGuide.spacing, seconds, mTravelShare, mFillSpeed, mMaxApproach);
        a.settle = settleSecondsFor(mFillCount, mGuide.spacing, seconds, mTravelShare, a.fillSpeed, mSettleTime,
                                    float(end - a.arriveFrame) / fps);
        mSum.arrivals.push_back(a);
        if (mPlan.opt.onArrival) mPlan.opt.onArrival(a);
        rebuildGuide(frame, &a);
    }

    // Frame 0: the initial state, with the targets listed at frame 0.
    int initialFrame() {
        const auto t0 = Clock::now();
        StageTimes before = mSim.stageTimes();
        for (; mNext < mTargets.size() && mTargets[mNext].frame <= 0; ++mNext) startTarget(mNext, 0);
        emit(0, t0, before);
        return 1;
    }

    // Resuming: the reports and the timeline up to the checkpoint's frame.
    int replayTimeline() {
        mSum.frames = mPlan.resumed.reports;
        const int first = mPlan.resumed.frame + 1;
        for (; mNext < mTargets.size() && mTargets[mNext].frame < first; ++mNext) {
            mSim.setTarget(mPlan.fields[mNext], mPlan.nTarget[mNext]);
            mFillCount = mPlan.nTarget[mNext];
        }
        return first;
    }

    void advance(int f) {
        const auto t0 = Clock::now();
        StageTimes before = mSim.stageTimes();
        // A target listed at frame k drives the simulation from frame k on.
        bool started = false;
        for (; mNext < mTargets.size() && mTargets[mNext].frame < f; ++mNext) {
            startTarget(mNext, f - 1);
            started = true;
        }
        if (mArrive && !started && mSim.target() && f > 1 && (f - 1) % mFillEvery == 0) rebuildGuide(f - 1);
        mSim.advanceFrame();
        emit(f, t0, before);
        const int frames = mOut.frames, every = mOut.checkpointEvery;
        const RunOptions& opt = mPlan.opt;
        const bool stop = (opt.wasInterrupted && opt.wasInterrupted()) || f == opt.stopAfterFrame;
        if ((every > 0 && (f % every == 0 || f == frames)) || (stop && f < frames)) {
            mWriter.wait(mSim.stageTimes());  // the frames a checkpoint counts are on disk
            writeCheckpoint(mOut.dir, mPlan.scene, f, mPlan.nSource, mSum.frames,
                            [&](std::ostream& os) { mSim.saveState(os); });
        }
        if (stop && f < frames)
            CLOUD_THROW(Interrupted, "stopped after frame " << f << " of " << frames
                                                            << "; continue with `cloudmorph "
                                                               "simulate --resume "
                                                            << mOut.dir << "`");
    }

    // The frame's report (metrics, overlap with the target, stage times) and files.
    void emit(int frame, Clock::time_point t0, const StageTimes& before) {
        FrameReport r;
        r.frame = frame;
        r.time = frame / double(mSum.settings.fps);
        r.metrics = mSim.metrics(mOut.eta);
        const bool thisFrame = frame == mOut.frames || (mOut.vdbEvery > 0 && frame % mOut.vdbEvery == 0);
        const bool files = thisFrame && (mOut.vdb || mOut.nvdb || mOut.vol);
        // The density splat serves the IoU and coverage (with a target) and the files: a frame
        // with neither skips it. The files' liquid and vapour come from the same pass.
        if (mSim.target() || files) {
            std::vector<SparseVoxels> vox;
            {
                ScopedStage t(&mSim.stageTimes(), "splat");
                std::vector<SplatField> fields{SplatField::Density};
                if (files && mOut.vdb && mOut.water)
                    fields.insert(fields.end(), {SplatField::Liquid, SplatField::Vapor});
                vox = mSim.splat(fields, mOut.voxel);  // on the simulation's device
                if (mSim.target()) overlapWithTarget(vox[0], r.metrics);
            }
            if (files) writeFiles(r, std::move(vox));
        }
        r.msStage = stageDelta(mSim.stageTimes(), before);
        r.msFrame = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        mSum.frames.push_back(r);
        if (mOut.metrics) mMetricsFiles.write(mOut.dir, mSum.frames);
        if (mPlan.opt.onFrame) mPlan.opt.onFrame(r, mOut.frames);
    }

    void overlapWithTarget(const SparseVoxels& vox, Metrics& m) {
        // The target's interior on the output lattice changes only with the target.
        if (mSim.target() != mInteriorOf) {
            mInteriorOf = mSim.target();
            mInterior = targetInterior(mInteriorOf->view(), mOut.voxel);
        }
        OverlapStats o = overlap(vox, mOut.iouThreshold, mInterior);
        m.iou = o.iou;
        m.coverage = o.coverage;
    }

    // The splats read the simulation, so they run in emit(); building the grids and writing
    // the files reads only them and may overlap the next frame. `vox`: the density, then the
    // liquid and the vapour where they are written.
    void writeFiles(const FrameReport& r, std::vector<SparseVoxels> vox) {
        FrameFiles files;
        files.frame = r.frame;
        files.time = r.time;
        files.count = int64_t(r.metrics.count);
        if (vox.size() == 3) {
            files.liquid = std::make_shared<SparseVoxels>(std::move(vox[1]));
            files.vapor = std::make_shared<SparseVoxels>(std::move(vox[2]));
        }
        files.density = std::make_shared<SparseVoxels>(std::move(vox[0]));
        {
            // One frame in flight at most: the frame waits here for the last one's files.
            ScopedStage t(&mSim.stageTimes(), "write-wait");
            mWriter.wait(mSim.stageTimes());
        }
        mWriter.start([files, out = mOut, origin = mPlan.origin] { files.write(out, origin); });
        if (!mOut.overlapWrite) mWriter.wait(mSim.stageTimes());
    }

    RunPlan& mPlan;
    const OutputSettings& mOut;
    const std::vector<TargetSpec>& mTargets;
    Sim& mSim;
    RunSummary& mSum;
    bool mArrive = false;
    int mFillEvery = 1;
    float mSettleTime = 0.f;  ///< control.settle_time, s
    float mMinApproach = 0, mMaxApproach = 0, mTravelShare = 0, mFillSpeed = 0;
    FillGuideSettings mGuide;
    std::size_t mNext = 0;       ///< the next target of the timeline to start
    std::size_t mFillCount = 0;  ///< the lattice fill of the target driving the simulation
    const SdfField* mInteriorOf = nullptr;
    TargetInterior mInterior;
    FrameWriter mWriter;
    MetricsFiles mMetricsFiles;
};

}  // namespace

RunSummary runScene(const Scene& scene, const RunOptions& opt) {
    scene.validate();
    RunSummary sum;
    sum.settings = SimSettings::fromParams(scene.params);
    RunPlan plan = planRun(scene, opt, sum);
    if (opt.backend == Backend::Cuda) {
        CudaSimulation sim(sum.settings, std::move(plan.particles));
        FrameLoop<CudaSimulation>(plan, sim, sum).run();
    } else {
        Simulation sim(sum.settings, std::move(plan.particles));
        FrameLoop<Simulation>(plan, sim, sum).run();
    }
    return sum;
}

}  // namespace cloud
