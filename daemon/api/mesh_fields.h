#pragma once

// Every mesh export parameter once (parameter_table.h): the export command's mesh options, the
// API's MeshParameters, and pipeline::MeshParams.

#include <vector>

#include "daemon/api/parameter_table.h"
#include "microvol/v1/microvol.pb.h"
#include "pipeline/export/mesh.h"

namespace microvol::api {

using MeshField = ParameterField<pipeline::MeshParams>;

const std::vector<MeshField>& meshFields();

}  // namespace microvol::api
