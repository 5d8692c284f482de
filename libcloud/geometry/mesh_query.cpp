#include "libcloud/geometry/mesh_query.h"

#include "libcloud/geometry/geometry.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>

#include "libcloud/core/error.h"

namespace cloud {

struct MeshQuery::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    float scale = 1.f;  // mesh size, for ray epsilons
};

MeshQuery::MeshQuery(const TriMesh& mesh) : mImpl(new Impl), mMesh(&mesh) {
    validateMesh(mesh);
    mImpl->device = rtcNewDevice(nullptr);
    if (!mImpl->device)
        CLOUD_THROW(Error, "Embree: cannot create a device (error " << rtcGetDeviceError(nullptr) << ")");
    mImpl->scene = rtcNewScene(mImpl->device);
    rtcSetSceneFlags(mImpl->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(mImpl->scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry geom = rtcNewGeometry(mImpl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), mesh.vertices.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), mesh.triangles.size()));
    if (!vb || !ib) CLOUD_THROW(ResourceError, "Embree: cannot allocate geometry buffers");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        vb[3 * i] = mesh.vertices[i].x;
        vb[3 * i + 1] = mesh.vertices[i].y;
        vb[3 * i + 2] = mesh.vertices[i].z;
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) ib[3 * t + k] = mesh.triangles[t][k];
    rtcCommitGeometry(geom);
    rtcAttachGeometry(mImpl->scene, geom);
    rtcReleaseGeometry(geom);
    rtcCommitScene(mImpl->scene);
    mLo = mesh.boundsMin();
    mHi = mesh.boundsMax();
    mImpl->scale = std::max(1e-6f, length(mHi - mLo));
}

MeshQuery::~MeshQuery() {
    if (mImpl->scene) rtcReleaseScene(mImpl->scene);
    if (mImpl->device) rtcReleaseDevice(mImpl->device);
}

// Count the surface crossings of the ray org + t dir, t > 0 (dir unit length). Hits closer
// together than a tiny epsilon are one crossing (an edge or vertex shared by triangles).
int MeshQuery::countCrossings(const Vec3f& org, const Vec3f& dir, std::vector<float>* ts) const {
    const float eps = 1e-6f * mImpl->scale;
    float tnear = 0.f;
    int count = 0;
    RTCIntersectContext ctx;
    for (int guard = 0; guard < 100000; ++guard) {
        rtcInitIntersectContext(&ctx);
        RTCRayHit rh;
        rh.ray.org_x = org.x;
        rh.ray.org_y = org.y;
        rh.ray.org_z = org.z;
        rh.ray.dir_x = dir.x;
        rh.ray.dir_y = dir.y;
        rh.ray.dir_z = dir.z;
        rh.ray.tnear = tnear;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.flags = 0;
        rh.ray.time = 0.f;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(mImpl->scene, &ctx, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) break;
        if (ts) ts->push_back(rh.ray.tfar);
        ++count;
        tnear = rh.ray.tfar + eps;
    }
    return count;
}

namespace {
struct ClosestQuery {
    const TriMesh* mesh;
    Vec3f p;
    float best2;
    int tri;
};

bool closestCallback(RTCPointQueryFunctionArguments* args) {
    auto* q = static_cast<ClosestQuery*>(args->userPtr);
    const auto& t = q->mesh->triangles[args->primID];
    const float d2 =
        pointTriangleDistance2(q->p, q->mesh->vertices[t[0]], q->mesh->vertices[t[1]], q->mesh->vertices[t[2]]);
    if (d2 < q->best2) {
        q->best2 = d2;
        q->tri = int(args->primID);
        args->query->radius = std::sqrt(d2);
        return true;  // the query radius shrank
    }
    return false;
}
}  // namespace

float MeshQuery::closestDistance(const Vec3f& p, float maxDist, int* triangle) const {
    RTCPointQuery query;
    query.x = p.x;
    query.y = p.y;
    query.z = p.z;
    query.time = 0.f;
    query.radius = maxDist;
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    ClosestQuery q{mMesh, p, maxDist * maxDist, -1};
    rtcPointQuery(mImpl->scene, &query, &ctx, closestCallback, &q);
    if (triangle) *triangle = q.tri;
    return q.tri >= 0 ? std::sqrt(q.best2) : maxDist;
}

bool MeshQuery::inside(const Vec3f& p) const {
    // Seven directions well spread over the sphere and off every axis and diagonal, so
    // that lattice-aligned meshes (boxes) are never grazed.
    static const Vec3f dirs[7] = {{0.5774f, 0.6318f, 0.5172f},   {-0.6851f, 0.4322f, 0.5865f},
                                  {0.3113f, -0.8047f, 0.5055f},  {-0.4472f, -0.3711f, -0.8139f},
                                  {0.8230f, -0.2917f, -0.4873f}, {-0.2012f, 0.9231f, -0.3278f},
                                  {-0.9159f, -0.3346f, 0.2216f}};
    int votes = 0;
    for (const auto& d : dirs) votes += (countCrossings(p, d * (1.f / length(d)), nullptr) & 1) ? 1 : -1;
    return votes > 0;
}

std::vector<uint8_t> MeshQuery::classifyLattice(const Vec3f& origin, float spacing, const int n[3]) const {
    const std::size_t total = std::size_t(n[0]) * n[1] * n[2];
    // Per point: low nibble counts inside votes, high nibble outside votes.
    std::vector<uint8_t> votes(total, 0);
    auto index = [&](int i, int j, int k) { return std::size_t(i) + std::size_t(n[0]) * (j + std::size_t(n[1]) * k); };
    // Irrational sub-voxel offsets keep lines off faces and edges that lie on lattice planes.
    const float jit[3] = {0.000731f * spacing, 0.000419f * spacing, 0.000577f * spacing};
    for (int a = 0; a < 3; ++a) {
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        tbb::parallel_for(0, n[c], [&](int kc) {
            std::vector<float> ts;
            for (int kb = 0; kb < n[b]; ++kb) {
                Vec3f org = origin;
                org[b] += kb * spacing + jit[b];
                org[c] += kc * spacing + jit[c];
                // Start the ray before the mesh along axis a.
                const float start = std::min(origin[a], mLo[a]) - spacing;
                org[a] = start;
                Vec3f dir(0, 0, 0);
                dir[a] = 1.f;
                ts.clear();
                countCrossings(org, dir, &ts);
                if (ts.size() & 1) continue;  // odd: not a closed crossing pattern, abstain
                std::size_t h = 0;
                int idx[3];
                idx[b] = kb;
                idx[c] = kc;
                for (int ia = 0; ia < n[a]; ++ia) {
                    const float t = origin[a] + ia * spacing - start;
                    while (h < ts.size() && ts[h] < t) ++h;
                    idx[a] = ia;
                    uint8_t& v = votes[index(idx[0], idx[1], idx[2])];
                    v += (h & 1) ? 0x01 : 0x10;
                }
            }
        });
    }
    std::vector<uint8_t> result(total);
    std::atomic<std::size_t> fallback{0};
    tbb::parallel_for(0, n[2], [&](int k) {
        std::size_t local = 0;
        for (int j = 0; j < n[1]; ++j)
            for (int i = 0; i < n[0]; ++i) {
                const std::size_t id = index(i, j, k);
                const int in = votes[id] & 0x0F, out = votes[id] >> 4;
                if (in != out) {
                    result[id] = in > out;
                } else {
                    ++local;
                    result[id] = inside(origin + Vec3f(float(i), float(j), float(k)) * spacing);
                }
            }
        fallback += local;
    });
    mLastFallback = fallback;
    return result;
}

}  // namespace cloud
