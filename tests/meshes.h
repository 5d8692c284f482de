// tests/meshes.h - the optional public test meshes (Stanford, Crane, ...), found at run time,
// and the topology of a mesh (boundary edges and loops, Euler characteristic) for the tests
// of the procedural stand-ins that need no file.
#pragma once

#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "libcloud/geometry/mesh.h"

namespace testutil {

/// Where the optional meshes are: $CLOUD_MESH_DIR when set (even to a folder without them),
/// else ../shared/data/meshes beside the source tree where that exists, else "".
inline std::string meshDir() {
    if (const char* env = std::getenv("CLOUD_MESH_DIR")) return env;
    const std::filesystem::path beside = std::filesystem::path(CLOUD_SOURCE_DIR) / ".." / "shared" / "data" / "meshes";
    std::error_code ec;
    return std::filesystem::is_directory(beside, ec) ? beside.lexically_normal().string() : std::string();
}

/// The path of mesh `name` in meshDir(), or "" where it is not there.
inline std::string findMesh(const std::string& name) {
    const std::string dir = meshDir();
    if (dir.empty()) return "";
    const std::filesystem::path p = std::filesystem::path(dir) / name;
    std::error_code ec;
    return std::filesystem::is_regular_file(p, ec) ? p.string() : std::string();
}

/// How many tests of this run were skipped for a missing mesh (test_main.cpp then exits 77,
/// the SKIP_RETURN_CODE of the `meshes` ctest entries).
inline int& meshSkips() {
    static int n = 0;
    return n;
}

/// The path of mesh `name`, or "" after printing "skipped: NAME not found (scripts/fetch_meshes.sh)"
/// and counting the skip; a test returns at once on "".
inline std::string optionalMesh(const std::string& name) {
    std::string p = findMesh(name);
    if (p.empty()) {
        std::cout << "skipped: " << name << " not found (scripts/fetch_meshes.sh)" << std::endl;
        ++meshSkips();
    }
    return p;
}

struct Topology {
    std::size_t vertices = 0, edges = 0, faces = 0;
    std::size_t boundaryEdges = 0;     ///< edges of one face
    std::size_t nonManifoldEdges = 0;  ///< edges of more than two faces
    std::size_t boundaryLoops = 0;     ///< connected chains of boundary edges
    long euler() const { return long(vertices) - long(edges) + long(faces); }
};

/// Counts over the vertices that faces use, welded by position (loadMesh keeps a vertex per
/// face corner).
inline Topology topology(const cloud::TriMesh& m) {
    std::map<std::array<float, 3>, uint32_t> weld;
    std::vector<uint32_t> id(m.vertices.size());
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
        id[i] =
            weld.emplace(std::array<float, 3>{m.vertices[i].x, m.vertices[i].y, m.vertices[i].z}, uint32_t(weld.size()))
                .first->second;
    std::map<std::pair<uint32_t, uint32_t>, int> edgeFaces;
    std::map<uint32_t, int> used;
    for (const auto& t : m.triangles)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = id[t[k]], b = id[t[(k + 1) % 3]];
            ++edgeFaces[{std::min(a, b), std::max(a, b)}];
            used[a] = 1;
        }
    Topology r;
    r.vertices = used.size(), r.edges = edgeFaces.size(), r.faces = m.triangles.size();
    // Boundary loops: components of the boundary edges (union-find over their vertices).
    std::map<uint32_t, uint32_t> parent;
    auto find = [&](uint32_t v) {
        while (parent[v] != v) v = parent[v] = parent[parent[v]];
        return v;
    };
    for (const auto& [e, n] : edgeFaces) {
        if (n > 2) ++r.nonManifoldEdges;
        if (n != 1) continue;
        ++r.boundaryEdges;
        for (uint32_t v : {e.first, e.second}) parent.emplace(v, v);
        parent[find(e.first)] = find(e.second);
    }
    for (const auto& [v, p] : parent) r.boundaryLoops += v == p;
    return r;
}

}  // namespace testutil
