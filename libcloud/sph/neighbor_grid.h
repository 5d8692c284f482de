// libcloud/sph/neighbor_grid.h - uniform hashed grid of cell size h, built by counting sort,
// and the compressed neighbour lists (CSR) that the PBF passes read.
//
// Cells are hashed into a power-of-two table (no bound on the domain: a source 10 m away
// costs nothing extra). Building is a counting sort over the hash keys: count, exclusive
// scan, stable scatter - the same structure the CUDA side builds with a device sort. The
// order of particles within a cell is their index order, so everything downstream is
// deterministic whatever the thread count. No per-particle heap allocation: the buffers
// grow geometrically and are reused step after step.
#pragma once

#include <cstdint>
#include <vector>

#include "libcloud/core/parallel.h"
#include "libcloud/core/vec.h"

namespace cloud {

/// The slot of a particle that a phase round removed (NeighborGrid::patchNeighbors' newOf).
constexpr uint32_t kNoSlot = 0xFFFFFFFFu;

struct CellKey {
    CLOUD_HD_INLINE static void cellOf(const Vec3f& p, float invCell, int c[3]) {
        c[0] = int(floorf(p.x * invCell));
        c[1] = int(floorf(p.y * invCell));
        c[2] = int(floorf(p.z * invCell));
    }
    CLOUD_HD_INLINE static uint32_t hash(int x, int y, int z, uint32_t mask) {
        return (uint32_t(x) * 73856093u ^ uint32_t(y) * 19349663u ^ uint32_t(z) * 83492791u) & mask;
    }
    /// The table bucket of the cell holding p.
    CLOUD_HD_INLINE static uint32_t bucketOf(const Vec3f& p, float invCell, uint32_t mask) {
        int c[3];
        cellOf(p, invCell, c);
        return hash(c[0], c[1], c[2], mask);
    }
    /// Table size for n particles: a power of two >= 2n, at least 1024.
    static std::size_t tableSize(std::size_t n) {
        std::size_t table = 1024;
        while (table < 2 * n) table <<= 1;
        return table;
    }
};

/// Read-only view of the built grid: sorted particle order and the table's cell ranges.
struct GridView {
    float invCell = 1.f;
    uint32_t mask = 0;                    ///< table size - 1
    const uint32_t* cellStart = nullptr;  ///< tableSize + 1 entries, ranges into `order`
    const uint32_t* order = nullptr;      ///< particle indices sorted by hash key

    /// Call f(j) for every particle j in the 27 cells around p (each bucket once even when
    /// two cells hash to the same bucket). Candidates only: the caller checks |p - x_j| < h.
    template <typename F>
    CLOUD_HD_INLINE void forCandidates(const Vec3f& p, const F& f) const {
        forCandidatesWithin(p, 1e30f, f);
    }

    /// The same, skipping the cells whose box lies farther than `radius` (<= the cell size)
    /// from p: about 21 of the 27 cells on average, and the emptiest ones.
    template <typename F>
    CLOUD_HD_INLINE void forCandidatesWithin(const Vec3f& p, float radius, const F& f) const {
        forCellsWithin(p, radius, [&](int, uint32_t b) {
            for (uint32_t k = cellStart[b]; k < cellStart[b + 1]; ++k) f(order[k]);
        });
    }

    /// The buckets forCandidatesWithin reads, in its order: f(o, b) for the cell at offset
    /// o = (dx + 1) + 3 (dy + 1) + 9 (dz + 1) from p's cell (o ascending), b its bucket; the
    /// cells of cellsNear only, and not a bucket that an earlier of them hashed to.
    template <typename F>
    CLOUD_HD_INLINE void forCellsWithin(const Vec3f& p, float radius, const F& f) const {
        int c[3];
        const uint32_t near = cellsNear(p, radius, c);
        // Two cells share a bucket only on a hash collision: a bit per bucket's low 6 bits
        // rules most repeats out before the list of buckets seen is searched.
        uint32_t seen[27];
        int nseen = 0;
        uint64_t low = 0;
        for (int o = 0; o < 27; ++o) {
            if (!(near >> o & 1u)) continue;
            const uint32_t b = bucketAt(c, o);
            const uint64_t bit = uint64_t(1) << (b & 63u);
            if (low & bit) {
                bool dup = false;
                for (int s = 0; s < nseen; ++s) dup |= seen[s] == b;
                if (dup) continue;
            }
            low |= bit;
            seen[nseen++] = b;
            f(o, b);
        }
    }

    /// The cell of p (into c) and a bit per offset o (as in forCellsWithin) whose cell's box
    /// does not lie `radius` or farther from p.
    CLOUD_HD_INLINE uint32_t cellsNear(const Vec3f& p, float radius, int c[3]) const {
        CellKey::cellOf(p, invCell, c);
        // Distance from p to the lower and upper face of its cell, per axis.
        float lo[3], hi[3];
        const float cell = 1.f / invCell;
        for (int a = 0; a < 3; ++a) {
            lo[a] = p[a] - float(c[a]) * cell;
            hi[a] = cell - lo[a];
            lo[a] *= lo[a];
            hi[a] *= hi[a];
        }
        const float r2 = radius * radius;
        uint32_t near = 0;
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const float d2 = (dx < 0 ? lo[0] : (dx > 0 ? hi[0] : 0.f)) +
                                     (dy < 0 ? lo[1] : (dy > 0 ? hi[1] : 0.f)) +
                                     (dz < 0 ? lo[2] : (dz > 0 ? hi[2] : 0.f));
                    if (!(d2 >= r2)) near |= 1u << ((dx + 1) + 3 * (dy + 1) + 9 * (dz + 1));
                }
        return near;
    }

    /// The bucket of the cell at offset o from cell c.
    CLOUD_HD_INLINE uint32_t bucketAt(const int c[3], int o) const {
        return CellKey::hash(c[0] + o % 3 - 1, c[1] + o / 3 % 3 - 1, c[2] + o / 9 - 1, mask);
    }
};

/// Neighbour lists in fixed-stride slots, count[i] of them for particle i, in one of two
/// layouts. Row-major (pitch 0, the host's): index[i * stride .. i * stride + count[i]), so
/// that the host's lane blocks load 8 slots at once (the stride is a multiple of 32,
/// NeighborBodies::grow). Interleaved (pitch = n, the device's): entry e of i at
/// index[i + e * pitch], so that the threads of a warp read their e-th entries side by side.
/// A loop walks k = begin(i); k < end(i); k += step() (the host's lane blocks need pitch 0).
/// One pass fills them (no count-then-fill).
struct NeighborView {
    uint32_t stride = 0;
    const uint32_t* count = nullptr;
    const uint32_t* index = nullptr;
    std::size_t n = 0;  ///< rows (particles); the host's lane blocks read the arrays' last entry with care
    std::size_t pitch = 0;
    // 64-bit offsets: n * stride passes 2^32 from 67M particles at stride 64.
    CLOUD_HD_INLINE std::size_t begin(std::size_t i) const { return pitch ? i : i * stride; }
    CLOUD_HD_INLINE std::size_t step() const { return pitch ? pitch : 1; }
    CLOUD_HD_INLINE std::size_t end(std::size_t i) const { return begin(i) + std::size_t(count[i]) * step(); }
};

/// The per-particle bodies of a neighbour build, shared by the TBB builder below and the
/// CUDA one (cuda/cuda_simulation.cu), so that both produce the same lists in the same order.
struct NeighborBodies {
    /// Morton code (21 bits per axis, x lowest) of the cell of size 1/invCell holding p.
    CLOUD_HD_INLINE static uint64_t mortonKey(const Vec3f& p, float invCell) {
        int c[3];
        CellKey::cellOf(p, invCell, c);
        uint64_t k = 0;
        for (int b = 0; b < 21; ++b)
            for (int a = 0; a < 3; ++a) k |= uint64_t((uint32_t(c[a] + (1 << 20)) >> b) & 1u) << (3 * b + a);
        return k;
    }
    /// Candidates j != i closer than h into the row out[0], out[step], .. (stride slots; step
    /// 1 or the interleaved pitch, see NeighborView); returns how many there are. The last
    /// slot takes the stores past a full row, so a row holds stride - 1: a count of stride or
    /// more overflowed (fits() is false) and the build repeats with grow()'s stride.
    CLOUD_HD_INLINE static uint32_t gather(const GridView& g, const Vec3f* x, std::size_t i, float h, uint32_t stride,
                                           uint32_t* out, std::size_t step = 1) {
        uint32_t c = 0;
        const Vec3f xi = x[i];
        const float h2 = h * h;
        const uint32_t last = stride - 1;
        g.forCandidatesWithin(xi, h, [&](uint32_t j) {
            // Branch-free (kept/dropped is random in a moving cloud; mispredictions cost more
            // than stores): every candidate is stored at out[c], the dropped ones overwritten
            // by the next; once c reaches the last slot the row is full (see fits()).
            out[std::size_t(c < last ? c : last) * step] = j;
            c += (j != i && length2(xi - x[j]) < h2) ? 1u : 0u;
        });
        return c;
    }
    /// Whether a row of `stride` slots holds a gather() of `count` candidates. At count ==
    /// stride the last slot may hold a dropped candidate (a later store overwrote the kept one).
    CLOUD_HD_INLINE static bool fits(uint32_t count, uint32_t stride) { return count < stride; }
    /// The stride that fits a gather() of `most` candidates: the next multiple of 32 (not a
    /// doubling: a lattice at h = 2d and skin 0.2 h has ~56 candidates, and a compressed one's
    /// few rows of 64 would double the lists' 512 B a particle where 96 slots hold them).
    CLOUD_HD_INLINE static uint32_t grow(uint32_t stride, uint32_t most) {
        return fits(most, stride) ? stride : (most + 1 + 31) / 32 * 32;
    }
    /// The cell table from bucket keys sorted stably (the device's radix sort): for slot k of
    /// n + 1, cellStart[b] = k for every bucket b whose first key >= b sits at slot k, i.e.
    /// cellStart[b] = the number of keys < b, as the host's counting sort gives. Each entry
    /// of cellStart[0, table] is written once; no atomics.
    CLOUD_HD_INLINE static void cellStartAt(std::size_t k, std::size_t n, const uint32_t* sortedKeys, uint32_t table,
                                            uint32_t* cellStart) {
        const uint32_t lo = k == 0 ? 0u : sortedKeys[k - 1] + 1;
        const uint32_t hi = k == n ? table : sortedKeys[k];
        for (uint32_t b = lo; b <= hi; ++b) cellStart[b] = uint32_t(k);
    }
    /// The buckets forCellsWithin(p, radius) visits, in its order, into bucket[27]; their count.
    CLOUD_HD_INLINE static int bucketsAround(const GridView& g, const Vec3f& p, float radius, uint32_t* bucket) {
        int nb = 0;
        g.forCellsWithin(p, radius, [&](int, uint32_t b) { bucket[nb++] = b; });
        return nb;
    }
    /// The rank of `b` among bucket[0, nb) (nb when absent).
    CLOUD_HD_INLINE static int rankOf(const uint32_t* bucket, int nb, uint32_t b) {
        int r = 0;
        while (r < nb && bucket[r] != b) ++r;
        return r;
    }
    /// Sorts ins[0, nins) (ascending indices) stably by the rank of their buckets key[].
    CLOUD_HD_INLINE static void sortByRank(const uint32_t* bucket, int nb, const uint32_t* key, uint32_t* ins,
                                           uint32_t nins) {
        for (uint32_t a = 1; a < nins; ++a) {
            const uint32_t v = ins[a];
            const int rv = rankOf(bucket, nb, key[v]);
            uint32_t b = a;
            while (b > 0 && rankOf(bucket, nb, key[ins[b - 1]]) > rv) ins[b] = ins[b - 1], --b;
            ins[b] = v;
        }
    }
    /// Row w of the candidate lists after a phase round moved or removed some particles (old j
    /// -> newOf[j], kNoSlot where removed) and placed some anew (`placed`, new indices): its
    /// old row `old` (old indices; w neither removed nor placed) without the removed and
    /// placed ones, merged with the placed ones `ins` (ascending, closer than `radius` at the
    /// reference positions ref) into out[0, stride). An old entry that stays is a particle
    /// that kept its slot (one that moved is placed), so the old row's order holds. The order
    /// is gather()'s over the grid built at ref: by the rank of a candidate's bucket (key, new
    /// indices) in forCellsWithin's order around ref[w], then by index. `ins` is sorted in
    /// place. Returns the count; fits() as for gather().
    CLOUD_HD_INLINE static uint32_t patchRow(const GridView& g, const Vec3f* ref, std::size_t w, float radius,
                                             const uint32_t* key, const uint32_t* old, uint32_t nold,
                                             const uint32_t* newOf, const uint8_t* placed, uint32_t* ins, uint32_t nins,
                                             uint32_t stride, uint32_t* out) {
        const uint32_t last = stride - 1;
        uint32_t c = 0, e = 0;
        // The next surviving old candidate; false past the last.
        uint32_t j = 0;
        int rj = -1;  // j's rank, -1 until needed
        auto nextOld = [&]() {
            rj = -1;
            while (e < nold) {
                const uint32_t o = old[e++];
                if (newOf[o] == kNoSlot || placed[newOf[o]]) continue;
                j = newOf[o];
                return true;
            }
            return false;
        };
        bool haveOld = nextOld();
        if (nins > 0) {
            uint32_t bucket[27];
            const int nb = bucketsAround(g, ref[w], radius, bucket);
            sortByRank(bucket, nb, key, ins, nins);
            for (uint32_t k = 0; k < nins; ++k) {
                const uint32_t t = ins[k];
                const int rt = rankOf(bucket, nb, key[t]);
                while (haveOld) {
                    if (rj < 0) rj = rankOf(bucket, nb, key[j]);
                    if (rj > rt || (rj == rt && j > t)) break;
                    out[c < last ? c : last] = j, ++c;
                    haveOld = nextOld();
                }
                out[c < last ? c : last] = t, ++c;
            }
        }
        // The rest of the old row keeps its order.
        for (; haveOld; haveOld = nextOld()) out[c < last ? c : last] = j, ++c;
        return c;
    }
    /// patchRow where nothing was removed or placed anew among the old rows (only new
    /// particles joined): row[0, count) merged in place with ins[0, nins); the new count.
    /// Returns count + nins; when that does not fit the stride the row is left as it was.
    CLOUD_HD_INLINE static uint32_t insertRow(const GridView& g, const Vec3f* ref, std::size_t w, float radius,
                                              const uint32_t* key, uint32_t* row, uint32_t count, uint32_t* ins,
                                              uint32_t nins, uint32_t stride) {
        const uint32_t total = count + nins;
        if (nins == 0 || !fits(total, stride)) return total;
        uint32_t bucket[27];
        const int nb = bucketsAround(g, ref[w], radius, bucket);
        sortByRank(bucket, nb, key, ins, nins);
        // From the back: the larger of the last old entry and the last insert goes last.
        uint32_t e = count, k = nins, at = total;
        int rj = -1;  // the rank of row[e - 1], -1 until needed
        while (k > 0) {
            const uint32_t t = ins[k - 1];
            const int rt = rankOf(bucket, nb, key[t]);
            if (e > 0 && rj < 0) rj = rankOf(bucket, nb, key[row[e - 1]]);
            const uint32_t j = e > 0 ? row[e - 1] : 0;
            if (e > 0 && (rj > rt || (rj == rt && j > t))) {
                row[--at] = row[--e];
                rj = -1;
            } else {
                row[--at] = t, --k;
            }
        }
        return total;
    }
    /// Keep the candidates cand[0], cand[step], .. (ncand of them) of i closer than sqrt(h2) at
    /// positions x, in order, into out's row of the same layout.
    CLOUD_HD_INLINE static uint32_t filter(const Vec3f* x, std::size_t i, const uint32_t* cand, uint32_t ncand,
                                           float h2, uint32_t* out, std::size_t step = 1) {
        const Vec3f xi = x[i];
        uint32_t k = 0;
        // Branch-free: write every candidate, advance past the kept ones (3x faster on the
        // host, measured side by side); the row has room since k <= e < ncand < stride.
        for (uint32_t e = 0; e < ncand; ++e) {
            const uint32_t j = cand[std::size_t(e) * step];
            out[std::size_t(k) * step] = j;
            k += length2(xi - x[j]) < h2 ? 1u : 0u;
        }
        return k;
    }
};

/// Host-side builder (TBB).
class NeighborGrid {
public:
    /// Build the grid over positions `x` (n of them) with cell size `cell` (m).
    void build(const Vec3f* x, std::size_t n, float cell);
    /// Build neighbour lists (every j != i with |x_i - x_j| < h) from the built grid. The
    /// slot stride starts at 64 and grows (and the pass repeats) if a particle has 64 or more.
    void buildNeighbors(const Vec3f* x, std::size_t n, float h);

    /// After a phase round: the grid and candidate lists (radius `radius`) of the n particles
    /// that the round made from the nOld ones these lists hold (old i -> newOf[i], kNoSlot
    /// where removed; the slots no old particle took hold new ones), then the exact lists
    /// within h at pos. A kept particle in its own slot within sqrt(keep2) of its reference
    /// position oldRef[i] (the skin check's bound) keeps it; one moved to another slot keeps
    /// it too but is placed (its row gathered again), and a new one, or one the round moved
    /// farther, is placed at pos. The new references go to ref (n). Only the rows of placed
    /// particles are gathered, and only the rows next to a placed or removed one are merged
    /// again (the others stay as they are), giving the same lists, in the same order, as
    /// build(ref) and buildNeighbors(ref). The exact lists must be the ones at pos of the
    /// particles the round neither moved nor removed (the step's, filtered at p before the
    /// round): only the rows that changed are filtered again. False (the lists unusable:
    /// rebuild them) when the cell table would change size or a row would overflow the stride.
    bool patchNeighbors(const Vec3f* oldRef, std::size_t nOld, const uint32_t* newOf, const Vec3f* pos, std::size_t n,
                        float radius, float keep2, float h, Vec3f* ref);

    /// From the candidate lists of the last buildNeighbors (radius h(1+skin)), keep the
    /// pairs closer than h at positions x: the exact lists the passes read. One cheap pass
    /// over ~2x the neighbours instead of a grid walk over ~6x.
    void filterNeighbors(const Vec3f* x, std::size_t n, float h);

    GridView grid() const { return {mInvCell, mMask, mCellStart.data(), mOrder.data()}; }
    /// The exact lists (after filterNeighbors).
    NeighborView neighbors() const { return {mStride, mExactCount.data(), mExactIndex.data(), mExactCount.size()}; }
    /// The candidate lists (of the last buildNeighbors or patchNeighbors).
    NeighborView candidates() const { return {mStride, mCount.data(), mIndex.data(), mCount.size()}; }
    const std::vector<uint32_t>& order() const { return mOrder; }
    std::size_t neighborCount() const;
    std::size_t bytes() const;
    /// Bytes a particle needs at `stride` list slots: its key, order, count and exact count
    /// (4 x 4), its share of the cell table and the scatter copy (<= 4 entries each, 2 x 16)
    /// and the candidate and exact lists (2 x 4 x stride).
    static std::size_t bytesPerParticle(unsigned stride = 64) { return 4 * 4 + 2 * 16 + 2 * 4 * std::size_t(stride); }

private:
    /// filterNeighbors of rows[0, count) (rows null: of the first count).
    void filterRows(const Vec3f* x, const uint32_t* rows, std::size_t count, float h);

    float mInvCell = 1.f;
    uint32_t mMask = 0;
    uint32_t mStride = 64;
    std::vector<uint32_t> mKey, mCellStart, mOrder, mIndex, mCount, mScatter, mExactIndex, mExactCount;
    // patchNeighbors: placed flags and list, the old index of each slot, the rows merged
    // again, the placed ones inserted into each row (CSR).
    std::vector<uint8_t> mPlaced, mRedo;
    std::vector<uint32_t> mPlacedList, mOldOf, mInsStart, mIns;
};

}  // namespace cloud
