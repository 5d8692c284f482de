// The neighbour grid: the lists hold exactly the pairs closer than h, and the device's way of
// building the cell table (a stable sort of bucket keys, then NeighborBodies::cellStartAt)
// gives the host's counting-sort table and order bit for bit - the ordering that lets the CPU
// and the CUDA simulation sum neighbours in the same order.
#include <catch2/catch.hpp>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "libcloud/neighbor_grid.h"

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
