#include "vdb/run_scene.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "libcloud/error.h"
#include "libcloud/fileutil.h"
#include "vdb/grid_io.h"
#include "vdb/shapes_io.h"
#include "vdb/volumes.h"

namespace cloud {

std::string framePath(const std::string& dir, const std::string& name, int frame) {
    char buf[32];
    std::snprintf(buf, sizeof buf, ".%04d.vdb", frame);
    return (std::filesystem::path(dir) / (name + buf)).string();
}

openvdb::FloatGrid::Ptr densityGrid(const SparseVoxels& v, const std::string& name) {
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(v.voxelSize));
    g->setName(name);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto acc = g->getAccessor();
    for (std::size_t i = 0; i < v.value.size(); ++i)
        acc.setValue(openvdb::Coord(v.ijk[i][0], v.ijk[i][1], v.ijk[i][2]), v.value[i]);
    g->insertMeta("units", openvdb::StringMetadata("density / rest density (dimensionless); voxel size in metres"));
    return g;
}

namespace {

void writeMetrics(const std::string& dir, const std::vector<FrameReport>& frames) {
    std::vector<std::string> stages;
    for (const auto& f : frames)
        for (const auto& kv : f.msStage)
            if (std::find(stages.begin(), stages.end(), kv.first) == stages.end()) stages.push_back(kv.first);
    std::sort(stages.begin(), stages.end());
    writeAtomically((std::filesystem::path(dir) / "metrics.csv").string(), [&](const std::string& tmp) {
        std::ofstream os(tmp);
        os << "frame,time_s,count,mean_density,frac_below,frac_above,mean_momentum,kinetic_energy,iou,coverage,"
              "leakage,air,condensed,evaporated,total_mass,total_water,ms_frame";
        for (auto& s : stages) os << ",ms_" << s;
        os << "\n" << std::setprecision(9);
        for (const auto& f : frames) {
            const Metrics& m = f.metrics;
            os << f.frame << "," << f.time << "," << m.count << "," << m.meanDensity << "," << m.fracBelow << ","
               << m.fracAbove << "," << m.meanMomentum << "," << m.kineticEnergy << "," << m.iou << "," << m.coverage
               << "," << m.leakage << "," << m.air << "," << m.condensed << "," << m.evaporated << ","
               << m.totalMass << "," << m.totalWater << "," << f.msFrame;
            for (auto& s : stages) {
                auto it = f.msStage.find(s);
                os << "," << (it == f.msStage.end() ? 0.0 : it->second);
            }
            os << "\n";
        }
        if (!os.flush()) CLOUD_THROW(IoError, qpath(tmp) << ": write failed (disk full?)");
    });
    writeAtomically((std::filesystem::path(dir) / "metrics.jsonl").string(), [&](const std::string& tmp) {
        std::ofstream os(tmp);
        os << std::setprecision(9);
        for (const auto& f : frames) {
            const Metrics& m = f.metrics;
            os << "{\"frame\":" << f.frame << ",\"time\":" << f.time << ",\"count\":" << m.count
               << ",\"mean_density\":" << m.meanDensity << ",\"frac_below\":" << m.fracBelow
               << ",\"frac_above\":" << m.fracAbove << ",\"mean_momentum\":" << m.meanMomentum
               << ",\"kinetic_energy\":" << m.kineticEnergy << ",\"iou\":" << m.iou << ",\"coverage\":" << m.coverage
               << ",\"leakage\":" << m.leakage << ",\"air\":" << m.air << ",\"condensed\":" << m.condensed
               << ",\"evaporated\":" << m.evaporated << ",\"total_mass\":" << m.totalMass
               << ",\"total_water\":" << m.totalWater << ",\"ms_frame\":" << f.msFrame << ",\"ms_stage\":{";
            bool first = true;
            for (const auto& kv : f.msStage) os << (first ? "" : ",") << "\"" << kv.first << "\":" << kv.second, first = false;
            os << "}}\n";
        }
        if (!os.flush()) CLOUD_THROW(IoError, qpath(tmp) << ": write failed (disk full?)");
    });
}

}  // namespace

RunSummary runScene(const Scene& scene, const RunOptions& opt) {
    using clock = std::chrono::steady_clock;
    scene.validate();
    if (opt.backend == Backend::Cuda)
        CLOUD_THROW(CudaError, "the CUDA simulation backend is not built into this version yet; use --device cpu");
    const ParamSet& P = scene.params;
    RunSummary sum;
    sum.settings = SimSettings::fromParams(P);
    const SimSettings& S = sum.settings;
    const int frames = P.getInt("frames");
    const float eta = float(P.getFloat("phase.eta"));
    const float outVoxel = float(P.getFloat("output.voxel_size")) * S.h;
    const float iouThr = float(P.getFloat("output.iou_threshold"));
    const bool writeVdb = P.getBool("output.vdb"), writeMetricsFiles = P.getBool("output.metrics");
    const bool writeNvdb = P.getBool("output.nvdb"), writeVol = P.getBool("output.vol"), water = P.getBool("output.water");
    const std::string name = P.getString("output.name");
    std::string outDir = opt.outDir;
    if (outDir.empty()) {
        std::filesystem::path d(P.getString("output.dir"));
        outDir = d.is_absolute() || scene.baseDir.empty() ? d.string() : (std::filesystem::path(scene.baseDir) / d).string();
    }
    sum.outDir = outDir;

    // Everything that reads input first: targets (SDFs) and sources.
    TargetCache targets(sdfSettingsFromParams(P));
    std::vector<std::shared_ptr<const SdfField>> fields;
    for (const auto& t : scene.targets) fields.push_back(targets.get(t.shape));
    ParticleStore particles = sampleSources(scene.sources, S.spacing, float(P.getFloat("particles.jitter")),
                                            uint64_t(P.getInt("particles.seed")));
    if (particles.size() == 0)
        CLOUD_THROW(ValueError, (scene.file.empty() ? std::string("command line") : scene.file)
                                    << ": the sources hold no particle at spacing " << S.spacing
                                    << " m (a shape smaller than the spacing?)");
    sum.particles = particles.size();

    std::error_code ec;
    std::filesystem::create_directories(outDir, ec);
    if (ec || !std::filesystem::is_directory(outDir))
        CLOUD_THROW(IoError, qpath(outDir) << ": cannot create the output directory (" << ec.message() << ")");

    // Phase transitions: only when the volumes call for them (auto), or as the scene says.
    const std::size_t nSource = particles.size();
    std::size_t nMax = 0, nMin = ~std::size_t(0);
    std::vector<std::size_t> nTarget;
    for (const auto& f : fields) {
        nTarget.push_back(latticeInside(f->view(), S.spacing).size());
        nMax = std::max(nMax, nTarget.back()), nMin = std::min(nMin, nTarget.back());
    }
    sum.targetParticles = nTarget;
    auto decide = [&](const std::string& mode, bool needed) { return mode == "on" || (mode == "auto" && needed); };
    PhaseSettings ph;
    const double tol = P.getFloat("phase.auto_tolerance");
    ph.condense = decide(P.getString("phase.condensation"), double(nMax) > (1 + tol) * double(nSource));
    ph.evaporate = decide(P.getString("phase.evaporation"), double(nMin) < (1 - tol) * double(nSource));
    ph.eta = eta;
    ph.kc = float(P.getFloat("phase.kc"));
    ph.kv = float(P.getFloat("phase.kv"));
    ph.h = S.h;
    ph.spacing = S.spacing;
    ph.restDensity = S.fluid.restDensity;
    ph.densityUnit = S.control.densityUnit;
    ph.minDistance = float(P.getFloat("phase.min_distance")) * S.spacing;
    ph.seed = uint64_t(P.getInt("particles.seed"));
    AirParcels air;
    if (ph.condense) {
        // Air parcels on the source lattice inside every target that needs growth (where
        // condensation can take place: M(-phi)); each carries the particle mass and q_v.
        std::vector<Vec3f> pts;
        for (std::size_t t = 0; t < fields.size(); ++t)
            if (nTarget[t] > nSource || P.getString("phase.condensation") == "on") {
                auto in = latticeInside(fields[t]->view(), S.spacing);
                pts.insert(pts.end(), in.begin(), in.end());
            }
        std::sort(pts.begin(), pts.end(), [](const Vec3f& a, const Vec3f& b) {
            return a.z != b.z ? a.z < b.z : (a.y != b.y ? a.y < b.y : a.x < b.x);
        });
        pts.erase(std::unique(pts.begin(), pts.end(),
                              [](const Vec3f& a, const Vec3f& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }),
                  pts.end());
        air.x = pts;
        air.mass.assign(pts.size(), S.mass);
        air.vapor.assign(pts.size(), float(P.getFloat("phase.air_vapor")));
        air.id.assign(pts.size(), 0);
    }
    Simulation sim(S, std::move(particles));
    if (ph.condense || ph.evaporate) sim.enablePhaseTransitions(ph, std::move(air));
    sum.condensation = ph.condense;
    sum.evaporation = ph.evaporate;
    std::size_t nextTarget = 0;
    auto emit = [&](int frame, clock::time_point t0, const StageTimes& before) {
        FrameReport r;
        r.frame = frame;
        r.time = frame / double(S.fps);
        r.metrics = sim.metrics(eta);
        const auto& Pp = sim.particles();
        {
            ScopedStage t(&sim.stageTimes(), "splat");
            SparseVoxels vox = splatDensity(Pp.x.data(), Pp.mass.data(), Pp.size(), S.h, outVoxel, S.fluid.restDensity);
            if (sim.target()) {
                OverlapStats o = overlap(vox, iouThr, sim.target()->view());
                r.metrics.iou = o.iou;
                r.metrics.coverage = o.coverage;
            }
            if (writeVdb || writeNvdb || writeVol) {
                ScopedStage tw(&sim.stageTimes(), "write");
                auto g = densityGrid(vox);
                g->insertMeta("frame", openvdb::Int32Metadata(frame));
                g->insertMeta("time_s", openvdb::DoubleMetadata(r.time));
                g->insertMeta("particles", openvdb::Int64Metadata(int64_t(Pp.size())));
                g->insertMeta("tool_version", openvdb::StringMetadata(std::string("cloudmorph ") + CLOUD_VERSION));
                const std::string base = framePath(outDir, name, frame);
                const std::string stem = base.substr(0, base.size() - 4);
                if (writeVdb) {
                    openvdb::GridPtrVec grids{g};
                    if (water) {
                        auto w = densityGrid(splatQuantity(Pp.x.data(), Pp.mass.data(), Pp.water.data(), Pp.size(), S.h,
                                                           outVoxel, S.fluid.restDensity), "liquid");
                        auto v = densityGrid(splatQuantity(Pp.x.data(), Pp.mass.data(), Pp.vapor.data(), Pp.size(), S.h,
                                                           outVoxel, S.fluid.restDensity), "vapor");
                        w->insertMeta("units", openvdb::StringMetadata("liquid water density w, kg/m^3"));
                        v->insertMeta("units", openvdb::StringMetadata("vapor density v, kg/m^3"));
                        grids.push_back(w), grids.push_back(v);
                    }
                    writeGrids(base, grids);
                }
                if (writeNvdb) writeNanoVdb(*g, stem + ".nvdb");
                if (writeVol) {
                    writeMitsubaVol(*g, stem + ".vol");
                    const std::string volName = std::filesystem::path(stem + ".vol").filename().string();
                    writeMitsubaScene(denseVolume(*g), volName, stem + ".xml");
                }
            }
        }
        for (const auto& kv : sim.stageTimes().ms) {
            auto it = before.ms.find(kv.first);
            double d = kv.second - (it == before.ms.end() ? 0.0 : it->second);
            if (d > 0) r.msStage[kv.first] = d;
        }
        r.msFrame = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
        sum.frames.push_back(r);
        if (writeMetricsFiles) writeMetrics(outDir, sum.frames);
        if (opt.onFrame) opt.onFrame(r, frames);
    };
    // Frame 0: the initial state, with the first target.
    {
        const auto t0 = clock::now();
        StageTimes before = sim.stageTimes();
        while (nextTarget < scene.targets.size() && scene.targets[nextTarget].frame <= 0)
            sim.setTarget(fields[nextTarget++]);
        emit(0, t0, before);
    }
    for (int f = 1; f <= frames; ++f) {
        const auto t0 = clock::now();
        StageTimes before = sim.stageTimes();
        // A target listed at frame k drives the simulation from frame k on.
        while (nextTarget < scene.targets.size() && scene.targets[nextTarget].frame < f)
            sim.setTarget(fields[nextTarget++]);
        sim.advanceFrame();
        emit(f, t0, before);
    }
    sum.times = sim.stageTimes();
    sum.solverBytes = sim.bytes();
    return sum;
}

}  // namespace cloud
