// cuda/sdf_layouts.cu - device code only (no OpenVDB): the dense and the NanoVDB target
// read by the same kernels (see cuda/sdf_layouts.h).
#include "cuda/sdf_layouts.h"

#include <nanovdb/NanoVDB.h>

#include "cuda/device_ops.cuh"
#include "cuda/parallel.cuh"
#include "libcloud/pbf/passes.h"

namespace cloud {

namespace {
using detail::DeviceBuffer;
using detail::growBuffer;

template <typename T>
void upload(DeviceBuffer<T>& d, const T* h, std::size_t count, cudaStream_t s) {
    growBuffer(d, count, false, s, "the SDF layout benchmark");
    CLOUD_CUDA_CHECK(cudaMemcpyAsync(d.ptr, h, count * sizeof(T), cudaMemcpyHostToDevice, s));
}

/// Only the sample: phi and gradient of every position into `out`.
template <typename Field>
struct SampleBody {
    Field f;
    const Vec3f* x;
    SdfSample* out;
    __device__ void operator()(std::size_t i) const { out[i] = f.sample(x[i]); }
};

struct Timer {
    cudaEvent_t a = nullptr, b = nullptr;
    Timer() {
        CLOUD_CUDA_CHECK(cudaEventCreate(&a));
        CLOUD_CUDA_CHECK(cudaEventCreate(&b));
    }
    ~Timer() {
        cudaEventDestroy(a);
        cudaEventDestroy(b);
    }
    template <typename F>
    double ms(cudaStream_t s, int reps, const F& launch) {
        launch();  // warm-up
        CLOUD_CUDA_CHECK(cudaEventRecord(a, s));
        for (int r = 0; r < reps; ++r) launch();
        CLOUD_CUDA_CHECK(cudaEventRecord(b, s));
        CLOUD_CUDA_CHECK(cudaEventSynchronize(b));
        float t = 0;
        CLOUD_CUDA_CHECK(cudaEventElapsedTime(&t, a, b));
        return double(t) / reps;
    }
};

}  // namespace

SdfLayoutTiming timeSdfLayouts(const SdfField& f, const NanoSdfBytes& nano, const std::vector<Vec3f>& xs,
                               const ControlParams& control, float rho0, float dt, int reps) {
    CudaExec ex;
    CLOUD_CUDA_CHECK(cudaSetDevice(0));
    CLOUD_CUDA_CHECK(cudaStreamCreateWithFlags(&ex.stream, cudaStreamNonBlocking));
    struct StreamGuard {
        cudaStream_t s;
        ~StreamGuard() { cudaStreamDestroy(s); }
    } guard{ex.stream};
    const std::size_t n = xs.size();
    DeviceBuffer<float> phi, rho;
    DeviceBuffer<Vec3f> grad, x, v, p, normal, v2, p2;
    DeviceBuffer<uint8_t> nphi, ngrad;
    DeviceBuffer<SdfSample> out;
    upload(phi, f.phi.data(), f.phi.size(), ex.stream);
    if (!f.grad.empty()) upload(grad, f.grad.data(), f.grad.size(), ex.stream);
    upload(nphi, nano.phi.data(), nano.phi.size(), ex.stream);
    if (!nano.grad.empty()) upload(ngrad, nano.grad.data(), nano.grad.size(), ex.stream);
    upload(x, xs.data(), n, ex.stream);
    for (auto* b : {&v, &p, &normal, &v2, &p2}) growBuffer(*b, n, false, ex.stream, "the SDF layout benchmark");
    growBuffer(rho, n, false, ex.stream, "the SDF layout benchmark");
    growBuffer(out, n, false, ex.stream, "the SDF layout benchmark");
    // Densities a little below rest (the drive of Eq 15 acts).
    const std::vector<float> rh(n, 0.9f * rho0);
    upload(rho, rh.data(), n, ex.stream);
    // Normals and both velocities start at zero (v accumulates over the timed launches).
    for (auto* b : {&normal, &v, &v2}) CLOUD_CUDA_CHECK(cudaMemsetAsync(b->ptr, 0, n * sizeof(Vec3f), ex.stream));

    SdfFieldView dense = f.view();
    dense.phi = phi.ptr;
    dense.grad = f.grad.empty() ? nullptr : grad.ptr;
    const NanoSdfView nv = nanoSdfView(f, nphi.ptr, nano.grad.empty() ? nullptr : ngrad.ptr);

    SdfLayoutTiming t;
    t.denseBytes = phi.bytes() + grad.bytes();
    t.nanoBytes = nano.phi.size() + nano.grad.size();
    Timer timer;
    t.denseSampleMs = timer.ms(ex.stream, reps, [&] {
        ex.parallelFor("sdf-dense", n, SampleBody<SdfFieldView>{dense, x.ptr, out.ptr});
    });
    t.nanoSampleMs = timer.ms(ex.stream, reps, [&] {
        ex.parallelFor("sdf-nanovdb", n, SampleBody<NanoSdfView>{nv, x.ptr, out.ptr});
    });
    // The control pass: v accumulates over the launches, the same work for both layouts.
    auto view = [&](DeviceBuffer<Vec3f>& vv, DeviceBuffer<Vec3f>& pp) {
        return ParticlesView{n, x.ptr, vv.ptr, pp.ptr, nullptr, nullptr, nullptr, nullptr};
    };
    t.denseControlMs = timer.ms(
        ex.stream, reps, [&] { controlPredictPass(ex, view(v, p), rho.ptr, normal.ptr, dense, control, dt, true); });
    t.nanoControlMs = timer.ms(
        ex.stream, reps, [&] { controlPredictPass(ex, view(v2, p2), rho.ptr, normal.ptr, nv, control, dt, true); });
    // One launch each from v = 0: the same bits?
    CLOUD_CUDA_CHECK(cudaMemsetAsync(v.ptr, 0, n * sizeof(Vec3f), ex.stream));
    CLOUD_CUDA_CHECK(cudaMemsetAsync(v2.ptr, 0, n * sizeof(Vec3f), ex.stream));
    controlPredictPass(ex, view(v, p), rho.ptr, normal.ptr, dense, control, dt, true);
    controlPredictPass(ex, view(v2, p2), rho.ptr, normal.ptr, nv, control, dt, true);
    std::vector<Vec3f> a(n), b(n), c(n), d(n);
    CLOUD_CUDA_CHECK(cudaMemcpyAsync(a.data(), v.ptr, n * sizeof(Vec3f), cudaMemcpyDeviceToHost, ex.stream));
    CLOUD_CUDA_CHECK(cudaMemcpyAsync(b.data(), v2.ptr, n * sizeof(Vec3f), cudaMemcpyDeviceToHost, ex.stream));
    CLOUD_CUDA_CHECK(cudaMemcpyAsync(c.data(), p.ptr, n * sizeof(Vec3f), cudaMemcpyDeviceToHost, ex.stream));
    CLOUD_CUDA_CHECK(cudaMemcpyAsync(d.data(), p2.ptr, n * sizeof(Vec3f), cudaMemcpyDeviceToHost, ex.stream));
    CLOUD_CUDA_CHECK(cudaStreamSynchronize(ex.stream));
    for (std::size_t i = 0; i < n; ++i)
        t.mismatches += !(a[i].x == b[i].x && a[i].y == b[i].y && a[i].z == b[i].z && c[i].x == d[i].x &&
                          c[i].y == d[i].y && c[i].z == d[i].z);
    return t;
}

}  // namespace cloud
