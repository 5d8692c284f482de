// cuda/cuda_simulation.cu - the simulation step on the device (see libcloud/pbf/cuda_simulation.h).
// Device code only: no OpenVDB here; the target reaches the device as the dense SdfField.
//
// Each step is Simulation::step (libcloud/pbf/simulation.cpp) pass for pass, with the same pass
// bodies (libcloud/pbf/passes.h) and the same neighbour bodies (NeighborBodies in
// libcloud/sph/neighbor_grid.h). The orders match the CPU's exactly:
//  * the Morton re-sort is a stable LSD radix sort of the same 63-bit keys over 0..n-1
//    (std::stable_sort on the CPU): the same permutation;
//  * the hashed cell table is a stable radix sort of the bucket keys (the CPU's stable
//    counting sort), cellStart[b] = the first sorted slot with key >= b;
//  * the lists are filled by the same walk, so they hold the same j in the same order.
// What the host reads inside a frame: a 4-byte pinned value per neighbour refresh (the
// Verlet-skin decision) and, after a rebuild, one for slot overflow; with phase transitions,
// a few counters once per frame (the round itself runs here: DevicePhaseOps).
#include <cuda_runtime.h>

#include <cub/device/device_radix_sort.cuh>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <istream>
#include <map>
#include <memory>
#include <numeric>
#include <ostream>
#include <vector>

#include "cuda/device_ops.cuh"
#include "cuda/parallel.cuh"
#include "libcloud/pbf/cuda_simulation.h"
#include "libcloud/core/device.h"
#include "libcloud/core/error.h"
#include "libcloud/scene/metrics_step.h"
#include "libcloud/phase/phase_step.h"
#include "libcloud/splat/splat_step.h"
#include "libcloud/pbf/step.h"
#include "libcloud/scene/checkpoint.h"

namespace cloud {

namespace detail {

class CudaSimImpl;

/// The Ops of a phase round (libcloud/phase/phase_step.h) on the device: DeviceOps, and the next
/// state in the simulation's spare buffers (defined after CudaSimImpl).
struct DevicePhaseOps : DeviceOps {
    CudaSimImpl* m = nullptr;
    ParticlesView cloudOut(std::size_t c, uint32_t*& id);
    void airOut(std::size_t a, Vec3f*& x, float*& mass, float*& vapor, uint32_t*& id);
    void commit(std::size_t cloud, std::size_t airN);
};

/// Public members and methods only: nvcc's extended lambdas may not live in private members.
/// The per-particle arrays are the tables of libcloud/sph/particles.h, libcloud/pbf/simulation.h and
/// libcloud/pbf/cuda_simulation.h, inherited so that the passes name them directly (x.ptr, rho.ptr).
class CudaSimImpl : public ParticleArrays<DeviceBuffer>,
                    public StepScratch<DeviceBuffer>,
                    public DeviceGridArrays<DeviceBuffer> {
public:
    using Cloud = ParticleArrays<DeviceBuffer>;
    using Scratch = StepScratch<DeviceBuffer>;
    using Grid = DeviceGridArrays<DeviceBuffer>;
    Cloud& cloud() { return *this; }
    const Cloud& cloud() const { return *this; }
    WithTheta withTheta() const { return WithTheta(core.S.kessler.on); }

    StepState core;  // settings, targets, phase settings, counters (libcloud/pbf/step.h)
    CudaExec ex;
    std::size_t n = 0;
    uint32_t stride = 64;
    DeviceBuffer<MetricsSums> metricSums;  // metrics(): block sums of the cloud, then the air
    // neighbour grid and lists besides the per-particle ones
    DeviceBuffer<uint32_t> cellStart, candIndex, exactIndex;
    DeviceBuffer<uint8_t> cubTemp;
    GridView cellGrid;  // the last grid build (its order is in sortVal or sortValAlt)
    bool refValid = false;
    uint32_t* pinned = nullptr;  // host flags read back
    uint32_t* dFlag = nullptr;   // device flags
    // host side
    ParticleStore host;
    bool hostValid = false;
    // Phase transitions on the device (libcloud/phase/phase_step.h through DevicePhaseOps): the
    // air parcels live here, `air` is a host copy refreshed when read (airHostValid).
    AirParcels air;
    bool airHostValid = true;
    std::size_t airCount = 0;
    AirArrays<DeviceBuffer> dAir, dNextAir;  // the parcels, and the next ones a round writes
    Cloud next;          // the next cloud (written by a round's compaction, swapped in at its commit)
    DevicePhaseOps ops;  // scratch of the phase round and the splat, kept between frames
    // cuda.graphs: the PBF iterations' executable graph and the buffers and sizes it was
    // captured with (p and mass stay in place through a re-sort, so the key changes only when
    // n, the stride or a buffer's size does)
    static constexpr int kGraphKey = 11;
    cudaGraphExec_t pbfExec = nullptr;
    const void* pbfKey[kGraphKey] = {};
    bool pbfLaunched = false;  // the first step launches (block sizes are chosen outside a capture)
    long graphCaptures = 0;
    // targets, uploaded once each
    struct DeviceSdf {
        std::shared_ptr<const SdfField> keep;
        DeviceBuffer<float> phi;
        DeviceBuffer<Vec3f> grad;
        SdfFieldView view;
    };
    std::map<const SdfField*, std::unique_ptr<DeviceSdf>> targets;
    DeviceSdf guide;  // control.approach = arrive: the fill guide (view invalid: none)
    /// `slot` holds `f` on the device from now on (f null: an invalid view, buffers kept).
    void uploadField(DeviceSdf& slot, std::shared_ptr<const SdfField> f) {
        slot.keep = std::move(f);
        slot.view = SdfFieldView();
        if (!slot.keep) return;
        ensure(slot.phi, slot.keep->phi.size());
        up(slot.phi, slot.keep->phi);
        if (!slot.keep->grad.empty()) {
            ensure(slot.grad, slot.keep->grad.size());
            up(slot.grad, slot.keep->grad);
        }
        slot.view = slot.keep->view();
        slot.view.phi = slot.phi.ptr;
        slot.view.grad = slot.keep->grad.empty() ? nullptr : slot.grad.ptr;
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
    }
    SdfFieldView targetView;  // core.target on the device
    // stage timing with events
    bool timing = true;
    struct Mark {
        const char* name;
        cudaEvent_t a, b;
    };
    std::vector<Mark> marks;
    std::size_t nMarks = 0;
    StageTimes times;

    std::unique_ptr<LaunchProfile> profile;  // CLOUD_CUDA_PROFILE

    ~CudaSimImpl() {
        if (profile) profile->print(stderr);
        if (pbfExec) cudaGraphExecDestroy(pbfExec);
        for (Mark& k : marks) cudaEventDestroy(k.a), cudaEventDestroy(k.b);
        if (pinned) cudaFreeHost(pinned);
        if (dFlag) cudaFree(dFlag);
        if (ex.stream) cudaStreamDestroy(ex.stream);
    }

    // ---- memory ---------------------------------------------------------------------------
    std::string fitMessage(std::size_t want) const {
        size_t freeB = 0, totalB = 0;
        cudaMemGetInfo(&freeB, &totalB);
        std::ostringstream os;
        os << "CUDA: " << want << " particles need about "
           << double(want) * CudaSimulation::bytesPerParticle(stride) / double(1ull << 30) << " GiB of device memory ("
           << CudaSimulation::bytesPerParticle(stride) << " B a particle at " << stride << " neighbour slots); "
           << double(freeB) / double(1ull << 30) << " GiB are free of " << double(totalB) / double(1ull << 30)
           << " GiB: about " << CudaSimulation::particlesThatFit(freeB + bytes(), stride)
           << " particles fit (use a larger particles.spacing or --device cpu)";
        return os.str();
    }
    std::size_t bytes() const {
        std::size_t b = cellStart.bytes() + candIndex.bytes() + exactIndex.bytes() + cubTemp.bytes();
        auto add = [&](const char*, const auto& a) { b += a.bytes(); };
        cloud().forEach(WithTheta::Yes, add), next.forEach(WithTheta::Yes, add);
        static_cast<const Scratch&>(*this).forEach(nullptr, add);
        static_cast<const Grid&>(*this).forEach(add);
        dAir.forEach(add), dNextAir.forEach(add);
        for (const auto& t : targets) b += t.second->phi.bytes() + t.second->grad.bytes();
        b += guide.phi.bytes() + guide.grad.bytes();
        return b + ops.bytes();
    }
    /// Grow `b` to hold `count` (1.5x geometric growth: no reallocation every frame when the
    /// cloud grows); `keep` copies the old contents.
    template <typename T>
    void ensure(DeviceBuffer<T>& b, std::size_t count, bool keep = false, std::size_t particles = 0) {
        try {
            growBuffer(b, count, keep, ex.stream, "the particles");
        } catch (const ResourceError&) {
            CLOUD_THROW(ResourceError, fitMessage(particles ? particles : n));  // say how many would fit
        }
    }
    /// Every per-particle buffer for m particles (state kept).
    void ensureParticles(std::size_t m) {
        cloud().forEach(withTheta(), [&](const char*, auto& a) { ensure(a, m, true, m); });  // state kept
        static_cast<Scratch&>(*this).forEach(&core.S, [&](const char*, auto& a) { ensure(a, m, false, m); });
        static_cast<Grid&>(*this).forEach([&](const char*, auto& a) { ensure(a, m, false, m); });
        ensure(cellStart, CellKey::tableSize(m) + 1, false, m);
        ensureLists(m);
    }
    void ensureLists(std::size_t m) {
        ensure(candIndex, m * stride, false, m);
        ensure(exactIndex, m * stride, false, m);
    }

    // ---- host <-> device ------------------------------------------------------------------
    template <typename T>
    void up(DeviceBuffer<T>& d, const std::vector<T>& h) {
        if (!h.empty())
            CLOUD_CUDA_CHECK(cudaMemcpyAsync(d.ptr, h.data(), h.size() * sizeof(T), cudaMemcpyHostToDevice, ex.stream));
    }
    template <typename T>
    void down(std::vector<T>& h, const DeviceBuffer<T>& d, std::size_t count) {
        h.resize(count);
        if (count)
            CLOUD_CUDA_CHECK(cudaMemcpyAsync(h.data(), d.ptr, count * sizeof(T), cudaMemcpyDeviceToHost, ex.stream));
    }
    void upload(const ParticleStore& P) {
        n = P.size();
        ensureParticles(n);
        cloud().zip(P, withTheta(), [&](const char*, auto& d, const auto& h) { up(d, h); });
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));  // the host vectors may go away
    }
    const ParticleStore& download() {
        if (hostValid) return host;
        cloud().zip(host, withTheta(), [&](const char*, const auto& d, auto& h) { down(h, d, n); });
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
        hostValid = true;
        return host;
    }
    uint32_t readFlag(int which) {
        CLOUD_CUDA_CHECK(cudaMemcpyAsync(pinned + which, dFlag + which, 4, cudaMemcpyDeviceToHost, ex.stream));
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
        return pinned[which];
    }

    // ---- stage timing ---------------------------------------------------------------------
    std::size_t beginStage(const char* name) {
        if (!timing) return ~std::size_t(0);
        if (nMarks == marks.size()) {
            Mark k{name, nullptr, nullptr};
            CLOUD_CUDA_CHECK(cudaEventCreate(&k.a));
            CLOUD_CUDA_CHECK(cudaEventCreate(&k.b));
            marks.push_back(k);
        }
        marks[nMarks].name = name;
        CLOUD_CUDA_CHECK(cudaEventRecord(marks[nMarks].a, ex.stream));
        return nMarks++;
    }
    void endStage(std::size_t k) {
        if (k != ~std::size_t(0)) CLOUD_CUDA_CHECK(cudaEventRecord(marks[k].b, ex.stream));
    }
    void resolveTimes() {
        if (nMarks == 0) return;
        CLOUD_CUDA_CHECK(cudaEventSynchronize(marks[nMarks - 1].b));
        for (std::size_t k = 0; k < nMarks; ++k) {
            float ms = 0;
            CLOUD_CUDA_CHECK(cudaEventElapsedTime(&ms, marks[k].a, marks[k].b));
            times.add(marks[k].name, ms);
        }
        nMarks = 0;
    }
    struct Stage {
        CudaSimImpl* m;
        std::size_t k;
        Stage(CudaSimImpl* s, const char* name) : m(s), k(s->beginStage(name)) {}
        ~Stage() {
            if (k != ~std::size_t(0)) cudaEventRecord(m->marks[k].b, m->ex.stream);  // no throw here
        }
    };

    // ---- neighbours -----------------------------------------------------------------------
    /// The exact lists, interleaved (NeighborView: entry e of i at i + e n), as the candidates.
    NeighborView lists() const { return {stride, exactCount.ptr, exactIndex.ptr, n, n}; }

    template <typename K>
    void radixSort(cub::DoubleBuffer<K>& keys, cub::DoubleBuffer<uint32_t>& vals, int endBit) {
        std::size_t temp = 0;
        CLOUD_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp, keys, vals, cubItems(n), 0, endBit, ex.stream));
        ensure(cubTemp, temp);
        CLOUD_CUDA_CHECK(
            cub::DeviceRadixSort::SortPairs(cubTemp.ptr, temp, keys, vals, cubItems(n), 0, endBit, ex.stream));
    }

    /// Largest |pos - refPos|^2 as float bits (non-negative floats order as unsigned; NaN
    /// reads as huge, so NaN positions rebuild like on the CPU).
    float worstDisplacement2(const Vec3f* pos) {
        CLOUD_CUDA_CHECK(cudaMemsetAsync(dFlag, 0, 4, ex.stream));
        const Vec3f* ref = refPos.ptr;
        uint32_t* flag = dFlag;
        ex.parallelFor("skin-check", n, [=] __device__(std::size_t i) {
            uint32_t d = __float_as_uint(length2(pos[i] - ref[i]));
            const unsigned act = __activemask();
            d = __reduce_max_sync(act, d);
            if ((threadIdx.x & 31) == unsigned(__ffs(act) - 1)) atomicMax(flag, d);
        });
        const uint32_t bits = readFlag(0);
        float w;
        std::memcpy(&w, &bits, 4);
        return w;
    }

    void filter(const Vec3f* pos) {
        const uint32_t* cand = candIndex.ptr;
        const uint32_t* ccount = candCount.ptr;
        uint32_t* out = exactIndex.ptr;
        uint32_t* ocount = exactCount.ptr;
        const std::size_t rows = n;
        const float h2 = core.S.h * core.S.h;
        ex.parallelFor("neighbors-filter", n, [=] CLOUD_HD(std::size_t i) {
            ocount[i] = NeighborBodies::filter(pos, i, cand + i, ccount[i], h2, out + i, rows);
        });
    }

    /// Permute every particle array by the Morton order of their cells (as the CPU does).
    void resortByMorton(const Vec3f* pos, float radius) {
        const float inv = 1.f / radius;
        uint64_t* key = morton.ptr;
        uint32_t* val = sortVal.ptr;
        ex.parallelFor("morton", n, [=] CLOUD_HD(std::size_t i) {
            key[i] = NeighborBodies::mortonKey(pos[i], inv);
            val[i] = uint32_t(i);
        });
        cub::DoubleBuffer<uint64_t> keys(morton.ptr, mortonAlt.ptr);
        cub::DoubleBuffer<uint32_t> vals(sortVal.ptr, sortValAlt.ptr);
        radixSort(keys, vals, 63);
        const uint32_t* o = vals.Current();
        // p and mass, which the PBF graph reads, are copied back into place (24 B a particle)
        // so that the graph's buffers survive a re-sort; the others swap with the spare.
        cloud().forEach(withTheta(), [&](const char*, auto& a) {
            gatherVia(o, a, spareFor(a), static_cast<void*>(&a) == &p || static_cast<void*>(&a) == &mass);
        });
    }
    /// a = a[o] through the spare buffer: swapped with it, or copied back (inPlace).
    template <typename T>
    void gatherVia(const uint32_t* o, DeviceBuffer<T>& a, DeviceBuffer<T>& spare, bool inPlace) {
        const T* src = a.ptr;
        T* dst = spare.ptr;
        ex.parallelFor("reorder", n, [=] CLOUD_HD(std::size_t k) { dst[k] = src[o[k]]; });
        if (inPlace)
            CLOUD_CUDA_CHECK(cudaMemcpyAsync(a.ptr, spare.ptr, n * sizeof(T), cudaMemcpyDeviceToDevice, ex.stream));
        else
            a.swap(spare);
    }

    /// The hashed cell table over pos (NeighborGrid::build on the device, cuda/device_ops.cuh).
    void buildGrid(const Vec3f* pos, float cell) {
        ensure(cellStart, CellKey::tableSize(n) + 1);
        cellGrid = buildCellGrid(ex, pos, n, cell, bucket, bucketAlt, sortVal, sortValAlt, cellStart, cubTemp);
    }

    /// Candidate lists within `radius` (NeighborGrid::buildNeighbors); the slots grow on overflow.
    void buildCandidates(const Vec3f* pos, float radius) {
        for (;;) {
            ensureLists(n);
            CLOUD_CUDA_CHECK(cudaMemsetAsync(dFlag + 1, 0, 4, ex.stream));
            const GridView g = cellGrid;
            uint32_t* count = candCount.ptr;
            uint32_t* index = candIndex.ptr;
            uint32_t* most = dFlag + 1;
            const uint32_t s = stride;
            const std::size_t rows = n;  // interleaved rows (NeighborView)
            ex.parallelFor("neighbors", n, [=] __device__(std::size_t i) {
                const uint32_t c = NeighborBodies::gather(g, pos, i, radius, s, index + i, rows);
                count[i] = c;
                if (!NeighborBodies::fits(c, s)) atomicMax(most, c);
            });
            const uint32_t worst = readFlag(1);  // 0 when every row fits
            if (NeighborBodies::fits(worst, stride)) return;
            stride = NeighborBodies::grow(stride, worst);
        }
    }

    /// Morton re-sort, cell grid, candidates within `radius` and exact lists at x or p (the
    /// rebuild of libcloud/pbf/step.h refreshNeighbors).
    void rebuildLists(bool predicted, float radius) {
        resortByMorton(predicted ? p.ptr : x.ptr, radius);
        const Vec3f* pos = predicted ? p.ptr : x.ptr;  // the arrays were swapped
        buildGrid(pos, radius);
        buildCandidates(pos, radius);
        filter(pos);
        CLOUD_CUDA_CHECK(cudaMemcpyAsync(refPos.ptr, pos, n * sizeof(Vec3f), cudaMemcpyDeviceToDevice, ex.stream));
        refValid = true;
    }

    ParticlesView view() { return viewOf(cloud(), n, withTheta()); }

    // ---- phase transitions (on the device, once per frame; DevicePhaseOps below) ----------
    PhaseStats phaseOnDevice(float dt);
    void uploadAir(const AirParcels& a) {
        airCount = a.size();
        dAir.zip(a, [&](const char*, auto& d, const auto& h) { ensure(d, airCount), up(d, h); });
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
    }
    const AirParcels& downloadAir() {
        if (airHostValid) return air;
        dAir.zip(air, [&](const char*, const auto& d, auto& h) { down(h, d, airCount); });
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
        airHostValid = true;
        return air;
    }

    // ---- the PBF iterations, launched or replayed as a CUDA graph (cuda.graphs) ----------
    void pbfIterations(const FluidParams& fluid) {
        cloud::pbfIterations(ex, core.S, n, p.ptr, mass.ptr, lists(), fluid, rho.ptr, lambda.ptr, dp.ptr);
    }
    /// The graph reads the buffers it was captured with: a step replays it while its key
    /// holds; otherwise (a phase round changed n, a buffer grew) it is captured again and
    /// the executable updated in place where CUDA allows.
    void pbfGraph(const FluidParams& fluid) {
        const void* key[kGraphKey] = {p.ptr,
                                      mass.ptr,
                                      exactCount.ptr,
                                      exactIndex.ptr,
                                      rho.ptr,
                                      lambda.ptr,
                                      dp.ptr,
                                      fluid.cohesionRest,
                                      fluid.surfaceRest,
                                      reinterpret_cast<const void*>(std::uintptr_t(n)),
                                      reinterpret_cast<const void*>(std::uintptr_t(stride))};
        if (!pbfExec || !std::equal(key, key + kGraphKey, pbfKey)) {
            cudaGraph_t g = nullptr;
            CLOUD_CUDA_CHECK(cudaStreamBeginCapture(ex.stream, cudaStreamCaptureModeThreadLocal));
            try {
                pbfIterations(fluid);
            } catch (...) {
                cudaStreamEndCapture(ex.stream, &g);
                if (g) cudaGraphDestroy(g);
                throw;
            }
            CLOUD_CUDA_CHECK(cudaStreamEndCapture(ex.stream, &g));
            cudaGraphExec_t& e = pbfExec;
            if (e) {
                cudaGraphExecUpdateResultInfo info;
                if (cudaGraphExecUpdate(e, g, &info) != cudaSuccess) {
                    cudaGetLastError();
                    cudaGraphExecDestroy(e);
                    e = nullptr;
                }
            }
            if (!e) CLOUD_CUDA_CHECK(cudaGraphInstantiate(&e, g, 0));
            cudaGraphDestroy(g);
            std::copy(key, key + kGraphKey, pbfKey);
            ++graphCaptures;
        }
        CLOUD_CUDA_CHECK(cudaGraphLaunch(pbfExec, ex.stream));
    }
};

ParticlesView DevicePhaseOps::cloudOut(std::size_t c, uint32_t*& id) {
    m->next.forEach(m->withTheta(), [&](const char*, auto& a) { m->ensure(a, c, false, c); });
    id = m->next.id.ptr;
    return viewOf(m->next, c, m->withTheta());
}
void DevicePhaseOps::airOut(std::size_t a, Vec3f*& x, float*& mass, float*& vapor, uint32_t*& id) {
    m->dNextAir.forEach([&](const char*, auto& b) { m->ensure(b, a); });
    x = m->dNextAir.x.ptr, mass = m->dNextAir.mass.ptr, vapor = m->dNextAir.vapor.ptr, id = m->dNextAir.id.ptr;
}
void DevicePhaseOps::commit(std::size_t cloud, std::size_t airN) {
    m->cloud().zip(m->next, m->withTheta(), [](const char*, auto& a, auto& b) { a.swap(b); });
    m->dAir.zip(m->dNextAir, [](const char*, auto& a, auto& b) { a.swap(b); });
    m->n = cloud;
    m->airCount = airN;
    m->ensureParticles(cloud);  // the scratch and lists follow the new count (state kept)
}

PhaseStats CudaSimImpl::phaseOnDevice(float dt) {
    PhaseState st;
    st.P = view();
    st.id = id.ptr;
    st.airCount = airCount;
    st.airX = dAir.x.ptr, st.airMass = dAir.mass.ptr, st.airVapor = dAir.vapor.ptr, st.airId = dAir.id.ptr;
    const SdfFieldView sdf = core.target ? targetView : SdfFieldView();
    const PhaseStats ps = phaseRound(ops, core.phase, st, rho.ptr, lists(), sdf, dt, core.frame, core.nextId);
    if (ps.condensed || ps.evaporated) {
        refValid = false;  // the lists no longer match the particles
        hostValid = false;
        airHostValid = false;
    }
    return ps;
}

/// The device backend of Algorithm 1 (libcloud/pbf/step.h): CudaSimImpl's buffers, CudaExec.
struct DeviceStep {
    CudaSimImpl& m;

    CudaExec ex() const { return m.ex; }
    StepState& state() { return m.core; }
    std::size_t count() const { return m.n; }
    void prepareStep() { m.hostValid = false; }  // the buffers follow n (ensureParticles)
    ParticlesView view() { return m.view(); }
    float* rho() { return m.rho.ptr; }
    float* lambda() { return m.lambda.ptr; }
    Vec3f* dp() { return m.dp.ptr; }
    Vec3f* normal() { return m.normal.ptr; }
    float* rest() {
        m.ensure(m.rest, m.n, false, m.n);
        return m.rest.ptr;
    }
    float* surfaceRest() {
        m.ensure(m.surfaceRest, m.n, false, m.n);
        return m.surfaceRest.ptr;
    }
    Vec3f* omega() { return m.omega.ptr; }
    Vec3f* vtmp() { return m.vtmp.ptr; }
    void swapVelocity() { m.v.swap(m.vtmp); }
    NeighborView lists() const { return m.lists(); }
    CudaSimImpl::Stage stage(const char* name) { return CudaSimImpl::Stage(&m, name); }

    bool listsValid() const { return m.refValid; }
    float worstDisplacement2(const Vec3f* pos) { return m.worstDisplacement2(pos); }
    void filterLists(const Vec3f* pos) { m.filter(pos); }
    void rebuildLists(bool predicted, float radius) { m.rebuildLists(predicted, radius); }

    bool comparisonControl(float) { return false; }  // refused at construction
    SdfFieldView targetView() const { return m.core.target ? m.targetView : SdfFieldView(); }
    SdfFieldView guideView() const { return m.guide.view; }
    PhaseStats phaseRound(float dt) { return m.phaseOnDevice(dt); }
    bool patchLists(float, float) { return false; }  // the device rebuilds after a round
    void pbf(const FluidParams& fluid) {
        if (m.core.S.cudaGraphs && !m.ex.debugSync && !m.ex.profile && m.pbfLaunched)
            m.pbfGraph(fluid);
        else
            m.pbfIterations(fluid);
        m.pbfLaunched = true;
    }
    void frameDone() { m.resolveTimes(); }
};

/// sumMetrics' read-back: the last block sums of the cloud and the air, one synchronisation.
struct ReadSums {
    cudaStream_t stream;
    void operator()(const MetricsSums* c, std::size_t nc, MetricsSums* cd, const MetricsSums* a, std::size_t na,
                    MetricsSums* ad) const {
        if (nc) CLOUD_CUDA_CHECK(cudaMemcpyAsync(cd, c, nc * sizeof(MetricsSums), cudaMemcpyDeviceToHost, stream));
        if (na) CLOUD_CUDA_CHECK(cudaMemcpyAsync(ad, a, na * sizeof(MetricsSums), cudaMemcpyDeviceToHost, stream));
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(stream));
    }
};

}  // namespace detail

using detail::CudaSimImpl;
using detail::DeviceStep;
using detail::ReadSums;

CudaSimulation::CudaSimulation(const SimSettings& s, ParticleStore particles) : m(new CudaSimImpl) {
    const CudaDeviceInfo dev = queryCudaDevices();
    if (dev.count == 0) CLOUD_THROW(CudaError, "CUDA backend: no CUDA device (" << dev.whyNone << ")");
    if (s.control.controller != Controller::Paper && s.control.controller != Controller::Potential)
        CLOUD_THROW(ValueError,
                    "control.controller: the comparison controllers run on the CPU backend only (--device cpu)");
    m->core.S = s;
    CLOUD_CUDA_CHECK(cudaSetDevice(0));
    CLOUD_CUDA_CHECK(cudaStreamCreateWithFlags(&m->ex.stream, cudaStreamNonBlocking));
    // CLOUD_CUDA_SYNC=1: synchronise and check after every launch (names the failing pass).
    m->ex.debugSync = std::getenv("CLOUD_CUDA_SYNC") != nullptr;
    // CLOUD_CUDA_PROFILE=1: time every launch by name (synchronised), the table at the end.
    if (std::getenv("CLOUD_CUDA_PROFILE")) {
        m->profile = std::make_unique<LaunchProfile>();
        m->ex.profile = m->profile.get();
    }
    m->ops.ex = m->ex;
    m->ops.m = m.get();
    CLOUD_CUDA_CHECK(cudaMallocHost(&m->pinned, 16));
    CLOUD_CUDA_CHECK(cudaMalloc(&m->dFlag, 16));
    // Fit check before anything is allocated or filled: what the buffers need against what is free.
    const std::size_t want = particles.size();
    if (want * bytesPerParticle(m->stride) + kFixedBytes > dev.freeMemory)
        CLOUD_THROW(ResourceError, m->fitMessage(want));
    m->core.nextId = prepareParticles(s, particles);
    m->upload(particles);
    m->host = std::move(particles);
    m->hostValid = true;
}

CudaSimulation::~CudaSimulation() = default;

void CudaSimulation::enablePhaseTransitions(const PhaseSettings& s, AirParcels air) {
    enablePhase(m->core, s, air);
    m->air = std::move(air);
    m->uploadAir(m->air);
    m->airHostValid = true;
}
bool CudaSimulation::phaseTransitionsOn() const { return m->core.phaseOn; }
const AirParcels& CudaSimulation::air() const { return m->downloadAir(); }

void CudaSimulation::setTarget(std::shared_ptr<const SdfField> target, std::size_t fillCount) {
    m->core.phase.fillCount = fillCount;
    m->core.target = std::move(target);
    m->targetView = SdfFieldView();
    if (!m->core.target) return;
    auto& slot = m->targets[m->core.target.get()];
    if (!slot) {
        slot.reset(new CudaSimImpl::DeviceSdf);
        m->uploadField(*slot, m->core.target);
    }
    m->targetView = slot->view;
}

const ArrivalSteer& CudaSimulation::steer() const { return m->core.steer; }

void CudaSimulation::setArrival(std::shared_ptr<const SdfField> guide, const ArrivalSteer& steer) {
    setSteer(m->core, steer);
    if (guide != m->core.guide) m->uploadField(m->guide, guide);
    m->core.guide = std::move(guide);
}

const SdfField* CudaSimulation::target() const { return m->core.target.get(); }

void CudaSimulation::step() {
    DeviceStep b{*m};
    algorithm1Step(b);
}

void CudaSimulation::advanceFrame() {
    DeviceStep b{*m};
    cloud::advanceFrame(b);
}

const ParticleStore& CudaSimulation::particles() { return m->download(); }
const SimSettings& CudaSimulation::settings() const { return m->core.S; }
StageTimes& CudaSimulation::stageTimes() { return m->times; }
void CudaSimulation::setStageTiming(bool on) { m->timing = on; }

Metrics CudaSimulation::metrics(float eta) {
    CudaSimImpl& s = *m;
    DeviceStep b{s};
    if (s.n > 0 && metricsDensities(b)) s.hostValid = false;  // a rebuild re-sorts the particles
    MetricsSums sums;
    {
        CudaSimImpl::Stage t(&s, "metrics");
        // The densities at x (above), the block sums of libcloud/scene/metrics_step.h on the device; only the
        // last <= 256 sums of the cloud and of the air come back (no particle does).
        MetricsInput in;
        in.n = s.n;
        in.x = s.x.ptr, in.v = s.v.ptr, in.mass = s.mass.ptr, in.water = s.water.ptr, in.vapor = s.vapor.ptr;
        in.theta = s.core.S.kessler.on ? s.theta.ptr : nullptr, in.rho = s.rho.ptr;
        in.target = b.targetView();
        in.h = s.core.S.h, in.rho0 = s.core.S.fluid.restDensity, in.eta = eta;
        s.ensure(s.metricSums, metricsRoom(s.n, s.airCount));
        sums = sumMetrics(s.ex, in, s.airCount, s.dAir.mass.ptr, s.dAir.vapor.ptr, s.metricSums.ptr,
                          ReadSums{s.ex.stream});
    }
    s.resolveTimes();
    return metricsFromSums(sums, s.n, s.airCount, s.core.S.kessler.on, s.core.framePhase);
}

SparseVoxels CudaSimulation::splat(SplatField field, float voxelSize) {
    return std::move(splat(std::vector<SplatField>{field}, voxelSize)[0]);
}

std::vector<SparseVoxels> CudaSimulation::splat(const std::vector<SplatField>& fields, float voxelSize) {
    CudaSimImpl& s = *m;
    const std::vector<const float*> q = splatFieldArrays(fields, s.water.ptr, s.vapor.ptr);
    std::vector<SparseVoxels> out(fields.size());
    splatRound(s.ops, s.x.ptr, s.mass.ptr, q.data(), int(q.size()), s.n, s.core.S.h, voxelSize,
               s.core.S.fluid.restDensity, out.data());
    return out;
}

void CudaSimulation::saveState(std::ostream& os) {
    SimState st = stateRecord(m->core);
    if (m->refValid) m->down(st.refPos, m->refPos, m->n);
    CLOUD_CUDA_CHECK(cudaStreamSynchronize(m->ex.stream));  // download() may return at once
    const ParticleStore& P = m->download();
    writeSimState(os, st, P, m->downloadAir());
}

void CudaSimulation::loadState(std::istream& is) {
    SimState st;
    ParticleStore P;
    AirParcels air;
    readSimState(is, st, P, air, m->core.S.kessler.on);  // the state is replaced only once it has been read whole
    m->air = std::move(air);
    m->uploadAir(m->air);
    m->airHostValid = true;
    restoreRecord(m->core, st);
    setArrival(std::move(st.guide), st.steer);
    m->upload(P);
    m->host = std::move(P);
    m->hostValid = true;
    m->refValid = false;
    if (!st.refPos.empty()) {
        // Rebuild the candidate lists at the recorded positions, particles in their order
        // (like Simulation::loadState): the next steps then filter or rebuild as the CPU does.
        m->up(m->refPos, st.refPos);
        const float radius = m->core.S.h + m->core.S.skin * m->core.S.h;
        m->buildGrid(m->refPos.ptr, radius);
        m->buildCandidates(m->refPos.ptr, radius);
        m->refValid = true;
        CLOUD_CUDA_CHECK(cudaStreamSynchronize(m->ex.stream));
    }
}

long CudaSimulation::frame() const { return m->core.frame; }
long CudaSimulation::stepCount() const { return m->core.steps; }
long CudaSimulation::neighborRebuilds() const { return m->core.rebuilds; }
long CudaSimulation::graphCaptures() const { return m->graphCaptures; }
std::size_t CudaSimulation::bytes() const { return m->bytes(); }
void CudaSimulation::synchronize() { m->ex.synchronize(); }

std::size_t CudaSimulation::neighborCount() {
    std::vector<uint32_t> c;
    m->down(c, m->exactCount, m->n);
    m->ex.synchronize();
    return std::accumulate(c.begin(), c.end(), std::size_t(0));
}

std::vector<KernelProfile> CudaSimulation::profileKernels(int reps) {
    CudaSimImpl& s = *m;
    const std::size_t n = s.n;
    const double entries = double(neighborCount());
    cudaEvent_t a, b;
    CLOUD_CUDA_CHECK(cudaEventCreate(&a));
    CLOUD_CUDA_CHECK(cudaEventCreate(&b));
    auto time = [&](const char* name, double bytes, auto&& launch) {
        launch();  // warm
        CLOUD_CUDA_CHECK(cudaEventRecord(a, s.ex.stream));
        for (int r = 0; r < reps; ++r) launch();
        CLOUD_CUDA_CHECK(cudaEventRecord(b, s.ex.stream));
        CLOUD_CUDA_CHECK(cudaEventSynchronize(b));
        float ms = 0;
        CLOUD_CUDA_CHECK(cudaEventElapsedTime(&ms, a, b));
        return KernelProfile{name, double(ms) / reps, bytes * 1e-9};
    };
    // Compulsory traffic: each array a pass reads or writes, once; the lists' used entries
    // (4 B each) and the count; neighbours' data is counted once (it is the same arrays).
    const double listB = 4.0 * entries + 4.0 * n;
    std::vector<KernelProfile> out;
    out.push_back(time("density", 12.0 * n + 4.0 * n + listB + 4.0 * n,
                       [&] { densityPass(s.ex, n, s.x.ptr, s.mass.ptr, s.lists(), s.core.S.h, s.tmpF.ptr); }));
    out.push_back(time("pbf-lambda", 12.0 * n + 4.0 * n + listB + 8.0 * n, [&] {
        lambdaPass(s.ex, n, s.p.ptr, s.mass.ptr, s.lists(), s.core.S.fluid, s.tmpF.ptr, s.lambda.ptr);
    }));
    out.push_back(time("pbf-delta", 12.0 * n + 8.0 * n + listB + 12.0 * n, [&] {
        deltaPass<false>(s.ex, n, s.p.ptr, s.mass.ptr, s.lambda.ptr, s.lists(), s.core.S.fluid, s.dp.ptr);
    }));
    std::vector<uint32_t> cc;
    s.down(cc, s.candCount, n);
    s.ex.synchronize();
    const double cand = double(std::accumulate(cc.begin(), cc.end(), std::size_t(0)));
    out.push_back(time("neighbors-filter", 12.0 * n + 4.0 * n + 4.0 * cand + 4.0 * entries + 4.0 * n,
                       [&] { s.filter(s.p.ptr); }));
    cudaEventDestroy(a);
    cudaEventDestroy(b);
    return out;
}

double measureCopyBandwidth(std::size_t bytes) {
    const CudaDeviceInfo dev = queryCudaDevices();
    if (dev.count == 0) CLOUD_THROW(CudaError, "no CUDA device (" << dev.whyNone << ")");
    void *a = nullptr, *b = nullptr;
    CLOUD_CUDA_CHECK(cudaMalloc(&a, bytes));
    CLOUD_CUDA_CHECK(cudaMalloc(&b, bytes));
    cudaEvent_t e0, e1;
    CLOUD_CUDA_CHECK(cudaEventCreate(&e0));
    CLOUD_CUDA_CHECK(cudaEventCreate(&e1));
    CLOUD_CUDA_CHECK(cudaMemcpy(b, a, bytes, cudaMemcpyDeviceToDevice));
    float best = 1e30f;
    for (int r = 0; r < 10; ++r) {
        CLOUD_CUDA_CHECK(cudaEventRecord(e0));
        CLOUD_CUDA_CHECK(cudaMemcpyAsync(b, a, bytes, cudaMemcpyDeviceToDevice));
        CLOUD_CUDA_CHECK(cudaEventRecord(e1));
        CLOUD_CUDA_CHECK(cudaEventSynchronize(e1));
        float ms = 0;
        CLOUD_CUDA_CHECK(cudaEventElapsedTime(&ms, e0, e1));
        best = std::min(best, ms);
    }
    cudaEventDestroy(e0), cudaEventDestroy(e1);
    cudaFree(a), cudaFree(b);
    return 2.0 * double(bytes) / (best * 1e-3) * 1e-9;
}

}  // namespace cloud
