#pragma once

// Tells the service manager (systemd, a unit with Type=notify) how the daemon stands, by the
// sd_notify protocol: one datagram on the Unix socket named by $NOTIFY_SOCKET. Without that
// variable (started by hand, by a test, by another supervisor) it does nothing.

#include <string_view>

namespace microvol::daemon {

// `state` is newline-separated assignments, e.g. "READY=1" once every listener accepts
// connections, "STOPPING=1" when a stop begins. Failures are ignored: the service manager only
// learns less.
void notifyServiceManager(std::string_view state);

}  // namespace microvol::daemon
