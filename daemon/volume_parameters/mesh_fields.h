#pragma once

// Every mesh export parameter once (daemon/parameters/parameter_field.h): the export command's mesh
// options, the API's MeshParameters, and pipeline::MeshParams.

#include <vector>

#include "daemon/parameters/parameter_field.h"
#include "pipeline/export/mesh.h"

namespace microvol::api {

using MeshField = ParameterField<pipeline::MeshParams>;

const std::vector<MeshField>& meshFields();

}  // namespace microvol::api
