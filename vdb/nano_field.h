// vdb/nano_field.h - the dense target field as NanoVDB grids (libcloud/geometry/sdf_nano.h reads them).
#pragma once

#include "libcloud/geometry/sdf_nano.h"

namespace cloud {

/// The field's box as NanoVDB grids "sdf" and "sdf_gradient" (every box voxel active, voxel
/// (0,0,0) at the field's origin), built through OpenVDB (toLevelSetGrids, then
/// nanovdb::openToNanoVDB). Costs ~the dense field's bytes again, once per target.
NanoSdfBytes toNanoSdf(const SdfField& field);

}  // namespace cloud
