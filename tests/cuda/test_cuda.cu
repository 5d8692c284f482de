// CPU/GPU agreement of the kernels launched through both sides of the parallel-for.
#include <catch2/catch.hpp>

#include <vector>

#include "cuda/parallel.cuh"
#include "libcloud/sph/kernels.h"

using namespace cloud;

namespace {
template <typename Exec>
void evalKernels(const Exec& ex, std::size_t n, float h, float* w, Vec3f* g) {
    ex.parallelFor("kernels", n, [=] CLOUD_HD(std::size_t i) {
        const float r = h * float(i) / float(n);
        w[i] = poly6(r * r, h);
        g[i] = spikyGrad(Vec3f(r, 0.5f * r, 0.f), h);
    });
}
}  // namespace

TEST_CASE("Poly6 and Spiky agree between the TBB and the CUDA side", "[cuda]") {
    const std::size_t n = 100000;
    const float h = 0.08f;
    std::vector<float> wh(n);
    std::vector<Vec3f> gh(n);
    evalKernels(TbbExec{}, n, h, wh.data(), gh.data());
    float* wd = nullptr;
    Vec3f* gd = nullptr;
    CLOUD_CUDA_CHECK(cudaMalloc(&wd, n * sizeof(float)));
    CLOUD_CUDA_CHECK(cudaMalloc(&gd, n * sizeof(Vec3f)));
    CudaExec ex;
    evalKernels(ex, n, h, wd, gd);
    ex.synchronize();
    std::vector<float> w(n);
    std::vector<Vec3f> g(n);
    CLOUD_CUDA_CHECK(cudaMemcpy(w.data(), wd, n * sizeof(float), cudaMemcpyDeviceToHost));
    CLOUD_CUDA_CHECK(cudaMemcpy(g.data(), gd, n * sizeof(Vec3f), cudaMemcpyDeviceToHost));
    cudaFree(wd);
    cudaFree(gd);
    // Relative to each kernel's scale (W(0), max |grad W|): nvcc contracts to FMA, so near
    // r = h, where (h^2 - r^2)^3 cancels, the two sides differ by rounding of the scale.
    const float wScale = poly6(0.f, h), gScale = 45.f / (kPi * h * h * h * h * h * h) * h * h;
    double worst = 0;
    for (std::size_t i = 0; i < n; ++i) {
        worst = std::max(worst, double(std::abs(w[i] - wh[i]) / wScale));
        worst = std::max(worst, double(length(g[i] - gh[i]) / gScale));
    }
    INFO("worst difference relative to the kernel scale: " << worst);
    CHECK(worst < 1e-6);
}
