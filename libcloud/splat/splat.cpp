#include "libcloud/splat/splat.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <utility>

#include <tbb/parallel_reduce.h>

#include "libcloud/core/error.h"
#include "libcloud/core/host_ops.h"
#include "libcloud/splat/splat_step.h"

namespace cloud {

namespace {

using splat_detail::packCell;
using splat_detail::SplatCells;

/// The sorted distinct cells of size 1/invH that hold the particles. A task per chunk of
/// the particles drops the repeats that a small table of recent keys catches (the simulation
/// keeps the particles in Morton order, so most are), sorts and dedups what is left; the
/// chunks' sorted runs are then merged pairwise, the pairs of a round in parallel.
void occupiedCells(const Vec3f* x, std::size_t n, float invH, std::vector<uint64_t>& keys, std::vector<uint64_t>& out) {
    constexpr std::size_t kChunk = 4096;
    constexpr uint32_t kRecent = 64;  // keys remembered, by their low bits
    const std::size_t chunks = (n + kChunk - 1) / kChunk;
    keys.resize(n);
    out.resize(n);
    std::vector<std::size_t> runEnd(chunks);
    uint64_t* k = keys.data();
    std::size_t* re = runEnd.data();
    TbbExec{}.parallelFor(
        "splat-cells", chunks,
        [=](std::size_t ch) {
            const std::size_t b = ch * kChunk, e = std::min(n, b + kChunk);
            uint64_t recent[kRecent];
            for (uint64_t& r : recent) r = ~uint64_t(0);  // no cell packs to all ones
            std::size_t m = 0;
            for (std::size_t i = b; i < e; ++i) {
                int c[3];
                CellKey::cellOf(x[i], invH, c);
                const uint64_t key = packCell(c[0], c[1], c[2]);
                uint64_t& r = recent[(key ^ key >> 21 ^ key >> 42) % kRecent];
                k[b + m] = key;  // kept where it is new (no branch: hits and misses mix)
                m += r != key;
                r = key;
            }
            std::sort(k + b, k + b + m);
            re[ch] = b + std::size_t(std::unique(k + b, k + b + m) - (k + b));
        },
        1);
    // A run of w chunks from chunk a: from[a kChunk, re[a]); two runs merged into `to` there.
    uint64_t *from = keys.data(), *to = out.data();
    for (std::size_t w = 1; w < chunks; w *= 2) {
        TbbExec{}.parallelFor(
            "splat-cells-merge", (chunks + 2 * w - 1) / (2 * w),
            [=](std::size_t p) {
                const std::size_t a = 2 * p * w, b = a + w;
                if (b >= chunks) {
                    std::copy(from + a * kChunk, from + re[a], to + a * kChunk);
                    return;
                }
                re[a] = std::size_t(
                    std::set_union(from + a * kChunk, from + re[a], from + b * kChunk, from + re[b], to + a * kChunk) -
                    to);
            },
            1);
        std::swap(from, to);
    }
    const std::size_t count = chunks ? re[0] : 0;
    if (from != out.data()) std::copy(from, from + count, out.data());
    out.resize(count);
}

/// out = the sorted distinct keys of in - s, in and in + s (in sorted, distinct): the cells
/// dilated by one along the axis whose packCell field has unit s. A shift keeps the order,
/// so this is a merge of three sorted runs.
void dilate(const std::vector<uint64_t>& in, uint64_t s, std::vector<uint64_t>& out) {
    out.clear();
    const std::size_t n = in.size();
    std::size_t a = 0, b = 0, c = 0;  // heads of the runs in - s, in, in + s
    while (c < n) {                   // in + s holds the largest key: it ends last
        uint64_t v = in[c] + s;
        if (b < n && in[b] < v) v = in[b];
        if (a < n && in[a] - s < v) v = in[a] - s;
        out.push_back(v);
        if (a < n && in[a] - s == v) ++a;
        if (b < n && in[b] == v) ++b;
        if (in[c] + s == v) ++c;
    }
}

/// The particles of the occupied cells' grid buckets (SplatCells), copied out in cell order
/// with the weights m q[f] of `fields` fields.
struct CellCopy {
    std::vector<uint32_t> count, start;
    std::vector<float> px, py, pz, w[kMaxSplatFields];
    std::vector<uint64_t> filled;
    SplatCells build(const GridView& g, const std::vector<uint64_t>& occ, const Vec3f* x, const float* mass,
                     const float* const* q, int fields) {
        const std::size_t n = occ.size();
        count.resize(n + 1), start.resize(n + 1);
        const uint64_t* key = occ.data();
        uint32_t *cnt = count.data(), *st = start.data();
        auto bucketOf = [=](std::size_t i) {
            int c[3];
            splat_detail::unpackCell(key[i], c);
            return CellKey::hash(c[0], c[1], c[2], g.mask);
        };
        TbbExec{}.parallelFor("splat-cell-count", n, [=](std::size_t i) {
            const uint32_t b = bucketOf(i);
            cnt[i] = g.cellStart[b + 1] - g.cellStart[b];
        });
        HostOps{}.scan(cnt, st, n);
        px.resize(st[n]), py.resize(st[n]), pz.resize(st[n]);
        float *ox = px.data(), *oy = py.data(), *oz = pz.data(), *ow[kMaxSplatFields] = {};
        for (int f = 0; f < fields; ++f) w[f].resize(st[n]), ow[f] = w[f].data();
        const float* qf[kMaxSplatFields] = {};
        for (int f = 0; f < fields; ++f) qf[f] = q[f];
        TbbExec{}.parallelFor("splat-cell-copy", n, [=](std::size_t i) {
            const uint32_t b = bucketOf(i);
            for (uint32_t k = g.cellStart[b], o = st[i]; k < g.cellStart[b + 1]; ++k, ++o) {
                const uint32_t j = g.order[k];
                ox[o] = x[j].x, oy[o] = x[j].y, oz[o] = x[j].z;
                for (int f = 0; f < fields; ++f) ow[f][o] = mass[j] * (qf[f] ? qf[f][j] : 1.f);
            }
        });
        filled.assign((std::size_t(g.mask) + 64) / 64, 0);
        for (std::size_t i = 0; i < n; ++i) {
            const uint32_t b = bucketOf(i);
            filled[b >> 6] |= uint64_t(1) << (b & 63u);
        }
        SplatCells cells;
        cells.key = key, cells.n = n, cells.start = st;
        cells.px = ox, cells.py = oy, cells.pz = oz;
        for (int f = 0; f < fields; ++f) cells.w[f] = ow[f];
        cells.filled = filled.data();
        return cells;
    }
};

/// splatRound's voxels and bits by a task per brick, for C fields at once: the bricks from
/// the occupied cells by three axis dilations (no sort of 27 keys a cell), the occupied
/// cells' particles copied out in cell order, gatherRun into room for every voxel of a
/// brick, then each field's kept voxels packed in brick order.
template <int C>
std::vector<SparseVoxels> splat(const Vec3f* x, const float* mass, const float* const* q, std::size_t n, float h,
                                float vs, float rho0) {
    static_assert(sizeof(SparseVoxels().ijk[0]) == 3 * sizeof(int32_t), "voxel coordinates are packed");
    HostOps hostOps;
    std::vector<SparseVoxels> out(C);
    for (SparseVoxels& o : out) o.voxelSize = vs;
    if (n == 0) return out;
    NeighborGrid grid;
    grid.build(x, n, h);
    const GridView g = grid.grid();
    std::vector<uint64_t> keys, occ, a, b;
    occupiedCells(x, n, 1.f / h, keys, occ);
    dilate(occ, 1, a);
    dilate(a, uint64_t(1) << 21, b);
    dilate(b, uint64_t(1) << 42, a);
    const std::vector<uint64_t>& bricks = a;
    const std::size_t nBricks = bricks.size();
    CellCopy copy;
    const SplatCells cells = copy.build(g, occ, x, mass, q, C);
    const int per = int(std::ceil(h / vs)) + 1;
    // Room for every voxel of every brick, then each field's kept ones packed.
    std::vector<uint32_t> room(nBricks + 1), start(nBricks + 1), at(nBricks + 1);
    std::array<std::vector<uint32_t>, C> kept;
    const uint64_t* bk = bricks.data();
    {
        uint32_t* r = room.data();
        TbbExec{}.parallelFor("splat-room", nBricks, [=](std::size_t i) {
            int c[3], lo, hi;
            splat_detail::unpackCell(bk[i], c);
            uint32_t total = 1;
            for (int d = 0; d < 3; ++d) {
                splat_detail::brickRange(c[d], h, vs, per, lo, hi);
                total *= hi >= lo ? uint32_t(hi - lo + 1) : 0u;
            }
            r[i] = total;
        });
    }
    hostOps.scan(room.data(), start.data(), nBricks);
    const std::size_t voxels = std::max<std::size_t>(start[nBricks], 1);
    std::array<std::unique_ptr<float[]>, C> val;
    std::array<std::unique_ptr<int32_t[]>, C> ijk;
    splat_detail::RunOut ro;
    ro.start = start.data();
    for (int f = 0; f < C; ++f) {
        val[f].reset(new float[voxels]);
        ijk[f].reset(new int32_t[voxels * 3]);
        kept[f].resize(nBricks + 1);
        ro.val[f] = val[f].get(), ro.ijk[f] = ijk[f].get(), ro.kept[f] = kept[f].data();
    }
    // A task per kRun bricks in key order, gathered in runs of up to kRunBricks of a column
    // (consecutive keys: z + 1, same x and y) that fill at most kGroups groups of voxels
    // together; each run's columns a step on from the last's.
    constexpr std::size_t kRun = 32;
    const uint32_t* rm = room.data();
    TbbExec{}.parallelFor(
        "splat", (nBricks + kRun - 1) / kRun,
        [=](std::size_t r) {
            std::size_t hint[25] = {};
            const std::size_t end = std::min(nBricks, (r + 1) * kRun);
            for (std::size_t i = r * kRun; i < end;) {
                constexpr uint32_t kBatch = splat_detail::kBatch;
                constexpr uint64_t kZ = (uint64_t(1) << 21) - 1;  // packCell's z field
                std::size_t e = i + 1;
                for (uint32_t voxels = rm[i];
                     e < end && e - i < std::size_t(splat_detail::kRunBricks) && bk[e] == bk[e - 1] + 1 &&
                     (bk[e - 1] & kZ) != kZ && voxels + rm[e] <= kBatch;
                     ++e)
                    voxels += rm[e];
                splat_detail::gatherRun<C>(g, cells, x, mass, q, bk + i, int(e - i), h, vs, per, rho0, ro, i, hint);
                i = e;
            }
        },
        1);
    const uint32_t* st = start.data();
    for (int f = 0; f < C; ++f) {
        hostOps.scan(kept[f].data(), at.data(), nBricks);
        const std::size_t m = at[nBricks];
        out[f].ijk.resize(m);
        out[f].value.resize(m);
        const uint32_t *o = at.data(), *k = kept[f].data();
        const float* v = val[f].get();
        const int32_t* c = ijk[f].get();
        float* ov = out[f].value.data();
        int32_t* oc = reinterpret_cast<int32_t*>(out[f].ijk.data());
        TbbExec{}.parallelFor(
            "splat-compact", nBricks,
            [=](std::size_t i) {
                std::copy(v + st[i], v + st[i] + k[i], ov + o[i]);
                std::copy(c + 3 * std::size_t(st[i]), c + 3 * (std::size_t(st[i]) + k[i]), oc + 3 * std::size_t(o[i]));
            },
            64);
    }
    return out;
}

}  // namespace

SparseVoxels splatDensity(const Vec3f* x, const float* mass, std::size_t n, float h, float vs, float rho0) {
    const float* q = nullptr;
    return std::move(splat<1>(x, mass, &q, n, h, vs, rho0)[0]);
}

SparseVoxels splatQuantity(const Vec3f* x, const float* mass, const float* q, std::size_t n, float h, float vs,
                           float rho0) {
    return std::move(splat<1>(x, mass, &q, n, h, vs, rho0)[0]);
}

std::vector<SparseVoxels> splatFields(const Vec3f* x, const float* mass, const float* const* q, int fields,
                                      std::size_t n, float h, float vs, float rho0) {
    static_assert(kMaxSplatFields == 3, "a splat instance per field count");
    switch (fields) {
        case 1:
            return splat<1>(x, mass, q, n, h, vs, rho0);
        case 2:
            return splat<2>(x, mass, q, n, h, vs, rho0);
        case 3:
            return splat<3>(x, mass, q, n, h, vs, rho0);
        default:
            CLOUD_THROW(ValueError, "splatFields: " << fields << " fields, expected 1 to " << kMaxSplatFields);
    }
}

std::vector<const float*> splatFieldArrays(const std::vector<SplatField>& fields, const float* water,
                                           const float* vapor) {
    if (fields.empty() || fields.size() > std::size_t(kMaxSplatFields))
        CLOUD_THROW(ValueError, "splat: " << fields.size() << " fields, expected 1 to " << kMaxSplatFields);
    std::vector<const float*> q;
    for (const SplatField f : fields)
        q.push_back(f == SplatField::Density ? nullptr : f == SplatField::Liquid ? water : vapor);
    return q;
}

std::size_t countInterior(const SdfFieldView& t, float vs) {
    if (!t.valid()) return 0;
    const Vec3f lo = t.boxMin(), hi = t.boxMax();
    int a0[3], a1[3];
    for (int a = 0; a < 3; ++a) a0[a] = int(std::ceil(lo[a] / vs)), a1[a] = int(std::floor(hi[a] / vs));
    return tbb::parallel_reduce(
        tbb::blocked_range<int>(a0[2], a1[2] + 1), std::size_t(0),
        [&](const tbb::blocked_range<int>& r, std::size_t acc) {
            for (int k = r.begin(); k < r.end(); ++k)
                for (int j = a0[1]; j <= a1[1]; ++j)
                    for (int i = a0[0]; i <= a1[0]; ++i) acc += t.phiAt(Vec3f(float(i), float(j), float(k)) * vs) < 0.f;
            return acc;
        },
        std::plus<std::size_t>());
}

OverlapStats overlap(const SparseVoxels& v, float threshold, const SdfFieldView& t, std::size_t targetVoxels) {
    OverlapStats s;
    s.targetVoxels = targetVoxels != ~std::size_t(0) ? targetVoxels : countInterior(t, v.voxelSize);
    // Counts, so a parallel sum is exact: the same numbers whatever the thread count.
    using Counts = std::pair<std::size_t, std::size_t>;  // cloud voxels, and those inside
    const Counts sum = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, v.value.size(), 4096), Counts(0, 0),
        [&](const tbb::blocked_range<std::size_t>& r, Counts acc) {
            for (std::size_t i = r.begin(); i < r.end(); ++i) {
                if (!(v.value[i] > threshold)) continue;
                ++acc.first;
                const auto& c = v.ijk[i];
                if (t.valid() && t.phiAt(Vec3f(float(c[0]), float(c[1]), float(c[2])) * v.voxelSize) < 0.f)
                    ++acc.second;
            }
            return acc;
        },
        [](Counts a, const Counts& b) { return Counts(a.first + b.first, a.second + b.second); });
    s.cloudVoxels = sum.first;
    s.both = sum.second;
    const double uni = double(s.cloudVoxels) + double(s.targetVoxels) - double(s.both);
    s.iou = uni > 0 ? s.both / uni : 0;
    s.coverage = s.targetVoxels ? double(s.both) / s.targetVoxels : 0;
    return s;
}

}  // namespace cloud
