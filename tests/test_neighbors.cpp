// The neighbour grid: the lists hold exactly the pairs closer than h, and the device's way of
// building the cell table (a stable sort of bucket keys, then NeighborBodies::cellStartAt)
// gives the host's counting-sort table and order bit for bit - the same lists in the same order
// on both sides (the CPU sums them eight at a time, libcloud/sph/lanes.h); and those eight-lane
// passes give the one-lane (device) bodies' results to float rounding.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <sys/mman.h>
#include <unistd.h>

#include "libcloud/sph/neighbor_grid.h"
#include "libcloud/pbf/passes.h"

using namespace cloud;

namespace {
std::vector<Vec3f> cloudOf(std::size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.5f, 0.5f);
    std::vector<Vec3f> x(n);
    for (auto& p : x) p = Vec3f(u(rng), u(rng), 0.3f * u(rng));  // a slab: many empty buckets
    return x;
}
}  // namespace

TEST_CASE("Neighbour lists hold exactly the pairs closer than h, in a fixed order", "[neighbors]") {
    const std::vector<Vec3f> x = cloudOf(3000, 7);
    const float h = 0.05f, skin = 0.2f * h;
    NeighborGrid g;
    g.build(x.data(), x.size(), h + skin);
    g.buildNeighbors(x.data(), x.size(), h + skin);
    g.filterNeighbors(x.data(), x.size(), h);
    const NeighborView nb = g.neighbors();
    std::size_t pairs = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
        std::vector<uint32_t> got(nb.index + nb.begin(i), nb.index + nb.end(i)), want;
        for (std::size_t j = 0; j < x.size(); ++j)
            if (j != i && length2(x[i] - x[j]) < h * h) want.push_back(uint32_t(j));
        std::sort(got.begin(), got.end());
        REQUIRE(got == want);
        pairs += want.size();
    }
    CHECK(pairs > 2 * x.size());  // ~5 neighbours a particle: the test sees real lists
}

TEST_CASE("Particles sorted by cell get the rows NeighborBodies::gather stores", "[neighbors][lanes]") {
    // The simulation sorts the particles by cell before a build: runs of one cell share its
    // candidates on the host. Every row must be gather()'s, entries and order, whether a
    // run is long or a particle is alone; a small table makes buckets repeat around a cell.
    for (std::size_t n : {std::size_t(600), std::size_t(5000)}) {
        std::vector<Vec3f> x = cloudOf(n, unsigned(n) + 3);
        const float scale = n < 1000 ? 0.4f : 1.f;  // several particles a cell either way
        for (auto& p : x) p = p * scale;
        for (std::size_t i = 0; i < 60; ++i) x[i + 100] = x[i];  // coincident pairs
        const float radius = 0.072f;
        std::sort(x.begin(), x.end(), [&](const Vec3f& a, const Vec3f& b) {
            return NeighborBodies::mortonKey(a, 1.f / radius) < NeighborBodies::mortonKey(b, 1.f / radius);
        });
        NeighborGrid g;
        g.build(x.data(), n, radius);
        g.buildNeighbors(x.data(), n, radius);
        const NeighborView built = g.candidates();
        std::vector<uint32_t> row(built.stride);
        std::size_t inRuns = 0;
        for (std::size_t i = 0; i < n; ++i) {
            INFO("n = " << n << ", particle " << i);
            const uint32_t k = NeighborBodies::gather(g.grid(), x.data(), i, radius, built.stride, row.data());
            REQUIRE(k == built.count[i]);
            REQUIRE(std::equal(row.begin(), row.begin() + k, built.index + built.begin(i)));
            int a[3], b[3];
            CellKey::cellOf(x[i], 1.f / radius, a);
            CellKey::cellOf(x[i + 1 < n ? i + 1 : i - 1], 1.f / radius, b);
            inRuns += a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
        }
        CHECK(inRuns > n / 2);  // most particles share their cell with the next one
    }
}

TEST_CASE("A row of exactly as many candidates as slots is rebuilt wider, never truncated", "[neighbors]") {
    // 64 neighbours of particle 0 (at the start stride of 64) all in the cell below its own,
    // which the walk visits first: its own cell comes later, and a 64-slot row would keep
    // particle 0 in its last slot in place of its 64th neighbour (the filter keeps it too,
    // at distance 0). Every particle here has exactly 64 candidates within h.
    const float h = 1.f;
    std::vector<Vec3f> x{Vec3f(0.5f, 0.5f, 0.1f)};
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) x.push_back(Vec3f(0.35f + 0.1f * i, 0.35f + 0.1f * j, -0.45f + 0.1f * k));
    REQUIRE(x.size() == 65);
    NeighborGrid g;
    g.build(x.data(), x.size(), h);
    g.buildNeighbors(x.data(), x.size(), h);
    g.filterNeighbors(x.data(), x.size(), h);
    const NeighborView nb = g.neighbors();
    CHECK(nb.stride > 64);
    for (std::size_t i = 0; i < x.size(); ++i) {
        INFO("particle " << i);
        std::vector<uint32_t> got(nb.index + nb.begin(i), nb.index + nb.end(i));
        std::sort(got.begin(), got.end());
        std::vector<uint32_t> want;
        for (std::size_t j = 0; j < x.size(); ++j)
            if (j != i) want.push_back(uint32_t(j));
        REQUIRE(got == want);
    }
}

TEST_CASE("The device's sort-based cell table equals the host's counting sort", "[neighbors][cuda-parity]") {
    for (std::size_t n : {std::size_t(1), std::size_t(700), std::size_t(20000)}) {
        const std::vector<Vec3f> x = cloudOf(n, unsigned(n));
        const float cell = 0.06f;
        NeighborGrid g;
        g.build(x.data(), n, cell);
        const GridView v = g.grid();
        const uint32_t table = v.mask + 1;
        REQUIRE(table == CellKey::tableSize(n));
        // The device's steps, on the host: bucket keys, a stable sort of 0..n-1 by key (cub's
        // radix sort is stable), then the table from the sorted keys.
        std::vector<uint32_t> key(n), order(n);
        for (std::size_t i = 0; i < n; ++i) key[i] = CellKey::bucketOf(x[i], 1.f / cell, v.mask);
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
        std::vector<uint32_t> sorted(n), start(table + 1, 0xFFFFFFFFu);
        for (std::size_t k = 0; k < n; ++k) sorted[k] = key[order[k]];
        uint32_t* s = start.data();
        const uint32_t* sk = sorted.data();
        TbbExec{}.parallelFor("grid-cells", n + 1,
                              [=](std::size_t k) { NeighborBodies::cellStartAt(k, n, sk, table, s); });
        INFO("n = " << n);
        CHECK(std::equal(start.begin(), start.end(), v.cellStart));
        CHECK(std::equal(order.begin(), order.end(), v.order));
    }
}

namespace {
/// The device's lanes (one neighbour a step) run serially on the host: LanesFor picks the
/// lanes by the executor's backend, so this executor says Cuda.
struct OneLaneExec {
    static constexpr Backend backend = Backend::Cuda;
    template <typename F>
    void parallelFor(const char*, std::size_t n, const F& f) const {
        for (std::size_t i = 0; i < n; ++i) f(i);
    }
};
}  // namespace

TEST_CASE("The host's lane blocks give the one-lane results, lists in the same order", "[neighbors][lanes]") {
    // Clusters of coincident particles (zero distances) and lists of every length mod 8.
    std::vector<Vec3f> x = cloudOf(4000, 11);
    for (std::size_t i = 0; i < 40; ++i) x[i + 40] = x[i];
    const std::size_t n = x.size();
    const float h = 0.06f, skin = 0.2f * h;
    NeighborGrid g;
    g.build(x.data(), n, h + skin);
    g.buildNeighbors(x.data(), n, h + skin);
    g.filterNeighbors(x.data(), n, h);
    const NeighborView nb = g.neighbors();
    // The lists: what NeighborBodies::filter keeps, in its order. The candidates are rebuilt
    // here (radius h + skin) to filter them row by row.
    NeighborGrid c;
    c.build(x.data(), n, h + skin);
    c.buildNeighbors(x.data(), n, h + skin);
    c.filterNeighbors(x.data(), n, h + skin);
    const NeighborView cand = c.neighbors();
    std::vector<uint32_t> row(cand.stride);
    // The candidate rows: what NeighborBodies::gather (the device's body) stores, in its order.
    const NeighborView built = c.candidates();
    for (std::size_t i = 0; i < n; ++i) {
        const uint32_t k = NeighborBodies::gather(c.grid(), x.data(), i, h + skin, built.stride, row.data());
        REQUIRE(k == built.count[i]);
        REQUIRE(std::equal(row.begin(), row.begin() + k, built.index + built.begin(i)));
    }
    bool lengths[8] = {};
    for (std::size_t i = 0; i < n; ++i) {
        const uint32_t k =
            NeighborBodies::filter(x.data(), i, cand.index + cand.begin(i), cand.count[i], h * h, row.data());
        REQUIRE(k == nb.count[i]);
        REQUIRE(std::equal(row.begin(), row.begin() + k, nb.index + nb.begin(i)));
        lengths[k % 8] = true;
    }
    for (bool seen : lengths) CHECK(seen);

    std::vector<float> mass(n), rho8(n), rho1(n), lam8(n), lam1(n);
    for (std::size_t i = 0; i < n; ++i) mass[i] = 1e-4f * (1.f + 0.1f * float(i % 7));
    FluidParams f;
    f.h = h;
    f.relaxation = 1e-3f;
    f.unilateral = false;
    f.scorrK = 0.001f;
    f.scorrW = 1.f / poly6(0.04f * h * h, h);
    densityPass(TbbExec{}, n, x.data(), mass.data(), nb, h, rho8.data());
    densityPass(OneLaneExec{}, n, x.data(), mass.data(), nb, h, rho1.data());
    lambdaPass(TbbExec{}, n, x.data(), mass.data(), nb, f, rho8.data(), lam8.data());
    lambdaPass(OneLaneExec{}, n, x.data(), mass.data(), nb, f, rho1.data(), lam1.data());
    std::vector<Vec3f> n8(n), n1(n), d8(n), d1(n);
    colorNormalPass(TbbExec{}, n, x.data(), mass.data(), rho1.data(), nb, h, n8.data());
    colorNormalPass(OneLaneExec{}, n, x.data(), mass.data(), rho1.data(), nb, h, n1.data());
    deltaPass<true>(TbbExec{}, n, x.data(), mass.data(), lam1.data(), nb, f, d8.data());
    deltaPass<true>(OneLaneExec{}, n, x.data(), mass.data(), lam1.data(), nb, f, d1.data());
    double worstRho = 0, worstLam = 0, worstN = 0, worstD = 0, scaleN = 0, scaleD = 0, scaleLam = 0;
    for (std::size_t i = 0; i < n; ++i) {
        REQUIRE(std::isfinite(lam8[i]));
        REQUIRE(isFinite(d8[i]));
        worstRho = std::max(worstRho, double(std::abs(rho8[i] - rho1[i]) / rho1[i]));
        worstLam = std::max(worstLam, double(std::abs(lam8[i] - lam1[i])));
        worstN = std::max(worstN, double(length(n8[i] - n1[i])));
        worstD = std::max(worstD, double(length(d8[i] - d1[i])));
        scaleLam = std::max(scaleLam, double(std::abs(lam1[i])));
        scaleN = std::max(scaleN, double(length(n1[i])));
        scaleD = std::max(scaleD, double(length(d1[i])));
    }
    // Only the order of the sums differs: float rounding, relative to each field's scale.
    CHECK(worstRho < 1e-5);
    CHECK(worstLam < 1e-5 * scaleLam);
    CHECK(worstN < 1e-5 * scaleN);
    CHECK(worstD < 1e-5 * scaleD);
}

TEST_CASE("The host's lane blocks read no byte past the positions' last entry", "[neighbors][lanes]") {
    // The positions end where a page that may not be read begins: a 16-byte load of the last
    // entry (index n - 1) faults there.
    const std::vector<Vec3f> cloud = cloudOf(3000, 5);
    const std::size_t n = cloud.size(), bytes = n * sizeof(Vec3f);
    const std::size_t page = std::size_t(sysconf(_SC_PAGESIZE)), span = (bytes + page - 1) / page * page;
    void* base = mmap(nullptr, span + page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    REQUIRE(base != MAP_FAILED);
    REQUIRE(mprotect(static_cast<char*>(base) + span, page, PROT_NONE) == 0);
    Vec3f* x = reinterpret_cast<Vec3f*>(static_cast<char*>(base) + span - bytes);
    std::copy(cloud.begin(), cloud.end(), x);
    const float h = 0.06f, skin = 0.2f * h;
    NeighborGrid g;
    g.build(x, n, h + skin);
    g.buildNeighbors(x, n, h + skin);
    g.filterNeighbors(x, n, h);
    const NeighborView nb = g.neighbors();
    std::size_t rowsWithLast = 0;
    for (std::size_t i = 0; i < n; ++i)
        rowsWithLast += std::count(nb.index + nb.begin(i), nb.index + nb.end(i), uint32_t(n - 1));
    REQUIRE(rowsWithLast > 0);  // the last particle has neighbours, so its entry is read
    std::vector<float> mass(n, 1e-4f), rho8(n), rho1(n);
    densityPass(TbbExec{}, n, x, mass.data(), nb, h, rho8.data());
    densityPass(OneLaneExec{}, n, x, mass.data(), nb, h, rho1.data());
    for (std::size_t i = 0; i < n; ++i) REQUIRE(std::abs(rho8[i] - rho1[i]) <= 1e-5f * rho1[i]);
    munmap(base, span + page);
}

namespace {
/// Every row of a and b (n of them) holds the same particles in the same order.
bool sameRows(const NeighborView& a, const NeighborView& b, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i)
        if (!std::equal(a.index + a.begin(i), a.index + a.end(i), b.index + b.begin(i), b.index + b.end(i)))
            return false;
    return true;
}

/// What a phase round hands the lists: particles removed, some kept ones moved, new ones
/// condensed, laid out as phase_step.h's step 4 does (the removed slots below the next count
/// filled in order by the new ones, then by the kept ones beyond that count; new ones left
/// over from the old count on); the patched lists against a build at the references
/// patchNeighbors gives.
struct PatchCase {
    std::vector<Vec3f> ref, pos, newRef;
    std::vector<uint32_t> newOf;
    std::vector<uint8_t> isNew;  ///< per new slot: a condensed particle
    std::size_t nOld = 0, n = 0, movedSlots = 0;
    NeighborGrid lists;
    bool patched = false;

    PatchCase(std::size_t nOld_, int removeEvery, int moveEvery, std::size_t added, float h, float skin) : nOld(nOld_) {
        // The lists built at ref, filtered at positions within skin/2 of it (the step's p).
        ref = cloudOf(nOld, 11);
        std::mt19937 rng(5);
        std::uniform_real_distribution<float> u(-0.2f * skin, 0.2f * skin);
        std::vector<Vec3f> before(nOld);
        for (std::size_t i = 0; i < nOld; ++i) before[i] = ref[i] + Vec3f(u(rng), u(rng), u(rng));
        lists.build(ref.data(), nOld, h + skin);
        lists.buildNeighbors(ref.data(), nOld, h + skin);
        lists.filterNeighbors(before.data(), nOld, h);
        std::vector<uint32_t> removed;
        for (std::size_t i = 0; i < nOld; ++i)
            if (removeEvery > 0 && int(i % removeEvery) == 1) removed.push_back(uint32_t(i));
        n = nOld - removed.size() + added;
        newOf.assign(nOld, kNoSlot);
        std::vector<uint8_t> gone(nOld, 0);
        for (uint32_t i : removed) gone[i] = 1;
        for (std::size_t i = 0; i < nOld; ++i)
            if (!gone[i] && i < n) newOf[i] = uint32_t(i);
        std::size_t next = added;  // the removed slot the next kept particle beyond n takes
        for (std::size_t i = n; i < nOld; ++i)
            if (!gone[i]) newOf[i] = removed[next++], ++movedSlots;
        pos.assign(n, Vec3f(0, 0, 0));
        isNew.assign(n, 1);
        for (std::size_t i = 0; i < nOld; ++i) {
            if (newOf[i] == kNoSlot) continue;
            Vec3f p = before[i];
            if (moveEvery > 0 && int(i % moveEvery) == 2) p += Vec3f(0.3f * h, 0, 0);  // merged: moved
            pos[newOf[i]] = p;
            isNew[newOf[i]] = 0;
        }
        const std::vector<Vec3f> fresh = cloudOf(added, 12);
        for (std::size_t k = 0; k < added; ++k) {
            const std::size_t w = k < removed.size() ? removed[k] : nOld + (k - removed.size());
            REQUIRE(isNew[w]);
            pos[w] = fresh[k];
        }
        newRef.resize(n);
        patched = lists.patchNeighbors(ref.data(), nOld, newOf.data(), pos.data(), n, h + skin, 0.25f * skin * skin, h,
                                       newRef.data());
    }
};
}  // namespace

TEST_CASE("Lists patched after removals, moves and additions equal a build at the new references", "[neighbors]") {
    const float h = 0.05f, skin = 0.2f * h;
    struct Round {
        int removeEvery;
        std::size_t added;
        const char* what;
    };
    // Growth only; an exchange (as many condensed as removed); more removed than condensed
    // (kept particles from the tail move into the holes); more condensed than removed.
    for (const Round r : {Round{0, 300, "growth"}, Round{9, 334, "exchange"}, Round{9, 40, "shrink"},
                          Round{9, 500, "exchange and growth"}}) {
        INFO(r.what << ": removing every " << r.removeEvery << "th, " << r.added << " added");
        PatchCase c(3000, r.removeEvery, r.removeEvery ? 13 : 0, r.added, h, skin);
        REQUIRE(c.patched);
        // References: kept where the particle stayed within skin/2, the position elsewhere.
        std::size_t placed = 0;
        for (std::size_t i = 0; i < c.nOld; ++i) {
            if (c.newOf[i] == kNoSlot) continue;
            const std::size_t w = c.newOf[i];
            const bool moved = r.removeEvery && i % 13 == 2;
            const Vec3f want = moved ? c.pos[w] : c.ref[i];
            REQUIRE((c.newRef[w].x == want.x && c.newRef[w].y == want.y && c.newRef[w].z == want.z));
            placed += moved;
        }
        for (std::size_t w = 0; w < c.n; ++w)
            if (c.isNew[w])
                REQUIRE((c.newRef[w].x == c.pos[w].x && c.newRef[w].y == c.pos[w].y && c.newRef[w].z == c.pos[w].z));
        CHECK((r.removeEvery ? placed > 100 : placed == 0));
        CHECK((std::string(r.what) == "shrink" ? c.movedSlots > 200 : c.movedSlots == 0));
        NeighborGrid fresh;
        fresh.build(c.newRef.data(), c.n, h + skin);
        fresh.buildNeighbors(c.newRef.data(), c.n, h + skin);
        fresh.filterNeighbors(c.pos.data(), c.n, h);
        CHECK(sameRows(c.lists.candidates(), fresh.candidates(), c.n));
        CHECK(sameRows(c.lists.neighbors(), fresh.neighbors(), c.n));
        CHECK(fresh.neighborCount() > 2 * c.n);
    }
}

TEST_CASE("A patch that would change the cell table's size is refused (the lists are rebuilt)", "[neighbors]") {
    const float h = 0.05f, skin = 0.2f * h;
    // 3000 -> about 1000 particles: a table of 2048 buckets instead of 8192.
    PatchCase c(3000, 0, 0, 0, h, skin);  // nothing changed: patched
    CHECK(c.patched);
    std::vector<uint32_t> newOf(3000, kNoSlot);
    std::vector<Vec3f> pos, ref(1000);
    for (std::size_t i = 0; i < 1000; ++i) newOf[i] = uint32_t(i), pos.push_back(c.ref[i]);
    CHECK(!c.lists.patchNeighbors(c.ref.data(), 3000, newOf.data(), pos.data(), pos.size(), h + skin,
                                  0.25f * skin * skin, h, ref.data()));
}

TEST_CASE("The cells near a point: those within the radius, each bucket once, in offset order", "[neighbors]") {
    // Against every one of the 27 cells' box distances, for radii from 0 to the cell size and
    // points anywhere in their cell (on its faces included); then forCellsWithin's buckets
    // against the first cell of each bucket in offset order, with tables of 16 buckets (most
    // points' 27 cells collide) and of 1024.
    const float cell = 0.05f;
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    int repeats = 0;
    for (const uint32_t mask : {15u, 1023u}) {
        GridView v;
        v.invCell = 1.f / cell;
        v.mask = mask;
        for (int t = 0; t < 20000; ++t) {
            const float radius = t % 50 == 0 ? cell : cell * u(rng);
            Vec3f p(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f);
            if (t % 7 == 0) p.x = std::floor(p.x / cell) * cell;  // on a face
            int c[3];
            const uint32_t near = v.cellsNear(p, radius, c);
            uint32_t want = 0;
            std::vector<std::pair<int, uint32_t>> cells;
            for (int o = 0; o < 27; ++o) {
                const int d[3] = {o % 3 - 1, o / 3 % 3 - 1, o / 9 - 1};
                float d2 = 0.f;
                for (int a = 0; a < 3; ++a) {
                    const float lo = p[a] - float(c[a]) * cell, hi = cell - lo;
                    d2 += d[a] < 0 ? lo * lo : (d[a] > 0 ? hi * hi : 0.f);
                }
                if (d2 >= radius * radius) continue;
                want |= 1u << o;
                const uint32_t b = CellKey::hash(c[0] + d[0], c[1] + d[1], c[2] + d[2], mask);
                bool seen = false;
                for (const auto& e : cells) seen |= e.second == b;
                if (seen)
                    ++repeats;
                else
                    cells.emplace_back(o, b);
            }
            REQUIRE(near == want);
            std::vector<std::pair<int, uint32_t>> got;
            v.forCellsWithin(p, radius, [&](int o, uint32_t b) { got.emplace_back(o, b); });
            REQUIRE(got == cells);
        }
    }
    CHECK(repeats > 10000);  // the small table's collisions were exercised
}
