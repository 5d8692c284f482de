// libcloud/scene/checkpoint.cpp - the checkpoint file (libcloud/scene/checkpoint.h).
#include "libcloud/scene/checkpoint.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <istream>
#include <map>
#include <ostream>

#include <nlohmann/json.hpp>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"
#include "libcloud/core/hash.h"
#include "libcloud/scene/scene.h"

namespace cloud {

namespace {
constexpr uint32_t kStateMagic = 0x4B434D43;  // "CMCK"
// 2: theta (empty unless microphysics.kessler); 3: the control-particle set; 4: the arrival
// control's speed and fill guide; 5: the fill's progress (control.fill_patience); 6: the
// target's fill speed; 7: its settle (control.settle_time); 8: the cloud's count at the last
// guide (control.fill_clump)
constexpr uint32_t kStateVersion = 8;

template <typename T>
void putVec(std::ostream& os, const std::vector<T>& v) {
    const uint64_t n = v.size();
    os.write(reinterpret_cast<const char*>(&n), sizeof n);
    os.write(reinterpret_cast<const char*>(v.data()), std::streamsize(n * sizeof(T)));
}
template <typename T>
void getVec(std::istream& is, std::vector<T>& v) {
    uint64_t n = 0;
    is.read(reinterpret_cast<char*>(&n), sizeof n);
    if (!is || n > (uint64_t(1) << 34)) CLOUD_THROW(IoError, "checkpoint: truncated or corrupt particle data");
    v.resize(n);
    is.read(reinterpret_cast<char*>(v.data()), std::streamsize(n * sizeof(T)));
    if (!is) CLOUD_THROW(IoError, "checkpoint: truncated particle data");
}
template <typename T>
void putPod(std::ostream& os, const T& v) {
    os.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
void getPod(std::istream& is, T& v) {
    is.read(reinterpret_cast<char*>(&v), sizeof v);
    if (!is) CLOUD_THROW(IoError, "checkpoint: truncated state");
}
}  // namespace

void writeSimState(std::ostream& os, const SimState& st, const ParticleStore& P, const AirParcels& air) {
    putPod(os, kStateMagic);
    putPod(os, kStateVersion);
    putPod(os, int64_t(st.frame));
    putPod(os, st.nextId);
    P.forEach(WithTheta::Yes, [&](const char*, const auto& a) { putVec(os, a); });
    putVec(os, st.refPos);
    air.forEach([&](const char*, const auto& a) { putVec(os, a); });
    putVec(os, st.cpFrom), putVec(os, st.cpTo);
    putPod(os, st.cpSpacing), putPod(os, st.cpTravelTime), putPod(os, st.cpElapsed);
    putPod(os, st.steer);
    const SdfField empty;
    const SdfField& g = st.guide ? *st.guide : empty;
    putPod(os, g.origin), putPod(os, g.voxel), putPod(os, g.n), putVec(os, g.phi), putVec(os, g.grad);
}

void readSimState(std::istream& is, SimState& st, ParticleStore& P, AirParcels& air, bool theta) {
    uint32_t magic = 0, version = 0;
    getPod(is, magic);
    getPod(is, version);
    if (magic != kStateMagic) CLOUD_THROW(IoError, "checkpoint: not a cloudmorph simulation state");
    if (version != kStateVersion)
        CLOUD_THROW(IoError, "checkpoint: state version " << version << ", this build reads version " << kStateVersion);
    int64_t frame = 0;
    getPod(is, frame);
    getPod(is, st.nextId);
    P.forEach(WithTheta::Yes, [&](const char*, auto& a) { getVec(is, a); });
    getVec(is, st.refPos);
    air.forEach([&](const char*, auto& a) { getVec(is, a); });
    getVec(is, st.cpFrom), getVec(is, st.cpTo);
    getPod(is, st.cpSpacing), getPod(is, st.cpTravelTime), getPod(is, st.cpElapsed);
    getPod(is, st.steer);
    auto g = std::make_shared<SdfField>();
    getPod(is, g->origin), getPod(is, g->voxel), getPod(is, g->n), getVec(is, g->phi), getVec(is, g->grad);
    if (!g->phi.empty()) {
        const std::size_t cells = std::size_t(std::max(g->n[0], 0)) * std::max(g->n[1], 0) * std::max(g->n[2], 0);
        if (g->phi.size() != cells || g->grad.size() != cells || !g->view().valid())
            CLOUD_THROW(IoError, "checkpoint: inconsistent fill guide");
        st.guide = std::move(g);
    }
    const std::size_t n = P.x.size();
    bool sizesAgree = true;
    P.forEach(P.withTheta(), [&](const char*, const auto& a) { sizesAgree = sizesAgree && a.size() == n; });
    air.forEach([&](const char*, const auto& a) { sizesAgree = sizesAgree && a.size() == air.size(); });
    if (!sizesAgree || (!st.refPos.empty() && st.refPos.size() != n) || st.cpFrom.size() != st.cpTo.size() ||
        (!st.cpFrom.empty() && !(st.cpTravelTime > 0.f)))
        CLOUD_THROW(IoError, "checkpoint: inconsistent array sizes");
    if (n > 0 && P.hasTheta() != theta)
        CLOUD_THROW(IoError, "checkpoint: saved with microphysics.kessler "
                                 << (P.hasTheta() ? "on" : "off") << ", the scene has it " << (theta ? "on" : "off"));
    st.frame = long(frame);
}

namespace {
const char kCheckpointMagic[] = "CLOUDMORPH-CHECKPOINT 1\n";

// The scene's identity for resuming: everything but the frame count (a run may be extended).
uint64_t sceneHash(const Scene& sc) {
    Scene copy = sc;
    copy.params.set("frames", "0");
    Fnv1a h;
    h.bytes(sceneToJson(copy));
    return h.value;
}

// A report record: the frame's numbers and every field of Metrics (libcloud/scene/metrics.h).
nlohmann::json reportJson(const FrameReport& f) {
    nlohmann::json j = {{"frame", f.frame}, {"time", f.time}, {"ms_frame", f.msFrame}, {"ms_stage", f.msStage}};
    forEachMetric(f.metrics, [&](const MetricField& field, const auto& v) { j[field.key] = v; });
    return j;
}

FrameReport reportFrom(const nlohmann::json& j) {
    FrameReport f;
    f.frame = j.at("frame"), f.time = j.at("time"), f.msFrame = j.at("ms_frame");
    f.msStage = j.at("ms_stage").get<std::map<std::string, double>>();
    forEachMetric(f.metrics, [&](const MetricField& field, auto& v) {
        v = field.flags & metric::kOptional ? j.value(field.key, v) : j.at(field.key).get<std::decay_t<decltype(v)>>();
    });
    return f;
}

void writeString(std::ostream& os, const std::string& s) {
    const uint64_t n = s.size();
    os.write(reinterpret_cast<const char*>(&n), sizeof n);
    os.write(s.data(), std::streamsize(n));
}

std::string readString(std::istream& is, const std::string& path) {
    uint64_t n = 0;
    is.read(reinterpret_cast<char*>(&n), sizeof n);
    if (!is || n > (uint64_t(1) << 32)) CLOUD_THROW(IoError, qpath(path) << ": truncated or corrupt checkpoint");
    std::string s(n, '\0');
    is.read(&s[0], std::streamsize(n));
    if (!is) CLOUD_THROW(IoError, qpath(path) << ": truncated checkpoint");
    return s;
}

CheckpointInfo readCheckpointHeader(std::istream& is, const std::string& path) {
    char magic[sizeof kCheckpointMagic - 1];
    is.read(magic, sizeof magic);
    if (!is || std::string(magic, sizeof magic) != kCheckpointMagic)
        CLOUD_THROW(IoError, qpath(path) << ": not a cloudmorph checkpoint");
    CheckpointInfo c;
    c.version = readString(is, path);
    if (c.version != std::string("cloudmorph ") + CLOUD_VERSION)
        CLOUD_THROW(IoError, qpath(path) << ": written by " << c.version << ", this is cloudmorph " << CLOUD_VERSION
                                         << "; a checkpoint resumes only with the version that wrote it");
    c.sceneJson = readString(is, path);
    is.read(reinterpret_cast<char*>(&c.hash), sizeof c.hash);
    is.read(reinterpret_cast<char*>(&c.nSource), sizeof c.nSource);
    is.read(reinterpret_cast<char*>(&c.frame), sizeof c.frame);
    if (!is) CLOUD_THROW(IoError, qpath(path) << ": truncated checkpoint");
    try {
        for (const auto& j : nlohmann::json::parse(readString(is, path))) c.reports.push_back(reportFrom(j));
    } catch (const nlohmann::json::exception& e) {
        CLOUD_THROW(IoError, qpath(path) << ": corrupt metrics record (" << e.what() << ")");
    }
    return c;
}
}  // namespace

std::string checkpointPath(const std::string& outDir) {
    return (std::filesystem::path(outDir) / "checkpoint.cmck").string();
}

void writeCheckpoint(const std::string& outDir, const Scene& scene, int frame, std::size_t nSource,
                     const std::vector<FrameReport>& reports, const std::function<void(std::ostream&)>& saveState) {
    const std::string path = checkpointPath(outDir);
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream os(tmp, std::ios::binary);
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        os << kCheckpointMagic;
        writeString(os, std::string("cloudmorph ") + CLOUD_VERSION);
        writeString(os, sceneToJson(scene));
        const uint64_t hash = sceneHash(scene), ns = nSource;
        const int32_t fr = frame;
        os.write(reinterpret_cast<const char*>(&hash), sizeof hash);
        os.write(reinterpret_cast<const char*>(&ns), sizeof ns);
        os.write(reinterpret_cast<const char*>(&fr), sizeof fr);
        nlohmann::json rep = nlohmann::json::array();
        for (const auto& r : reports) rep.push_back(reportJson(r));
        writeString(os, rep.dump());
        saveState(os);
        if (!os.flush()) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

Scene sceneFromCheckpoint(const std::string& outDir) {
    const std::string path = checkpointPath(outDir);
    std::ifstream is(path, std::ios::binary);
    if (!is) CLOUD_THROW(IoError, qpath(path) << ": no checkpoint to resume from");
    CheckpointInfo c = readCheckpointHeader(is, path);
    return sceneFromJson(c.sceneJson, path);
}

bool sameScene(const Scene& scene, const std::string& recorded) {
    nlohmann::json r, c = nlohmann::json::parse(sceneToJson(scene));
    try {
        r = nlohmann::json::parse(recorded);
    } catch (const nlohmann::json::exception&) {
        return false;
    }
    if (!r.is_object() || !r.contains("params") || !r["params"].is_object()) return false;
    nlohmann::json rp = r["params"], cp = c["params"];
    rp.erase("frames"), cp.erase("frames");
    for (auto it = cp.begin(); it != cp.end(); ++it) {
        const bool same = rp.contains(it.key()) ? rp[it.key()] == it.value() : scene.params.isDefault(it.key());
        if (!same) return false;
        rp.erase(it.key());
    }
    if (!rp.empty()) return false;  // a parameter this version does not know
    r.erase("params"), c.erase("params");
    return r == c;
}

std::unique_ptr<std::istream> openCheckpoint(const Scene& scene, const std::string& outDir, int frames,
                                             CheckpointInfo& info) {
    const std::string path = checkpointPath(outDir);
    auto is = std::make_unique<std::ifstream>(path, std::ios::binary);
    if (!*is) CLOUD_THROW(IoError, qpath(path) << ": no checkpoint to resume from");
    info = readCheckpointHeader(*is, path);
    if (info.hash != sceneHash(scene) && !sameScene(scene, info.sceneJson))
        CLOUD_THROW(ValueError, qpath(path) << ": the checkpoint is from another scene (or other parameters); "
                                               "resume with the scene that wrote it, or `simulate --resume "
                                            << outDir << "` alone");
    if (info.frame > frames)
        CLOUD_THROW(ValueError,
                    qpath(path) << ": the checkpoint is at frame " << info.frame << ", beyond 'frames' = " << frames);
    return is;
}

}  // namespace cloud
