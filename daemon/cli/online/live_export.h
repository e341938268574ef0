#pragma once

// `microvol export --session N`: a session's live volume exported by microvold. The options are
// parsed by the export command (the mesh's by daemon/volume_parameters/mesh_fields.h) into the
// request.

#include <string>

#include "microvol/v1/microvol.pb.h"

namespace microvol::cli {

// Streams the export (OME-TIFF or a mesh, request.format() its name) into a temporary file
// beside `output`, then moves it into place; a short stream or an error leaves nothing. Prints
// the daemon's progress on a terminal and the JSON report. Returns the exit code.
int exportThroughDaemon(const v1::ExportRequest& request, const std::string& output);

// The daemon writes the OME-Zarr store at request.path() on its host (the socket is local, so
// that is this host), live until request.until_slices() or Ctrl-C. Prints progress (a terminal)
// or, live, one JSON line per update, then the JSON report. Returns the exit code.
int exportZarrThroughDaemon(const v1::ExportZarrRequest& request, const std::string& output);

}  // namespace microvol::cli
