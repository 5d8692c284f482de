// libcloud/sph/lanes.h - neighbour loops a block of lanes at a time.
//
// A neighbour-loop body is written once over a lane type L (passes.h):
//     for (k = nb.begin(i); k < nb.end(i); k += L::width * nb.step()) {
//         const auto b = L::block(nb.index, k, nb.end(i), i);   // up to `width` neighbours
//         ... L::gather(mass, b), L::gather(p, b) ...            // values of those neighbours
//     }
// and summed per lane, then across lanes in a fixed order (L::sum): each particle's result
// depends on its own list only, never on the thread count.
//   ScalarLanes: one neighbour a step, the device's loop (and any host without AVX2).
//   Avx2Lanes:   eight neighbours a step, the host's loop when the build targets x86-64-v3
//                (CLOUD_MARCH, the default). Lanes past the end of a list hold the particle
//                itself: masses and other gather() values read 0 there, positions read the
//                particle's own (a zero distance), so every term is 0. A block of 3-vectors
//                is eight 16-byte loads transposed (faster on Zen 3 than three AVX2
//                gathers); a load reads 4 bytes past its vector, so a block that holds
//                the array's last entry (n - 1, n given to block()) gathers instead.
// Both evaluate the same formulas; their sums differ in rounding only (different order).
#pragma once

#include <cstddef>
#include <cstdint>

#include "libcloud/core/platform.h"
#include "libcloud/core/vec.h"

#if defined(__AVX2__) && defined(__FMA__) && !defined(__CUDACC__)
#define CLOUD_HAVE_AVX2_LANES 1
#include <immintrin.h>
#endif

namespace cloud {

/// A 3-vector of lane values (float for ScalarLanes, 8 floats for Avx2Lanes).
template <typename F>
struct LaneVec {
    F x, y, z;
    CLOUD_HD_INLINE LaneVec() : x(0.f), y(0.f), z(0.f) {}
    CLOUD_HD_INLINE LaneVec(F a, F b, F c) : x(a), y(b), z(c) {}
    CLOUD_HD_INLINE explicit LaneVec(const Vec3f& v) : x(v.x), y(v.y), z(v.z) {}
    CLOUD_HD_INLINE LaneVec operator+(const LaneVec& o) const { return {x + o.x, y + o.y, z + o.z}; }
    CLOUD_HD_INLINE LaneVec operator-(const LaneVec& o) const { return {x - o.x, y - o.y, z - o.z}; }
    CLOUD_HD_INLINE LaneVec operator*(F s) const { return {x * s, y * s, z * s}; }
    CLOUD_HD_INLINE LaneVec& operator+=(const LaneVec& o) {
        x += o.x, y += o.y, z += o.z;
        return *this;
    }
};
template <typename F>
CLOUD_HD_INLINE F length2(const LaneVec<F>& a) {
    return a.x * a.x + a.y * a.y + a.z * a.z;
}
template <typename F>
CLOUD_HD_INLINE LaneVec<F> cross(const LaneVec<F>& a, const LaneVec<F>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Scalar lane operations (the lane-generic kernels in kernels.h call these by name).
CLOUD_HD_INLINE float laneMax(float a, float b) { return a > b ? a : b; }
CLOUD_HD_INLINE float laneSqrt(float a) { return sqrtf(a); }
/// a where a > 0, else 0 (the r = 0 guard of the gradients).
CLOUD_HD_INLINE float lanePositiveOr0(float test, float a) { return test > 0.f ? a : 0.f; }

struct ScalarLanes {
    using F = float;
    static constexpr int width = 1;
    struct Block {
        uint32_t j;
    };
    CLOUD_HD_INLINE static Block block(const uint32_t* index, std::size_t k, std::size_t /*end*/, std::size_t /*self*/,
                                       std::size_t /*n*/) {
        return {index[k]};
    }
    CLOUD_HD_INLINE static F gather(const float* a, const Block& b) { return a[b.j]; }
    /// Like gather, but lanes past the list's end read the particle's own value (for
    /// divisors, which must not be 0 there).
    CLOUD_HD_INLINE static F gatherOwn(const float* a, const Block& b) { return a[b.j]; }
    CLOUD_HD_INLINE static LaneVec<F> gather(const Vec3f* a, const Block& b) { return LaneVec<F>(a[b.j]); }
    CLOUD_HD_INLINE static F first(float v) { return v; }
    CLOUD_HD_INLINE static float sum(F v) { return v; }
    CLOUD_HD_INLINE static Vec3f sum(const LaneVec<F>& v) { return Vec3f(v.x, v.y, v.z); }
};

#if defined(CLOUD_HAVE_AVX2_LANES)

/// Eight floats in an AVX register.
struct F8 {
    __m256 v;
    F8() = default;
    F8(__m256 a) : v(a) {}
    F8(float a) : v(_mm256_set1_ps(a)) {}
    F8 operator+(F8 o) const { return _mm256_add_ps(v, o.v); }
    F8 operator-(F8 o) const { return _mm256_sub_ps(v, o.v); }
    F8 operator*(F8 o) const { return _mm256_mul_ps(v, o.v); }
    F8 operator/(F8 o) const { return _mm256_div_ps(v, o.v); }
    F8 operator-() const { return _mm256_xor_ps(v, _mm256_set1_ps(-0.f)); }
    F8& operator+=(F8 o) { return v = _mm256_add_ps(v, o.v), *this; }
    F8& operator-=(F8 o) { return v = _mm256_sub_ps(v, o.v), *this; }
};
inline F8 operator+(float a, F8 b) { return F8(a) + b; }
inline F8 operator*(float a, F8 b) { return F8(a) * b; }
inline F8 operator-(float a, F8 b) { return F8(a) - b; }
inline F8 laneMax(F8 a, F8 b) { return _mm256_max_ps(a.v, b.v); }
inline F8 laneSqrt(F8 a) { return _mm256_sqrt_ps(a.v); }
inline F8 lanePositiveOr0(F8 test, F8 a) {
    return _mm256_and_ps(_mm256_cmp_ps(test.v, _mm256_setzero_ps(), _CMP_GT_OQ), a.v);
}

struct Avx2Lanes {
    using F = F8;
    static constexpr int width = 8;
    struct Block {
        __m256i j;     ///< neighbour indices; the particle itself past the list's end
        __m256i live;  ///< all ones in the lanes that hold a neighbour
        bool last;     ///< a lane holds index n - 1 (the 3-vector loads would read past it)
    };
    /// Lanes k .. min(k + 8, end) of the list `index` of particle `self`, among n particles.
    /// The eight slots from k are loaded whole (a masked load stalls the loop on Zen 3) and
    /// those past `end` replaced: a list's rows are NeighborView::stride slots, a multiple of
    /// 8, and k - begin is a multiple of 8 below the count, so the load stays in the row.
    static Block block(const uint32_t* index, std::size_t k, std::size_t end, std::size_t self, std::size_t n) {
        const int left = int(end - k);  // >= 1
        const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        const __m256i live = _mm256_cmpgt_epi32(_mm256_set1_epi32(left < 8 ? left : 8), lane);
        const __m256i j = _mm256_blendv_epi8(_mm256_set1_epi32(int(self)),
                                             _mm256_loadu_si256(reinterpret_cast<const __m256i*>(index + k)), live);
        const bool last = _mm256_movemask_epi8(_mm256_cmpeq_epi32(j, _mm256_set1_epi32(int(n - 1)))) != 0;
        return {j, live, last};
    }
    /// Eight scalar loads (a little faster than an AVX2 gather on Zen 3).
    static F gather(const float* a, const Block& b) {
        return _mm256_and_ps(gatherOwn(a, b).v, _mm256_castsi256_ps(b.live));
    }
    static F gatherOwn(const float* a, const Block& b) {
        alignas(32) uint32_t j[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(j), b.j);
        return _mm256_setr_ps(a[j[0]], a[j[1]], a[j[2]], a[j[3]], a[j[4]], a[j[5]], a[j[6]], a[j[7]]);
    }
    static LaneVec<F> gather(const Vec3f* a, const Block& b) {
        if (b.last) {
            const float* base = &a->x;
            const __m256i j3 = _mm256_add_epi32(b.j, _mm256_add_epi32(b.j, b.j));
            return {_mm256_i32gather_ps(base, j3, 4), _mm256_i32gather_ps(base + 1, j3, 4),
                    _mm256_i32gather_ps(base + 2, j3, 4)};
        }
        alignas(32) uint32_t j[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(j), b.j);
        // Row r holds vectors r (low half) and r + 4 (high half) as x, y, z, (next x).
        auto rows = [&](int r) {
            return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(&a[j[r]].x)), _mm_loadu_ps(&a[j[r + 4]].x),
                                        1);
        };
        const __m256 r0 = rows(0), r1 = rows(1), r2 = rows(2), r3 = rows(3);
        const __m256 lo01 = _mm256_unpacklo_ps(r0, r1), hi01 = _mm256_unpackhi_ps(r0, r1);  // x0 x1 y0 y1, z0 z1 . .
        const __m256 lo23 = _mm256_unpacklo_ps(r2, r3), hi23 = _mm256_unpackhi_ps(r2, r3);
        return {_mm256_shuffle_ps(lo01, lo23, 0x44), _mm256_shuffle_ps(lo01, lo23, 0xEE),
                _mm256_shuffle_ps(hi01, hi23, 0x44)};
    }
    static F first(float v) { return _mm256_setr_ps(v, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f); }
    /// Lanes summed in a fixed order: ((0+4)+(2+6)) + ((1+5)+(3+7)).
    static float sum(F a) {
        __m128 s = _mm_add_ps(_mm256_castps256_ps128(a.v), _mm256_extractf128_ps(a.v, 1));
        s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        s = _mm_add_ss(s, _mm_movehdup_ps(s));
        return _mm_cvtss_f32(s);
    }
    static Vec3f sum(const LaneVec<F>& v) { return Vec3f(sum(v.x), sum(v.y), sum(v.z)); }
};

using HostLanes = Avx2Lanes;
#else
using HostLanes = ScalarLanes;
#endif

}  // namespace cloud
