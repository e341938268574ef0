#pragma once

// What every online subcommand shares: the --socket or --address choice, a stub for microvold,
// deadlines (with the token when remote), and the one-line error report for a failed call.

#include <chrono>
#include <memory>
#include <string>
#include <string_view>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "microvol/v1/microvol.grpc.pb.h"
#include "pipeline/core/error.h"

namespace microvol::cli {

// The socket chosen by --socket (default /run/microvol/microvold.sock).
std::string& socketOption();
// The daemon: on the Unix socket, or with --address over TLS (the token in every context).
std::unique_ptr<v1::Microvol::Stub> connect();
// Checks --address/--token-file/--ca after parsing and reads the token; errors name the file.
Status checkRemoteOptions();
// "microvol <command>: <status message>" on stderr; returns the failure exit status.
int reportStatus(std::string_view command, const grpc::Status& status);
// A context whose call must finish within `timeout` (zero: no deadline, for streams that end
// when the user says so).
std::unique_ptr<grpc::ClientContext> contextWithDeadline(
    std::chrono::seconds timeout = std::chrono::seconds(10));

// A slice as the online commands print it (one JSON object per line).
nlohmann::json sliceJson(const v1::Slice& slice);

}  // namespace microvol::cli
