#pragma once

// microvold's ordered startup and teardown: arguments -> data directory and store -> gRPC server
// on the Unix socket (mode 0660) -> wait for SIGTERM/SIGINT -> stop accepting, finish in-flight
// calls, close the store. Returns the process exit status.

namespace microvol::daemon {

int runDaemon(int argc, char** argv);

}  // namespace microvol::daemon
