#include "vdb/nano_field.h"

#include <nanovdb/util/OpenToNanoVDB.h>

#include "libcloud/core/error.h"
#include "vdb/dense_field.h"

namespace cloud {

namespace {
std::vector<uint8_t> bytesOf(const nanovdb::GridHandle<nanovdb::HostBuffer>& h) {
    return std::vector<uint8_t>(h.data(), h.data() + h.size());
}
}  // namespace

NanoSdfBytes toNanoSdf(const SdfField& field) {
    if (field.phi.empty()) CLOUD_THROW(ValueError, "toNanoSdf: the field is empty");
    const openvdb::GridPtrVec grids = toLevelSetGrids(field);
    NanoSdfBytes out;
    out.phi = bytesOf(nanovdb::openToNanoVDB(*openvdb::gridPtrCast<openvdb::FloatGrid>(grids[0])));
    if (grids.size() > 1)
        out.grad = bytesOf(nanovdb::openToNanoVDB(*openvdb::gridPtrCast<openvdb::Vec3fGrid>(grids[1])));
    return out;
}

}  // namespace cloud
